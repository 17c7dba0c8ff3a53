"""Cost of one ``act()`` call of the paper's controllers, printed as a table.

``python benchmarks/controller_throughput.py [--calls N]``

For each controller (stages 1-4 and the LQG reference) and batch size ``n`` (1 and 20
satellites), the median over five repeats of the wall time of ``N`` calls
of ``act()`` on a fixed stream of plausible observations (roll/pitch noise
of the earth sensor's size, wheel momenta near the bias, the orbit phase
advancing), after a warm-up that includes any compilation.  Prints
microseconds per call and satellite-steps per second.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from baselines.lqg import LQGBaseline
from baselines.paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline
from sat_attitude_env.observation import ObservationLayout


def stage_policies() -> list:
    """The four stages' controllers and the LQG reference on the full-state layout."""
    names = ObservationLayout(full_state=True).names()
    return [FullStateBaseline(observation_names=names), PaperBaseline(observation_names=names),
            SteadyStateYawBaseline(observation_names=names),
            SteadyStateYawBaseline(raised=True, observation_names=names,
                                   name="SteadyStateYawBaseline(raised)"),
            LQGBaseline(observation_names=names)]


def observations(n: int, count: int, seed: int = 0) -> np.ndarray:
    """``(count, n, 8)`` full-state observations (rad, N m s, orbit phase)."""
    rng = np.random.default_rng(seed)
    obs = np.empty((count, n, 8))
    u = 1.1e-3 * np.arange(count)[:, None] + rng.uniform(0, 2 * np.pi, n)
    obs[:, :, 0:2] = rng.normal(0.0, 1e-3, (count, n, 2))
    obs[:, :, 2:4] = rng.normal(0.0, 0.02, (count, n, 2))
    obs[:, :, 4] = 12.0 + rng.normal(0.0, 0.02, (count, n))
    obs[:, :, 5], obs[:, :, 6] = np.cos(u), np.sin(u)
    obs[:, :, 7] = rng.normal(0.0, 1e-3, (count, n))
    return obs


def time_act(policy, n: int, calls: int, repeats: int = 5) -> float:
    """Median seconds per ``act()`` call."""
    obs = observations(n, calls)
    policy.reset(num_envs=n)
    for k in range(min(calls, 50)):  # warm-up (and compilation, if any)
        policy.act(obs[k])
    times = []
    for _ in range(repeats):
        policy.reset(num_envs=n)
        start = time.perf_counter()
        for k in range(calls):
            policy.act(obs[k])
        times.append((time.perf_counter() - start) / calls)
    return float(np.median(times))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="act() calls per repeat (default 2000)")
    args = parser.parse_args(argv)
    if args.calls < 1:
        parser.error(f"--calls={args.calls}: must be >= 1")
    print("| controller | n | act() (us/call) | satellite-steps/s |")
    print("|---|---|---|---|")
    for policy in stage_policies():
        for n in (1, 20):
            t = time_act(policy, n, args.calls)
            print(f"| {policy.name} | {n} | {t * 1e6:.1f} | {n / t:,.0f} |", flush=True)


if __name__ == "__main__":
    main()
