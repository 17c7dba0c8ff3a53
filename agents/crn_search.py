"""Policy search with common random numbers for :class:`~agents.linear_actor.LinearActor`.

What is searched: the LQG design's eight positive weights, in log units
(:data:`PARAM_NAMES`): the LQR state weights on yaw, roll, pitch and the yaw
and roll rates (the control weight stays fixed: only the ratio matters;
the pitch-rate weight stays 0), the filter's torque-noise and
disturbance-noise intensities (the earth-sensor sigma stays fixed: again
only the ratio matters) and the momentum-removal time constant.  Each
candidate is redesigned by :func:`baselines.lqg.design_lqg` into the
actor's matrices and start-up schedule.  Why not the matrices themselves:
every point of this space is a stable, consistent filter and regulator, and
eight dimensions can be searched with a few antithetic pairs per step; the
gain matrices alone (K 18, L 24 entries) would need many more evaluations
per step than the 2-hour budget allows.

One iteration:

* ``pairs`` directions ``eps ~ N(0, I)`` (generator seeded by run seed and
  iteration), candidates ``theta +- sigma eps`` and ``theta`` itself;
* all flown side by side in one batched simulation on the same bank of
  ``train_days`` training days (fixed evaluation seeds of the randomised
  scenario, the same every iteration: common random numbers, so candidates
  differ only by their parameters);
* objective: the benchmark's figure on that bank, the mean over days of the
  worst-axis max |angle| (rad) after the first orbit, a termination
  counting as the attitude limit (:func:`sat_attitude_env.evaluation.evaluate_many`);
* antithetic gradient ``g = sum_i (f+_i - f-_i) eps_i / (2 sigma pairs)``,
  proposal ``theta - step g / |g|``;
* accepted only when it improves the same figure on ``val_days`` held-out
  days (other seeds); then ``step`` grows 1.5x, otherwise it halves; the run
  ends when ``step < min_step``, after ``iterations`` or after ``budget_s``.

Learning curve (``curve.jsonl``): at iteration 0 (the initialisation, the
LQG's design) and after every accepted step, the current actor on the
benchmark's evaluation seeds (``curve_seeds``, default 0-4) of ``paper``
and ``generalization``, one day each; never used for any decision.
Training and validation seeds are ``10000 + 1000 * seed + i`` and
``10500 + 1000 * seed + i`` of the scenario, which maps them to
environment seeds (``generalization``: +50 000), disjoint from the
benchmark's.

Commands::

    python -m agents.crn_search train --out runs/linear_actor_crn/seed_0 --seed 0
    python -m agents.crn_search evaluate runs/linear_actor_crn/seed_0 --scenarios paper generalization
    python -m agents.crn_search curves runs/linear_actor_crn/seed_* --out docs/figures/linear_actor_curves

A run directory: ``run.json`` (producer, configuration), ``state.json``
(the search state after the last iteration, written atomically; ``--resume``
continues from it), ``progress.jsonl`` (one line per iteration),
``curve.jsonl``, ``final/`` (the actor: :func:`agents.linear_actor.save_actor`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from baselines.lqg import design_lqg
from sat_attitude_env.evaluation import evaluate_many, summarize
from sat_attitude_env.scenarios import get_scenario

from .errors import RunDirError
from .linear_actor import ActorParams, LinearActor, load_actor, save_actor

__all__ = ["PARAM_NAMES", "SearchConfig", "design_kwargs", "initial_theta", "search", "main"]

#: The searched parameters (natural logs of these design arguments).
PARAM_NAMES = ("q_yaw", "q_roll", "q_pitch", "q_yaw_rate", "q_roll_rate", "torque_noise", "disturbance_noise",
               "removal_orbits")
_PRODUCER = "agents.crn_search"


@dataclass(frozen=True)
class SearchConfig:
    """The search's settings (module docstring); ``hyperparams`` YAML
    files hold these keys."""

    seed: int = 0
    scenario: str = "generalization"
    train_days: int = 16
    val_days: int = 16
    # Training/validation day length, orbits (None: the scenario's own, one day).
    day_orbits: Optional[float] = 4.0
    pairs: int = 6
    sigma: float = 0.2
    step: float = 0.4
    max_step: float = 1.0
    min_step: float = 0.02
    iterations: int = 200
    budget_s: float = 5400.0
    curve_seeds: int = 5
    curve_scenarios: tuple = ("paper", "generalization")
    # Learning-curve episodes, orbits: the scenarios' own length (one day) unless given.
    curve_orbits: Optional[float] = None
    # The searched subset of PARAM_NAMES (default all); the others stay at the LQG's values.
    searched: tuple = PARAM_NAMES

    def __post_init__(self):
        for name in ("train_days", "val_days", "pairs", "iterations", "curve_seeds"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}={v!r}: must be an int >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 40:
            raise ValueError(f"seed={self.seed!r}: must be an int in [0, 40) (seed banks are 1000 apart)")
        for name in ("day_orbits", "sigma", "step", "max_step", "min_step", "budget_s"):
            v = getattr(self, name)
            if name == "day_orbits" and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name}={v!r}: must be a finite number > 0")
        if self.day_orbits is not None and self.day_orbits <= 1.0:
            raise ValueError(f"day_orbits={self.day_orbits!r}: must exceed the 1-orbit transient window")
        get_scenario(self.scenario)
        object.__setattr__(self, "curve_scenarios", tuple(self.curve_scenarios))
        for s in self.curve_scenarios:
            get_scenario(s)
        object.__setattr__(self, "searched", tuple(self.searched))
        bad = [x for x in self.searched if x not in PARAM_NAMES]
        if bad or not self.searched:
            raise ValueError(f"searched={self.searched!r}: must be a non-empty subset of {PARAM_NAMES}")

    @classmethod
    def from_dict(cls, d: dict) -> "SearchConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown search setting(s) {unknown}; known: {sorted(known)}")
        return cls(**d)

    def train_seeds(self) -> list:
        return [10_000 + 1000 * self.seed + i for i in range(self.train_days)]

    def val_seeds(self) -> list:
        return [10_500 + 1000 * self.seed + i for i in range(self.val_days)]


def design_kwargs(theta) -> dict:
    """``design_lqg`` keywords of the log-parameters ``theta`` (8)."""
    w = np.exp(np.asarray(theta, dtype=np.float64))
    return dict(state_weights=(w[0], w[1], w[2], w[3], w[4], 0.0), torque_noise=w[5], disturbance_noise=w[6],
                removal_orbits=w[7])


def initial_theta() -> np.ndarray:
    """The log-parameters of ``design_lqg``'s defaults (``LQGBaseline``)."""
    return np.log([1.0, 1.0, 1.0, 3e4, 3e4, 1e-10, 1e-16, 1.0])


def _params(theta, config) -> Optional[ActorParams]:
    """The actor parameters of ``theta`` or ``None`` when no stable design exists."""
    try:
        return ActorParams.from_design(design_lqg(config, **design_kwargs(theta)))
    except (ValueError, np.linalg.LinAlgError):
        return None


def _scores(thetas, config, scenario: str, seeds: Sequence[int], orbits: Optional[float]) -> tuple:
    """Each ``theta``'s benchmark figure on ``seeds`` (mean worst-axis max,
    rad; terminations at the limit), flown in one batch, the number of
    terminations per theta and the satellite-steps simulated."""
    params = [_params(t, config) for t in thetas]
    ok = [i for i, p in enumerate(params) if p is not None]
    figures = np.full(len(thetas), config.attitude_limit)
    terms = np.zeros(len(thetas), dtype=int)
    if not ok:
        return figures, terms, 0
    rows = np.repeat(np.arange(len(ok)), len(seeds))
    actor = LinearActor([params[i] for i in ok], config, row_params=rows)
    (results,) = evaluate_many([actor], scenario, list(seeds) * len(ok), orbits)
    steps = sum(r.steps for r in results)
    for j, i in enumerate(ok):
        rs = results[j * len(seeds):(j + 1) * len(seeds)]
        figures[i] = np.mean([max(r.max_abs_rad.values()) for r in rs])
        terms[i] = sum(r.terminated for r in rs)
    return figures, terms, steps


def _curve_point(theta, cfg: SearchConfig, nominal) -> dict:
    params = _params(theta, nominal)
    out = {}
    for sc in cfg.curve_scenarios:
        (rows,) = evaluate_many([LinearActor(params, get_scenario(sc).nominal)], sc, range(cfg.curve_seeds),
                                cfg.curve_orbits)
        s = summarize(rows)
        out[sc] = {"worst_axis_max_rad": s["worst_axis_max_rad"], "terminated": s["terminated"],
                   "max_abs_rad": s["max_abs_rad"]}
    return out


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _append(path: Path, record: dict) -> None:
    with open(path, "a") as f:
        f.write(json.dumps(record) + "\n")


def _prepare(out: Path, cfg: SearchConfig, resume: bool) -> Optional[dict]:
    """Create the run directory, or check it holds this run (``resume``);
    returns the saved state or ``None``.  Never deletes anything."""
    manifest = out / "run.json"
    if out.exists() and not out.is_dir():
        raise RunDirError(f"--out {out}: is a file")
    if out.is_dir() and any(out.iterdir()):
        if not resume:
            raise RunDirError(f"--out {out}: not empty; give --resume to continue a run there, or another --out")
        try:
            old = json.loads(manifest.read_text())
        except (OSError, ValueError) as e:
            raise RunDirError(f"{manifest}: not a run of {_PRODUCER} ({e})") from None
        try:
            same = old.get("producer") == _PRODUCER and SearchConfig.from_dict(old["config"]) == cfg
        except (KeyError, TypeError, ValueError):
            same = False
        if not same:
            raise RunDirError(f"{out} holds another run (its run.json differs); give another --out")
        state_path = out / "state.json"
        return json.loads(state_path.read_text()) if state_path.is_file() else None
    out.mkdir(parents=True, exist_ok=True)
    _write_atomic(manifest, json.dumps({"producer": _PRODUCER, "config": asdict(cfg),
                                        "param_names": list(PARAM_NAMES),
                                        "command": " ".join(["python -m agents.crn_search"] + sys.argv[1:])},
                                       indent=1) + "\n")
    return None


def search(cfg: SearchConfig, out, resume: bool = False, log=print) -> Path:
    """Run the search into the run directory ``out``; returns ``out/final``."""
    out = Path(out)
    state = _prepare(out, cfg, resume)
    sc = get_scenario(cfg.scenario)
    nominal = sc.nominal
    start = time.monotonic()
    if state is None:
        theta = initial_theta()
        (val,), _, vsteps = _scores([theta], nominal, sc.name, cfg.val_seeds(), cfg.day_orbits)
        state = dict(iteration=0, theta=theta.tolist(), step=cfg.step, val=float(val), env_steps=int(vsteps),
                     wall_s=0.0, accepted=0, done=False)
        point = _curve_point(theta, cfg, nominal)
        _append(out / "curve.jsonl", dict(iteration=0, env_steps=state["env_steps"], wall_s=0.0, **point))
        _write_atomic(out / "state.json", json.dumps(state) + "\n")
        log(f"iteration 0: validation {val:.4e} rad; curve {json.dumps(point)}")
    wall0 = state["wall_s"]
    theta = np.array(state["theta"])
    while not state["done"]:
        it = state["iteration"] + 1
        rng = np.random.default_rng([cfg.seed, it])
        eps = rng.standard_normal((cfg.pairs, theta.size))
        eps *= np.array([name in cfg.searched for name in PARAM_NAMES], dtype=float)
        cands = [theta] + [theta + cfg.sigma * e for e in eps] + [theta - cfg.sigma * e for e in eps]
        f, terms, steps = _scores(cands, nominal, sc.name, cfg.train_seeds(), cfg.day_orbits)
        diff = f[1:1 + cfg.pairs] - f[1 + cfg.pairs:]
        g = (diff[:, None] * eps).sum(axis=0) / (2.0 * cfg.sigma * cfg.pairs)
        norm = float(np.linalg.norm(g))
        proposal = theta - state["step"] * g / norm if norm > 0 else theta
        (pval,), _, vsteps = _scores([proposal], nominal, sc.name, cfg.val_seeds(), cfg.day_orbits)
        accepted = bool(pval < state["val"])
        rec = dict(iteration=it, train_center=float(f[0]), train_best=float(f.min()), train_terminated=int(terms.sum()),
                   grad_norm=norm, step=state["step"], proposal_val=float(pval), val=state["val"], accepted=accepted,
                   theta=proposal.tolist() if accepted else theta.tolist())
        state["env_steps"] += int(steps + vsteps)
        if accepted:
            theta = proposal
            state.update(theta=theta.tolist(), val=float(pval), accepted=state["accepted"] + 1,
                         step=min(cfg.max_step, 1.5 * state["step"]))
        else:
            state["step"] = 0.5 * state["step"]
        state["iteration"] = it
        state["wall_s"] = wall0 + time.monotonic() - start
        rec.update(env_steps=state["env_steps"], wall_s=state["wall_s"])
        _append(out / "progress.jsonl", rec)
        log(f"iteration {it}: train centre {f[0]:.4e}, proposal validation {pval:.4e} vs {rec['val']:.4e} "
            f"{'accepted' if accepted else 'rejected'}, step {rec['step']:.3f}, {state['wall_s']:.0f} s")
        if accepted:
            point = _curve_point(theta, cfg, nominal)
            _append(out / "curve.jsonl", dict(iteration=it, env_steps=state["env_steps"], wall_s=state["wall_s"],
                                              **point))
            log(f"  curve {json.dumps(point)}")
        stop = (state["step"] < cfg.min_step or it >= cfg.iterations
                or state["wall_s"] >= cfg.budget_s)
        state["done"] = bool(stop)
        _write_atomic(out / "state.json", json.dumps(state) + "\n")
    actor = LinearActor(_params(theta, nominal), nominal, name=f"linear_actor_crn_s{cfg.seed}")
    final = save_actor(actor, out / "final", extra={
        "search": {"param_names": list(PARAM_NAMES), "theta": theta.tolist(),
                   "design_kwargs": {k: (list(v) if isinstance(v, tuple) else v)
                                     for k, v in design_kwargs(theta).items()},
                   "iterations": state["iteration"], "accepted": state["accepted"], "env_steps": state["env_steps"],
                   "wall_s": state["wall_s"], "config": asdict(cfg)}})
    log(f"final actor: {final} ({state['iteration']} iterations, {state['accepted']} accepted, "
        f"{state['wall_s']:.0f} s)")
    return final


def _load_config(path: Optional[str], overrides: dict) -> SearchConfig:
    d = {}
    if path:
        import yaml

        p = Path(path)
        if not p.is_file():
            p = Path(__file__).resolve().parent / "hyperparams" / (path if path.endswith(".yml") else path + ".yml")
        d = yaml.safe_load(p.read_text()) or {}
        if not isinstance(d, dict):
            raise ValueError(f"{p}: must hold a mapping of search settings")
    d.update({k: v for k, v in overrides.items() if v is not None})
    for key in ("curve_scenarios", "searched"):
        if key in d:
            d[key] = tuple(d[key])
    return SearchConfig.from_dict(d)


def _actor_dir(path: Path) -> Path:
    return path / "final" if (path / "final" / "actor.json").is_file() else path


def curves(run_dirs: Sequence, out: Optional[str] = None) -> dict:
    """The learning curves of run directories: worst-axis max on each curve
    scenario against environment steps and wall clock; PNG and JSON at
    ``out`` (``.png``/``.json`` appended) when given."""
    data = {}
    for d in run_dirs:
        d = Path(d)
        points = [json.loads(x) for x in (d / "curve.jsonl").read_text().splitlines() if x.strip()]
        # Keys name the run by its last two path parts: no machine paths in the JSON.
        data[f"{d.resolve().parent.name}/{d.resolve().name}"] = points
    if out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        scenarios = sorted({k for pts in data.values() for p in pts for k in p
                            if isinstance(p[k], dict) and "worst_axis_max_rad" in p[k]})
        fig, axes = plt.subplots(1, 2 * len(scenarios), figsize=(5 * 2 * len(scenarios), 3.6), squeeze=False)
        for j, sc in enumerate(scenarios):
            for name, pts in data.items():
                y = [p[sc]["worst_axis_max_rad"] for p in pts]
                axes[0, 2 * j].step([p["env_steps"] for p in pts], y, where="post", marker="o", label=name)
                axes[0, 2 * j + 1].step([p["wall_s"] for p in pts], y, where="post", marker="o", label=name)
            axes[0, 2 * j].set_xlabel("satellite-steps of 1 s simulated")
            axes[0, 2 * j + 1].set_xlabel("wall clock, s")
            for k in (2 * j, 2 * j + 1):
                axes[0, k].set_ylabel(f"{sc}: worst-axis max, rad")
                axes[0, k].grid(alpha=0.3)
            axes[0, 2 * j].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out + ".png", dpi=110)
        Path(out + ".json").write_text(json.dumps(data, indent=1) + "\n")
    return data


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.crn_search", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="run the search")
    t.add_argument("--out", required=True)
    t.add_argument("--hyperparams", default=None, help="YAML file of SearchConfig keys (or a name in agents/hyperparams)")
    t.add_argument("--resume", action="store_true")
    for f in fields(SearchConfig):
        if f.name not in ("curve_scenarios", "curve_orbits", "day_orbits", "searched"):
            t.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=None)
    e = sub.add_parser("evaluate", help="evaluate a saved actor (a run directory or an actor directory)")
    e.add_argument("path")
    e.add_argument("--scenarios", nargs="+", default=["paper", "generalization"])
    e.add_argument("--seeds", type=int, default=5)
    e.add_argument("--lqg", action="store_true", help="also fly LQGBaseline side by side")
    e.add_argument("--checks", action="store_true",
                   help="also the paper day without disturbance and with its orbit-rate terms negated")
    e.add_argument("--json", default=None)
    c = sub.add_parser("curves", help="learning curves of run directories")
    c.add_argument("runs", nargs="+")
    c.add_argument("--out", default=None, help="output prefix: writes PREFIX.png and PREFIX.json")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "train":
            overrides = {f.name: getattr(args, f.name) for f in fields(SearchConfig)
                         if f.name not in ("curve_scenarios", "curve_orbits", "day_orbits", "searched")}
            cfg = _load_config(args.hyperparams, overrides)
            search(cfg, args.out, resume=args.resume, log=lambda s: print(s, flush=True))
        elif args.cmd == "evaluate":
            from baselines.lqg import LQGBaseline

            actor = load_actor(_actor_dir(Path(args.path)))
            rows = []
            cases = [(sc, sc, None) for sc in args.scenarios]
            if args.checks:
                # The disturbance checks on the paper day: none at all, and the
                # paper disturbance with its orbit-rate terms negated.
                base = get_scenario("paper").config()
                cases += [("paper", "paper/no_disturbance", dict(disturbance=False)),
                          ("paper", "paper/negated_orbit_rate",
                           dict(disturbance_a1=tuple(-x for x in base.disturbance_a1),
                                disturbance_a2=tuple(-x for x in base.disturbance_a2)))]
            for sc, label, overrides in cases:
                pols = [actor] + ([LQGBaseline(get_scenario(sc).nominal)] if args.lqg else [])
                for res in evaluate_many(pols, sc, range(args.seeds), overrides=overrides):
                    s = summarize(res, case=label)
                    rows.append(s)
                    print(f"{label:26s} {s['controller']:24s} worst-axis max {s['worst_axis_max_rad']:.4e} rad "
                          f"(yaw/roll/pitch {s['max_abs_rad']['yaw']:.3e} / {s['max_abs_rad']['roll']:.3e} / "
                          f"{s['max_abs_rad']['pitch']:.3e}), terminated {s['terminated']}/{s['seeds']}, "
                          f"peak wheel excursion {s['peak_wheel_excursion']:.2f} N m s", flush=True)
            if args.json:
                Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
        else:
            curves(args.runs, args.out)
    except (ValueError, RunDirError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
