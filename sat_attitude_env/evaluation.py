"""The evaluator: any :class:`~sat_attitude_env.policy.Policy` on a named
scenario (:mod:`sat_attitude_env.scenarios`) over several seeds, metrics
computed from ``info`` (the truth).

One satellite per seed runs in one native vectorised environment.  Several
policies can share one simulation (:func:`evaluate_many`): each gets its own
slice of the batch, with the same seeds, so they face the same initial
states, noise draws and disturbances.

On a task whose ``info`` has a ``tracking_error`` (the maneuver task) the
angles scored are that error, the body's deviation from the desired frame,
and their maxima are also kept per phase of the plan (``info["phase"]``:
a hold, scored as ``"dwell"`` and including the holds before the first slew
and after the last, or a slew).

Metrics per episode (see :data:`METRICS`).  Angles are taken after the
*transient window* (default: the first orbit, ``transient_orbits=1``), which
covers the loops' settling (slowest attitude pole ~1e-3 rad/s, integral
poles ~5e-4 rad/s) and the first momentum-removal time constant; an episode
must be longer than that window.  Efforts and the return cover the steps
flown.  A terminated episode never scores better than it flew: from its
termination to the end of the window every angle counts as
``attitude_limit``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np
from numba import njit

from . import ENV_ID, FULL_STATE_ENV_ID
from .config import SatelliteConfig
from .scenarios import get_scenario, make_env
from .validation import check_finite_non_negative, check_window

__all__ = ["METRICS", "YAW_SETTLE_THRESHOLD_RAD", "EpisodeResult", "check_policy_config", "evaluate",
           "evaluate_many", "summarize"]

_AXES = ("yaw", "roll", "pitch")

#: The yaw-estimate error below which an estimate counts as settled
#: (0.1 deg, the accuracy the paper reports for its observer).
YAW_SETTLE_THRESHOLD_RAD = math.radians(0.1)

#: Per-episode metric keys and their meaning (units).
METRICS = {
    "max_abs_rad": "max |yaw|, |roll|, |pitch| after the transient window, rad "
                   "(attitude_limit from a termination to the end of the window)",
    "rms_rad": "RMS yaw, roll, pitch after the transient window, rad (same rule)",
    "max_abs_by_phase_rad": "on the maneuver task: max |tracking error| per axis after the transient "
                            "window while the desired frame holds ('dwell': info phase 0, the plan's "
                            "dwells and the holds before its first slew and after its last) and during "
                            "slews ('slew'), rad (None elsewhere; a termination counts as attitude_limit "
                            "in both)",
    "yaw_estimate_rms_deg": "RMS of (policy's yaw_estimate - true yaw) after the transient, deg "
                            "(None if the policy reports none)",
    "yaw_estimate_skill": "1 - RMS(yaw estimate error) / RMS(true yaw) after the transient: "
                          "1 is a perfect estimate, 0 is no better than an estimate of constant zero",
    "yaw_estimate_settle_time_s": "time from the start until the yaw-estimate error falls below 0.1 deg "
                                  "and stays there to the end, s (None if it never does or the episode "
                                  "terminated)",
    "wheel_effort": "sum over wheels of integral |h_dot| dt over the steps flown, N m s",
    "coil_effort": "sum over coils of integral |m| dt over the steps flown, A m^2 s",
    "peak_wheel_excursion": "max over time of |h_i - nominal_i| per wheel, N m s",
    "return": "sum of rewards",
    "terminated": "the episode ended by termination (attitude limit / non-finite state)",
    "terminated_at_s": "time of the termination, s (None if none)",
    "steps": "control steps flown",
    "faults": "what the episode's faults were, as drawn (sat_attitude_env.params.describe_faults: the failed "
              "wheel and its failure time, outages as (start, end), biases; times in s since the ascending "
              "node); None on a scenario without faults",
}


@dataclass
class EpisodeResult:
    """One episode's metrics (see :data:`METRICS`)."""

    controller: str
    scenario: str
    seed: int
    orbits: float
    max_abs_rad: dict
    rms_rad: dict
    max_abs_by_phase_rad: Optional[dict]
    yaw_estimate_rms_deg: Optional[float]
    yaw_estimate_skill: Optional[float]
    yaw_estimate_settle_time_s: Optional[float]
    wheel_effort: float
    coil_effort: float
    peak_wheel_excursion: list
    ret: float
    terminated: bool
    terminated_at_s: Optional[float]
    steps: int
    faults: Optional[dict] = None
    trace: Optional[dict] = field(default=None, repr=False)

    def as_dict(self) -> dict:
        """The metrics as JSON-ready values (no trace; ``ret`` as ``return``)."""
        d = {k: getattr(self, k) for k in ("controller", "scenario", "seed", "orbits", "max_abs_rad",
                                           "rms_rad", "max_abs_by_phase_rad", "yaw_estimate_rms_deg", "yaw_estimate_skill",
                                           "yaw_estimate_settle_time_s", "wheel_effort", "coil_effort",
                                           "peak_wheel_excursion")}
        d.update({"return": self.ret, "terminated": self.terminated,
                  "terminated_at_s": self.terminated_at_s, "steps": self.steps, "faults": self.faults})
        return d


def check_policy_config(policy, config: SatelliteConfig) -> None:
    """``ValueError`` if ``policy`` was built for a satellite whose control
    period or orbit period differs from the simulated ``config``'s: its
    onboard timing (filters, observer, orbit-phase models) would be wrong.
    Policies without a nominal ``config`` attribute are not checked."""
    nominal = getattr(policy, "config", None)
    if nominal is None:
        return
    for name in ("control_period", "orbit_period"):
        ours, theirs = getattr(nominal, name), getattr(config, name)
        if not math.isclose(ours, theirs, rel_tol=1e-9):
            raise ValueError(
                f"policy {policy.name!r} was built for {name}={ours:g} s but the environment simulates "
                f"{name}={theirs:g} s; build it from the scenario's nominal config "
                "(baselines.make_controller(name, get_scenario(scenario).nominal))")


def _yaw_estimate_reader(policy):
    """A function returning ``policy``'s current yaw estimates (rad) or
    ``None``: its ``yaw_estimate()`` when it has one (no copies), otherwise
    ``diagnostics().get("yaw_estimate")``.  A subclass that overrides
    ``diagnostics`` below the class defining ``yaw_estimate`` is read
    through ``diagnostics``: the most derived report is the policy's."""
    def owner(name):
        return next((k for k in type(policy).__mro__ if name in vars(k)), None)

    direct, reported = owner("yaw_estimate"), owner("diagnostics")
    if direct is not None and (reported is None or issubclass(direct, reported)):
        return policy.yaw_estimate
    diagnostics = getattr(policy, "diagnostics", None)
    if diagnostics is None:
        return lambda: None
    return lambda: diagnostics().get("yaw_estimate")


# The per-step bookkeeping is compiled: in Python it cost more than the
# simulation and the controllers together.

@njit(cache=True)
def _score_yaw(estimate, estimated, yaw_true, active, scored, elapsed, threshold, err_sq, true_sq, samples,
               settled_from, last_bad):
    """Accumulate the yaw-estimate error of the running episodes whose
    policy gave an estimate (``estimated``) this step."""
    for j in range(estimate.shape[0]):
        if not (active[j] and estimated[j]):
            continue
        err = estimate[j] - yaw_true[j]
        if scored:
            err_sq[j] += err * err
            true_sq[j] += yaw_true[j] * yaw_true[j]
            samples[j] += 1.0
        bad = abs(err) >= threshold
        if bad:
            settled_from[j] = elapsed
        last_bad[j] = bad


@njit(cache=True)
def _score_step(scored, dt, limit, attitude, wheel_torque, dipole, wheel_momentum, nominal, reward, term,
                trunc, active, max_abs, sum_sq, count, wheel, coil, excursion, ret, n_steps, terminated):
    """Accumulate one step's metrics of the running episodes; returns
    whether any is still running.  An angle that is no longer finite (the
    step that terminated a diverged state) counts as ``limit``."""
    running = False
    for j in range(attitude.shape[0]):
        if not active[j]:
            continue
        for a in range(3):
            x = abs(attitude[j, a])
            if not math.isfinite(x):
                x = limit
            if scored:
                if x > max_abs[j, a]:
                    max_abs[j, a] = x
                sum_sq[j, a] += x * x
            wheel[j] += abs(wheel_torque[j, a]) * dt
            coil[j] += abs(dipole[j, a]) * dt
            e = abs(wheel_momentum[j, a] - nominal[a])
            if e > excursion[j, a]:
                excursion[j, a] = e
        if scored:
            count[j] += 1.0
        ret[j] += reward[j]
        n_steps[j] += 1
        if term[j]:
            terminated[j] = True
        if term[j] or trunc[j]:
            active[j] = False
        else:
            running = True
    return running


@njit(cache=True)
def _score_phase(scored, error, phase, active, limit, by_phase):
    """Keep the per-phase maxima ``by_phase[j, phase, axis]`` of the running
    episodes' tracking error (a non-finite angle counts as ``limit``)."""
    if not scored:
        return
    for j in range(error.shape[0]):
        if not active[j]:
            continue
        k = 1 if phase[j] >= 0.5 else 0
        for a in range(3):
            x = abs(error[j, a])
            if not math.isfinite(x):
                x = limit
            if x > by_phase[j, k, a]:
                by_phase[j, k, a] = x


def _wants_full_state(policy) -> bool:
    return getattr(policy, "env_id", ENV_ID) == FULL_STATE_ENV_ID


def evaluate(policy, scenario_name="paper", seeds: Sequence[int] = (0, 1, 2, 3, 4),
             orbits: Optional[float] = None, **kwargs) -> list:
    """Run ``policy`` on a scenario for each seed (one satellite per seed, one
    batch); returns a list of :class:`EpisodeResult`.  Keyword arguments as
    for :func:`evaluate_many`."""
    return evaluate_many([policy], scenario_name, seeds, orbits, **kwargs)[0]


def evaluate_many(policies: Sequence, scenario_name="paper", seeds: Sequence[int] = (0, 1, 2, 3, 4),
                  orbits: Optional[float] = None, *, transient_orbits: float = 1.0,
                  full_state: Optional[bool] = None, record_every: int = 0,
                  record_orbits: Optional[float] = None, overrides: Optional[dict] = None,
                  progress: Optional[Callable[[int], None]] = None) -> list:
    """Run several policies side by side in one batched simulation.

    Args:
        policies: objects with the :class:`~sat_attitude_env.policy.Policy`
            interface; policy ``k`` drives sub-environments
            ``k * len(seeds) ... (k + 1) * len(seeds) - 1``.  A policy with a
            nominal ``config`` must match the simulated control and orbit
            periods (:func:`check_policy_config`); one with
            ``observation_names`` gets those observation columns.
        scenario_name: a registered scenario name or a
            :class:`~sat_attitude_env.scenarios.Scenario`.
        seeds: one episode per evaluation seed (the scenario maps them to
            environment seeds).
        orbits: episode length in orbits (default: the scenario's).
        transient_orbits: angles and the yaw-estimate error are scored only
            after this many orbits; the episode must be longer.
        full_state: use ``EarthPointingFullState-v0`` (default: when any
            policy asks for it via ``env_id``).  Policies that do not read
            ``yaw_measured`` are unaffected by it.
        record_every: if > 0, keep a trace of the first seed of each policy
            every this many steps (time, attitude, yaw estimate, wheel
            momentum, dipole; on the maneuver task also tracking error and
            desired attitude) in ``EpisodeResult.trace``, up to its episode's
            end.
        record_orbits: stop recording after this many orbits (default: all).
        overrides: SatelliteConfig fields replacing the scenario's.
        progress: called after every step with the satellite-steps it
            simulated (the batch size), and at an early end (every episode
            terminated) with the ones left undone, so the calls sum to
            ``len(policies) * len(seeds) * episode_steps``; e.g. a
            progress bar's ``update``.

    Returns: one list of :class:`EpisodeResult` per policy, in seed order.
    """
    policies = list(policies)
    seeds = [int(s) for s in seeds]
    if not policies or not seeds:
        raise ValueError("need at least one policy and one seed")
    transient_orbits = check_finite_non_negative("transient_orbits", transient_orbits)
    sc = get_scenario(scenario_name)
    if full_state is None:
        full_state = sc.env_id is None and any(_wants_full_state(p) for p in policies)
    cfg = sc.config(orbits, **(overrides or {}))
    dt = cfg.control_period
    steps = cfg.episode_steps
    transient = transient_orbits * cfg.orbit_period
    check_window(steps * dt, transient)
    for p in policies:
        check_policy_config(p, cfg)
    k, s = len(policies), len(seeds)
    n = k * s
    env = make_env(sc, n, orbits, full_state, **(overrides or {}))
    env_names = tuple(env.unwrapped.observation_names)
    tracking = "tracking_error" in env.unwrapped.info_keys
    error_key = "tracking_error" if tracking else "attitude"
    by_phase = np.zeros((n, 2, 3))
    # Policies that read observations by name get them reordered to their layout.
    columns = []
    for p in policies:
        names = getattr(p, "observation_names", None)
        if names is not None and not set(names) <= set(env_names):
            raise ValueError(f"policy {p.name!r} expects observations {tuple(names)}, env gives {env_names}")
        columns.append(None if names is None or tuple(names) == env_names
                       else [env_names.index(x) for x in names])
    nominal = np.array(cfg.nominal_wheel_momentum)
    slices = [slice(i * s, (i + 1) * s) for i in range(k)]

    obs, info = env.reset(seed=sc.env_seeds(seeds) * k, options=dict(sc.reset_options) or None)
    faults = ([row.get("faults", {}) for row in env.unwrapped.satellites] if cfg.has_faults else [None] * n)
    for p in policies:
        p.reset(seed=seeds[0], num_envs=s)
    active = np.ones(n, dtype=bool)
    terminated = np.zeros(n, dtype=bool)
    n_steps = np.zeros(n, dtype=np.int64)
    max_abs = np.zeros((n, 3))
    sum_sq = np.zeros((n, 3))
    count = np.zeros(n)
    yaw_err_sq = np.zeros(n)
    yaw_samples = np.zeros(n)  # scored steps with an estimate (a termination pads none)
    yaw_true_sq = np.zeros(n)
    has_yaw = np.zeros(k, dtype=bool)
    # Yaw-estimate settling: the elapsed time of the first sample after the
    # last one whose error was at or above the threshold.
    settled_from = np.zeros(n)
    last_bad = np.zeros(n, dtype=bool)
    wheel = np.zeros(n)
    coil = np.zeros(n)
    excursion = np.zeros((n, 3))
    ret = np.zeros(n)
    rec_until = steps if record_orbits is None else int(record_orbits * cfg.orbit_period / dt)
    traces = [dict(time=[], attitude=[], yaw_estimate=[], wheel_momentum=[], dipole=[],
                   **(dict(tracking_error=[], desired_attitude=[]) if tracking else {}))
              for _ in policies] if record_every else None
    action = np.zeros((n, 6), dtype=np.float32)
    yaw_estimates = [_yaw_estimate_reader(p) for p in policies]
    # This step's yaw estimates, and which rows have one; scored in one call.
    yaw_estimate = np.zeros(n)
    estimated = np.zeros(n, dtype=bool)
    estimates_now = [False] * k
    for step in range(steps):
        # A trace stops with its episode (the simulator autoresets after it).
        record = None
        if traces is not None and step % record_every == 0 and step < rec_until:
            record = [bool(active[sl.start]) for sl in slices]
        # The observation and info here are at elapsed time step * dt.
        yaw_true = info[error_key][:, 0]
        for i, (p, sl) in enumerate(zip(policies, slices)):
            o = obs[sl] if columns[i] is None else obs[sl][:, columns[i]]
            action[sl] = p.act(o)
            est = yaw_estimates[i]()
            if (est is not None) != estimates_now[i]:
                estimates_now[i] = est is not None
                estimated[sl] = est is not None
            if est is not None:
                has_yaw[i] = True
                yaw_estimate[sl] = est
            if record is not None and record[i]:
                j = sl.start
                traces[i]["time"].append(float(info["time"][j]))
                traces[i]["attitude"].append(info["attitude"][j].copy())
                if tracking:
                    traces[i]["tracking_error"].append(info["tracking_error"][j].copy())
                    traces[i]["desired_attitude"].append(info["desired_attitude"][j].copy())
                traces[i]["yaw_estimate"].append(np.nan if est is None else float(est[0]))
                traces[i]["wheel_momentum"].append(info["wheel_momentum"][j].copy())
        if any(estimates_now):
            _score_yaw(yaw_estimate, estimated, yaw_true, active, step * dt > transient, (step + 1) * dt,
                       YAW_SETTLE_THRESHOLD_RAD, yaw_err_sq, yaw_true_sq, yaw_samples, settled_from, last_bad)
        obs, reward, term, trunc, info = env.step(action)
        if tracking:
            _score_phase((step + 1) * dt > transient, info[error_key], info["phase"], active,
                         cfg.attitude_limit, by_phase)
        running = _score_step((step + 1) * dt > transient, dt, cfg.attitude_limit, info[error_key],
                              info["wheel_torque"], info["dipole"], info["wheel_momentum"], nominal, reward,
                              term, trunc, active, max_abs, sum_sq, count, wheel, coil, excursion, ret,
                              n_steps, terminated)
        if record is not None:
            for i, sl in enumerate(slices):
                if record[i]:
                    traces[i]["dipole"].append(info["dipole"][sl.start].copy())
        if progress is not None:
            progress(n)
        if not running:
            if progress is not None and step + 1 < steps:
                progress(n * (steps - step - 1))
            break
    env.close()

    # A terminated episode scores attitude_limit on every axis from its
    # termination to the end of the window (steps n_steps+1 .. steps).
    first_scored = math.floor(transient / dt) + 1
    missing = np.where(terminated, steps - np.maximum(n_steps, first_scored - 1), 0).clip(0)
    limit = cfg.attitude_limit
    sum_sq += (missing * limit * limit)[:, None]
    count += missing
    np.maximum(max_abs, np.where((missing > 0)[:, None], limit, 0.0), out=max_abs)
    np.maximum(by_phase, np.where((missing > 0)[:, None, None], limit, 0.0), out=by_phase)

    results = []
    for i, (p, sl) in enumerate(zip(policies, slices)):
        rows = []
        for j, seed in zip(range(sl.start, sl.stop), seeds):
            c = max(count[j], 1.0)
            rms = np.sqrt(sum_sq[j] / c)
            trace = None
            if traces is not None and j == sl.start:
                trace = {key: np.array(v) for key, v in traces[i].items()}
            yaw_rms = skill = settle = None
            if has_yaw[i]:
                samples = max(yaw_samples[j], 1.0)
                yaw_rms = math.sqrt(yaw_err_sq[j] / samples)
                true_rms = math.sqrt(yaw_true_sq[j] / samples)
                skill = 1.0 - yaw_rms / true_rms if true_rms > 0 else None
                if not terminated[j] and not last_bad[j]:
                    settle = float(settled_from[j])
            rows.append(EpisodeResult(
                controller=p.name, scenario=sc.name, seed=seed, orbits=steps * dt / cfg.orbit_period,
                max_abs_rad=dict(zip(_AXES, map(float, max_abs[j]))),
                rms_rad=dict(zip(_AXES, map(float, rms))),
                max_abs_by_phase_rad=({phase: dict(zip(_AXES, map(float, by_phase[j, k])))
                                       for k, phase in enumerate(("dwell", "slew"))} if tracking else None),
                yaw_estimate_rms_deg=None if yaw_rms is None else math.degrees(yaw_rms),
                yaw_estimate_skill=skill, yaw_estimate_settle_time_s=settle,
                wheel_effort=float(wheel[j]), coil_effort=float(coil[j]),
                peak_wheel_excursion=[float(x) for x in excursion[j]], ret=float(ret[j]),
                terminated=bool(terminated[j]),
                terminated_at_s=float(n_steps[j] * dt) if terminated[j] else None,
                steps=int(n_steps[j]), faults=faults[j], trace=trace,
            ))
        results.append(rows)
    return results


def _mean_std(values):
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    return float(np.mean(values)), float(np.std(values))


def summarize(rows: Sequence[EpisodeResult], **extra) -> dict:
    """One JSON row for the episodes of one controller on one scenario:
    the mean over seeds of each metric with a ``*_std`` companion (the
    standard deviation over seeds), ``terminated`` (a count),
    ``worst_axis_max_rad`` (the mean over seeds of the largest per-axis
    max, with its ``_std``; on the maneuver task also ``max_abs_by_phase_rad`` and
    ``worst_axis_max_dwell_rad`` / ``worst_axis_max_slew_rad``),
    ``peak_wheel_excursion`` (the max), ``yaw_estimate_settled``
    (how many episodes' yaw estimates settled; the settle time is the mean
    over those), on a scenario with faults ``faults`` (each seed's, with
    its ``seed``, in seed order), plus the ``extra`` keys."""
    rows = list(rows)
    if not rows:
        raise ValueError("summarize needs at least one episode")
    out = {"controller": rows[0].controller, "scenario": rows[0].scenario, "seeds": len(rows),
           "orbits": rows[0].orbits}
    for key in ("max_abs_rad", "rms_rad"):
        out[key], out[key + "_std"] = {}, {}
        for axis in _AXES:
            out[key][axis], out[key + "_std"][axis] = _mean_std([getattr(r, key)[axis] for r in rows])
    for key, attr in (("yaw_estimate_rms_deg",) * 2, ("yaw_estimate_skill",) * 2,
                      ("yaw_estimate_settle_time_s",) * 2, ("wheel_effort",) * 2, ("coil_effort",) * 2,
                      ("return", "ret")):
        out[key], out[key + "_std"] = _mean_std([getattr(r, attr) for r in rows])
    has_estimate = rows[0].yaw_estimate_rms_deg is not None
    out["yaw_estimate_settled"] = (sum(r.yaw_estimate_settle_time_s is not None for r in rows)
                                   if has_estimate else None)
    if rows[0].max_abs_by_phase_rad is not None:
        out["max_abs_by_phase_rad"] = {
            phase: {axis: float(np.mean([r.max_abs_by_phase_rad[phase][axis] for r in rows]))
                    for axis in _AXES} for phase in ("dwell", "slew")}
        for phase in ("dwell", "slew"):
            out[f"worst_axis_max_{phase}_rad"] = float(np.mean(
                [max(r.max_abs_by_phase_rad[phase].values()) for r in rows]))
    out["terminated"] = int(sum(r.terminated for r in rows))
    out["worst_axis_max_rad"], out["worst_axis_max_rad_std"] = _mean_std([max(r.max_abs_rad.values())
                                                                          for r in rows])
    out["peak_wheel_excursion"] = max(max(r.peak_wheel_excursion) for r in rows)
    if rows[0].faults is not None:
        out["faults"] = [dict(seed=r.seed, **r.faults) for r in rows]
    out.update(extra)
    return out
