"""Environment throughput, measured in one run on this machine.

    python benchmarks/env_throughput.py [--quick] [--json PATH]

Prints a Markdown table: single-environment steps/s next to Gymnasium's
``Pendulum-v1`` and ``CartPole-v1`` (all unwrapped, fixed zero/valid
actions, autoreset by hand); the native vectorised environment's env-steps/s
at n = 1, 64, 1024, 4096 next to ``SyncVectorEnv`` of the single
environment at n = 64; and the peak resident memory of a process holding the
vectorised environment at n = 4096 while stepping it.

Each figure is the best of several timed repeats, interleaved between the
environments compared, so a busy machine penalises them alike.  Targets (the
project's): a single step at most 3x the cost of a ``Pendulum-v1`` step; at
least 1,000,000 env-steps/s at n = 4096 on one core.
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

import sat_attitude_env

# One core: numpy must not spread the batched arithmetic over threads.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def single_env_rate(env_id: str, steps: int) -> float:
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    space = env.action_space
    action = np.zeros(space.shape, dtype=space.dtype) if hasattr(space, "shape") and space.shape else 0
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def vector_steps_per_s(env, n: int, steps: int) -> float:
    """Env-steps/s of a batched ``env`` of ``n`` satellites, zero actions."""
    env.reset(seed=0)
    action = np.zeros((n, 6), dtype=np.float32)
    env.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    return n * steps / (time.perf_counter() - start)


def vector_rate(n: int, steps: int) -> float:
    env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
    return vector_steps_per_s(env, n, steps)


def sync_rate(n: int, steps: int) -> float:
    env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=n, vectorization_mode="sync")
    return vector_steps_per_s(env, n, steps)


def best(fn, *args, repeats: int) -> float:
    return max(fn(*args) for _ in range(repeats))


_PEAK = ("import re\n"
         "print(int(re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()).group(1)))\n")


def peak_memory_mb(n: int, steps: int):
    """Peak RSS (VmHWM, which exec resets, unlike ru_maxrss) of a fresh
    process that builds and steps the vector env, and of one that only
    imports the packages."""
    code = (
        "import numpy as np, gymnasium as gym, sat_attitude_env\n"
        f"env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs={n}, vectorization_mode='vector_entry_point')\n"
        "env.reset(seed=0)\n"
        f"a = np.zeros(({n}, 6), dtype=np.float32)\n"
        f"for _ in range({steps}): env.step(a)\n"
    )
    base = "import numpy, gymnasium, sat_attitude_env\n"

    def run(c):
        out = subprocess.run([sys.executable, "-c", c + _PEAK], capture_output=True, text=True, check=True)
        return int(out.stdout.split()[-1]) / 1024

    return run(code), run(base)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats (a smoke run)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    repeats = 2 if args.quick else 5
    single_steps = 2000 if args.quick else 20000

    rates = {}
    for _ in range(repeats):  # interleaved repeats
        for env_id in ("Pendulum-v1", "CartPole-v1", sat_attitude_env.ENV_ID):
            rates[env_id] = max(rates.get(env_id, 0.0), single_env_rate(env_id, single_steps))
    vec = {}
    for n in (1, 64, 1024, 4096):
        steps = max(20, (20000 if not args.quick else 2000) // n)
        vec[n] = best(vector_rate, n, steps, repeats=repeats)
    sync64 = best(sync_rate, 64, 20 if args.quick else 200, repeats=repeats)
    peak, base = peak_memory_mb(4096, 50)

    ours = rates[sat_attitude_env.ENV_ID]
    ratio = rates["Pendulum-v1"] / ours
    print("### Single environment (steps/s, unwrapped, one core)\n")
    print("| environment | steps/s | cost relative to Pendulum-v1 |")
    print("|---|---:|---:|")
    for env_id, rate in rates.items():
        print(f"| {env_id} | {rate:,.0f} | {rates['Pendulum-v1'] / rate:.2f}x |")
    print(f"\nTarget: at most 3x Pendulum-v1's cost per step: {'met' if ratio <= 3 else 'MISSED'} ({ratio:.2f}x).\n")
    print("### Vectorised environment (env-steps/s, one core)\n")
    print("| n | EarthPointingVectorEnv | SyncVectorEnv of EarthPointingEnv |")
    print("|---:|---:|---:|")
    for n, rate in vec.items():
        print(f"| {n} | {rate:,.0f} | {f'{sync64:,.0f}' if n == 64 else ''} |")
    target = vec[4096] >= 1e6
    print(f"\nTarget: at least 1,000,000 env-steps/s at n = 4096: {'met' if target else 'MISSED'}"
          f" ({vec[4096]:,.0f}; aim 3,000,000).\n")
    print(f"Peak resident memory stepping n = 4096: {peak:,.0f} MB "
          f"(of which {base:,.0f} MB is Python + numpy + gymnasium imported, nothing built).")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"single_steps_per_s": rates, "vector_env_steps_per_s": vec,
                       "sync_vector_env_steps_per_s_n64": sync64, "peak_rss_mb_n4096": peak,
                       "baseline_rss_mb": base, "pendulum_cost_ratio": ratio}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
