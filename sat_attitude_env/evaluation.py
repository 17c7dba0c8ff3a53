"""The evaluation harness: any :class:`~sat_attitude_env.policy.Policy` on a named
scenario over several seeds, metrics computed from ``info`` (the truth).

One satellite per seed runs in one native vectorised environment (seed
``s`` gives sub-environment ``i`` the seed ``seeds[i]``).  Several policies
can share one simulation (:func:`evaluate_many`): each gets its own slice
of the batch, with the same seeds, so they face the same initial states,
noise draws and disturbances.

Metrics per episode (see :data:`METRICS`).  Angles are taken after the
*transient window* (default: the first orbit, ``transient_orbits=1``), which
covers the loops' settling (slowest attitude pole ~1e-3 rad/s, integral
poles ~5e-4 rad/s) and the first momentum-removal time constant.  Efforts
and the return cover the whole episode.
"""

from __future__ import annotations

import json
import sys
import math
import time
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from . import ENV_ID, FULL_STATE_ENV_ID
from .scenarios import make_env

__all__ = ["METRICS", "EpisodeResult", "evaluate", "evaluate_many", "summarize", "markdown_table",
           "to_json"]

#: Per-episode metric keys and their meaning (units).
METRICS = {
    "max_abs_rad": "max |yaw|, |roll|, |pitch| after the transient window, rad",
    "rms_rad": "RMS yaw, roll, pitch after the transient window, rad",
    "yaw_estimate_rms_deg": "RMS of (policy's yaw_estimate - true yaw) after the transient, deg "
                            "(None if the policy reports none)",
    "wheel_effort": "sum over wheels of integral |h_dot| dt over the episode, N m s",
    "coil_effort": "sum over coils of integral |m| dt over the episode, A m^2 s",
    "peak_wheel_excursion": "max over time of |h_i - nominal_i| per wheel, N m s",
    "return": "sum of rewards",
    "terminated": "the episode ended by termination (attitude limit / non-finite state)",
    "steps": "control steps run",
}


@dataclass
class EpisodeResult:
    """One episode's metrics (see :data:`METRICS`)."""

    policy: str
    scenario: str
    seed: int
    orbits: float
    max_abs_rad: dict
    rms_rad: dict
    yaw_estimate_rms_deg: Optional[float]
    wheel_effort: float
    coil_effort: float
    peak_wheel_excursion: list
    ret: float
    terminated: bool
    steps: int
    trace: Optional[dict] = field(default=None, repr=False)

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("policy", "scenario", "seed", "orbits", "max_abs_rad",
                                           "rms_rad", "yaw_estimate_rms_deg", "wheel_effort",
                                           "coil_effort", "peak_wheel_excursion")}
        d["return"] = self.ret
        d["terminated"] = self.terminated
        d["steps"] = self.steps
        return d


def _wants_full_state(policy) -> bool:
    return getattr(policy, "env_id", ENV_ID) == FULL_STATE_ENV_ID


def evaluate(policy, scenario_name: str = "paper", seeds: Sequence[int] = (0, 1, 2, 3, 4),
             orbits: Optional[float] = None, **kwargs) -> list:
    """Run ``policy`` on ``scenario_name`` for each seed (one satellite per
    seed, one batch); returns a list of :class:`EpisodeResult`.

    ``orbits`` overrides the scenario's episode length.  The environment is
    the full-state one when ``policy.env_id`` says so (stage 1).  Other
    keyword arguments as for :func:`evaluate_many`.
    """
    return evaluate_many([policy], scenario_name, seeds, orbits, **kwargs)[0]


def evaluate_many(policies: Sequence, scenario_name: str = "paper",
                  seeds: Sequence[int] = (0, 1, 2, 3, 4), orbits: Optional[float] = None, *,
                  transient_orbits: float = 1.0, full_state: Optional[bool] = None,
                  record_every: int = 0, record_orbits: Optional[float] = None,
                  overrides: Optional[dict] = None, progress: bool = False) -> list:
    """Run several policies side by side in one batched simulation.

    Args:
        policies: objects with the :class:`~sat_attitude_env.policy.Policy`
            interface; policy ``k`` drives sub-environments
            ``k * len(seeds) ... (k + 1) * len(seeds) - 1``.
        scenario_name: a key of :data:`SCENARIOS`.
        seeds: one episode per seed.
        orbits: episode length in orbits (default: the scenario's).
        transient_orbits: angles and the yaw-estimate error are scored only
            after this many orbits.
        full_state: use ``EarthPointingFullState-v0`` (default: when any
            policy asks for it via ``env_id``).  Policies that do not read
            ``yaw_measured`` are unaffected by it.
        record_every: if > 0, keep a trace of the first seed of each policy
            every this many steps (time, attitude, yaw estimate, wheel
            momentum, dipole) in ``EpisodeResult.trace``.
        record_orbits: stop recording after this many orbits (default: all).
        overrides: SatelliteConfig fields replacing the scenario's.
        progress: print a line per simulated orbit.

    Returns: one list of :class:`EpisodeResult` per policy, in seed order.
    """
    policies = list(policies)
    seeds = [int(s) for s in seeds]
    if not policies or not seeds:
        raise ValueError("need at least one policy and one seed")
    if full_state is None:
        full_state = any(_wants_full_state(p) for p in policies)
    env = make_env(scenario_name, len(policies) * len(seeds), orbits, full_state, **(overrides or {}))
    cfg = env.unwrapped.config if hasattr(env, "unwrapped") else env.config
    env_names = tuple(env.unwrapped.observation_names)
    for p in policies:
        names = getattr(p, "observation_names", None)
        if names is not None and tuple(names) != env_names and not set(names) <= set(env_names):
            raise ValueError(f"policy {p.name!r} expects observations {names}, env gives {env_names}")
    k, s = len(policies), len(seeds)
    n = k * s
    dt = cfg.control_period
    steps = cfg.episode_steps
    transient = transient_orbits * cfg.orbit_period
    nominal = np.array(cfg.nominal_wheel_momentum)
    slices = [slice(i * s, (i + 1) * s) for i in range(k)]
    # Policies that read observations by name get them reordered to their layout.
    columns = []
    for p in policies:
        names = getattr(p, "observation_names", None)
        columns = columns + [None if names is None or tuple(names) == env_names
                             else [env_names.index(x) for x in names]]

    obs, info = env.reset(seed=seeds * k)
    for p in policies:
        p.reset(seed=seeds[0], num_envs=s)
    active = np.ones(n, dtype=bool)
    terminated = np.zeros(n, dtype=bool)
    n_steps = np.zeros(n, dtype=np.int64)
    max_abs = np.zeros((n, 3))
    sum_sq = np.zeros((n, 3))
    count = np.zeros(n)
    yaw_err_sq = np.zeros(n)
    has_yaw = np.zeros(k, dtype=bool)
    wheel = np.zeros(n)
    coil = np.zeros(n)
    excursion = np.zeros((n, 3))
    ret = np.zeros(n)
    rec_until = steps if record_orbits is None else int(record_orbits * cfg.orbit_period / dt)
    traces = [dict(time=[], attitude=[], yaw_estimate=[], wheel_momentum=[], dipole=[])
              for _ in policies] if record_every else None
    action = np.zeros((n, 6), dtype=np.float32)
    start = time.perf_counter()
    per_orbit = max(1, int(cfg.orbit_period / dt))
    for step in range(steps):
        # A trace stops with its episode (the simulator autoresets after it).
        record = ([traces is not None and step % record_every == 0 and step < rec_until
                   and bool(active[sl.start]) for sl in slices] if traces is not None else None)
        truth_time = info["time"]
        scored = active & (truth_time > transient)
        yaw_true = info["attitude"][:, 0]
        for i, (p, sl) in enumerate(zip(policies, slices)):
            o = obs[sl] if columns[i] is None else obs[sl][:, columns[i]]
            action[sl] = p.act(o)
            est = p.diagnostics().get("yaw_estimate") if hasattr(p, "diagnostics") else None
            if est is not None:
                has_yaw[i] = True
                err = np.asarray(est, dtype=float) - yaw_true[sl]
                yaw_err_sq[sl] += np.where(scored[sl], err * err, 0.0)
            if record is not None and record[i]:
                j = sl.start
                traces[i]["time"].append(float(truth_time[j]))
                traces[i]["attitude"].append(info["attitude"][j].copy())
                traces[i]["yaw_estimate"].append(np.nan if est is None else float(est[0]))
                traces[i]["wheel_momentum"].append(info["wheel_momentum"][j].copy())
        obs, reward, term, trunc, info = env.step(action)
        att = np.abs(info["attitude"])
        scored = (active & (info["time"] > transient))[:, None]
        np.maximum(max_abs, np.where(scored, att, 0.0), out=max_abs)
        sum_sq += np.where(scored, att * att, 0.0)
        count += scored[:, 0]
        a = active[:, None]
        wheel += np.where(active, np.abs(info["wheel_torque"]).sum(1) * dt, 0.0)
        coil += np.where(active, np.abs(info["dipole"]).sum(1) * dt, 0.0)
        np.maximum(excursion, np.where(a, np.abs(info["wheel_momentum"] - nominal), 0.0), out=excursion)
        ret += np.where(active, reward, 0.0)
        n_steps += active
        if record is not None:
            for i, sl in enumerate(slices):
                if record[i]:
                    traces[i]["dipole"].append(info["dipole"][sl.start].copy())
        terminated |= active & term
        active &= ~(term | trunc)
        if progress and (step + 1) % per_orbit == 0:
            print(f"  orbit {(step + 1) // per_orbit}: {time.perf_counter() - start:.0f} s wall,"
                  f" {int(active.sum())} running", file=sys.stderr, flush=True)
        if not active.any():
            break
    env.close()

    results = []
    for i, (p, sl) in enumerate(zip(policies, slices)):
        rows = []
        for j, seed in zip(range(sl.start, sl.stop), seeds):
            c = max(count[j], 1.0)
            rms = np.sqrt(sum_sq[j] / c)
            trace = None
            if traces is not None and j == sl.start:
                trace = {key: np.array(v) for key, v in traces[i].items()}
            rows.append(EpisodeResult(
                policy=p.name, scenario=scenario_name, seed=seed, orbits=steps * dt / cfg.orbit_period,
                max_abs_rad=dict(zip(("yaw", "roll", "pitch"), map(float, max_abs[j]))),
                rms_rad=dict(zip(("yaw", "roll", "pitch"), map(float, rms))),
                yaw_estimate_rms_deg=(float(np.degrees(math.sqrt(yaw_err_sq[j] / c)))
                                      if has_yaw[i] else None),
                wheel_effort=float(wheel[j]), coil_effort=float(coil[j]),
                peak_wheel_excursion=[float(x) for x in excursion[j]], ret=float(ret[j]),
                terminated=bool(terminated[j]), steps=int(n_steps[j]), trace=trace,
            ))
        results.append(rows)
    return results


def summarize(rows: Sequence[EpisodeResult]) -> dict:
    """Means over episodes (``terminated``: a count)."""
    rows = list(rows)
    mean = lambda xs: float(np.mean(xs))  # noqa: E731
    yaw_est = [r.yaw_estimate_rms_deg for r in rows if r.yaw_estimate_rms_deg is not None]
    return {
        "policy": rows[0].policy, "scenario": rows[0].scenario, "seeds": len(rows),
        "orbits": rows[0].orbits,
        "max_abs_rad": {a: mean([r.max_abs_rad[a] for r in rows]) for a in ("yaw", "roll", "pitch")},
        "rms_rad": {a: mean([r.rms_rad[a] for r in rows]) for a in ("yaw", "roll", "pitch")},
        "yaw_estimate_rms_deg": mean(yaw_est) if yaw_est else None,
        "wheel_effort": mean([r.wheel_effort for r in rows]),
        "coil_effort": mean([r.coil_effort for r in rows]),
        "peak_wheel_excursion": max(max(r.peak_wheel_excursion) for r in rows),
        "return": mean([r.ret for r in rows]),
        "terminated": int(sum(r.terminated for r in rows)),
    }


def _e(x):
    return "-" if x is None else f"{x:.3g}"


def markdown_table(summaries: Sequence[dict]) -> str:
    """One row per summary (means over seeds)."""
    head = ("| policy | scenario | seeds | orbits | max yaw | max roll | max pitch | rms yaw | rms roll "
            "| rms pitch | yaw est. rms (deg) | wheel effort (N m s) | coil effort (A m² s) "
            "| peak wheel dh (N m s) | return | terminated |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for s in summaries:
        m, r = s["max_abs_rad"], s["rms_rad"]
        lines.append(
            f"| {s['policy']} | {s['scenario']} | {s['seeds']} | {s['orbits']:.2f} | {_e(m['yaw'])} "
            f"| {_e(m['roll'])} | {_e(m['pitch'])} | {_e(r['yaw'])} | {_e(r['roll'])} | {_e(r['pitch'])} "
            f"| {_e(s['yaw_estimate_rms_deg'])} | {_e(s['wheel_effort'])} | {_e(s['coil_effort'])} "
            f"| {_e(s['peak_wheel_excursion'])} | {s['return']:.1f} | {s['terminated']} |")
    lines.append("")
    lines.append("Angles in rad (means over seeds of per-episode max and RMS after the transient window).")
    return "\n".join(lines)


def to_json(obj, path=None) -> str:
    text = json.dumps(obj, indent=2)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    return text
