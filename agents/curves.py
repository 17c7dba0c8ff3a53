"""Learning curves from run directories: evaluation worst-axis max angle
against environment steps and wall clock, mean and spread over seeds.

    sat-attitude learning-curves RUN_DIR... --out runs/learning_curves.png    (--overwrite to replace it)
    python -m agents.curves RUN_DIR ...                          (the same)

``LABEL=RUN_DIR`` puts a run in the method ``LABEL``.  Each run directory's ``eval.jsonl`` (one line per evaluation during
training, :mod:`agents.callbacks`) gives, per evaluated scenario, the
worst-axis max |angle| of every evaluation episode after the transient
window; a run's point is the mean over its episodes, and an evaluation in
which any episode terminated is marked.  Runs are grouped into *methods*
by their manifest (algorithm, hyperparameter file and its contents, warm
start); the runs of a method are its seeds.  The x axes are environment steps (1-s control
periods simulated: the run's decisions times its
``simulated_seconds_per_timestep``; an imitation warm start's decisions,
evaluated after each of its rounds, come first) and the run's wall clock.  Per method and scenario the curve is the mean over
seeds at each evaluation both have, and the band the min-max over seeds
(only a line with one seed).  Angles are plotted in radians on a log axis.

The JSON holds, per method and scenario: ``env_steps``, ``wall_clock_s``
(mean over seeds), ``mean``, ``min``, ``max`` (rad), ``terminated`` (any
seed's evaluation had a termination), ``seeds`` and the ``runs``
(relative to the repository, :func:`recorded_path`).
Needs matplotlib only (no torch).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

__all__ = ["read_run", "recorded_path", "method_label", "learning_curves", "main"]


def read_run(run_dir) -> dict:
    """``{"label", "run", "points": {scenario: [(env_steps, wall_clock_s, worst_rad, terminated), ...]}}``
    for one run directory (``"LABEL=DIR"`` names its method ``LABEL``);
    ``ValueError`` when it has no ``run.json`` or no evaluations."""
    label = None
    if isinstance(run_dir, str) and "=" in run_dir:
        label, run_dir = run_dir.split("=", 1)
    run_dir = Path(run_dir)
    try:
        manifest = json.loads((run_dir / "run.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"{run_dir}: no readable run.json ({type(e).__name__}: {e})") from None
    if not isinstance(manifest, dict):
        raise ValueError(f"{run_dir / 'run.json'}: not a run manifest (a JSON object)")
    points: dict = {}
    path = run_dir / "eval.jsonl"
    try:
        lines = path.read_text().splitlines() if path.is_file() else []
        per_step = float(manifest.get("simulated_seconds_per_timestep", 1.0))
        # Decisions simulated by an imitation warm start come before the RL timesteps.
        warm = (manifest.get("progress") or {}).get("warm_start") or {}
        imitation = sum(r["samples"] for r in warm.get("rounds", [])) or int(warm.get("samples", 0))
    except (OSError, UnicodeDecodeError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise ValueError(f"{run_dir}: run.json or eval.jsonl cannot be read ({type(e).__name__}: {e})") from None
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            e = json.loads(line)
            decisions = (e["imitation_decisions"] if e.get("phase") == "imitation"
                         else imitation + e["timesteps"])
            scenarios = e.get("scenarios") or {"paper": e}
            for name, r in scenarios.items():
                per_episode = r.get("worst_axis_max_rad")
                worst = (float(np.mean(per_episode)) if per_episode
                         else float(max(r["max_abs_angle_rad"].values())))
                points.setdefault(name, []).append(
                    (float(decisions) * per_step, float(e["wall_clock_s"]), worst, bool(r["terminations"])))
        except KeyError as err:
            raise ValueError(f"{path}:{number}: an evaluation without the key {err} (not written by "
                             "agents.train?)") from None
        except (TypeError, ValueError, AttributeError) as err:
            raise ValueError(f"{path}:{number}: not an evaluation line ({type(err).__name__}: {err})") from None
    if not points:
        raise ValueError(f"{run_dir}: no evaluations in {path} (train with --eval-freq > 0)")
    hyper = json.dumps(manifest.get("hyperparams"), sort_keys=True, default=str)
    return {"label": label or method_label(manifest), "run": recorded_path(run_dir), "points": points,
            "hyperparams_hash": hashlib.sha256(hyper.encode()).hexdigest()[:6]}


#: The repository (the directory the ``agents`` package sits in).
_REPOSITORY = Path(__file__).resolve().parent.parent


def recorded_path(run_dir) -> str:
    """How the JSON names a run directory: relative to the repository
    (``runs/ppo_lqg/seed_0``; ``../runs/...`` for one beside it), never an
    absolute path of the machine it was made on."""
    return Path(os.path.relpath(Path(run_dir).resolve(), _REPOSITORY)).as_posix()


def method_label(manifest: dict) -> str:
    """``algo/<hyperparameter file stem>``, ``+<expert>`` when ``--warm-start`` was given."""
    stem = Path(str(manifest.get("hyperparams_file") or manifest.get("algo"))).stem
    label = f"{manifest.get('algo')}/{stem}"
    warm = (manifest.get("args") or {}).get("warm_start")
    return f"{label}+{warm}" if warm else label


def _aggregate(runs: list, scenario: str) -> Optional[dict]:
    series = [np.array(r["points"][scenario], dtype=float) for r in runs if scenario in r["points"]]
    if not series:
        return None
    # The evaluations every seed has (same eval_freq: the same steps).
    common = sorted(set.intersection(*(set(s[:, 0]) for s in series)))
    if not common:
        raise ValueError(f"runs {[r['run'] for r in runs]} share no evaluation step on {scenario!r} "
                         "(different eval_freq?): give them separately")
    rows = []
    for s in series:
        index = {x: i for i, x in enumerate(s[:, 0])}
        rows.append(s[[index[x] for x in common]])
    stack = np.stack(rows)  # (seeds, points, 4)
    worst = stack[:, :, 2]
    return {"env_steps": [float(x) for x in common], "wall_clock_s": stack[:, :, 1].mean(axis=0).tolist(),
            "mean": worst.mean(axis=0).tolist(), "min": worst.min(axis=0).tolist(),
            "max": worst.max(axis=0).tolist(), "terminated": stack[:, :, 3].any(axis=0).astype(bool).tolist(),
            "seeds": len(series), "runs": [r["run"] for r in runs if scenario in r["points"]]}


def learning_curves(run_dirs: Sequence, out: Optional[str] = None, json_out: Optional[str] = None,
                    reference: Optional[dict] = None) -> dict:
    """Curves for ``run_dirs`` (see the module docstring); writes the PNG
    ``out`` and the JSON ``json_out`` when given.  ``reference`` maps a
    label to ``{scenario: rad}`` drawn as horizontal lines (e.g. a
    classical controller's figure).  Returns the JSON's content."""
    runs = [read_run(d) for d in run_dirs]
    if not runs:
        raise ValueError("learning_curves: no run directories given")
    # A method is a label and its hyperparameters: runs of one file that
    # changed in between are told apart by a hash of the hyperparameters.
    groups: dict = {}
    for r in runs:
        groups.setdefault((r["label"], r["hyperparams_hash"]), []).append(r)
    labels = [label for label, _ in groups]
    methods = {(label if labels.count(label) == 1 else f"{label}#{h}"): group
               for (label, h), group in groups.items()}
    scenarios = sorted({s for r in runs for s in r["points"]}, key=lambda s: (s != "paper", s))
    result = {label: {s: agg for s in scenarios if (agg := _aggregate(group, s)) is not None}
              for label, group in methods.items()}
    if json_out:
        Path(json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(json_out).write_text(json.dumps({"methods": result, "reference_rad": reference or {}}, indent=1) + "\n")
    if out:
        _plot(result, scenarios, out, reference or {})
    return result


def _plot(result: dict, scenarios: list, out: str, reference: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(scenarios), 2, figsize=(11, 3.4 * len(scenarios)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for row, scenario in enumerate(scenarios):
        for col, key in enumerate(("env_steps", "wall_clock_s")):
            ax = axes[row, col]
            for k, (label, per) in enumerate(result.items()):
                c = per.get(scenario)
                if c is None:
                    continue
                x = np.array(c[key]) / (1e6 if key == "env_steps" else 60.0)
                colour = colours[k % len(colours)]
                ax.plot(x, c["mean"], marker=".", color=colour, label=f"{label} ({c['seeds']} seed"
                        f"{'s' if c['seeds'] > 1 else ''})")
                if c["seeds"] > 1:
                    ax.fill_between(x, c["min"], c["max"], color=colour, alpha=0.2)
                bad = np.array(c["terminated"])
                if bad.any():
                    ax.plot(x[bad], np.array(c["mean"])[bad], "x", color="k")
            for j, (name, values) in enumerate(reference.items()):
                if scenario in values:
                    ax.axhline(values[scenario], ls="--", lw=1, color=f"C{(j + 5) % 10}", label=name)
            ax.set_yscale("log")
            ax.set_xlabel("environment steps (1-s periods simulated), millions" if key == "env_steps"
                          else "wall clock, minutes")
            ax.set_ylabel(f"{scenario}: worst-axis max |angle|, rad")
            ax.grid(True, which="both", alpha=0.3)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
    fig.suptitle("Evaluation during training: mean over evaluation episodes (x: a termination), "
                 "mean and min-max over seeds", fontsize=9)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", help="run directories (their eval.jsonl and run.json); "
                                           "LABEL=DIR names the method a run belongs to")
    p.add_argument("--out", required=True, help="PNG to write (e.g. runs/learning_curves.png)")
    p.add_argument("--json", dest="json_out", default=None, help="JSON to write (default: --out with .json)")
    p.add_argument("--reference", default=None,
                   help="JSON file {label: {scenario: rad}} of horizontal reference lines")
    p.add_argument("--overwrite", action="store_true", help="replace --out and --json if they exist")


def read_reference(path) -> dict:
    """The ``--reference`` file: ``{label: {scenario: rad}}``; ``ValueError``
    naming the file when it is missing, not JSON or not of that form."""
    try:
        reference = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise ValueError(f"--reference {path}: cannot be read as JSON ({type(e).__name__}: {e})") from None
    ok = isinstance(reference, dict) and all(
        isinstance(v, dict) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v.values())
        for v in reference.values())
    if not ok:
        raise ValueError(f"--reference {path}: must be a JSON object {{label: {{scenario: rad}}}}")
    return reference


def run_from_args(args) -> int:
    reference = read_reference(args.reference) if args.reference else None
    json_out = args.json_out or str(Path(args.out).with_suffix(".json"))
    if Path(json_out).resolve() == Path(args.out).resolve():
        raise ValueError(f"--json {json_out} is the same file as --out")
    for flag, path in (("--out", args.out), ("--json", json_out)):
        if Path(path).exists() and not args.overwrite:
            raise ValueError(f"{flag} {path} exists: pass --overwrite to replace it, or choose another path")
        if Path(path).is_dir():
            raise ValueError(f"{flag} {path} is a directory")
    result = learning_curves(args.runs, args.out, json_out, reference)
    for label, per in result.items():
        for scenario, c in per.items():
            best = int(np.argmin(c["mean"]))
            print(f"{label:<28} {scenario:<15} seeds {c['seeds']}  last {c['mean'][-1]:.3g} rad  "
                  f"best {c['mean'][best]:.3g} rad at {c['env_steps'][best]:.3g} env steps")
    print(f"wrote {args.out} and {json_out}")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.curves", description=__doc__.splitlines()[0])
    add_arguments(p)
    try:
        return run_from_args(p.parse_args(argv))
    except ValueError as e:
        print(f"{p.prog}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
