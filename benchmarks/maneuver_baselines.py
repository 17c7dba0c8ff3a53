"""The paper's method in the desired frame on the maneuver task, one day per seed.

Runs :class:`baselines.maneuver.ManeuverBaseline` (nonlinear and linear
decoupling, and the design alternatives ``rate_step_feedforward=False`` and
``measurement_yaw="estimate"``) and the LQG reference in deviation
coordinates (:mod:`baselines.maneuver_lqg`) on the ``maneuver`` and
``maneuver_nonsmooth`` scenarios (plans of 32 slews drawn per seed, filling
most of the day) and on a noise- and disturbance-free variant of each, and
prints one markdown table per scenario: the max tracking error per axis
over the plan's dwells and over its slews after the first orbit (the window
the evaluator leaves out of Earth pointing's figures too) and over the whole
plan (worst over the seeds), the wheel effort, the peak wheel excursion,
terminations and successes.  The noise- and disturbance-free variants show
what the decoupling alone changes.  The reference line is
:class:`baselines.paper.PaperBaseline` on the Earth-pointing ``paper``
scenario with the same seeds.

    python benchmarks/maneuver_baselines.py [--seeds 5] [--quick]
"""

from __future__ import annotations

import argparse
import math
import time
from functools import partial

import numpy as np

from baselines.maneuver import ManeuverBaseline
from baselines.maneuver_lqg import ManeuverLQG, PlanLQG
from baselines.paper import PaperBaseline
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.scenarios import Scenario, get_scenario, make_env

_AXES = ("yaw", "roll", "pitch")
#: (row label, factory of the nominal config).
VARIANTS = (
    ("nonlinear", partial(ManeuverBaseline, decoupling="nonlinear")),
    ("linear", partial(ManeuverBaseline, decoupling="linear")),
    ("nonlinear, no rate-step feed-forward",
     partial(ManeuverBaseline, decoupling="nonlinear", rate_step_feedforward=False)),
    ("linear, no rate-step feed-forward", partial(ManeuverBaseline, decoupling="linear", rate_step_feedforward=False)),
    ("nonlinear, yaw estimate in the measurement",
     partial(ManeuverBaseline, decoupling="nonlinear", measurement_yaw="estimate")),
    ("LQG, nadir filter (ManeuverLQG)", ManeuverLQG),
    ("LQG re-linearised along the plan, no rate-step feed-forward",
     partial(PlanLQG, rate_step_feedforward=False)),
    ("LQG re-linearised along the plan (PlanLQG)", PlanLQG),
)


def quiet(name: str) -> Scenario:
    """Scenario ``name`` without disturbance torque and earth-sensor noise."""
    sc = get_scenario(name)
    fields = dict(sc.fields) | dict(disturbance=False, earth_sensor_sigma=0.0)
    return Scenario(f"{name}_quiet", f"{sc.description}; no disturbance, no sensor noise", fields,
                    env_id=sc.env_id, env_kwargs=sc.env_kwargs)


def fly(policy, scenario, seeds, orbits=None) -> list:
    """One episode per seed of ``policy`` on ``scenario``; per episode the max
    |tracking error| per axis (rad) over the plan's dwells and over its slews
    (:meth:`~sat_attitude_env.maneuver.ManeuverPlan.windows`: the holds
    before the first slew and after the plan are Earth pointing and left
    out), the wheel effort (N m s), the peak wheel excursion from the
    nominal momentum (N m s), termination and success."""
    sc = get_scenario(scenario)
    env = make_env(sc, len(seeds), orbits)
    cfg = env.config
    obs, _ = env.reset(seed=sc.env_seeds(seeds))
    plans = list(env.plans)
    policy.reset(num_envs=len(seeds))
    n, dt = len(seeds), cfg.control_period
    kind = np.zeros((n, cfg.episode_steps), dtype=np.int8)  # 0 outside the plan, 1 dwell, 2 slew
    for i, plan in enumerate(plans):
        for label, t0, t1 in plan.windows():
            k0, k1 = int(math.ceil(t0 / dt)), min(cfg.episode_steps, int(math.ceil(t1 / dt)))
            kind[i, k0:k1] = 1 if label == "dwell" else 2
    # Maxima over the plan's windows after the transient (first orbit, as
    # the evaluator scores Earth pointing) and over the whole plan.
    transient = int(round(cfg.orbit_period / dt))
    worst = np.full((n, 2, 3), np.nan)
    whole = np.zeros((n, 2, 3))
    effort, excursion = np.zeros(n), np.zeros(n)
    terminated, success = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    nominal = np.array(cfg.nominal_wheel_momentum)
    alive = np.ones(n, dtype=bool)
    for k in range(cfg.episode_steps):
        obs, _, term, trunc, info = env.step(policy.act(obs))
        # info describes the state after step k, at t = (k + 1) dt.
        j = min(k + 1, cfg.episode_steps - 1)
        err = np.abs(info["tracking_error"])
        for i in np.flatnonzero(alive & (kind[:, j] > 0)):
            w = kind[i, j] - 1
            whole[i, w] = np.maximum(whole[i, w], err[i])
            if j >= transient:
                worst[i, w] = np.fmax(worst[i, w], err[i])
        effort += alive * np.abs(info["wheel_torque"]).sum(axis=1) * dt
        excursion = np.maximum(excursion, alive * np.abs(info["wheel_momentum"] - nominal).max(axis=1))
        terminated |= alive & term
        if "is_success" in info:
            success |= alive & (term | trunc) & np.asarray(info["is_success"], dtype=bool)
        alive &= ~(term | trunc)
    env.close()
    return [dict(dwell=worst[i, 0], slew=worst[i, 1], whole_dwell=whole[i, 0], whole_slew=whole[i, 1],
                 wheel_effort=effort[i], excursion=excursion[i],
                 terminated=bool(terminated[i]), success=bool(success[i])) for i in range(n)]


def table(scenario, seeds, orbits=None) -> str:
    sc = get_scenario(scenario)
    start = time.perf_counter()
    rows = []
    for label, factory in VARIANTS:
        res = fly(factory(sc.nominal, name=label), sc, seeds, orbits)
        dwell = np.nanmax([r["dwell"] for r in res], axis=0)
        slew = np.nanmax([r["slew"] for r in res], axis=0)
        whole = (max(r["whole_dwell"].max() for r in res), max(r["whole_slew"].max() for r in res))
        rows.append(f"| {label} | " + " | ".join("-" if np.isnan(v) else f"{v:.3g}" for v in (*dwell, *slew))
                    + f" | {whole[0]:.3g} | {whole[1]:.3g}"
                    + f" | {np.mean([r['wheel_effort'] for r in res]):.3g} | "
                    f"{max(r['excursion'] for r in res):.3g} | {sum(r['terminated'] for r in res)}/{len(res)} | "
                    f"{sum(r['success'] for r in res)}/{len(res)} |")
    wall = time.perf_counter() - start
    lines = [f"### {sc.name} ({len(seeds)} seeds, {wall:.0f} s wall)", "",
             "| controller | dwell yaw | dwell roll | dwell pitch | slew yaw | slew roll | slew pitch | "
             "whole plan: dwell | whole plan: slew | wheel effort (N m s) | peak wheel excursion (N m s) | "
             "terminated | success |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"] + rows
    lines += ["", "Max |tracking error| per axis over the plan's dwells and slews after the first orbit, rad, "
              "worst over the seeds ('-': no such window after it); 'whole plan': the worst axis over all of "
              "the plan's dwells / slews, the first orbit included; wheel effort: mean over the seeds of the "
              "integral of |h_dot| summed over the wheels."]
    return "\n".join(lines)


def reference(seeds, orbits=None) -> str:
    (res,) = evaluate_many([PaperBaseline()], "paper", seeds=seeds, orbits=orbits)
    worst = {a: max(e.max_abs_rad[a] for e in res) for a in _AXES}
    mean = {a: float(np.mean([e.max_abs_rad[a] for e in res])) for a in _AXES}
    return ("PaperBaseline on paper (Earth pointing): max yaw, roll, pitch "
            + ", ".join(f"{mean[a]:.3g}" for a in _AXES) + " rad (mean over seeds), "
            + ", ".join(f"{worst[a]:.3g}" for a in _AXES) + " rad (worst)")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    parser.add_argument("--quick", action="store_true", help="3 orbits instead of one day")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds {args.seeds}: must be >= 1")
    seeds = list(range(args.seeds))
    orbits = 3.0 if args.quick else None
    print(reference(seeds, orbits), "\n")
    scenarios = ["maneuver", "maneuver_nonsmooth", quiet("maneuver"), quiet("maneuver_nonsmooth")]
    for scenario in scenarios:
        print(table(scenario, seeds, orbits), "\n", flush=True)


if __name__ == "__main__":
    main()
