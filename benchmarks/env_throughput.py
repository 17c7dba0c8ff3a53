"""Environment throughput, measured in one run on this machine.

    python benchmarks/env_throughput.py [--quick] [--json PATH]

Prints Markdown tables:

* single-environment steps/s next to Gymnasium's ``Pendulum-v1`` and
  ``CartPole-v1`` (all unwrapped, fixed zero/valid actions, autoreset by
  hand), with the full ``info`` and with ``info_keys=()``;
* the native vectorised environment's env-steps/s at n = 1, 64, 1024, 4096
  next to ``SyncVectorEnv`` of the single environment at n = 64, and with
  the IGRF field at n = 4096 (the IGRF rows need the igrf extra);
* closed-loop evaluation: the paper's controller (stage 2) on 20 satellites
  batched, and the four stages side by side on 5 seeds each (what
  ``reproduce-paper`` runs), through the evaluator, in satellite-steps/s;
* cold start: a fresh process's import and first step with an empty
  compilation cache and with a warm one;
* the peak resident memory of a process stepping the vectorised
  environment at n = 4096.

Each rate is the best of several timed repeats, interleaved between the
environments compared, so a busy machine penalises them alike.  Targets (the
project's): a single step at most the cost of a ``Pendulum-v1`` step (aim
half); at least 3,000,000 env-steps/s at n = 4096 on one core (aim
5,000,000), and at n = 1 no slower than the single environment; closed-loop
evaluation at least 3x ``Pendulum-v1``'s steps/s in satellite-steps/s.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

import sat_attitude_env

# The IGRF rows need the igrf extra (ppigrf).
IGRF = importlib.util.find_spec("ppigrf") is not None

# One core: numpy must not spread the batched arithmetic over threads.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def single_env_rate(env_id: str, steps: int, **kwargs) -> float:
    env = gym.make(env_id, **kwargs).unwrapped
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


def vector_rate(n: int, steps: int, **kwargs) -> float:
    env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    return vector_steps_per_s(env, n, steps)


def sync_rate(n: int, steps: int) -> float:
    env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=n, vectorization_mode="sync")
    return vector_steps_per_s(env, n, steps)


def best(fn, *args, repeats: int, **kwargs) -> float:
    return max(fn(*args, **kwargs) for _ in range(repeats))


def closed_loop_rate(policies: int, seeds: int, orbits: float) -> float:
    """Satellite-steps/s of the evaluator running ``policies`` copies of the
    stage-2 controller (:class:`~baselines.paper.PaperBaseline`, or the four
    stages when ``policies`` is 4) on ``seeds`` seeds each, ``orbits`` long."""
    from baselines import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline
    from sat_attitude_env.evaluation import evaluate_many

    if policies == 4:
        ctrl = [FullStateBaseline(), PaperBaseline(), SteadyStateYawBaseline(),
                SteadyStateYawBaseline(raised=True)]
    else:
        ctrl = [PaperBaseline() for _ in range(policies)]
    start = time.perf_counter()
    rows = evaluate_many(ctrl, "paper", seeds=range(seeds), orbits=orbits, transient_orbits=orbits / 2)
    wall = time.perf_counter() - start
    return sum(r.steps for group in rows for r in group) / wall


_FIRST_STEP = ("import time\n"
               "t0 = time.perf_counter()\n"
               "import numpy as np, gymnasium as gym, sat_attitude_env\n"
               "t1 = time.perf_counter()\n"
               "env = gym.make(sat_attitude_env.ENV_ID)\n"
               "env.reset(seed=0)\n"
               "env.step(np.zeros(6, dtype=np.float32))\n"
               "t2 = time.perf_counter()\n"
               "print(t1 - t0, t2 - t1)\n")


def cold_start() -> dict:
    """Import and first-step wall clock (s) of fresh processes: with an
    empty Numba cache (everything compiled), then with the cache it left."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = {}
        for label in ("empty_cache", "warm_cache"):
            run = subprocess.run([sys.executable, "-c", _FIRST_STEP], capture_output=True, text=True,
                                 check=True, env=env)
            imported, first = (float(v) for v in run.stdout.split())
            out[label] = {"import_s": imported, "first_step_s": first}
    return out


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

    cases = {"Pendulum-v1": ("Pendulum-v1", {}), "CartPole-v1": ("CartPole-v1", {}),
             sat_attitude_env.ENV_ID: (sat_attitude_env.ENV_ID, {}),
             f"{sat_attitude_env.ENV_ID}, info_keys=()": (sat_attitude_env.ENV_ID, {"info_keys": ()})}
    if IGRF:
        cases[f"{sat_attitude_env.ENV_ID}, magnetic_field='igrf'"] = (sat_attitude_env.ENV_ID,
                                                                     {"magnetic_field": "igrf"})
    rates = {}
    for _ in range(repeats):  # interleaved repeats
        for label, (env_id, kwargs) in cases.items():
            rates[label] = max(rates.get(label, 0.0), single_env_rate(env_id, single_steps, **kwargs))
    vec = {}
    for n in (1, 64, 1024, 4096):
        steps = max(20, (20000 if not args.quick else 2000) // n)
        vec[n] = best(vector_rate, n, steps, repeats=repeats)
    sync64 = best(sync_rate, 64, 20 if args.quick else 200, repeats=repeats)
    igrf4096 = best(vector_rate, 4096, 20, repeats=repeats, magnetic_field="igrf") if IGRF else None
    orbits = 0.2 if args.quick else 1.0
    closed = {"stage 2, 20 satellites": best(closed_loop_rate, 1, 20, orbits, repeats=min(repeats, 3)),
              "stages 1-4 x 5 seeds": best(closed_loop_rate, 4, 5, orbits, repeats=min(repeats, 3))}
    cold = cold_start()
    peak, base = peak_memory_mb(4096, 50)

    pendulum = rates["Pendulum-v1"]
    ours = rates[sat_attitude_env.ENV_ID]
    ratio = pendulum / ours
    print("### Single environment (steps/s, unwrapped, one core)\n")
    print("| environment | steps/s | cost relative to Pendulum-v1 |")
    print("|---|---:|---:|")
    for label, rate in rates.items():
        print(f"| {label} | {rate:,.0f} | {pendulum / rate:.2f}x |")
    verdict = "met" if ratio <= 1.0 else "MISSED"
    print(f"\nTarget: at most Pendulum-v1's cost per step: {verdict} ({ratio:.2f}x; aim 0.5x).\n")
    print("### Vectorised environment (env-steps/s, one core)\n")
    print("| n | EarthPointingVectorEnv | SyncVectorEnv of EarthPointingEnv |")
    print("|---:|---:|---:|")
    for n, rate in vec.items():
        print(f"| {n} | {rate:,.0f} | {f'{sync64:,.0f}' if n == 64 else ''} |")
    if igrf4096 is not None:
        print(f"| 4096, magnetic_field='igrf' | {igrf4096:,.0f} | |")
    target = vec[4096] >= 3e6
    print(f"\nTarget: at least 3,000,000 env-steps/s at n = 4096: {'met' if target else 'MISSED'}"
          f" ({vec[4096]:,.0f}; aim 5,000,000).  At n = 1 no slower than the single environment: "
          f"{'met' if vec[1] >= ours else 'MISSED'} ({vec[1]:,.0f} vs {ours:,.0f}).\n")
    print("### Closed-loop evaluation (satellite-steps/s through the evaluator, one core)\n")
    print("| run | satellite-steps/s | relative to Pendulum-v1 steps/s |")
    print("|---|---:|---:|")
    for label, rate in closed.items():
        print(f"| {label} | {rate:,.0f} | {rate / pendulum:.2f}x |")
    worst = min(closed.values()) / pendulum
    print(f"\nTarget: at least 3x Pendulum-v1's steps/s: {'met' if worst >= 3 else 'MISSED'} ({worst:.2f}x).\n")
    print("### Cold start (fresh process, wall clock)\n")
    print("| compilation cache | import (s) | first reset + step (s) |")
    print("|---|---:|---:|")
    for label, t in cold.items():
        print(f"| {label.replace('_', ' ')} | {t['import_s']:.2f} | {t['first_step_s']:.2f} |")
    print(f"\nPeak resident memory stepping n = 4096: {peak:,.0f} MB "
          f"(of which {base:,.0f} MB is Python + numpy + gymnasium + numba imported, nothing built).")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"single_steps_per_s": rates, "vector_env_steps_per_s": vec,
                       "sync_vector_env_steps_per_s_n64": sync64, "igrf_vector_env_steps_per_s_n4096": igrf4096,
                       "closed_loop_sat_steps_per_s": closed,
                       "cold_start_s": cold, "peak_rss_mb_n4096": peak,
                       "baseline_rss_mb": base, "pendulum_cost_ratio": ratio}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
