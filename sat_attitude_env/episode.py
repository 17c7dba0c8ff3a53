"""One episode step for every environment: the compiled core.

The single environment is this core with ``n = 1``; the vectorised one adds
only autoreset.  The split follows gymnax's ``EnvParams`` / ``EnvState``:

* :class:`EpisodeParams` (frozen): everything fixed for an environment, the
  config, the observation layout and the arrays the kernels read;
* :class:`EpisodeState`: the satellites' state, one row each.  Its
  attributes are fixed (frozen), the arrays they hold are updated in place
  by :func:`episode_step`: copying every array every step would cost more
  than the step.

:func:`episode_step` clips and limits the commands, integrates the physics,
measures, scores the reward, termination, truncation and success, and
fills the truth behind ``info`` (:data:`~sat_attitude_env.observation.TRUTH`),
for every satellite, in one compiled call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from .config import SatelliteConfig
from .dynamics import fault_commands, limit_commands, rk4_step
from .observation import N_TRUTH, TRUTH, ObservationLayout, measure
from .params import (N_SAT, P_CONTROL_PERIOD, P_FAULTS, S_BIAS, T_ATTITUDE_LIMIT, T_EPISODE_STEPS,
                     T_SETTLE_TIME, T_SUCCESS_TOLERANCE, igrf_array, shared_physics)
from .field import DRAWN_FIELD
from .sensors import NoiseBlocks
from .task import Episode, draw_episode, draw_faults, fault_streams, out_of_bounds, reward_terms, validate_options

__all__ = ["EpisodeParams", "EpisodeState", "EarthPointingTask", "INFO_KEYS", "SKIP", "STEP", "OBSERVE",
           "episode_step", "first_bad_action", "run_step", "state_valid"]

#: Per-satellite modes of :func:`episode_step`: leave it alone; step it;
#: only measure it (its first observation after a reset).
SKIP, STEP, OBSERVE = 0, 1, 2

#: The truth ``info`` can hold (``reward_terms`` a dict of three floats).
INFO_KEYS = ("attitude", "body_rate", "wheel_momentum", "wheel_torque", "dipole", "magnetic_field",
             "disturbance_torque", "time", "reward_terms")

_TORQUE = TRUTH["wheel_torque"][0]
_DIPOLE = TRUTH["dipole"][0]
_TERMS = TRUTH["reward_terms"][0]
_FINITE = TRUTH["state_finite"][0]


@dataclass(frozen=True)
class EpisodeParams:
    """What stays fixed for an environment.

    Attributes:
        config: the validated :class:`~sat_attitude_env.config.SatelliteConfig`.
        layout: the :class:`~sat_attitude_env.observation.ObservationLayout`.
        phys, task: the shared physics and task arrays (:mod:`sat_attitude_env.params`).
        igrf: the IGRF model the kernels take, or ``None``
            (:func:`~sat_attitude_env.params.igrf_array`).
        low, high: the observation bounds (float32).
        standin: the observation reported for a state that is no longer
            finite (the middle of the bounds, so it stays in the space).
    """

    config: SatelliteConfig
    layout: ObservationLayout
    phys: np.ndarray
    igrf: Optional[np.ndarray]
    task: np.ndarray
    low: np.ndarray
    high: np.ndarray
    standin: np.ndarray

    @classmethod
    def build(cls, config: SatelliteConfig, layout: ObservationLayout) -> "EpisodeParams":
        low, high = layout.bounds(config)
        standin = (0.5 * (low.astype(np.float64) + high)).astype(np.float32)
        phys = shared_physics(config)
        igrf = igrf_array(phys)
        drawn = config.randomization is not None and config.randomization.field_tilt_deg is not None
        if drawn and igrf is None:
            igrf = DRAWN_FIELD
        return cls(config, layout, phys, igrf, layout.task(config), low, high, standin)

    @property
    def obs_dim(self) -> int:
        return self.low.shape[0]

    @property
    def names(self) -> tuple:
        """The observation's names."""
        return self.layout.names()

    @property
    def episode(self) -> "EpisodeParams":
        """The Earth-pointing parameters (these; a task's own wrap them)."""
        return self


@dataclass(frozen=True)
class EpisodeState:
    """The state of ``n`` satellites' episodes, one row each.

    Attributes:
        x: ``(n, 10)`` physical state (:mod:`sat_attitude_env.dynamics`).
        t0: ``(n,)`` episode start time, s; the time is ``t0 + steps * control_period``.
        steps: ``(n,)`` control steps taken in the episode.
        worst: ``(n,)`` largest true angle after ``settle_time``, rad.
        last_action: ``(n, 6)`` the previous clipped action.
        sat: ``(n, N_SAT)`` each satellite's (possibly randomised)
            parameters, its faults included.
        noise: the sensors' :class:`~sat_attitude_env.sensors.NoiseBlocks`.
    """

    x: np.ndarray
    t0: np.ndarray
    steps: np.ndarray
    worst: np.ndarray
    last_action: np.ndarray
    sat: np.ndarray
    noise: NoiseBlocks

    @classmethod
    def empty(cls, params: EpisodeParams, n: int) -> "EpisodeState":
        return cls(np.zeros((n, 10)), np.zeros(n), np.zeros(n, dtype=np.int64), np.zeros(n),
                   np.zeros((n, 6)), np.zeros((n, N_SAT)),
                   NoiseBlocks(n, params.layout.noise_groups(params.config)))

    @property
    def num_envs(self) -> int:
        return self.x.shape[0]

    @property
    def episode(self) -> "EpisodeState":
        """The Earth-pointing state (this; a task's own state wraps one)."""
        return self

    def start(self, index: int, episode: Episode, rng: np.random.Generator, config: SatelliteConfig) -> None:
        """Begin satellite ``index``'s new episode (drawn by
        :func:`~sat_attitude_env.task.draw_episode` from ``rng``, which then
        seeds its noise stream; with ``config.has_faults`` the faults are
        drawn from the :func:`~sat_attitude_env.task.fault_streams` of that
        seed)."""
        self.x[index, 0:4] = episode.quaternion
        self.x[index, 4:7] = episode.body_rate
        self.x[index, 7:10] = episode.wheel_momentum
        self.t0[index] = episode.time
        self.steps[index] = 0
        self.worst[index] = 0.0
        self.last_action[index] = 0.0
        self.sat[index] = episode.sat
        seed = self.noise.restart(index, rng)
        if config.has_faults:
            draw_faults(fault_streams(seed), config, episode.time, self.sat[index])

    def time(self, params: EpisodeParams) -> np.ndarray:
        """``(n,)`` simulation time since the ascending node, s."""
        return self.t0 + self.steps * params.config.control_period


#: How far ``|q|^2`` may stray from 1 in a valid state: RK4 renormalises
#: the quaternion each step, to ~1e-16; a state that overflowed renormalises
#: to zeros or NaN instead.
QUATERNION_TOLERANCE = 1e-9


@njit(cache=True)
def state_valid(x, i):
    """True when satellite ``i``'s state ``x[i]`` is finite and its quaternion
    is a unit quaternion (within :data:`QUATERNION_TOLERANCE`)."""
    for k in range(10):
        if not math.isfinite(x[i, k]):
            return False
    q2 = x[i, 0] * x[i, 0] + x[i, 1] * x[i, 1] + x[i, 2] * x[i, 2] + x[i, 3] * x[i, 3]
    return abs(q2 - 1.0) <= QUATERNION_TOLERANCE


# The parts every task's step shares.  The per-satellite halves (clip,
# limit, RK4; truth, termination, reward) stay written out in each task's
# kernel: as compiled calls, inlined or not, they cost the Earth-pointing
# kernel 20-60 % in back-to-back runs (the array arguments' reference
# counting, per satellite).

@njit(cache=True)
def first_bad_action(action, mode):
    """The first satellite to be stepped whose command is not finite, or -1."""
    for i in range(action.shape[0]):
        if mode[i] == STEP:
            for k in range(6):
                if not math.isfinite(action[i, k]):
                    return i
    return -1


@njit(cache=True)
def _episode_step(x, t0, steps, worst, last_action, sat, noise, noise_position, phys, igrf, task, standin,
                  action, mode, obs, truth, reward, flags):
    bad = first_bad_action(action, mode)
    if bad >= 0:
        return bad, 0, 0, 0
    dt = phys[P_CONTROL_PERIOD]
    faulty = phys[P_FAULTS] != 0.0
    block = noise.shape[0]
    exhausted = ended = not_finite = 0
    a = np.empty(6)
    applied = np.empty(6)
    torque = np.empty(3)
    dipole = np.empty(3)
    acting = np.empty(3)
    for i in range(x.shape[0]):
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
        p = noise_position[i]
        measure(i, x, t0[i] + steps[i] * dt, sat, phys, igrf, task, noise, p, last_action, obs, truth)
        noise_position[i] = p + 1
        if p + 1 >= block:
            exhausted += 1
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
            yaw, roll, pitch = truth[i, 0], truth[i, 1], truth[i, 2]
            terminated = (not finite) or out_of_bounds(yaw, roll, pitch, task[T_ATTITUDE_LIMIT])
            truncated = (not terminated) and steps[i] >= task[T_EPISODE_STEPS]
            if finite:
                r1, r2, r3 = reward_terms(yaw, roll, pitch, a, task)
            settled = steps[i] * dt > task[T_SETTLE_TIME]
            if settled and finite:
                worst[i] = max(worst[i], max(abs(yaw), max(abs(roll), abs(pitch))))
            # A success needs the whole settled window: an episode no longer
            # than settle_time has none to judge.
            success = truncated and settled and worst[i] <= task[T_SUCCESS_TOLERANCE]
        truth[i, _TERMS], truth[i, _TERMS + 1], truth[i, _TERMS + 2] = r1, r2, r3
        reward[i] = r1 + r2 + r3
        flags[0, i], flags[1, i], flags[2, i] = terminated, truncated, success
        if terminated or truncated:
            ended += 1
    return -1, exhausted, ended, not_finite


def run_step(kernel, state, n_obs: int, n_truth: int, action: np.ndarray, args: tuple):
    """Call a task's compiled step ``kernel(*args, obs, truth, reward,
    flags)`` on new output arrays; the shared half of every task's Python
    step (:func:`episode_step`): a non-finite command raises ``ValueError``
    naming it, an exhausted noise block is refilled."""
    n = state.num_envs
    obs = np.empty((n, n_obs), dtype=np.float32)
    truth = np.empty((n, n_truth))
    reward = np.zeros(n)
    flags = np.zeros((3, n), dtype=np.bool_)
    bad, exhausted, ended, not_finite = kernel(*args, obs, truth, reward, flags)
    if bad >= 0:
        k = int(np.flatnonzero(~np.isfinite(action[bad]))[0])
        where = f"at index {k}" if n == 1 else f"at index ({bad}, {k})"
        raise ValueError(f"action must be finite, got {action[bad, k]!r} {where}")
    if exhausted:
        state.episode.noise.refill()
    return obs, reward, flags, truth, (ended, not_finite)


def episode_step(params: EpisodeParams, state: EpisodeState, action: np.ndarray, mode: np.ndarray):
    """Advance every satellite as ``mode`` says (:data:`STEP`,
    :data:`OBSERVE` or :data:`SKIP` per satellite).

    ``action`` is ``(n, 6)`` float64 (rows of satellites not stepped are
    ignored).  Returns ``(obs, reward, flags, truth, counts)``: new arrays
    ``(n, obs_dim)`` float32, ``(n,)``, ``(3, n)`` bool (terminated,
    truncated, is_success) and ``(n, N_TRUTH)``
    (:data:`~sat_attitude_env.observation.TRUTH`).
    Rows of skipped satellites are not filled.  ``counts`` is ``(ended,
    not_finite)``: how many stepped satellites' episodes ended, and how many
    states are no longer finite, so that callers test flags only when there
    is something to find.  A non-finite action of a stepped satellite
    raises ``ValueError`` and changes nothing.
    """
    noise = state.noise
    return run_step(_episode_step, state, params.obs_dim, N_TRUTH, action, (
        state.x, state.t0, state.steps, state.worst, state.last_action, state.sat, noise.buffer, noise.position,
        params.phys, params.igrf, params.task, params.standin, action, mode))


class EarthPointingTask:
    """What the environments need of the Earth-pointing task: its params,
    state, compiled step, truth columns, ``info`` keys and reset draws.  A
    task (the maneuver's: :class:`~sat_attitude_env.maneuver_episode.ManeuverTask`)
    declares the same parts.

    Attributes:
        truth: the truth columns, name -> (first column, width).
        info_keys: the truth ``info`` can hold.
        scalars: the ``info`` keys reported as one float.
        step: the compiled step (:func:`episode_step`'s signature).
    """

    truth = TRUTH
    info_keys = INFO_KEYS
    scalars = ("time",)
    step = staticmethod(episode_step)

    def __init__(self, config: SatelliteConfig, layout: ObservationLayout):
        self.config = config
        self.layout = layout = layout.for_config(config)
        self.params = EpisodeParams.build(config, layout)

    def empty_state(self, n: int) -> EpisodeState:
        return EpisodeState.empty(self.params, n)

    def options(self, options):
        """``reset`` options checked (``ValueError`` naming a bad one)."""
        return validate_options(options, self.config)

    def begin(self, state, index: int, rng: np.random.Generator, options):
        """Start satellite ``index``'s episode from ``rng`` with checked
        ``options``; returns what the task drew for it besides the state
        (nothing for Earth pointing)."""
        state.start(index, draw_episode(rng, self.config, options), rng, self.config)
        return None
