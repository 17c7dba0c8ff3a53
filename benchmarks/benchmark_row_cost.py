"""What each row of ``sat-attitude benchmark`` costs, in CPU seconds.

    python benchmarks/benchmark_row_cost.py [--scenario paper] [--orbits 0.5] [--no-agents]

For one scenario and the benchmark's 5 seeds, the CPU time
(``time.process_time``: what a shared machine slows least) of the
evaluator flying a zero-action row (the simulation and the bookkeeping),
then of each registered controller and each shipped agent flown beside it,
less the zero row: the row's own cost.  Each figure is scaled to the
scenario's full episode (one day on most), which is what the benchmark
pays per scenario.  Agents also show their load time.  Each run is
preceded by a short one, so that compilation is not counted.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from baselines.registry import CONTROLLERS, controllers_for, flies_on
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.scenarios import get_scenario


class ZeroAction:
    """The cheapest row: zero action, no yaw estimate."""

    name = "zero"

    def reset(self, seed=None, num_envs=1):
        self._action = np.zeros((num_envs, 6), dtype=np.float32)

    def act(self, observation):
        return self._action


def cpu_seconds(policies, scenario: str, orbits: float) -> float:
    """CPU time of one benchmark-like run (5 seeds, traces every 30 steps)."""
    kwargs = dict(seeds=range(5), record_every=30, transient_orbits=0.0,
                  full_state=get_scenario(scenario).env_id is None)
    try:
        evaluate_many(policies, scenario, orbits=min(orbits, 0.02), **kwargs)
    except ValueError:  # too short for the scenario (a maneuver plan): warm up on the full run
        evaluate_many(policies, scenario, orbits=orbits, **kwargs)
    start = time.process_time()
    evaluate_many(policies, scenario, orbits=orbits, **kwargs)
    return time.process_time() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--orbits", type=float, default=0.5, help="episode measured (scaled to the scenario's)")
    parser.add_argument("--no-agents", dest="agents", action="store_false")
    args = parser.parse_args(argv)
    sc = get_scenario(args.scenario)
    scale = sc.config().episode_steps / sc.config(args.orbits).episode_steps
    base = cpu_seconds([ZeroAction()], sc.name, args.orbits)
    print(f"scenario {sc.name}, 5 seeds, CPU seconds per full episode ({sc.config().episode_orbits:.3g} orbits)")
    print("| row | load (s) | flight (s) |\n|---|---|---|")
    print(f"| simulation + evaluator, zero-action row | - | {base * scale:.1f} |")
    second = cpu_seconds([ZeroAction(), ZeroAction()], sc.name, args.orbits) - base
    print(f"| each further zero-action row | - | {second * scale:.1f} |", flush=True)
    for name in (n for n in CONTROLLERS if flies_on(CONTROLLERS[n].env_id, sc)):
        start = time.process_time()
        (policy,) = controllers_for(sc, [name])
        load = time.process_time() - start
        own = cpu_seconds([ZeroAction(), policy], sc.name, args.orbits) - base
        print(f"| controller {name} | {load:.2f} | {own * scale:.1f} |", flush=True)
    if args.agents:
        from agents.policy import load_policy, pretrained_names

        for name in pretrained_names():
            start = time.process_time()
            policy = load_policy(name, name=name)
            load = time.process_time() - start
            if flies_on(policy.env_id, sc):
                own = cpu_seconds([ZeroAction(), policy], sc.name, args.orbits) - base
                print(f"| agent {name} | {load:.2f} | {own * scale:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
