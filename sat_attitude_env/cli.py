"""The ``sat-attitude`` command line.

Subcommands live with the code they drive: this module defines
``simulate`` and collects the others from ``baselines.cli`` and
``agents.cli``, each of which exposes ``register(subparsers)``.  A package
whose optional dependencies are missing still registers its commands; they
fail with a message naming the extra to install.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time

import numpy as np

__all__ = ["main"]

_PLUGINS = ("baselines.cli", "agents.cli")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (argparse names the flag on error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _finite_float(text: str, low: float, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value < float("inf") and (value > low if strict else value >= low)):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite and {'>' if strict else '>='} {low:g}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _finite_float(text, 0.0, strict=True)


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _finite_float(text, 0.0, strict=False)


def _simulate(args) -> int:
    import gymnasium as gym

    import sat_attitude_env  # noqa: F401  (registers the ids)

    env = gym.make(args.env, episode_orbits=args.orbits)
    obs, info = env.reset(seed=args.seed)
    action = np.zeros(6, dtype=np.float32)
    angles, steps, ret, start = [], 0, 0.0, time.perf_counter()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(action)
        angles.append(info["attitude"])
        ret += reward
        steps += 1
    wall = time.perf_counter() - start
    angles = np.array(angles)
    summary = {
        "env": args.env,
        "policy": "zero action (open loop)",
        "seed": args.seed,
        "steps": steps,
        "simulated_time_s": float(info["time"]),
        "terminated": bool(terminated),
        "max_abs_deg": dict(zip(("yaw", "roll", "pitch"), np.degrees(np.abs(angles).max(0)).round(4).tolist())),
        "final_wheel_momentum_Nms": np.round(info["wheel_momentum"], 4).tolist(),
        "return": round(ret, 3),
        "wall_clock_s": round(wall, 2),
        "steps_per_s": round(steps / wall),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            print(f"{key:>26}: {value}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sat-attitude",
        description="Earth-pointing satellite attitude control without a yaw sensor.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate the default environment open loop and summarise")
    sim.add_argument("--env", default="sat_attitude_env/EarthPointing-v0")
    sim.add_argument("--orbits", type=positive_float, default=1.0)
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.set_defaults(func=_simulate)
    for name in _PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
