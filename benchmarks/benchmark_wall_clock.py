"""The default ``sat-attitude benchmark`` against 6e6 ``Pendulum-v1`` steps,
measured in one run on this machine.

    python benchmarks/benchmark_wall_clock.py [--pendulum-steps N] [--json PATH] [--output PATH] [-- BENCHMARK ARGS]

Times ``Pendulum-v1`` (one unwrapped environment, zero action, reset by hand
at truncation) for ``--pendulum-steps`` steps (default 6e6), then the Quick
start's ``sat-attitude benchmark`` as a fresh process (start-up, imports,
compilation cache reads and the table included), and prints both wall
clocks and their ratio.  The project's target: the ratio at most 1.  On a
shared machine both are slowed alike only roughly, so compare the ratio,
not the seconds, and rerun on an idle machine for the README.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import gymnasium as gym
import numpy as np

PENDULUM_STEPS = 6_000_000


def pendulum_seconds(steps: int) -> float:
    """Wall clock of ``steps`` steps of one unwrapped ``Pendulum-v1``, s."""
    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=0)
    action = np.zeros(1, dtype=np.float32)
    start = time.perf_counter()
    # Pendulum-v1 never terminates; its TimeLimit (stripped here) truncates at 200.
    for i in range(steps):
        env.step(action)
        if i % 200 == 199:
            env.reset()
    return time.perf_counter() - start


def benchmark_seconds(extra: list, output=None) -> float:
    """Wall clock of ``sat-attitude benchmark EXTRA`` in a fresh process, s;
    its tables go to the file ``output`` (default: discarded)."""
    command = [sys.executable, "-m", "sat_attitude_bench.cli", "benchmark", *extra]
    with open(output or os.devnull, "w") as out:
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=out)
        return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pendulum-steps", type=int, default=PENDULUM_STEPS)
    parser.add_argument("--json", default=None, help="write the numbers as JSON")
    parser.add_argument("--output", default=None, help="write the benchmark's tables to this file")
    parser.add_argument("benchmark_args", nargs="*", help="arguments for sat-attitude benchmark (after --)")
    args = parser.parse_args(argv)
    pendulum = pendulum_seconds(args.pendulum_steps)
    print(f"Pendulum-v1: {args.pendulum_steps:,} steps in {pendulum:.1f} s "
          f"({args.pendulum_steps / pendulum:,.0f} steps/s)", flush=True)
    bench = benchmark_seconds(args.benchmark_args, args.output)
    ratio = bench / (pendulum * PENDULUM_STEPS / args.pendulum_steps)
    print(f"sat-attitude benchmark {' '.join(args.benchmark_args)}: {bench:.1f} s")
    print(f"ratio to {PENDULUM_STEPS:.0e} Pendulum-v1 steps: {ratio:.2f} (target <= 1)")
    print(f"(load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"pendulum_steps": args.pendulum_steps, "pendulum_s": pendulum, "benchmark_s": bench,
                       "benchmark_args": args.benchmark_args, "ratio": ratio}, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
