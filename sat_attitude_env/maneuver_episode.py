"""One episode step of the maneuver task, compiled: the Earth-pointing
physics and sensors, scored against the desired frame of each satellite's
plan.

The step calls the shared pieces unchanged: :func:`~sat_attitude_env.dynamics.limit_commands`
(or :func:`~sat_attitude_env.dynamics.fault_commands` with faults),
:func:`~sat_attitude_env.dynamics.rk4_step`,
:func:`~sat_attitude_env.observation.measure` (the sensors with their
faults, the optional observations and the truth), the noise streams of
:class:`~sat_attitude_env.sensors.NoiseBlocks`,
:func:`~sat_attitude_env.task.reward_terms` and
:func:`~sat_attitude_env.task.out_of_bounds`.  What it adds: the desired
motion of the plan (:func:`~sat_attitude_env.maneuver.plan_motion`), the
tracking error ``psi`` (angles of ``C_bd = C_bo C_do^T``) that the reward,
termination and success are scored on, and an earth sensor that reports no
measurement outside its field of view (flagged in ``earth_sensor_valid``,
as an outage is).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from .config import SatelliteConfig
from .dynamics import fault_commands, limit_commands, rk4_step
from .episode import (INFO_KEYS, OBSERVE, SKIP, STEP, EarthPointingTask, EpisodeParams, EpisodeState,
                      first_bad_action, run_step, state_valid)
from .frames import dcm_components, nadir_angles
from .maneuver import (HOLD, MAX_SLEWS, PLAN_COLUMNS, ManeuverConfig, ManeuverPlan, desired_dcm_components,
                       desired_rate, draw_plan, plan_motion_of)
from .observation import DESIRED_NAMES, N_TRUTH, TRUTH, VALID_NAME, ObservationLayout, in_outage, measure
from .params import (P_CONTROL_PERIOD, P_FAULTS, P_ORBIT_RATE, S_BIAS, S_HELD_READING, T_ATTITUDE_LIMIT,
                     T_EPISODE_STEPS, T_SENSOR_RANGE, T_SETTLE_TIME)
from .task import RESET_OPTIONS, draw_episode, out_of_bounds, reward_terms, validate_options

__all__ = ["MANEUVER_TRUTH", "N_MANEUVER_TRUTH", "MANEUVER_INFO_KEYS", "MANEUVER_RESET_OPTIONS", "ManeuverParams",
           "ManeuverTask", "begin_episode", "split_options", "ManeuverState",
           "maneuver_step", "OBSERVE", "SKIP", "STEP"]

#: The maneuver's truth columns: Earth pointing's
#: (:data:`~sat_attitude_env.observation.TRUTH`; ``attitude`` is the body
#: relative to the orbit frame) and, after them, ``tracking_error`` (body
#: relative to the desired frame: yaw, roll, pitch, rad), ``tracking_rate``
#: (body rate relative to the desired frame, body axes, rad/s),
#: ``desired_attitude`` (beta, rad), ``phase`` (0 hold, 1 slew).
MANEUVER_TRUTH = dict(TRUTH, tracking_error=(N_TRUTH, 3), tracking_rate=(N_TRUTH + 3, 3),
                      desired_attitude=(N_TRUTH + 6, 3), phase=(N_TRUTH + 9, 1))
N_MANEUVER_TRUTH = N_TRUTH + 10
#: The truth ``info`` can hold: Earth pointing's and the tracking truth
#: (:data:`~sat_attitude_env.maneuver_episode.MANEUVER_TRUTH`).
MANEUVER_INFO_KEYS = INFO_KEYS + ("tracking_error", "tracking_rate", "desired_attitude", "phase")
#: Keys ``reset(options=...)`` accepts: Earth pointing's and ``plan``.
MANEUVER_RESET_OPTIONS = RESET_OPTIONS + ("plan",)
_PSI, _PSI_RATE, _BETA, _PHASE = (MANEUVER_TRUTH[k][0] for k in
                                  ("tracking_error", "tracking_rate", "desired_attitude", "phase"))
_TORQUE = TRUTH["wheel_torque"][0]
_DIPOLE = TRUTH["dipole"][0]
_TERMS = TRUTH["reward_terms"][0]
_FINITE = TRUTH["state_finite"][0]

# The maneuver's own task entries.
M_TOLERANCE, M_DWELL_SETTLE = 0, 1


@dataclass(frozen=True)
class ManeuverParams:
    """What stays fixed for a maneuver environment.

    Attributes:
        episode: the Earth-pointing :class:`~sat_attitude_env.episode.EpisodeParams`
            of the same satellite and optional observations (its physics,
            task arrays and observation layout are used unchanged).
        maneuver: the :class:`~sat_attitude_env.maneuver.ManeuverConfig`.
        mtask: the maneuver's task entries (``M_*``).
        names, low, high: the observation's names and bounds (float32).
        standin: the observation of a state that is no longer finite.
        placement: the column of this observation that each column of the
            Earth-pointing measurement lands in
            (:meth:`~sat_attitude_env.observation.ObservationLayout.placement`).
        columns: the columns of ``earth_sensor_valid`` and ``desired_yaw``
            (the first of the nine desired-motion columns).
    """

    episode: EpisodeParams
    maneuver: ManeuverConfig
    mtask: np.ndarray
    names: tuple
    low: np.ndarray
    high: np.ndarray
    standin: np.ndarray
    placement: np.ndarray
    columns: np.ndarray

    @classmethod
    def build(cls, config: SatelliteConfig, layout: ObservationLayout, maneuver: ManeuverConfig):
        if not isinstance(maneuver, ManeuverConfig):
            raise ValueError(f"maneuver={maneuver!r}: must be a ManeuverConfig")
        maneuver.check(config)
        layout = dataclasses.replace(layout, maneuver=True)
        episode = EpisodeParams.build(config, layout.measured())
        low, high = layout.bounds(config)
        standin = (0.5 * (low.astype(np.float64) + high)).astype(np.float32)
        mtask = np.array([maneuver.tracking_tolerance, maneuver.dwell_settle])
        columns = np.array([layout.index(VALID_NAME), layout.index(DESIRED_NAMES[0])], dtype=np.int64)
        return cls(episode, maneuver, mtask, layout.names(), low, high, standin, layout.placement(), columns)

    @property
    def obs_dim(self) -> int:
        return self.low.shape[0]


@dataclass(frozen=True)
class ManeuverState:
    """The state of ``n`` satellites' maneuver episodes.

    Attributes:
        episode: their :class:`~sat_attitude_env.episode.EpisodeState`
            (``worst`` holds the largest tracking-error angle of the judged
            hold steps, rad).
        plans: ``(n, MAX_SLEWS, PLAN_COLUMNS)``, each satellite's plan
            (:meth:`~sat_attitude_env.maneuver.ManeuverPlan.to_array`).
        judged: ``(n,)`` hold steps the success test has judged.
        scratch: ``(n, ep_obs_dim)`` float32, the Earth-pointing observation
            the step measures into.
    """

    episode: EpisodeState
    plans: np.ndarray
    judged: np.ndarray
    scratch: np.ndarray

    @classmethod
    def empty(cls, params: ManeuverParams, n: int) -> "ManeuverState":
        return cls(EpisodeState.empty(params.episode, n), np.zeros((n, MAX_SLEWS, PLAN_COLUMNS)),
                   np.zeros(n, dtype=np.int64), np.zeros((n, params.episode.obs_dim), dtype=np.float32))

    @property
    def num_envs(self) -> int:
        return self.plans.shape[0]

    @property
    def x(self) -> np.ndarray:
        """The ``(n, 10)`` physical states (:mod:`sat_attitude_env.dynamics`)."""
        return self.episode.x

    @property
    def last_action(self) -> np.ndarray:
        """The ``(n, 6)`` previous clipped actions."""
        return self.episode.last_action


@njit(cache=True)
def _maneuver_step(x, t0, steps, worst, judged, last_action, sat, noise, noise_position, phys, igrf, task,
                   mtask, standin, placement, columns, plans, action, mode, scratch, obs, truth, reward, flags):
    bad = first_bad_action(action, mode)
    if bad >= 0:
        return bad, 0, 0, 0
    n = x.shape[0]
    dt = phys[P_CONTROL_PERIOD]
    faulty = phys[P_FAULTS] != 0.0
    omega = phys[P_ORBIT_RATE]
    limit = task[T_ATTITUDE_LIMIT]
    sensor_range = task[T_SENSOR_RANGE]
    block = noise.shape[0]
    n_measured = scratch.shape[1]
    valid_column, desired_column = columns[0], columns[1]
    exhausted = ended = not_finite = 0
    a = np.empty(6)
    applied = np.empty(6)
    torque = np.empty(3)
    dipole = np.empty(3)
    acting = np.empty(3)
    for i in range(n):
        md = mode[i]
        if md == SKIP:
            continue
        if md == STEP:
            for k in range(6):
                a[k] = min(1.0, max(-1.0, action[i, k]))
            t = t0[i] + steps[i] * dt
            if faulty:
                fault_commands(a, last_action, i, t, x, sat, phys, task, applied, torque, dipole, acting)
                rk4_step(x, i, torque, acting, t, sat, phys, igrf)
            else:
                limit_commands(a, x[i, 7], x[i, 8], x[i, 9], sat[i, S_BIAS], phys, torque, dipole)
                rk4_step(x, i, torque, dipole, t, sat, phys, igrf)
            steps[i] += 1
            for k in range(6):
                last_action[i, k] = a[k]
        else:
            for k in range(3):
                torque[k] = 0.0
                dipole[k] = 0.0
        finite = state_valid(x, i)
        elapsed = steps[i] * dt
        p = noise_position[i]
        held_roll, held_pitch = sat[i, S_HELD_READING], sat[i, S_HELD_READING + 1]
        measure(i, x, t0[i] + elapsed, sat, phys, igrf, task, noise, p, last_action, scratch, truth)
        noise_position[i] = p + 1
        if p + 1 >= block:
            exhausted += 1

        # The desired frame and the tracking error C_bd = C_bo C_do^T.
        m = plan_motion_of(plans, i, elapsed)
        c = dcm_components(x[i, 0], x[i, 1], x[i, 2], x[i, 3])
        d = desired_dcm_components(m[0], m[1], m[2])
        e00 = c[0] * d[0] + c[1] * d[1] + c[2] * d[2]
        e01 = c[0] * d[3] + c[1] * d[4] + c[2] * d[5]
        e02 = c[0] * d[6] + c[1] * d[7] + c[2] * d[8]
        e10 = c[3] * d[0] + c[4] * d[1] + c[5] * d[2]
        e11 = c[3] * d[3] + c[4] * d[4] + c[5] * d[5]
        e12 = c[3] * d[6] + c[4] * d[7] + c[5] * d[8]
        e20 = c[6] * d[0] + c[7] * d[1] + c[8] * d[2]
        e21 = c[6] * d[3] + c[7] * d[4] + c[8] * d[5]
        e22 = c[6] * d[6] + c[7] * d[7] + c[8] * d[8]
        yaw = math.atan2(e12, e22)
        roll = math.atan2(-e02, math.sqrt(e00 * e00 + e01 * e01))
        pitch = math.atan2(e01, e00)
        (w1, w2, w3), _ = desired_rate((m[0], m[1], m[2]), (m[3], m[4], m[5]), (m[6], m[7], m[8]), omega)
        truth[i, _PSI], truth[i, _PSI + 1], truth[i, _PSI + 2] = yaw, roll, pitch
        truth[i, _PSI_RATE] = x[i, 4] - (e00 * w1 + e01 * w2 + e02 * w3)
        truth[i, _PSI_RATE + 1] = x[i, 5] - (e10 * w1 + e11 * w2 + e12 * w3)
        truth[i, _PSI_RATE + 2] = x[i, 6] - (e20 * w1 + e21 * w2 + e22 * w3)
        truth[i, _BETA], truth[i, _BETA + 1], truth[i, _BETA + 2] = m[0], m[1], m[2]
        truth[i, _PHASE] = m[9]

        for k in range(2, n_measured):
            obs[i, placement[k]] = scratch[i, k]
        # The earth sensor sees the Earth when the nadir is ahead of it
        # (r1 > 0) and within its range on both axes; otherwise it gives no
        # reading, as a horizon sensor that has lost the horizon.  In view,
        # the reading is measure()'s (the same arithmetic, biases included);
        # in an outage, measure() holds the last reading.
        nadir_roll, nadir_pitch = nadir_angles(c[0], c[3], c[6])
        in_view = c[0] > 0.0 and abs(nadir_roll) <= sensor_range and abs(nadir_pitch) <= sensor_range
        outage = faulty and in_outage(sat, i, t0[i] + elapsed)
        if in_view or outage:
            obs[i, placement[0]], obs[i, placement[1]] = scratch[i, 0], scratch[i, 1]
            obs[i, valid_column] = 0.0 if outage else 1.0
        else:
            obs[i, placement[0]] = obs[i, placement[1]] = obs[i, valid_column] = 0.0
            # Out of view is no reading: an outage holds the last one in view.
            sat[i, S_HELD_READING], sat[i, S_HELD_READING + 1] = held_roll, held_pitch
        for k in range(9):
            obs[i, desired_column + k] = m[k]
        if not finite:
            obs[i, :] = standin
        for k in range(3):
            truth[i, _TORQUE + k] = torque[k]
            truth[i, _DIPOLE + k] = dipole[k]
        truth[i, _FINITE] = 1.0 if finite else 0.0
        if not finite:
            not_finite += 1
        terminated = truncated = success = False
        r1 = r2 = r3 = 0.0
        if md == STEP:
            terminated = (not finite) or out_of_bounds(yaw, roll, pitch, limit)
            truncated = (not terminated) and steps[i] >= task[T_EPISODE_STEPS]
            if finite:
                r1, r2, r3 = reward_terms(yaw, roll, pitch, a, task)
            # Judged: hold steps after settle_time and dwell_settle into the hold.
            if (finite and m[9] == HOLD and elapsed > task[T_SETTLE_TIME] and m[10] >= mtask[M_DWELL_SETTLE]):
                judged[i] += 1
                worst[i] = max(worst[i], max(abs(yaw), max(abs(roll), abs(pitch))))
            success = truncated and judged[i] > 0 and worst[i] <= mtask[M_TOLERANCE]
        truth[i, _TERMS], truth[i, _TERMS + 1], truth[i, _TERMS + 2] = r1, r2, r3
        reward[i] = r1 + r2 + r3
        flags[0, i], flags[1, i], flags[2, i] = terminated, truncated, success
        if terminated or truncated:
            ended += 1
    return -1, exhausted, ended, not_finite


def maneuver_step(params: ManeuverParams, state: ManeuverState, action: np.ndarray, mode: np.ndarray):
    """Advance every satellite as ``mode`` says (``STEP``, ``OBSERVE`` or
    ``SKIP`` per satellite), as :func:`sat_attitude_env.episode.episode_step`
    does for Earth pointing.

    Returns ``(obs, reward, flags, truth, counts)``: ``(n, obs_dim)``
    float32, ``(n,)``, ``(3, n)`` bool (terminated, truncated, is_success),
    ``(n, N_MANEUVER_TRUTH)`` (:data:`MANEUVER_TRUTH`) and ``(ended,
    not_finite)``.  A non-finite action of a stepped satellite raises
    ``ValueError`` and changes nothing.
    """
    ep, st = params.episode, state.episode
    noise = st.noise
    return run_step(_maneuver_step, state, params.obs_dim, N_MANEUVER_TRUTH, action, (
        st.x, st.t0, st.steps, st.worst, state.judged, st.last_action, st.sat, noise.buffer, noise.position,
        ep.phys, ep.igrf, ep.task, params.mtask, params.standin, params.placement, params.columns, state.plans,
        action, mode, state.scratch))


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
    state.episode.start(index, draw_episode(rng, config, options), rng, config)
    drawn = draw_plan(rng, config, maneuver)
    flown = drawn if plan is None else plan
    state.plans[index] = flown.to_array()
    state.judged[index] = 0
    return flown


class ManeuverTask(EarthPointingTask):
    """The maneuver task's parts (as :class:`~sat_attitude_env.episode.EarthPointingTask`):
    :class:`ManeuverParams` and :class:`ManeuverState`, :func:`maneuver_step`,
    :data:`MANEUVER_TRUTH`; ``reset`` options may hold a ``plan``, and
    :meth:`begin` returns the plan flown."""

    truth = MANEUVER_TRUTH
    info_keys = MANEUVER_INFO_KEYS
    scalars = ("time", "phase")
    step = staticmethod(maneuver_step)

    def __init__(self, config: SatelliteConfig, layout: ObservationLayout, maneuver=None):
        self.config = config
        self.maneuver = _maneuver(maneuver)
        self.layout = dataclasses.replace(layout, maneuver=True).for_config(config)
        self.params = ManeuverParams.build(config, self.layout, self.maneuver)

    def empty_state(self, n: int) -> ManeuverState:
        return ManeuverState.empty(self.params, n)

    def options(self, options):
        return split_options(options, self.config)

    def begin(self, state, index, rng, options) -> ManeuverPlan:
        opts, plan = options
        return begin_episode(state, index, rng, self.config, self.maneuver, opts, plan)
