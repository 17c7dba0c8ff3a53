"""The paper's method in the desired frame on the maneuver task, one day per seed.

Runs :class:`baselines.maneuver.ManeuverBaseline` (nonlinear and linear
decoupling, and the design alternatives ``rate_step_feedforward=False`` and
``measurement_yaw="estimate"``) on the ``maneuver`` and ``maneuver_nonsmooth``
scenarios (plans drawn per seed by ``ManeuverConfig()``) and on a dense
variant of each whose plans fill the day (``ManeuverConfig(slews=(32, 32))``),
and prints one markdown table per scenario: the max tracking error per axis
during dwells and during slews (after the first orbit; worst over the seeds),
the wheel effort and the terminations.  The reference line is
:class:`baselines.paper.PaperBaseline` on the Earth-pointing ``paper``
scenario with the same seeds.

    python benchmarks/maneuver_baselines.py [--seeds 5] [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.maneuver import ManeuverBaseline
from baselines.paper import PaperBaseline
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.maneuver import ManeuverConfig
from sat_attitude_env.scenarios import Scenario, get_scenario

_AXES = ("yaw", "roll", "pitch")
VARIANTS = (
    ("nonlinear", dict(decoupling="nonlinear")),
    ("linear", dict(decoupling="linear")),
    ("nonlinear, no rate-step feed-forward", dict(decoupling="nonlinear", rate_step_feedforward=False)),
    ("linear, no rate-step feed-forward", dict(decoupling="linear", rate_step_feedforward=False)),
    ("nonlinear, yaw estimate in the measurement", dict(decoupling="nonlinear", measurement_yaw="estimate")),
)


def dense(name: str) -> Scenario:
    """``name`` with plans of 32 slews (those that do not fit the day are dropped)."""
    sc = get_scenario(name)
    smooth = sc.env_kwargs["maneuver"].smooth
    return Scenario(f"{name}_dense", f"{sc.description}; 32 slews drawn", dict(sc.fields), env_id=sc.env_id,
                    env_kwargs=dict(maneuver=ManeuverConfig(slews=(32, 32), smooth=smooth)))


def table(scenario, seeds, orbits=None) -> str:
    sc = get_scenario(scenario)
    policies = [ManeuverBaseline(sc.nominal, name=label, **kw) for label, kw in VARIANTS]
    start = time.perf_counter()
    results = evaluate_many(policies, sc, seeds=seeds, orbits=orbits)
    wall = time.perf_counter() - start
    lines = [f"### {sc.name} ({len(seeds)} seeds, {wall:.0f} s wall)", "",
             "| controller | dwell yaw | dwell roll | dwell pitch | slew yaw | slew roll | slew pitch | "
             "wheel effort (N m s) | terminated |", "|---|---|---|---|---|---|---|---|---|"]
    for label, res in zip((v[0] for v in VARIANTS), results):
        cells = []
        for phase in ("dwell", "slew"):
            for axis in _AXES:
                values = [e.max_abs_by_phase_rad[phase][axis] for e in res
                          if e.max_abs_by_phase_rad and e.max_abs_by_phase_rad[phase] is not None]
                cells.append(f"{max(values):.3g}" if values else "-")
        effort = np.mean([e.wheel_effort for e in res])
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {effort:.3g} | "
                     f"{sum(e.terminated for e in res)}/{len(res)} |")
    lines += ["", "Max |tracking error| per axis, rad, after the first orbit, worst over the seeds."]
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
    for scenario in ("maneuver", "maneuver_nonsmooth", dense("maneuver"), dense("maneuver_nonsmooth")):
        print(table(scenario, seeds, orbits), "\n", flush=True)


if __name__ == "__main__":
    main()
