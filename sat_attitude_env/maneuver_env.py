"""The maneuver task as Gymnasium environments: ``sat_attitude_env/Maneuver-v0``
(:class:`ManeuverEnv`) and its native vectorised entry point
(:class:`ManeuverVectorEnv`): the environment bases of
:mod:`sat_attitude_env.env` and :mod:`sat_attitude_env.vector_env` with the
parts of :class:`~sat_attitude_env.maneuver_episode.ManeuverTask`."""

from __future__ import annotations

from typing import Any, Optional, Sequence

from gymnasium.vector import AutoresetMode

from .config import SatelliteConfig
from .env import SatelliteEnv, make_config
from .maneuver import ManeuverConfig, ManeuverPlan
from .maneuver_episode import (MANEUVER_INFO_KEYS, MANEUVER_RESET_OPTIONS, ManeuverTask, begin_episode,
                               split_options)
from .observation import ObservationLayout
from .vector_env import SatelliteVectorEnv

__all__ = ["ManeuverEnv", "ManeuverVectorEnv", "MANEUVER_INFO_KEYS", "MANEUVER_RESET_OPTIONS", "begin_episode",
           "split_options"]


def _task(config, config_fields, maneuver, full_state, observe_last_action, observe_magnetometer) -> ManeuverTask:
    layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer, maneuver=True)
    return ManeuverTask(make_config(config, config_fields), layout, maneuver)


class ManeuverEnv(SatelliteEnv):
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
    ``observe_magnetometer`` append what they do for Earth pointing, and so
    do the faults (docs/faults.md: with outages or a wheel failure the three
    ``wheel_valid`` flags are appended; an outage also sets
    ``earth_sensor_valid`` to 0).  The true attitude is never observed.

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
        task = _task(config, config_fields, maneuver, full_state, observe_last_action, observe_magnetometer)
        self.maneuver = task.maneuver
        self._setup(task, render_mode, info_keys)

    @property
    def plan(self) -> Optional[ManeuverPlan]:
        """The plan of the current episode (``None`` before the first reset)."""
        return self._drawn


class ManeuverVectorEnv(SatelliteVectorEnv):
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
        task = _task(config, config_fields, maneuver, full_state, observe_last_action, observe_magnetometer)
        self.maneuver = task.maneuver
        self._setup(task, num_envs, autoreset_mode, render_mode, info_keys)

    @property
    def plans(self) -> list:
        """Each sub-environment's plan of its current episode."""
        return self._drawn
