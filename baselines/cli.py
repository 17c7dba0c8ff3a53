"""``sat-attitude evaluate`` and ``sat-attitude reproduce-paper``."""

from __future__ import annotations

import sys
import time

__all__ = ["register"]

_POLICIES = ("paper", "full-state", "steady-state", "steady-state-raised")


def _policy(name: str):
    from .paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline

    if name == "paper":
        return PaperBaseline()
    if name == "full-state":
        return FullStateBaseline()
    if name == "steady-state":
        return SteadyStateYawBaseline()
    if name == "steady-state-raised":
        return SteadyStateYawBaseline(raised=True)
    raise ValueError(f"unknown policy {name!r}; known: {_POLICIES}")


def _evaluate(args) -> int:
    from sat_attitude_env.evaluation import evaluate, markdown_table, summarize, to_json

    policy = _policy(args.policy)
    start = time.perf_counter()
    rows = evaluate(policy, args.scenario, seeds=range(args.seeds), orbits=args.orbits,
                    transient_orbits=args.transient_orbits)
    summary = summarize(rows)
    print(markdown_table([summary]))
    print(f"\n({time.perf_counter() - start:.0f} s wall)", file=sys.stderr)
    if args.json:
        to_json({"summary": summary, "episodes": [r.as_dict() for r in rows]}, args.json)
    return 0


def _reproduce(args) -> int:
    from sat_attitude_env.evaluation import to_json
    from .reproduce import reproduce, reproduction_table, save_figures

    start = time.perf_counter()
    rows, traces = reproduce(args.orbits, args.seeds, progress=args.progress)
    print(reproduction_table(rows))
    print(f"\n({time.perf_counter() - start:.0f} s wall)", file=sys.stderr)
    if args.json:
        to_json(rows, args.json)
    if args.figures:
        for path in save_figures(traces, args.figures):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add ``evaluate`` and ``reproduce-paper`` to the ``sat-attitude`` CLI."""
    from sat_attitude_env.cli import non_negative_float, positive_float, positive_int

    from sat_attitude_env.scenarios import SCENARIOS

    ev = sub.add_parser("evaluate", help="evaluate a baseline policy on a named scenario")
    ev.add_argument("--policy", choices=_POLICIES, default="paper")
    ev.add_argument("--scenario", choices=sorted(SCENARIOS), default="paper")
    ev.add_argument("--seeds", type=positive_int, default=5, help="episodes, seeds 0..N-1")
    ev.add_argument("--orbits", type=positive_float, default=None, help="episode length (default: scenario's)")
    ev.add_argument("--transient-orbits", type=non_negative_float, default=1.0,
                    help="initial window excluded from the angle metrics")
    ev.add_argument("--json", metavar="PATH", help="write summary and episodes as JSON")
    ev.set_defaults(func=_evaluate)

    rp = sub.add_parser("reproduce-paper", help="the paper's stages 1-4 side by side with its results")
    rp.add_argument("--orbits", type=positive_float, default=100.0)
    rp.add_argument("--seeds", type=positive_int, default=5)
    rp.add_argument("--json", metavar="PATH", help="write the per-stage results as JSON")
    rp.add_argument("--figures", metavar="DIR", help="write PNG figures (paper Figs. 4-7 analogues)")
    rp.add_argument("--progress", action="store_true", help="print a line per orbit")
    rp.set_defaults(func=_reproduce)

    from .benchmark import register as register_benchmark

    register_benchmark(sub)
