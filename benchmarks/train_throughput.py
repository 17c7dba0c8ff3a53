"""Training throughput: environment steps per second of PPO, beside the raw
environment's, on this machine.

    python benchmarks/train_throughput.py [--n-envs 16] [--timesteps 32768] [--threads 1] [--json]

Three figures, all with ``--n-envs`` satellites in one batched simulation:

* ``raw_env``: the bare :class:`~sat_attitude_env.EarthPointingVectorEnv`
  (zero actions, 1-s control period);
* ``ppo_decisions``: PPO (the shipped ``agents/hyperparams/ppo.yml``,
  collection and updates) in agent decisions per second;
* ``ppo_env_steps``: the same in 1-s environment steps per second (each
  decision holds its action for ``decision_period`` simulated seconds).

Run it with ``--threads 2`` to use both cores of a 2-core machine; the
shipped training runs used one thread each.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time



def raw_env_steps_per_s(n_envs: int, steps: int) -> float:
    from sat_attitude_env import EarthPointingVectorEnv

    from env_throughput import vector_steps_per_s

    return vector_steps_per_s(EarthPointingVectorEnv(n_envs, autoreset_mode="SameStep"), n_envs, steps)


def ppo_decisions_per_s(n_envs: int, timesteps: int) -> tuple:
    from agents.train import TrainArgs, load_hyperparams, train

    hp = load_hyperparams("ppo", "sat_attitude_env/EarthPointing-v0")
    with tempfile.TemporaryDirectory() as out:
        args = TrainArgs(algo="ppo", timesteps=timesteps, n_envs=n_envs, out=out, overwrite=True,
                         eval_freq=0, checkpoint_freq=10**12, progress_bar=False)
        start = time.perf_counter()
        model = train(args)
        wall = time.perf_counter() - start
    return model.num_timesteps / wall, int(hp["agent"].get("decision_period", 1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--timesteps", type=int, default=32768, help="PPO decisions to time")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    raw = raw_env_steps_per_s(args.n_envs, 2000)
    decisions, period = ppo_decisions_per_s(args.n_envs, args.timesteps)
    result = {"n_envs": args.n_envs, "torch_threads": args.threads,
              "raw_env_steps_per_s": round(raw), "ppo_decisions_per_s": round(decisions),
              "decision_period_s": period, "ppo_env_steps_per_s": round(decisions * period)}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k:>22}: {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
