"""The Gymnasium environment: a thin adapter over the pure physics.

:class:`SatelliteEnv` is the base every task's single environment shares
(in the spirit of gymnax's ``step``/``step_env``): action checks, the
compiled step, ``info`` and rendering.  A task environment declares its
parts (an :class:`~sat_attitude_env.episode.EarthPointingTask`-like
object) and nothing else.
"""

from __future__ import annotations

import collections
from typing import Any, Optional, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import SatelliteConfig
from .episode import INFO_KEYS, OBSERVE, STEP, EarthPointingTask, state_valid
from .observation import ObservationLayout
from .params import describe_satellite
from .render import strip_chart

__all__ = ["EarthPointingEnv", "SatelliteEnv", "INFO_KEYS", "info_slices", "validate_action",
           "validate_info_keys", "make_config"]

#: Names of the three reward terms in ``info["reward_terms"]``.
TERM_NAMES = ("attitude", "wheel_effort", "coil_effort")


def validate_info_keys(info_keys, valid: tuple = INFO_KEYS) -> tuple:
    """``info_keys`` (``None`` for all of ``valid``) as a tuple, checked."""
    if info_keys is None:
        return valid
    if isinstance(info_keys, str):
        raise ValueError(f"info_keys={info_keys!r}: must be a sequence of names, not one string")
    if isinstance(info_keys, (bytes, bytearray)):
        raise ValueError(f"info_keys={info_keys!r}: must be a sequence of names (strings)")
    keys = tuple(info_keys)
    unknown = [k for k in keys if not isinstance(k, str) or k not in valid]
    if unknown:
        raise ValueError(f"info_keys: unknown {unknown}; valid: {list(valid)}")
    return keys


def info_slices(keys, task) -> tuple:
    """``(vectors, scalars)`` of the truth ``info`` keys among ``keys`` in the
    ``task``'s truth columns: ``(key, first, stop)`` of each vector and
    ``(key, column)`` of each scalar (``reward_terms`` is built apart)."""
    vectors = [(key, task.truth[key][0], task.truth[key][0] + task.truth[key][1]) for key in keys
               if key not in task.scalars and key != "reward_terms"]
    scalars = [(key, task.truth[key][0]) for key in task.scalars if key in keys]
    return vectors, scalars


def make_config(config: Optional[SatelliteConfig], fields: dict) -> SatelliteConfig:
    """The environment's config: ``config`` (default: the paper's satellite)
    with the named ``fields`` replaced and validated."""
    if config is None:
        return SatelliteConfig.from_kwargs(**fields)
    if not isinstance(config, SatelliteConfig):
        raise TypeError(f"config must be a SatelliteConfig or None, got {type(config).__name__}")
    SatelliteConfig.check_field_names(fields)
    return config.replace(**fields)


def validate_action(action, batch: Optional[int] = None) -> np.ndarray:
    """``action`` as float64, shape ``(6,)`` (or ``(batch, 6)``).

    A wrong shape, a dtype that is not real (bool, complex, string, object)
    or a non-finite entry raises ``ValueError`` naming the problem; the
    finiteness check of a batch is left to the episode step, which refuses
    it before moving anything.
    """
    shape = (6,) if batch is None else (batch, 6)
    a = action if type(action) is np.ndarray else np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"action must be a real array of shape {shape}, got {action!r} "
                         f"(dtype {a.dtype})")
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    return np.asarray(a, dtype=np.float64)


class SatelliteEnv(gym.Env):
    """The single environment of a task (see the module docstring).

    Subclasses call :meth:`_setup` with their task's parts; the base holds
    the spaces, ``reset``, ``step``, ``info`` and ``render``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def _setup(self, task, render_mode: Optional[str], info_keys) -> None:
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode={render_mode!r}: must be one of {[None] + modes}")
        self.render_mode = render_mode
        self._task = task
        self.config, self.layout = task.config, task.layout
        self.info_keys = validate_info_keys(info_keys, task.info_keys)
        self._params = task.params
        self.observation_names = task.params.names
        self.observation_space = spaces.Box(task.params.low, task.params.high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self._state = task.empty_state(1)
        self._vectors, self._scalars = info_slices(self.info_keys, task)
        self._terms = "reward_terms" in self.info_keys
        self._time_column = task.truth["time"][0]
        self._terms_column = task.truth["reward_terms"][0]
        self._step_mode = np.array([STEP], dtype=np.int8)
        self._observe_mode = np.array([OBSERVE], dtype=np.int8)
        self._started = False
        self._ended = False
        self._drawn = None
        self._history = collections.deque(maxlen=2000)

    # Gymnasium API

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        opts = self._task.options(options)
        super().reset(seed=seed)
        self._drawn = self._task.begin(self._state, 0, self.np_random, opts)
        self._history.clear()
        self._started = True
        self._ended = False
        obs, _, _, truth, _ = self._task.step(self._params, self._state, self._state.last_action,
                                              self._observe_mode)
        return self._finish(obs, truth, False)

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            if not state_valid(self._state.x, 0):
                raise RuntimeError("step() after an episode that ended on an invalid state "
                                   "(info['state_finite'] was False): call reset() first")
            gym.logger.warn("step() called after the episode ended (terminated or truncated); "
                            "call reset() first: the state keeps evolving past the end")
        a = validate_action(action)
        obs, reward, flags, truth, (ended, not_finite) = self._task.step(self._params, self._state, a[None],
                                                                          self._step_mode)
        obs, info = self._finish(obs, truth, True)
        if not_finite:
            info["state_finite"] = False
        if ended:
            info["is_success"] = bool(flags[2, 0])
            self._ended = True
            return obs, float(reward[0]), bool(flags[0, 0]), bool(flags[1, 0]), info
        return obs, float(reward[0]), False, False, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        return strip_chart(self._history, self.config)

    # Internals

    @property
    def time(self) -> float:
        """Simulation time since the ascending node, s."""
        return float(self._state.episode.time(self._params.episode)[0])

    @property
    def state(self) -> np.ndarray:
        """A copy of the physical state ``(q (4), w (3), h (3))`` (:mod:`sat_attitude_env.dynamics`)."""
        return self._state.x[0].copy()

    @property
    def satellite(self) -> dict:
        """This episode's satellite as drawn at reset (domain randomisation
        included): :func:`sat_attitude_env.params.describe_satellite`."""
        return describe_satellite(self._state.episode.sat[0])

    def _finish(self, obs, truth, stepped):
        row = truth[0]
        info = {key: row[lo:hi] for key, lo, hi in self._vectors}
        for key, k in self._scalars:
            info[key] = float(row[k])
        if stepped and self._terms:
            k = self._terms_column
            info["reward_terms"] = dict(zip(TERM_NAMES, row[k:k + 3].tolist()))
        if self.render_mode is not None:
            self._history.append((float(row[self._time_column]), tuple(row[0:3]),
                                  (obs[0, 0], obs[0, 1]), tuple(self._state.x[0, 7:10])))
        return obs[0], info


class EarthPointingEnv(SatelliteEnv):
    """Earth-pointing bias-momentum satellite without a yaw sensor.

    ## Description

    A rigid satellite on a circular inclined orbit keeps its body axes on the
    rotating orbit frame (radial, along-track, orbit normal) with three
    reaction wheels, one of them carrying a 12 N m s pitch bias, and three
    magnetic torque coils.  Gravity gradient, the geomagnetic field and the
    paper's orbit-periodic disturbance act on it.  A two-axis earth sensor
    measures roll and pitch only; yaw, a rotation about the local vertical,
    is invisible to it.  Attitude error angles are yaw ``psi1`` (about
    ``b1``, radial), roll ``psi2`` (about ``b2``, along-track) and pitch
    ``psi3`` (about ``b3``, orbit normal).  Physics: ``docs/physics.md``,
    equations in :mod:`sat_attitude_env.dynamics`.

    ## Action Space

    ``Box(-1, 1, (6,), float32)``; entries outside are clipped.

    | index | command | scaled by |
    |-------|---------|-----------|
    | 0-2 | wheel torque ``h_dot`` about b1, b2, b3 (N m) | ``max_wheel_torque`` |
    | 3-5 | coil dipole along b1, b2, b3 (A m^2) | ``max_dipole`` |

    Commands are held for one ``control_period``.  A wheel torque that would
    carry a wheel beyond ``max_wheel_momentum`` from its nominal momentum
    ``(0, 0, bias)`` within the period is cut to reach the limit exactly.
    A non-finite action or a wrong shape raises ``ValueError`` and leaves the
    state unchanged.

    ## Observation Space

    ``Box(low, high, (7,), float32)`` (names in ``observation_names``):

    | index | observation | unit | bounds |
    |-------|-------------|------|--------|
    | 0 | measured roll (earth sensor) | rad | +-``earth_sensor_range`` |
    | 1 | measured pitch (earth sensor) | rad | +-``earth_sensor_range`` |
    | 2-4 | wheel momenta (tachometers) | N m s | nominal +- ``max_wheel_momentum`` |
    | 5 | cos of orbit phase ``Omega t`` | - | [-1, 1] |
    | 6 | sin of orbit phase | - | [-1, 1] |

    ``EarthPointingFullState-v0`` appends the measured yaw (rad, same noise)
    at index 7.  ``observe_last_action=True`` appends the previous action (6
    entries); ``observe_magnetometer=True`` appends the body-frame field (T,
    3 entries, ``magnetometer_sigma`` noise).  With earth-sensor outages or
    a wheel failure configured (``earth_sensor_outages``, ``wheel_failure``:
    docs/faults.md) the observation ends with four flags in [0, 1]:
    ``earth_sensor_valid`` (0: an outage, roll and pitch hold the last valid
    reading) and ``wheel_valid_1..3`` (0: failed).  True attitude is never
    observed.

    ## Rewards

    ``r = 1 / (1 + |psi|^2 / s^2) - w_wheel mean(a_wheel^2) - w_coil mean(a_coil^2)``
    with ``psi`` the *true* (yaw, roll, pitch) after the step,
    ``s = reward_angle_scale`` (1e-3 rad), ``a`` the clipped action and the
    weights ``wheel_effort_weight`` and ``coil_effort_weight`` (0.01 each).
    Each step's reward lies in ``[-(w_wheel + w_coil), 1]`` (``[-0.02, 1]`` by
    default); the terms are in
    ``info["reward_terms"]``.

    ## Starting State

    Yaw, roll, pitch uniform in +-``initial_attitude_range`` (5e-3 rad); body
    rate relative to the orbit frame uniform in +-``initial_rate_range``
    (1e-5 rad/s); wheel momenta uniform in +-``initial_wheel_range`` (0.1 N m
    s) about ``(0, 0, bias)``; time 0 (the ascending node).  ``reset``
    options ``attitude``, ``body_rate``, ``wheel_momentum`` and ``time`` set
    these exactly.  Domain randomisation (``randomization``) draws inertia,
    bias, disturbance and sensor-noise factors first.

    ## Episode End

    Terminated when any true angle exceeds ``attitude_limit`` (0.35 rad) or
    the state is no longer finite (then ``info["state_finite"]`` is False).
    Truncated after ``episode_orbits`` orbits (default 1, 6959 steps).  On the
    last step ``info["is_success"]`` is True when no termination happened
    and every true angle stayed within ``success_tolerance`` (2e-3 rad) after
    the episode's first ``settle_time`` (2000 s).

    ## Faults

    Off by default: ``wheel_failure``, ``earth_sensor_outages``,
    ``earth_sensor_bias``, ``tachometer_bias``, ``tachometer_scale_error``,
    ``residual_dipole``, ``command_delay`` (docs/faults.md).  They draw from
    the episode's own stream, so turning one on shifts no other draw;
    ``satellite["faults"]`` is what the episode drew.

    ## Info

    The truth, for evaluation and never for the policy: ``attitude`` (yaw,
    roll, pitch, rad), ``body_rate`` (relative to the orbit frame, body axes,
    rad/s), ``wheel_momentum`` (N m s), ``wheel_torque`` and ``dipole`` (as
    applied during the step, after saturation; N m, A m^2),
    ``magnetic_field`` (body, T), ``disturbance_torque`` (body, N m),
    ``time`` (s), ``reward_terms``.

    ## Arguments

    Every :class:`~sat_attitude_env.SatelliteConfig` field is a keyword
    argument, or pass ``config=SatelliteConfig(...)``; plus
    ``render_mode`` (``None`` or ``"rgb_array"``), ``full_state``,
    ``observe_last_action``, ``observe_magnetometer``.

    >>> import gymnasium as gym
    >>> import sat_attitude_env
    >>> env = gym.make("sat_attitude_env/EarthPointing-v0", episode_orbits=0.5)
    >>> env.unwrapped.config.bias_momentum
    12.0
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (7,)

    ## Version History

    * v0: first release.
    """

    def __init__(
        self,
        render_mode: Optional[str] = None,
        config: Optional[SatelliteConfig] = None,
        full_state: bool = False,
        observe_last_action: bool = False,
        observe_magnetometer: bool = False,
        info_keys: Optional[Sequence[str]] = None,
        **config_fields: Any,
    ):
        config = make_config(config, config_fields)
        layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer)
        self._setup(EarthPointingTask(config, layout), render_mode, info_keys)
