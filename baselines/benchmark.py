"""``sat-attitude benchmark``: the shipped agents and the paper's controllers
in one table, on the same scenarios and seeds, scored by one harness.

Rows: stage 1 (:class:`~baselines.paper.FullStateBaseline`, measured yaw),
stage 2 (:class:`~baselines.paper.PaperBaseline`), stages 3 and 4
(:class:`~baselines.paper.SteadyStateYawBaseline`, paper and raised gains)
and every agent shipped under ``agents/pretrained/`` (or retrained with
``--train``).  All rows of a scenario share one batched simulation
(:func:`sat_attitude_env.evaluation.evaluate_many`): the same initial states, noise
draws and disturbances per seed.  Only stage 1 reads the measured yaw; every
other row gets exactly the ``EarthPointing-v0`` observation.

Scenarios run in parallel worker processes (one torch thread each), or as
Ray tasks with ``--ray-address``.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Optional, Sequence

import numpy as np

from sat_attitude_env.evaluation import evaluate_many, to_json
from sat_attitude_env.parallel import run_grid
from sat_attitude_env.scenarios import SCENARIOS
from .reproduce import stage_policies

__all__ = ["BENCHMARK_SCENARIOS", "benchmark", "benchmark_table", "load_agents", "save_history_figure"]

#: The benchmark scenario and the robustness scenario.
BENCHMARK_SCENARIOS = ("paper", "robust")

_AXES = ("yaw", "roll", "pitch")


def load_agents(names: Optional[Sequence[str]] = None, train_timesteps: int = 0,
                train_dir: Optional[str] = None) -> list:
    """The shipped agents as policies (``names``: a subset; default all; a
    name that is a directory loads that model or run directory instead).

    With ``train_timesteps`` > 0 each is first retrained from scratch with
    its shipped hyperparameters for that many timesteps under ``train_dir``,
    and the new model is scored instead.  Returns ``[]`` without the
    ``agents`` extra (with a note on stderr).
    """
    try:
        from agents.policy import load_policy, pretrained_names
    except ImportError as e:
        print(f"note: no agent rows ({e}); install the agents extra: "
              'pip install "sat-attitude-env[agents]"', file=sys.stderr)
        return []
    available = pretrained_names()
    names = list(available if names is None else names)
    unknown = sorted(n for n in names if n not in available and not os.path.isdir(n))
    if unknown:
        raise ValueError(f"unknown shipped agent(s) {unknown}; shipped: {available} "
                         "(or name a model or run directory)")
    policies = []
    for name in names:
        if os.path.isdir(name):
            policies.append(load_policy(name, name=os.path.normpath(name)))
        elif train_timesteps > 0:
            run_dir = _retrain(name, train_timesteps, os.path.join(train_dir or "runs", name))
            policy = load_policy(run_dir, name=f"{name} (retrained, {train_timesteps} timesteps)")
        else:
            policy = load_policy(name, name=name)
        policies.append(policy)
    return policies


def _retrain(name: str, timesteps: int, out: str) -> str:
    """Train shipped agent ``name`` again from scratch with the arguments its
    manifest records (algorithm, environment, seed, hyperparameter file),
    for ``timesteps``, into ``out``; returns ``out``."""
    import dataclasses
    import json

    from agents.policy import PRETRAINED_DIR
    from agents.train import TrainArgs, train

    recorded = json.loads((PRETRAINED_DIR / name / "run.json").read_text())["args"]
    known = {f.name for f in dataclasses.fields(TrainArgs)}
    args = TrainArgs(**{k: v for k, v in recorded.items() if k in known})
    hyperparams = args.hyperparams
    if hyperparams and not os.path.isabs(hyperparams) and not os.path.exists(hyperparams):
        # Recorded relative to the repository root; the package sits in it.
        hyperparams = str(PRETRAINED_DIR.parent.parent / hyperparams)
    train(dataclasses.replace(args, timesteps=int(timesteps), out=out, resume=False, overwrite=True,
                              hyperparams=hyperparams, progress_bar=False, verbose=0, stop_after=None,
                              command=f"sat-attitude benchmark --train (retraining {name})"))
    return out


def _run_scenario(job) -> list:
    scenario, seeds, orbits, agent_names, train_timesteps, train_dir, record_every, transient = job
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    policies = [p for _, p in stage_policies()]
    policies += load_agents(agent_names, train_timesteps, train_dir)
    results = evaluate_many(policies, scenario, seeds=seeds, orbits=orbits, full_state=True,
                            record_every=record_every, transient_orbits=transient)
    stages = [1, 2, 3, 4] + [None] * (len(policies) - 4)
    return [_row(scenario, stage, p.name, res) for stage, p, res in zip(stages, policies, results)]


def _mean_std(values):
    values = [v for v in values if v is not None]
    if not values:
        return None, None
    return float(np.mean(values)), float(np.std(values))


def _row(scenario: str, stage, controller: str, results) -> dict:
    """A JSON row: the keys of ``reproduce-paper``'s rows (means over seeds)
    plus ``scenario`` and ``*_std`` companions, and seed 0's trace."""
    row = {"scenario": scenario, "stage": stage, "controller": controller, "seeds": len(results),
           "orbits": results[0].orbits}
    for key in ("max_abs_rad", "rms_rad"):
        row[key], row[key + "_std"] = {}, {}
        for axis in _AXES:
            row[key][axis], row[key + "_std"][axis] = _mean_std([getattr(r, key)[axis] for r in results])
    for key, attr in (("yaw_estimate_rms_deg", "yaw_estimate_rms_deg"), ("wheel_effort", "wheel_effort"),
                      ("coil_effort", "coil_effort"), ("return", "ret")):
        row[key], row[key + "_std"] = _mean_std([getattr(r, attr) for r in results])
    row["terminated"] = int(sum(r.terminated for r in results))
    row["worst_axis_max_rad"] = float(np.mean([max(r.max_abs_rad.values()) for r in results]))
    row["trace"] = results[0].trace
    return row


def benchmark(scenarios: Sequence[str] = BENCHMARK_SCENARIOS, seeds: Sequence[int] = range(5),
              orbits: Optional[float] = None, agent_names: Optional[Sequence[str]] = None,
              train_timesteps: int = 0, train_dir: Optional[str] = None, workers: Optional[int] = None,
              record_every: int = 30, transient_orbits: float = 1.0,
              ray_address: Optional[str] = None) -> list:
    """Every row on every scenario; returns JSON rows (see :func:`_row`).

    Scenarios are independent jobs: local processes (``workers``, default
    one per scenario up to the CPU count) or Ray tasks (``ray_address``)."""
    for s in scenarios:
        if s not in SCENARIOS:
            raise ValueError(f"unknown scenario {s!r}; known: {sorted(SCENARIOS)}")
    if orbits is not None and orbits <= transient_orbits:
        raise ValueError(f"orbits={orbits} leaves nothing after transient_orbits={transient_orbits}: "
                         "every angle would score 0")
    jobs = [(s, list(seeds), orbits, agent_names, train_timesteps, train_dir, record_every, transient_orbits)
            for s in scenarios]
    return [row for rows in run_grid(_run_scenario, jobs, workers, ray_address) for row in rows]


def _pm(mean, std, fmt="{:.3g}"):
    if mean is None:
        return "-"
    return f"{fmt.format(mean)} ± {fmt.format(std)}"


def benchmark_table(rows: Sequence[dict]) -> str:
    """One Markdown table per scenario, mean ± std over seeds."""
    out = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        group = [r for r in rows if r["scenario"] == scenario]
        best2 = next((r for r in group if r["stage"] == 2), None)
        out.append(f"### Scenario `{scenario}`: {SCENARIOS[scenario]['description']}\n")
        out.append("| controller | sees yaw | max yaw | max roll | max pitch | rms yaw | rms roll | rms pitch "
                   "| yaw est. rms (deg) | wheel effort (N m s) | coil effort (A m² s) | return "
                   "| terminated | worst axis / stage 2 |")
        out.append("|" + "---|" * 14)
        for r in group:
            m, ms, q, qs = r["max_abs_rad"], r["max_abs_rad_std"], r["rms_rad"], r["rms_rad_std"]
            ratio = (f"{r['worst_axis_max_rad'] / best2['worst_axis_max_rad']:.2f}x"
                     if best2 and best2["worst_axis_max_rad"] > 0 else "-")
            out.append(
                f"| {r['controller']} | {'yes' if r['stage'] == 1 else 'no'} "
                + "".join(f"| {_pm(m[a], ms[a])} " for a in _AXES)
                + "".join(f"| {_pm(q[a], qs[a])} " for a in _AXES)
                + f"| {_pm(r['yaw_estimate_rms_deg'], r['yaw_estimate_rms_deg_std'])} "
                f"| {_pm(r['wheel_effort'], r['wheel_effort_std'])} "
                f"| {_pm(r['coil_effort'], r['coil_effort_std'])} "
                f"| {_pm(r['return'], r['return_std'], '{:.0f}')} "
                f"| {r['terminated']}/{r['seeds']} | {ratio} |")
        orbits = group[0]["orbits"]
        out.append(f"\nAngles in rad, mean ± std over {group[0]['seeds']} seeds of each episode's max and RMS "
                   f"after the transient window; {orbits:.2f} orbits per episode.  'worst axis / stage 2': the "
                   "mean over seeds of the largest per-axis max, relative to the paper's method.\n")
    return "\n".join(out)


def save_history_figure(rows: Sequence[dict], path: str) -> None:
    """PNG: each controller's true yaw, roll, pitch (seed 0) on each scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(3, len(scenarios), figsize=(7 * len(scenarios), 9), sharex=True, squeeze=False)
    for j, scenario in enumerate(scenarios):
        for r in (r for r in rows if r["scenario"] == scenario):
            tr = r["trace"]
            if tr is None or len(tr["time"]) == 0:
                continue
            for i, axis in enumerate(_AXES):
                axes[i, j].plot(tr["time"] / 3600.0, tr["attitude"][:, i] * 1e3, lw=0.7, label=r["controller"])
        for i, axis in enumerate(_AXES):
            axes[i, j].set_ylabel(f"true {axis} (mrad)")
            axes[i, j].grid(alpha=0.3)
        axes[0, j].set_title(f"scenario {scenario}, seed 0")
        axes[-1, j].set_xlabel("time (h)")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run_cli(args) -> int:
    start = time.perf_counter()
    if args.orbits is not None and args.orbits <= args.transient_orbits:
        print(f"sat-attitude benchmark: --orbits {args.orbits} must exceed --transient-orbits "
              f"{args.transient_orbits} (the window the angle metrics skip)", file=sys.stderr)
        return 2
    rows = benchmark(args.scenario, range(args.seeds), args.orbits,
                     None if args.agents is None else [a for a in args.agents.split(",") if a],
                     args.train_timesteps if args.train else 0, args.train_dir, args.workers,
                     transient_orbits=args.transient_orbits, ray_address=args.ray_address)
    print(benchmark_table(rows))
    print(f"wall clock: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    if args.json:
        to_json([{k: v for k, v in r.items() if k != "trace"} for r in rows], args.json)
    if args.figure:
        save_history_figure(rows, args.figure)
    return 0


def register(sub) -> None:
    from sat_attitude_env.cli import non_negative_float, positive_float, positive_int

    p = sub.add_parser("benchmark", help="the shipped agents and the paper's controllers in one table",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", nargs="+", default=list(BENCHMARK_SCENARIOS), choices=sorted(SCENARIOS),
                   help="scenarios (default: paper robust)")
    p.add_argument("--seeds", type=positive_int, default=5, help="episodes per row: seeds 0..N-1 (default 5)")
    p.add_argument("--orbits", type=positive_float, default=None, help="episode length (default: the scenario's, one day)")
    p.add_argument("--agents", default=None,
                   help="comma-separated shipped agents to include (default: all; '' for none); "
                        "a model or run directory may stand for a name")
    p.add_argument("--train", action="store_true",
                   help="retrain every included agent with its shipped hyperparameters instead of loading it")
    p.add_argument("--train-timesteps", type=positive_int, default=200_000, help="budget per agent with --train")
    p.add_argument("--train-dir", default="runs/benchmark", help="where --train puts its runs")
    p.add_argument("--workers", type=positive_int, default=None, help="parallel processes (default: one per scenario, "
                                                              "at most the CPU count)")
    p.add_argument("--transient-orbits", type=non_negative_float, default=1.0,
                   help="initial window excluded from the angle metrics (default 1 orbit)")
    p.add_argument("--ray-address", default=None,
                   help="run the scenarios as Ray tasks on this cluster ('auto', 'ray://host:port', "
                        "or 'local'); needs the distributed extra")
    p.add_argument("--json", metavar="PATH", help="write the rows as JSON")
    p.add_argument("--figure", metavar="PATH", help="write a PNG of the controllers' angle histories")
    p.set_defaults(func=run_cli)
