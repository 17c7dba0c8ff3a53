"""``sat-attitude list``, ``simulate``, ``evaluate``, ``reproduce-paper``
and ``benchmark``."""

from __future__ import annotations

import json
import sys
import time

import gymnasium as gym
import numpy as np

from agents.policy import pretrained_names
from baselines.registry import CONTROLLERS, make_controller
from sat_attitude_env import ENV_ID
from sat_attitude_env.evaluation import evaluate, summarize
from sat_attitude_env.scenarios import SCENARIOS, get_scenario
from sat_attitude_env.validation import (comma_list, non_negative_float, non_negative_int, output_dir,
                                         output_file, positive_float, positive_int)

from .benchmark import BENCHMARK_SCENARIOS, benchmark
from .figures import require_matplotlib, save_benchmark_figure, save_maneuver_figure, save_stage_figures
from .policies import AGENTS_EXTRA_HINT, agents_extra_missing, resolve_policy, row_metadata
from .progress import progress_bar
from .report import json_rows, markdown_table, summary_table, to_json
from .reproduce import reproduce

__all__ = ["register"]

_AXES = ("yaw", "roll", "pitch")
_OPEN_LOOP = "zero"


def _stop_reason(terminated: bool, truncated: bool, steps: int, info: dict, cfg) -> str:
    t = float(info["time"])
    if terminated:
        # The maneuver task terminates on the tracking error, Earth pointing on the attitude.
        key = "tracking_error" if "tracking_error" in info else "attitude"
        att = np.abs(np.asarray(info[key], dtype=float))
        over = [a for a, v in zip(_AXES, att) if v > cfg.attitude_limit]
        if over:
            what = " tracking error" if key == "tracking_error" else ""
            why = f"{', '.join(over)}{what} exceeded attitude_limit={cfg.attitude_limit:g} rad"
        else:
            why = "the state stopped being finite"
        return f"terminated at step {steps} (t = {t:g} s): {why}"
    if truncated:
        return f"truncated at step {steps} (t = {t:g} s): episode_orbits={cfg.episode_orbits:g} reached"
    return f"stopped at step {steps} (t = {t:g} s)"


def _list(args) -> int:
    print("controllers (--policy, benchmark --controllers):")
    for spec in CONTROLLERS.values():
        stage = "" if spec.stage is None else f", paper stage {spec.stage}"
        print(f"  {spec.name:<22} {spec.description} ({'sees yaw' if spec.sees_yaw else 'no yaw'}{stage})")
    print("scenarios (--scenario):")
    for sc in SCENARIOS.values():
        print(f"  {sc.name:<22} {sc.description}")
    missing = agents_extra_missing()
    names = pretrained_names()
    print("shipped agents (--policy, benchmark --agents):"
          + (f" (need {', '.join(missing)}: {AGENTS_EXTRA_HINT})" if missing and names else ""))
    for name in names:
        print(f"  {name}")
    return 0


def _fits(made_for: str, env_id: str) -> bool:
    """Whether a policy made for ``made_for`` reads the observations of
    ``env_id``: the same task (registered entry point), and the measured yaw
    only where the environment gives it."""
    mine, theirs = gym.spec(made_for), gym.spec(env_id)
    return mine.entry_point == theirs.entry_point and (
        not mine.kwargs.get("full_state") or bool(theirs.kwargs.get("full_state")))


def _simulate(args) -> int:
    policy = None
    env_id = args.env
    made_for = None
    if args.policy != _OPEN_LOOP:
        if args.policy in CONTROLLERS:
            made_for = CONTROLLERS[args.policy].env_id
        else:
            policy = resolve_policy(args.policy, None, trust_pickles=args.trust_pickles)
            made_for = policy.env_id
    env_id = env_id or made_for or ENV_ID
    try:
        gym.spec(env_id)
    except gym.error.Error as e:
        raise ValueError(f"--env {env_id!r}: {e}") from None
    if made_for is not None and not _fits(made_for, env_id):
        raise ValueError(f"--policy {args.policy!r} is made for {made_for} and cannot fly --env {env_id!r}")
    try:
        env = gym.make(env_id, episode_orbits=args.orbits)
    except gym.error.Error as e:
        raise ValueError(f"--env {env_id!r}: {e}") from None
    cfg = env.unwrapped.config
    if args.policy in CONTROLLERS:
        # The simulated satellite is the default one: the controller's nominal.
        policy = make_controller(args.policy, cfg, observation_names=env.unwrapped.observation_names)
    obs, info = env.reset(seed=args.seed)
    if policy is not None:
        policy.reset(seed=args.seed, num_envs=1)
    zero = np.zeros(6, dtype=np.float32)
    max_abs = np.zeros(3)
    max_tracking = np.zeros(3) if "tracking_error" in info else None
    steps, ret, start = 0, 0.0, time.perf_counter()
    terminated = truncated = False
    with progress_bar(cfg.episode_steps, "simulate", "step") as bar:
        while not (terminated or truncated):
            action = zero if policy is None else policy.act(obs[None])[0]
            obs, reward, terminated, truncated, info = env.step(action)
            np.maximum(max_abs, np.abs(info["attitude"]), out=max_abs)
            if max_tracking is not None:
                np.maximum(max_tracking, np.abs(info["tracking_error"]), out=max_tracking)
            ret += reward
            steps += 1
            bar.update()
    wall = time.perf_counter() - start
    env.close()
    summary = {
        "env": env_id,
        "policy": "zero action (open loop)" if policy is None else policy.name,
        "seed": args.seed,
        "steps": steps,
        "simulated_time_s": float(info["time"]),
        "stop": _stop_reason(terminated, truncated, steps, info, cfg),
        "max_abs_rad": dict(zip(_AXES, (float(f"{v:.4g}") for v in max_abs))),
        **({} if max_tracking is None else
           {"max_abs_tracking_error_rad": dict(zip(_AXES, (float(f"{v:.4g}") for v in max_tracking)))}),
        "final_wheel_momentum_Nms": [round(float(h), 4) for h in info["wheel_momentum"]],
        "return": round(float(ret), 3),
        "wall_clock_s": round(wall, 2),
        "steps_per_s": round(steps / wall) if wall > 0 else None,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            print(f"{key:>26}: {value}")
    return 0


def _evaluate(args) -> int:
    sc = get_scenario(args.scenario)
    policy = resolve_policy(args.policy, sc, trust_pickles=args.trust_pickles)
    start = time.perf_counter()
    with progress_bar(args.seeds * sc.config(args.orbits).episode_steps, f"{args.policy} on {sc.name}",
                      "sat-step") as bar:
        rows = evaluate(policy, sc, seeds=range(args.seeds), orbits=args.orbits,
                        transient_orbits=args.transient_orbits, progress=bar.update)
    summary = summarize(rows, **row_metadata(policy, args.policy if args.policy in CONTROLLERS else None))
    print(markdown_table([summary]))
    print(f"({time.perf_counter() - start:.0f} s wall)", file=sys.stderr)
    if args.json:
        to_json({"summary": summary, "episodes": [r.as_dict() for r in rows]}, args.json)
    return 0


def _reproduce(args) -> int:
    if args.figures:
        require_matplotlib()
    start = time.perf_counter()
    rows, traces = reproduce(args.orbits, args.seeds, transient_orbits=args.transient_orbits, progress=None)
    print(markdown_table(rows, extra_columns=(("paper reports", "paper_reported"),)))
    print(f"({time.perf_counter() - start:.0f} s wall)", file=sys.stderr)
    if args.json:
        to_json(rows, args.json)
    if args.figures:
        for path in save_stage_figures(traces, args.figures, get_scenario("paper").nominal.bias_momentum):
            print(f"wrote {path}", file=sys.stderr)
    return 0


def _benchmark(args) -> int:
    if args.overwrite and not args.train:
        raise ValueError("--overwrite replaces runs of --train only: add --train")
    if args.figure or args.maneuver_figure:
        require_matplotlib()
    start = time.perf_counter()
    rows = benchmark(args.scenario, range(args.seeds), args.orbits, args.agents,
                     args.train_timesteps if args.train else 0, args.train_dir, args.workers,
                     transient_orbits=args.transient_orbits, ray_address=args.ray_address,
                     controllers=args.controllers, progress=None, overwrite=args.overwrite,
                     trust_pickles=args.trust_pickles)
    print(markdown_table(rows))
    print("### Summary: worst-axis max, relative to stage 2 (Earth pointing) or in rad (maneuver, holds)\n")
    print(summary_table(rows))
    print(f"wall clock: {time.perf_counter() - start:.0f} s", file=sys.stderr)
    if args.json:
        to_json(json_rows(rows), args.json)
    if args.figure:
        save_benchmark_figure(rows, args.figure)
        print(f"wrote {args.figure}", file=sys.stderr)
    if args.maneuver_figure:
        if save_maneuver_figure(rows, args.maneuver_figure):
            print(f"wrote {args.maneuver_figure}", file=sys.stderr)
        else:
            print("note: no --maneuver-figure: no row flew the maneuver scenario", file=sys.stderr)
    return 0


def _window_options(p, orbits_help: str) -> None:
    p.add_argument("--orbits", type=positive_float, default=None, help=orbits_help)
    p.add_argument("--transient-orbits", type=non_negative_float, default=1.0,
                   help="initial window excluded from the angle and yaw-estimate metrics, orbits; "
                        "the episode must be longer")


def _trust_pickles_option(parser) -> None:
    parser.add_argument("--trust-pickles", action="store_true",
                        help="load an agent directory that has only pickled files (model.zip, vecnormalize.pkl): "
                             "unpickling runs any code in them; only for files you trust (docs/agent-files.md)")


def register(sub) -> None:
    """Add ``list``, ``simulate``, ``evaluate``, ``reproduce-paper`` and ``benchmark``."""
    controllers = ", ".join(CONTROLLERS)
    ls = sub.add_parser("list", help="the registered controllers, scenarios and shipped agents",
                        description="The names the other commands accept, with what they are.")
    ls.set_defaults(func=_list)

    sim = sub.add_parser("simulate", help="simulate one episode (open loop or with a controller) and summarise",
                         description="Simulate one episode and print why it stopped, the max |angle| per "
                                     "axis (rad; on the maneuver task also the max |tracking error|), the "
                                     "final wheel momenta and the return.")
    sim.add_argument("--env", default=None,
                     help=f"environment id (default: the policy's, else {ENV_ID})")
    sim.add_argument("--policy", default=_OPEN_LOOP,
                     help=f"'{_OPEN_LOOP}' (zero action, open loop), a controller ({controllers}), "
                          "a shipped agent or a model directory")
    sim.add_argument("--orbits", type=positive_float, default=1.0, help="episode length, orbits")
    sim.add_argument("--seed", type=non_negative_int, default=0, help="reset seed")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    _trust_pickles_option(sim)
    sim.set_defaults(func=_simulate)

    ev = sub.add_parser("evaluate", help="evaluate one controller or agent on a named scenario",
                        description="Evaluate a controller (designed from the scenario's nominal satellite) "
                                    "or a learned agent over several seeds; one table row.")
    ev.add_argument("--policy", default="paper",
                    help=f"a controller ({controllers}), a shipped agent or a model directory")
    ev.add_argument("--scenario", choices=sorted(SCENARIOS), default="paper", help="scenario")
    ev.add_argument("--seeds", type=positive_int, default=5, help="episodes: seeds 0..N-1")
    _window_options(ev, "episode length, orbits (default: the scenario's)")
    ev.add_argument("--json", metavar="PATH", type=output_file, default=None,
                    help="write the summary and episodes as JSON")
    _trust_pickles_option(ev)
    ev.set_defaults(func=_evaluate)

    rp = sub.add_parser("reproduce-paper", help="the paper's stages 1-4 side by side with its results",
                        description="Every registered controller on the paper scenario, one shared "
                                    "simulation, beside what the paper reports.")
    rp.add_argument("--orbits", type=positive_float, default=100.0, help="episode length, orbits")
    rp.add_argument("--transient-orbits", type=non_negative_float, default=1.0,
                    help="initial window excluded from the angle and yaw-estimate metrics, orbits")
    rp.add_argument("--seeds", type=positive_int, default=5, help="episodes per controller: seeds 0..N-1")
    rp.add_argument("--json", metavar="PATH", type=output_file, default=None, help="write the rows as JSON")
    rp.add_argument("--figures", metavar="DIR", type=output_dir, default=None,
                    help="write PNG figures (paper Figs. 4-7 analogues); needs the plot extra")
    rp.set_defaults(func=_reproduce)

    bm = sub.add_parser("benchmark", help="every controller and shipped agent in one table per scenario",
                        description="Every registered controller and shipped agent on the benchmark "
                                    "scenarios, same seeds, one table per scenario.")
    bm.add_argument("--scenario", nargs="+", default=list(BENCHMARK_SCENARIOS), choices=sorted(SCENARIOS),
                    help="scenarios")
    bm.add_argument("--seeds", type=positive_int, default=5, help="episodes per row: seeds 0..N-1")
    _window_options(bm, "episode length, orbits (default: the scenario's)")
    bm.add_argument("--controllers", type=comma_list, default=None,
                    help=f"comma-separated controllers (default: all: {controllers}; '' for none)")
    bm.add_argument("--agents", type=comma_list, default=None,
                    help="comma-separated shipped agents or model/run directories (default: every shipped "
                         "agent; '' for none)")
    bm.add_argument("--train", action="store_true",
                    help="retrain every included shipped agent with its recorded arguments instead of loading it")
    bm.add_argument("--train-timesteps", type=positive_int, default=200_000, help="budget per agent with --train")
    bm.add_argument("--train-dir", default="runs/benchmark", help="where --train puts its runs")
    bm.add_argument("--overwrite", action="store_true",
                    help="with --train: replace runs already in --train-dir (only a directory holding a "
                         "training run is ever deleted)")
    bm.add_argument("--workers", type=positive_int, default=None,
                    help="parallel processes (default: one per scenario, at most the CPU count)")
    bm.add_argument("--ray-address", default=None,
                    help="run the scenarios as Ray tasks on this cluster ('auto', 'ray://host:port', or "
                         "'local'); needs the distributed extra")
    bm.add_argument("--json", metavar="PATH", type=output_file, default=None, help="write the rows as JSON")
    _trust_pickles_option(bm)
    bm.add_argument("--figure", metavar="PATH", type=output_file, default=None,
                    help="write a PNG of every row's worst-axis max, one panel per scenario (log scale, "
                         "yaw-blind floors drawn); needs the plot extra")
    bm.add_argument("--maneuver-figure", metavar="PATH", type=output_file, default=None,
                    help="write a PNG of desired against true angles of seed 0's plan on the maneuver "
                         "scenario; needs the plot extra")
    bm.set_defaults(func=_benchmark)
