"""The maneuver task as Gymnasium environments: ``sat_attitude_env/Maneuver-v0``
(:class:`ManeuverEnv`) and its native vectorised entry point
(:class:`ManeuverVectorEnv`), both thin adapters over
:func:`~sat_attitude_env.maneuver_episode.maneuver_step`."""

from __future__ import annotations

import dataclasses
from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from .config import SatelliteConfig
from .env import INFO_KEYS, gym_step, make_config
from .maneuver import ManeuverConfig, ManeuverPlan, draw_plan
from .maneuver_episode import MANEUVER_TRUTH, OBSERVE, STEP, ManeuverParams, ManeuverState, maneuver_step
from .observation import ObservationLayout
from .params import describe_satellite
from .task import RESET_OPTIONS, draw_episode, validate_options
from .vector_env import EarthPointingVectorEnv

__all__ = ["ManeuverEnv", "ManeuverVectorEnv", "MANEUVER_INFO_KEYS", "MANEUVER_RESET_OPTIONS", "begin_episode",
           "split_options"]

#: The truth ``info`` can hold: Earth pointing's and the tracking truth
#: (:data:`~sat_attitude_env.maneuver_episode.MANEUVER_TRUTH`).
MANEUVER_INFO_KEYS = INFO_KEYS + ("tracking_error", "tracking_rate", "desired_attitude", "phase")
#: Keys ``reset(options=...)`` accepts: Earth pointing's and ``plan``.
MANEUVER_RESET_OPTIONS = RESET_OPTIONS + ("plan",)
_SCALARS = ("time", "phase")
_TERM_NAMES = ("attitude", "wheel_effort", "coil_effort")


def _info_keys(info_keys) -> tuple:
    if info_keys is None:
        return MANEUVER_INFO_KEYS
    if isinstance(info_keys, (str, bytes, bytearray)):
        raise ValueError(f"info_keys={info_keys!r}: must be a sequence of names (strings), not one")
    keys = tuple(info_keys)
    unknown = [k for k in keys if not isinstance(k, str) or k not in MANEUVER_INFO_KEYS]
    if unknown:
        raise ValueError(f"info_keys: unknown {unknown}; valid: {list(MANEUVER_INFO_KEYS)}")
    return keys


def _slices(keys) -> list:
    return [(key, MANEUVER_TRUTH[key][0], MANEUVER_TRUTH[key][0] + MANEUVER_TRUTH[key][1]) for key in keys
            if key not in _SCALARS + ("reward_terms",)]


def _maneuver(maneuver) -> ManeuverConfig:
    if maneuver is None:
        return ManeuverConfig()
    if isinstance(maneuver, dict):
        known = {f.name for f in dataclasses.fields(ManeuverConfig)}
        unknown = sorted(set(maneuver) - known, key=str)
        if unknown:
            raise ValueError(f"maneuver: unknown ManeuverConfig field(s) {unknown}; valid: {sorted(known)}")
        return ManeuverConfig(**maneuver)
    if not isinstance(maneuver, ManeuverConfig):
        raise ValueError(f"maneuver={maneuver!r}: must be a ManeuverConfig, a dict of its fields, or None")
    return maneuver


def split_options(options, config: SatelliteConfig) -> tuple:
    """``(earth_pointing_options, plan)`` from ``reset`` options: the plan
    (``None`` if not given) checked with :meth:`ManeuverPlan.validate`, the
    rest by :func:`~sat_attitude_env.task.validate_options`.  Unknown keys
    and bad values raise ``ValueError`` naming them."""
    if options is None:
        return {}, None
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(set(options) - set(MANEUVER_RESET_OPTIONS), key=str)
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {list(MANEUVER_RESET_OPTIONS)}")
    rest = {k: v for k, v in options.items() if k != "plan"}
    plan = options.get("plan")
    if "plan" in options:
        if not isinstance(plan, ManeuverPlan):
            raise ValueError(f"reset option 'plan' must be a ManeuverPlan, got {plan!r}")
        plan.validate(config)
    return validate_options(rest, config), plan


def begin_episode(state: ManeuverState, index: int, rng: np.random.Generator, config: SatelliteConfig,
                  maneuver: ManeuverConfig, options: dict, plan: Optional[ManeuverPlan]) -> ManeuverPlan:
    """Start satellite ``index``'s episode from ``rng``: the Earth-pointing
    draws (:func:`~sat_attitude_env.task.draw_episode`) and noise seed, then
    the plan (drawn even when ``plan`` is given, so an option shifts no
    other draw).  Returns the plan flown."""
    state.episode.start(index, draw_episode(rng, config, options), rng)
    drawn = draw_plan(rng, config, maneuver)
    flown = drawn if plan is None else plan
    state.plans[index] = flown.to_array()
    state.judged[index] = 0
    return flown


class ManeuverEnv(gym.Env):
    """Large-angle maneuvers of an Earth-pointing bias-momentum satellite
    without a yaw sensor.

    ## Description

    The satellite, orbit, sensors and torques of
    :class:`~sat_attitude_env.env.EarthPointingEnv`; each episode carries a
    :class:`~sat_attitude_env.maneuver.ManeuverPlan`: slews of a *desired
    frame* ``d`` relative to the orbit frame by the angles ``beta = (b1 yaw,
    b2 roll, b3 pitch)`` (``C_do = R1(b1) R2(b2) R3(b3)``), with dwells
    between.  The body must track ``d``: the tracking error ``psi`` is the
    yaw, roll, pitch of ``C_bd = C_bo C_do^T``.  Plans are drawn each
    episode by :func:`~sat_attitude_env.maneuver.draw_plan` from the
    ``maneuver`` config (sized within the wheel-momentum, wheel-torque and
    field-of-view budgets) or given by the ``plan`` reset option.  Physics
    and the sizing rule: ``docs/physics.md`` ("Maneuvers").

    ## Action Space

    As Earth pointing: ``Box(-1, 1, (6,), float32)``, wheel torques (scaled
    by ``max_wheel_torque``) and coil dipoles (``max_dipole``).

    ## Observation Space

    ``Box(low, high, (17,), float32)`` (names in ``observation_names``):

    | index | observation | unit | bounds |
    |-------|-------------|------|--------|
    | 0, 1 | earth sensor: roll, pitch of the nadir in body axes | rad | +-``earth_sensor_range`` |
    | 2 | ``earth_sensor_valid``: 1 in range, 0 out (then 0, 0 above) | - | [0, 1] |
    | 3-5 | wheel momenta (tachometers) | N m s | nominal +- ``max_wheel_momentum`` |
    | 6, 7 | cos, sin of the orbit phase ``Omega t`` | - | [-1, 1] |
    | 8-10 | desired yaw, roll, pitch ``beta`` | rad | +-pi, +-pi/2, +-pi |
    | 11-13 | desired rates ``beta_dot`` | rad/s | +-``MAX_DESIRED_RATE`` |
    | 14-16 | desired accelerations ``beta_ddot`` | rad/s^2 | +-``MAX_DESIRED_ACCELERATION`` |

    Indices 0 and 1 are the nadir angles, not the tracking error: at
    ``beta = 0`` they are roll and pitch, on a rolled plan they hold the
    roll; :func:`~sat_attitude_env.maneuver.tracking_from_nadir` turns them
    into the tracking roll and pitch.  The sensor is in range when the nadir
    is ahead of it and both angles are within ``earth_sensor_range``.
    ``full_state`` appends the measured Earth-pointing yaw (body relative to
    the orbit frame, ``yaw_measured``), ``observe_last_action`` and
    ``observe_magnetometer`` append what they do for Earth pointing.  The
    true attitude is never observed.

    ## Rewards

    Earth pointing's :func:`~sat_attitude_env.task.reward_terms` of the
    tracking error ``psi``: ``1 / (1 + |psi|^2 / s^2)`` minus the effort
    terms, in ``[-(w_wheel + w_coil), 1]``.

    ## Starting State

    As Earth pointing (plans start at ``beta = 0``, so the drawn attitude
    is the initial tracking error); then the plan is drawn (always, after
    the other draws, so a ``plan`` option shifts nothing).

    ## Episode End

    Terminated when any tracking-error angle exceeds ``attitude_limit`` or
    the state is no longer finite; truncated after ``episode_orbits``.  On
    the last step ``info["is_success"]`` is True when no termination
    happened, at least one step was judged, and every tracking-error angle
    of every judged step was within ``maneuver.tracking_tolerance``: judged
    are the hold steps (``phase`` 0: before the first slew, the dwells,
    after the last slew) after ``settle_time`` from the episode start and
    ``maneuver.dwell_settle`` into their hold.

    ## Info

    Earth pointing's truth (``attitude`` is the body relative to the *orbit*
    frame) plus ``tracking_error`` (body relative to the desired frame,
    rad), ``tracking_rate`` (body rate relative to the desired frame, body
    axes, rad/s), ``desired_attitude`` (``beta``, rad) and ``phase`` (0
    hold, 1 slew).

    ## Arguments

    Every :class:`~sat_attitude_env.SatelliteConfig` field, or
    ``config=``; ``maneuver`` (a :class:`~sat_attitude_env.maneuver.ManeuverConfig`
    or a dict of its fields); ``full_state``, ``observe_last_action``,
    ``observe_magnetometer``; ``info_keys``.  ``reset(options=...)`` takes
    Earth pointing's options (``attitude`` and ``body_rate`` relative to the
    orbit frame, which is the desired frame at the start) and ``plan``.

    >>> import gymnasium as gym
    >>> import sat_attitude_env
    >>> env = gym.make("sat_attitude_env/Maneuver-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (17,)

    ## Version History

    * v0: first release.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        config: Optional[SatelliteConfig] = None,
        maneuver: Optional[ManeuverConfig] = None,
        full_state: bool = False,
        observe_last_action: bool = False,
        observe_magnetometer: bool = False,
        info_keys: Optional[Sequence[str]] = None,
        render_mode: Optional[str] = None,
        **config_fields: Any,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the maneuver environment does not render")
        self.render_mode = None
        self.config = make_config(config, config_fields)
        self.maneuver = _maneuver(maneuver)
        self.layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer,
                                                   maneuver=True)
        self.info_keys = _info_keys(info_keys)
        self._params = ManeuverParams.build(self.config, self.layout, self.maneuver)
        self.observation_names = self._params.names
        self.observation_space = spaces.Box(self._params.low, self._params.high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self._state = ManeuverState.empty(self._params, 1)
        self._slices = _slices(self.info_keys)
        self._scalars = [(k, MANEUVER_TRUTH[k][0]) for k in _SCALARS if k in self.info_keys]
        self._terms = "reward_terms" in self.info_keys
        self._step_mode = np.array([STEP], dtype=np.int8)
        self._observe_mode = np.array([OBSERVE], dtype=np.int8)
        self._started = False
        self._ended = False
        self.plan: Optional[ManeuverPlan] = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        opts, plan = split_options(options, self.config)
        super().reset(seed=seed)
        self.plan = begin_episode(self._state, 0, self.np_random, self.config, self.maneuver, opts, plan)
        self._started = True
        self._ended = False
        obs, _, _, truth, _ = maneuver_step(self._params, self._state, self._state.last_action,
                                            self._observe_mode)
        return self._finish(obs, truth, False)

    def step(self, action):
        return gym_step(self, maneuver_step, action)

    @property
    def time(self) -> float:
        """Simulation time since the ascending node, s."""
        return float(self._state.episode.time(self._params.episode)[0])

    @property
    def state(self) -> np.ndarray:
        """A copy of the physical state ``(q (4), w (3), h (3))``."""
        return self._state.x[0].copy()

    @property
    def satellite(self) -> dict:
        """This episode's satellite as drawn at reset
        (:func:`sat_attitude_env.params.describe_satellite`)."""
        return describe_satellite(self._state.episode.sat[0])

    def _finish(self, obs, truth, stepped):
        row = truth[0]
        info = {key: row[lo:hi] for key, lo, hi in self._slices}
        for key, k in self._scalars:
            info[key] = float(row[k])
        if stepped and self._terms:
            k = MANEUVER_TRUTH["reward_terms"][0]
            info["reward_terms"] = dict(zip(_TERM_NAMES, row[k:k + 3].tolist()))
        return obs[0], info


class ManeuverVectorEnv(EarthPointingVectorEnv):
    """``num_envs`` independent copies of :class:`ManeuverEnv` in one batched
    simulation: sub-environment ``i`` behaves exactly as a single
    :class:`ManeuverEnv` reset with seed ``seed + i`` (same draws, same plan,
    same trajectory), with the autoreset and ``info`` conventions of
    :class:`~sat_attitude_env.vector_env.EarthPointingVectorEnv` (``phase``
    and ``time`` as ``(num_envs,)`` arrays).  A ``plan`` reset option applies
    to every sub-environment and to later autoresets, as the other options.

    Arguments: ``num_envs``, ``autoreset_mode`` and everything
    :class:`ManeuverEnv` takes.
    """

    _step = staticmethod(maneuver_step)

    def __init__(
        self,
        num_envs: int = 1,
        config=None,
        maneuver: Optional[ManeuverConfig] = None,
        full_state: bool = False,
        observe_last_action: bool = False,
        observe_magnetometer: bool = False,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: Optional[str] = None,
        info_keys=None,
        **config_fields: Any,
    ):
        # The Earth-pointing adapter checks and sets up the batch, seeds and
        # autoreset; the task's parts are then swapped in.
        super().__init__(num_envs, config, full_state, observe_last_action, observe_magnetometer,
                         autoreset_mode, render_mode, info_keys=(), **config_fields)
        n = self.num_envs
        self.maneuver = _maneuver(maneuver)
        self.layout = dataclasses.replace(self.layout, maneuver=True)
        self.info_keys = _info_keys(info_keys)
        self._params = ManeuverParams.build(self.config, self.layout, self.maneuver)
        self.observation_names = self._params.names
        self.single_observation_space = spaces.Box(self._params.low, self._params.high, dtype=np.float32)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self._state = ManeuverState.empty(self._params, n)
        self._slices = _slices(self.info_keys)
        self._info_time = "time" in self.info_keys
        self._phase = "phase" in self.info_keys
        self._terms = "reward_terms" in self.info_keys
        self._template = {}
        for key in self.info_keys:
            if key != "reward_terms":
                self._template[key] = None
                self._template["_" + key] = self._all
        self._plan_option: Optional[ManeuverPlan] = None
        self.plans: list = [None] * n

    def reset(self, *, seed=None, options: Optional[dict] = None):
        """As :meth:`EarthPointingVectorEnv.reset`; ``options`` may hold a ``plan``."""
        rest, plan = split_options(options, self.config)
        previous, self._plan_option = self._plan_option, plan
        try:
            return super().reset(seed=seed, options=rest or None)
        except ValueError:
            self._plan_option = previous
            raise

    def _start_episode(self, i: int) -> None:
        self.plans[i] = begin_episode(self._state, i, self._rngs[i], self.config, self.maneuver, self._options,
                                      self._plan_option)

    def _info(self, truth, mask):
        info = super()._info(truth, mask)
        if self._phase:
            info["phase"] = truth[:, MANEUVER_TRUTH["phase"][0]]
        return info
