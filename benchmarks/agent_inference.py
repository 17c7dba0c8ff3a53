"""Cost of one ``AgentPolicy.act`` call per shipped agent, microseconds, and
how far the compiled actor is from ``predict()``.

    python benchmarks/agent_inference.py [--n 5] [--calls 20000]

For each shipped agent: the mean cost per call over ``--calls`` calls
with ``--n`` satellites (the evaluator calls ``act`` every 1-s control
period; a stand-alone agent decides every ``decision_period`` calls), and
separately the cost of a decision call and of a holding call, through
Stable-Baselines3's ``predict()`` (``direct_actor=False``, float32 torch,
one thread) and through the compiled float64 actor (:mod:`agents.inference`,
the default).  ``max diff``: the largest |compiled - predict| over the
decisions of the timed calls, in agent action units (actions in [-1, 1]),
both paths fed the same observations.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from agents.policy import load_policy, pretrained_names


def _time_calls(policy, obs: np.ndarray, calls: int) -> tuple:
    policy.reset(num_envs=obs.shape[1])
    period = policy.spec.decision_period
    decide, hold, actions = [], [], []
    clock = time.perf_counter
    for k in range(calls):
        t0 = clock()
        policy.act(obs[k % len(obs)])
        dt = clock() - t0
        (decide if k % period == 0 else hold).append(dt)
        if k % period == 0:
            actions.append(policy._agent_action.copy())  # the agent's own, before any base controller
    total = sum(decide) + sum(hold)
    return {"per_call_us": 1e6 * total / calls, "decision_us": 1e6 * float(np.mean(decide)),
            "hold_us": 1e6 * float(np.mean(hold)) if hold else float("nan")}, np.array(actions)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=5, help="satellites per act() call")
    parser.add_argument("--calls", type=int, default=20000, help="act() calls timed per agent and path")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    print(f"AgentPolicy.act, n = {args.n}, {args.calls} calls, one torch thread (us per call)")
    names = pretrained_names()
    width = max([len(name) for name in names] + [5]) + 2
    print(f"{'agent':<{width}}{'path':<10}{'mean':>9}{'decision':>11}{'hold':>9}{'max diff':>11}")
    for name in names:
        compiled = load_policy(name)
        slow = type(compiled)(compiled.model, compiled.spec, compiled.env_id, compiled.env_obs_dim,
                              obs_mean=compiled._mean, obs_var=None if compiled._std is None else compiled._std**2,
                              clip_obs=compiled._clip, epsilon=0.0, name=name,
                              observation_names=compiled.observation_names, direct_actor=False,
                              control_period=compiled.control_period)
        # Observations near the operating point (angles ~1e-3 rad, rates ~1e-6 rad/s, momenta ~1 N m s).
        obs = (rng.standard_normal((64, args.n, compiled.env_obs_dim)) * 1e-3).astype(np.float32)
        results = {label: _time_calls(p, obs, args.calls) for label, p in (("predict", slow), ("compiled", compiled))}
        diff = float(np.max(np.abs(results["compiled"][1] - results["predict"][1])))
        for label, (r, _) in results.items():
            shown = f"{diff:>11.1e}" if label == "compiled" else ""
            print(f"{name:<{width}}{label:<10}{r['per_call_us']:>9.1f}{r['decision_us']:>11.1f}"
                  f"{r['hold_us']:>9.2f}{shown}")


if __name__ == "__main__":
    main()
