"""The rate-filter sweep of ``docs/baselines.md``, printed as a Markdown table.

``python -m baselines.sweep_rate_filter [--orbits 3] [--seeds 2]``
``python -m baselines.sweep_rate_filter --scenarios [--orbits 3] [--seeds 3]``

Each row is one rate-filter model and bandwidth (the other gains are
:func:`~baselines.gains.paper_gains`), run as stage 2
(:class:`~baselines.paper.PaperBaseline`) and stage 1
(:class:`~baselines.paper.FullStateBaseline`) on the ``paper`` scenario, all
rows in one batched simulation with the same seeds.  Angles are the means
over seeds of the per-episode maximum after the first orbit (rad); the
yaw-estimate RMS error is stage 2's (deg).  The last column is the linear
analysis of :mod:`baselines.margins` (stage 2, no momentum removal): the
range of a factor on the applied wheel torque over which the closed loop
stays stable, or "unstable" when it is not at 1.

``--scenarios`` instead compares the chosen filter with ``"kalman2"`` (the
earlier default) for stages 1-3 on the other scenarios, each controller
designed from the scenario's nominal satellite (``design_gains`` on
``other_satellite``, the paper's gains elsewhere), with the yaw-estimate
settling time (under 0.1 deg) where the scenario starts with a yaw error.
"""

from __future__ import annotations

import argparse

import numpy as np

from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.evaluation import evaluate_many, summarize
from sat_attitude_env.observation import ObservationLayout
from sat_attitude_env.scenarios import scenario

from .gains import design_gains, paper_gains
from .margins import wheel_torque_gain_margin
from .paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline

#: Bandwidth factors over the design bandwidth (4 x the fastest loop).
FACTORS = {"kalman_disturbance": (0.5, 1.0, 2.0, 4.0), "kalman": (0.5, 1.0, 2.0),
           "kalman2": (0.5, 1.0, 2.0, 4.0), "derivative": (0.5, 1.0, 2.0, 4.0)}
#: Unknown-torque pole factors over its design value, at the design bandwidth.
DISTURBANCE_FACTORS = (0.5, 2.0, 4.0)


def rows():
    """``[(model, gains, label)]`` of the sweep."""
    g0 = paper_gains()
    out = []
    for model, factors in FACTORS.items():
        for f in factors:
            out.append((model, g0.replace(rate_filter_bandwidth=f * g0.rate_filter_bandwidth), ""))
    for f in DISTURBANCE_FACTORS:
        out.append(("kalman_disturbance",
                    g0.replace(rate_filter_disturbance_bandwidth=f * g0.rate_filter_disturbance_bandwidth),
                    f"x{f:g}"))
    return out


def sweep(orbits: float = 3.0, seeds: int = 2) -> str:
    """Run the sweep; returns the Markdown table."""
    names = ObservationLayout(full_state=True).names()
    design = paper_gains()
    cases = rows()
    policies = []
    for model, gains, _ in cases:
        policies.append(PaperBaseline(gains=gains, observation_names=names, rate_filter=model))
        policies.append(FullStateBaseline(gains=gains, observation_names=names, rate_filter=model))
    results = evaluate_many(policies, "paper", seeds=list(range(seeds)), orbits=orbits, full_state=True)
    lines = ["| filter | bandwidth (rad/s) | unknown-torque pole (rad/s) | max yaw | max roll | max pitch "
             "| yaw est. rms (deg) | terminated | stage 1 max yaw | stage 1 max pitch "
             "| linear: stable wheel-torque factor |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for k, (model, gains, note) in enumerate(cases):
        stage2, stage1 = results[2 * k], results[2 * k + 1]

        def mean(rows_, axis):
            return float(np.mean([r.max_abs_rad[axis] for r in rows_]))

        chosen = (model == "kalman_disturbance" and gains == design)
        label = f"**{model} (chosen)**" if chosen else model
        pole = f"{gains.rate_filter_disturbance_bandwidth:.3g}" if model == "kalman_disturbance" else "-"
        if note:
            pole += f" ({note})"
        rms = np.mean([r.yaw_estimate_rms_deg for r in stage2])
        margin = wheel_torque_gain_margin(PaperBaseline(gains=gains, rate_filter=model,
                                                        momentum_removal=False))
        margin = "unstable" if margin is None else f"{margin[0]:.3f}-{margin[1]:.3f}"
        lines.append(f"| {label} | {gains.rate_filter_bandwidth:.3g} | {pole} | {mean(stage2, 'yaw'):.3g} "
                     f"| {mean(stage2, 'roll'):.3g} | {mean(stage2, 'pitch'):.3g} | {rms:.3g} "
                     f"| {sum(r.terminated for r in stage2)}/{len(stage2)} | {mean(stage1, 'yaw'):.3g} "
                     f"| {mean(stage1, 'pitch'):.3g} | {margin} |")
    return "\n".join(lines)


#: Scenarios of the ``--scenarios`` comparison (the paper's is the sweep's).
SCENARIOS = ("robust", "other_satellite", "generalization", "yaw_observable")


def compare_scenarios(orbits: float = 3.0, seeds: int = 3) -> str:
    """The ``--scenarios`` table (Markdown)."""
    names = ObservationLayout(full_state=True).names()
    lines = ["| scenario | stage | rate filter | max yaw | max roll | max pitch | yaw est. rms (deg) "
             "| yaw est. under 0.1 deg after (s) | terminated |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in SCENARIOS:
        _, fields = scenario(name, orbits=orbits)
        nominal = SatelliteConfig.from_kwargs(**fields) if name == "other_satellite" else None
        gains = design_gains(nominal) if nominal is not None else None
        cases = [(stage, cls, model) for model in ("kalman2", "kalman_disturbance")
                 for stage, cls in ((1, FullStateBaseline), (2, PaperBaseline), (3, SteadyStateYawBaseline))]
        policies = [cls(nominal, gains, observation_names=names, rate_filter=model) for _, cls, model in cases]
        results = evaluate_many(policies, name, seeds=list(range(seeds)), orbits=orbits, full_state=True)
        for (stage, _, model), rows in sorted(zip(cases, results), key=lambda c: c[0][0]):
            s = summarize(rows)
            settle = s.get("yaw_estimate_settle_time_s")
            settle = "-" if settle is None or name != "yaw_observable" else f"{settle:.0f}"
            m = s["max_abs_rad"]
            lines.append(f"| {name} | {stage} | {model} | {m['yaw']:.3g} | {m['roll']:.3g} | {m['pitch']:.3g} "
                         f"| {s['yaw_estimate_rms_deg']:.3g} | {settle} "
                         f"| {sum(r.terminated for r in rows)}/{len(rows)} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--orbits", type=float, default=3.0, help="episode length in orbits (default 3)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="seeds 0..N-1 (default 2; 3 with --scenarios)")
    parser.add_argument("--scenarios", action="store_true",
                        help="compare the chosen filter with kalman2 on the other scenarios")
    args = parser.parse_args(argv)
    if args.seeds is None:
        args.seeds = 3 if args.scenarios else 2
    if not args.orbits > 1.0:
        parser.error(f"--orbits={args.orbits}: must be > 1 (the first orbit is the transient window)")
    if args.seeds < 1:
        parser.error(f"--seeds={args.seeds}: must be >= 1")
    if args.scenarios:
        print(f"{args.orbits:g} orbits, seeds 0-{args.seeds - 1}, first orbit excluded; means over seeds; "
              "rad unless marked")
        print(compare_scenarios(args.orbits, args.seeds))
        return
    print(f"paper scenario, {args.orbits:g} orbits, seeds 0-{args.seeds - 1}, first orbit excluded; "
          "stage 2 (PaperBaseline) unless marked stage 1 (FullStateBaseline); rad unless marked")
    print(sweep(args.orbits, args.seeds))


if __name__ == "__main__":
    main()
