"""A linear state-space recurrent actor that can represent the LQG exactly.

:class:`LinearActor` is a :class:`~sat_attitude_env.policy.Policy` for
``EarthPointing-v0`` deciding every control period (1 s).  Its internal
state is ``z`` (12, the LQG's filter state: attitude rad, rates rad/s and
six roll/pitch disturbance states N m) and ``t`` (3, the body torque its
last action is known to have exerted, N m).  Per period, from the measured
roll and pitch ``y``, the wheel momenta minus nominal ``dh`` and the orbit
phase:

* prediction ``z- = F z + G t`` (skipped on the first step);
* correction ``z = z- + L_k (y - H z-)``: ``L_k`` a fixed start-up
  schedule for the first ``N`` steps, then the constant ``L``;
* wheel torque ``u = -K z[:6] + D z[6:] + W dh + T_C``;
* coil dipole ``m`` and its torque ``T_C`` from the fixed momentum-removal
  law (:func:`baselines.paper.removal_dipole`: ``m = (dh x B_b) / (tau
  |B_b|^2)`` with the onboard non-tilted dipole field at the observed orbit
  phase and the estimated attitude, saturated keeping its direction);
* the applied torque: ``u`` clipped to the torque rating and cut at the
  momentum limits (:func:`sat_attitude_env.dynamics.limit_wheel_torque`,
  the simulator's rule), and ``t = -applied + W dh + T_C``.

What is linear time-invariant and what is not (``LQGBaseline`` is exactly
this with its design's matrices): the learnable part is the matrices ``F,
G, L, K, D, W`` and the schedule ``L_k`` (a time-varying gain over the
first steps, a known function of the step count, not of the data); the
removal law (bilinear in ``dh`` and the estimate, divided by ``|B_b|^2``)
and the two saturations are fixed, known functions of the observation and
the state that the actor computes itself.  No classical controller is
called at run time: the actor's kernel (:func:`actor_step`) is its own;
it shares only those two pure functions.

Float64 throughout in one compiled loop (explicit loops, the same
arithmetic order as :func:`baselines.lqg.lqg_step`, so an actor built by
:meth:`LinearActor.from_lqg` reproduces ``LQGBaseline``'s actions; the
tests bound the difference).  Several parameter sets can fly side by side
in one batch (``row_params``): the policy search (:mod:`agents.crn_search`)
evaluates a whole population in one simulation.

Files (:func:`save_actor`, :func:`load_actor`): a directory holding
``actor.json`` (format, nominal config, scalars, provenance), ``actor.npz``
(the matrices; read with ``allow_pickle=False``) and ``SHA256SUMS``.
Nothing in it is unpickled or executed.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from numba import njit

from sat_attitude_env import ENV_ID
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field

from baselines.lqg import N_STATES, LQGDesign, design_lqg
from baselines.paper import observation_batch, observation_columns, removal_dipole

from .checksums import verify_checksums, write_checksums
from .errors import AgentLoadError, ChecksumError

__all__ = ["ActorParams", "LinearActor", "actor_step", "save_actor", "load_actor", "FORMAT"]

#: ``actor.json``'s ``format`` key.
FORMAT = "sat-attitude-linear-actor/1"
_N_D = N_STATES - 6
_NEEDED = ("roll_measured", "pitch_measured", "wheel_momentum_1", "wheel_momentum_2",
           "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase")
#: Array name -> shape (``None`` for the schedule's free length).
_SHAPES = {"transition": (N_STATES, N_STATES), "torque_input": (N_STATES, 3), "kalman_gain": (N_STATES, 2),
           "gain_schedule": (None, N_STATES, 2), "feedback": (3, 6), "feedforward": (3, _N_D),
           "wheel_coupling": (3, 3)}


@dataclass(frozen=True, eq=False)
class ActorParams:
    """One parameter set of the actor, SI units (module docstring).

    Attributes:
        transition, torque_input: ``F`` (12, 12), ``G`` (12, 3).
        kalman_gain: ``L`` (12, 2), on (roll, pitch) innovations, rad.
        gain_schedule: ``L_k`` of the first steps (N, 12, 2), N >= 0.
        feedback: ``K`` (3, 6) on the plant estimate.
        feedforward: ``D`` (3, 6) on the disturbance states.
        wheel_coupling: ``W`` (3, 3) on the wheel-momentum deviation, N m per N m s.
        removal_time_constant: ``tau`` of the removal law, s (> 0).
    """

    transition: np.ndarray
    torque_input: np.ndarray
    kalman_gain: np.ndarray
    gain_schedule: np.ndarray
    feedback: np.ndarray
    feedforward: np.ndarray
    wheel_coupling: np.ndarray
    removal_time_constant: float

    def __post_init__(self):
        for name, shape in _SHAPES.items():
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
                raise ValueError(f"{name}: shape {a.shape}, expected {tuple('N' if s is None else s for s in shape)}")
            if not np.isfinite(a).all():
                raise ValueError(f"{name}: holds a non-finite entry")
            object.__setattr__(self, name, a)
        tau = self.removal_time_constant
        if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not math.isfinite(tau) or tau <= 0:
            raise ValueError(f"removal_time_constant={tau!r}: must be a finite number > 0, s")
        object.__setattr__(self, "removal_time_constant", float(tau))

    @classmethod
    def from_design(cls, design: LQGDesign) -> "ActorParams":
        """The matrices of an :class:`~baselines.lqg.LQGDesign` (its
        disturbance-torque matrix is the feed-forward)."""
        return cls(design.transition, design.torque_input, design.kalman_gain, design.gain_schedule,
                   design.feedback, design.disturbance_torque, design.wheel_coupling,
                   float(design.removal_time_constant))

    def arrays(self) -> dict:
        return {name: getattr(self, name) for name in _SHAPES}


def _stack(params: Sequence[ActorParams]) -> tuple:
    """The population's arrays, stacked along a leading axis (schedules
    zero-padded to the longest, with their lengths)."""
    p = len(params)
    n_sched = max(x.gain_schedule.shape[0] for x in params)
    sched = np.zeros((p, max(n_sched, 1), N_STATES, 2))
    lengths = np.zeros(p, dtype=np.int64)
    for i, x in enumerate(params):
        k = x.gain_schedule.shape[0]
        sched[i, :k] = x.gain_schedule
        lengths[i] = k
    out = [np.ascontiguousarray(np.stack([getattr(x, name) for x in params]))
           for name in ("transition", "torque_input", "kalman_gain", "feedback", "feedforward", "wheel_coupling")]
    taus = np.array([x.removal_time_constant for x in params])
    return (out[0], out[1], sched, lengths, out[2], out[3], out[4], out[5], taus)


@njit(cache=True)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def actor_step(obs, z, torque_prev, steps, rows, transition, torque_input, schedule, schedule_len, kalman_gain,
               feedback, feedforward, coupling, taus, cols, scal, action):
    """One control period of the actor for every satellite.

    ``obs`` ``(n, obs_dim)`` float64; ``z`` ``(n, 12)``, ``torque_prev``
    ``(n, 3)`` (N m) and ``steps`` ``(n,)`` int64 updated in place;
    ``rows`` ``(n,)`` the parameter set of each satellite, indexing the
    stacked arrays (leading axis); ``cols`` int64 observation columns
    (roll, pitch, h1, h2, h3, cos u, sin u); ``scal`` float64 (removal on,
    field strength T, sin i, cos i, bias N m s, max wheel torque N m, max
    wheel momentum N m s, max dipole A m^2, dt s); ``action`` ``(n, 6)``
    float32 written with the normalised actions."""
    n_z = transition.shape[1]
    removal = scal[0] != 0.0
    strength, sin_inc, cos_inc, bias = scal[1], scal[2], scal[3], scal[4]
    tau_max, span, max_dipole, dt = scal[5], scal[6], scal[7], scal[8]
    prior = np.empty(n_z)
    wanted = np.empty(3)
    applied = np.empty(3)
    dh = np.empty(3)
    for i in range(obs.shape[0]):
        q = rows[i]
        zi = z[i]
        if steps[i] > 0:
            for r in range(n_z):
                acc = 0.0
                for c in range(n_z):
                    acc += transition[q, r, c] * zi[c]
                for c in range(3):
                    acc += torque_input[q, r, c] * torque_prev[i, c]
                prior[r] = acc
        else:
            for r in range(n_z):
                prior[r] = zi[r]
        e_roll = obs[i, cols[0]] - prior[1]
        e_pitch = obs[i, cols[1]] - prior[2]
        k = steps[i]
        for r in range(n_z):
            if k < schedule_len[q]:
                zi[r] = prior[r] + schedule[q, k, r, 0] * e_roll + schedule[q, k, r, 1] * e_pitch
            else:
                zi[r] = prior[r] + kalman_gain[q, r, 0] * e_roll + kalman_gain[q, r, 1] * e_pitch

        h1, h2, h3 = obs[i, cols[2]], obs[i, cols[3]], obs[i, cols[4]]
        dh[0], dh[1], dh[2] = h1, h2, h3 - bias
        m1 = m2 = m3 = 0.0
        tc1 = tc2 = tc3 = 0.0
        if removal:
            bo1, bo2, bo3 = dipole_field(strength, sin_inc, cos_inc, obs[i, cols[5]], obs[i, cols[6]])
            m1, m2, m3, tc1, tc2, tc3 = removal_dipole(h1, h2, h3, bias, zi[0], zi[1], zi[2],
                                                       bo1, bo2, bo3, taus[q], max_dipole)
        for a in range(3):
            acc = 0.0
            for c in range(6):
                acc -= feedback[q, a, c] * zi[c]
            for c in range(n_z - 6):
                acc += feedforward[q, a, c] * zi[6 + c]
            for c in range(3):
                acc += coupling[q, a, c] * dh[c]
            wanted[a] = acc
        wanted[0] += tc1
        wanted[1] += tc2
        wanted[2] += tc3
        applied[0] = limit_wheel_torque(_clip(wanted[0] / tau_max, -1.0, 1.0) * tau_max, h1, 0.0, span, dt)
        applied[1] = limit_wheel_torque(_clip(wanted[1] / tau_max, -1.0, 1.0) * tau_max, h2, 0.0, span, dt)
        applied[2] = limit_wheel_torque(_clip(wanted[2] / tau_max, -1.0, 1.0) * tau_max, h3, bias, span, dt)
        for a in range(3):
            acc = -applied[a]
            for c in range(3):
                acc += coupling[q, a, c] * dh[c]
            torque_prev[i, a] = acc
        torque_prev[i, 0] += tc1
        torque_prev[i, 1] += tc2
        torque_prev[i, 2] += tc3
        steps[i] = k + 1
        for a in range(3):
            action[i, a] = _clip(applied[a] / tau_max, -1.0, 1.0)
        action[i, 3] = _clip(m1 / max_dipole, -1.0, 1.0)
        action[i, 4] = _clip(m2 / max_dipole, -1.0, 1.0)
        action[i, 5] = _clip(m3 / max_dipole, -1.0, 1.0)


class LinearActor:
    """The actor for ``n`` satellites (module docstring).

    Args:
        params: one :class:`ActorParams`, or a sequence of them flown side
            by side (then ``row_params`` says which row flies which).
        config: the nominal satellite (limits, bias, field model, periods).
        row_params: ``(num_envs,)`` ints into ``params`` (default: all 0);
            fixes the batch size.
        observation_names: the environment's (default ``EarthPointing-v0``'s).
        momentum_removal: use the coils (default).
        name: label in reports.
    """

    name = "linear_actor"
    env_id = ENV_ID

    def __init__(self, params, config: Optional[SatelliteConfig] = None, *, row_params=None,
                 observation_names: Optional[Sequence[str]] = None, momentum_removal: bool = True,
                 name: Optional[str] = None):
        population = [params] if isinstance(params, ActorParams) else list(params)
        if not population or not all(isinstance(p, ActorParams) for p in population):
            raise ValueError("params must be an ActorParams or a non-empty sequence of them")
        if not isinstance(momentum_removal, bool):
            raise ValueError(f"momentum_removal={momentum_removal!r}: must be True or False")
        self.config = cfg = SatelliteConfig() if config is None else config
        self.params = population
        self.momentum_removal = momentum_removal
        if name is not None:
            self.name = str(name)
        self.observation_names, ix = observation_columns(observation_names, _NEEDED)
        self.obs_dim = len(self.observation_names)
        self._cols = np.array([ix[k] for k in _NEEDED], dtype=np.int64)
        inc = math.radians(cfg.inclination_deg)
        self._scal = np.array([1.0 if momentum_removal else 0.0, cfg.earth_magnetic_moment / cfg.orbit_radius**3,
                               math.sin(inc), math.cos(inc), cfg.bias_momentum, cfg.max_wheel_torque,
                               cfg.max_wheel_momentum, cfg.max_dipole, cfg.control_period])
        self._arrays = _stack(population)
        self._rows = None
        if row_params is not None:
            rows = np.asarray(row_params)
            if rows.ndim != 1 or rows.size < 1 or not np.issubdtype(rows.dtype, np.integer) \
                    or rows.min() < 0 or rows.max() >= len(population):
                raise ValueError(f"row_params: must be a 1-d int array in [0, {len(population)}), got {row_params!r}")
            self._rows = rows.astype(np.int64)
        self.reset(num_envs=1 if self._rows is None else self._rows.size)

    @classmethod
    def from_lqg(cls, design: Optional[LQGDesign] = None, **kwargs) -> "LinearActor":
        """The actor with an LQG design's matrices (default :func:`design_lqg`
        of the paper's satellite): it flies as ``LQGBaseline`` does."""
        design = design_lqg() if design is None else design
        return cls(ActorParams.from_design(design), design.config, **kwargs)

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        """Clear the state for ``num_envs`` satellites (``seed`` unused: the
        actor draws nothing).  With ``row_params`` the batch size is fixed."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        if self._rows is not None and num_envs != self._rows.size:
            raise ValueError(f"num_envs={num_envs}: this actor flies {self._rows.size} rows (row_params)")
        self._n = n = int(num_envs)
        self._z = np.zeros((n, N_STATES))
        self._torque = np.zeros((n, 3))
        self._step_counts = np.zeros(n, dtype=np.int64)
        self._row_index = self._rows if self._rows is not None else np.zeros(n, dtype=np.int64)

    def act(self, observation) -> np.ndarray:
        """Normalised actions ``(n, 6)`` for observations ``(n, obs_dim)``
        (or ``(6,)`` for ``(obs_dim,)``)."""
        obs, batched = observation_batch(self, observation, bool(self._step_counts.any()))
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        actor_step(obs, self._z, self._torque, self._step_counts, self._row_index, *self._arrays, self._cols,
                   self._scal, action)
        return action if batched else action[0]

    def yaw_estimate(self) -> np.ndarray:
        return self._z[:, 0]

    def diagnostics(self) -> dict:
        """The state's attitude and rate estimates (rad, rad/s), ``(n,)``."""
        z = self._z
        return {"yaw_estimate": z[:, 0].copy(), "roll_estimate": z[:, 1].copy(), "pitch_estimate": z[:, 2].copy(),
                "yaw_rate_estimate": z[:, 3].copy(), "roll_rate_estimate": z[:, 4].copy(),
                "pitch_rate_estimate": z[:, 5].copy()}


def _config_fields(config: SatelliteConfig) -> dict:
    """The fields of ``config`` that differ from the defaults, JSON-ready."""
    if config.randomization is not None:
        raise ValueError("a nominal config has no randomization")
    default = SatelliteConfig()
    out = {}
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if v != getattr(default, f.name):
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def save_actor(actor: LinearActor, directory, extra: Optional[dict] = None) -> Path:
    """Write ``actor`` (one parameter set) to ``directory`` (created; files
    inside replaced): ``actor.json``, ``actor.npz``, ``SHA256SUMS``."""
    if len(actor.params) != 1:
        raise ValueError(f"save_actor saves one parameter set, the actor holds {len(actor.params)}")
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    p = actor.params[0]
    np.savez(d / "actor.npz", **p.arrays())
    meta = {"format": FORMAT, "producer": "agents.linear_actor", "name": actor.name, "env": ENV_ID,
            "nominal_config": _config_fields(actor.config), "momentum_removal": actor.momentum_removal,
            "removal_time_constant": p.removal_time_constant, **(extra or {})}
    (d / "actor.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    write_checksums(d, ["actor.json", "actor.npz"])
    return d


def load_actor(directory, name: Optional[str] = None, verify: bool = True) -> LinearActor:
    """Load an actor saved by :func:`save_actor`.  Checksums are verified
    first (``verify``); the arrays are read with ``allow_pickle=False``.
    Every failure is one :class:`~agents.errors.AgentLoadError` naming the file."""
    d = Path(directory)
    if verify:
        try:
            verify_checksums(d, required=("actor.json", "actor.npz"))
        except ChecksumError as e:
            raise AgentLoadError(str(e)) from None
    try:
        meta = json.loads((d / "actor.json").read_text())
        if meta.get("format") != FORMAT:
            raise ValueError(f"format {meta.get('format')!r}, expected {FORMAT!r}")
        fields = {k: tuple(v) if isinstance(v, list) else v for k, v in meta["nominal_config"].items()}
        config = SatelliteConfig.from_kwargs(**fields)
        removal = meta["momentum_removal"]
        tau = meta["removal_time_constant"]
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise AgentLoadError(f"{d / 'actor.json'} is not a valid actor manifest: {type(e).__name__}: {e}") from None
    try:
        with np.load(d / "actor.npz", allow_pickle=False) as npz:
            missing = sorted(set(_SHAPES) - set(npz.files))
            if missing:
                raise ValueError(f"lacks arrays {missing}")
            arrays = {k: npz[k] for k in _SHAPES}
        params = ActorParams(removal_time_constant=tau, **arrays)
    except Exception as e:  # noqa: BLE001  whatever a damaged archive raises, it is this file
        raise AgentLoadError(f"{d / 'actor.npz'} is not a valid actor file: {type(e).__name__}: {e}") from None
    return LinearActor(params, config, momentum_removal=removal, name=name or meta.get("name") or d.name)
