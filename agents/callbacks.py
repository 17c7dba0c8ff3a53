"""What training does at rollout boundaries: evaluate, checkpoint, stop.

Stable-Baselines3 calls :class:`TrainingCallback` at the start of every
rollout (after the previous update), the one instant at which the model,
optimiser, environment and random generators form a state a resumed run
can continue exactly.  Evaluations, checkpoints and a requested stop
(Ctrl-C, see :mod:`agents.train`) all happen there.

Evaluation during training runs the project's one evaluator
(:func:`sat_attitude_env.evaluation.evaluate_many`) on the current model
as an :class:`agents.policy.AgentPolicy`: ``eval_episodes`` satellites of
the ``paper`` scenario (the environment's default physics, disturbances
and noise, not the training overrides) with seeds ``eval_seed + i``,
``eval_orbits`` long, deterministic actions, the current normalisation
statistics frozen.  Score = mean over episodes of the worst-axis
max |angle| after the transient window + the number of terminations
(averaged over ``eval_scenarios`` when more than ``paper`` is asked for);
the lowest score's model is kept in ``best/``.
"""

from __future__ import annotations

import json

from sat_attitude_env import FULL_STATE_ENV_ID
from sat_attitude_env.evaluation import evaluate_many

from .policy import policy_for_model

__all__ = ["evaluate_model", "make_callback", "record_evaluation"]


def evaluate_model(model, spec, env_id: str, episodes: int, orbits: float, seed: int,
                   transient_orbits: float, scenarios=("paper",)) -> dict:
    """Score ``model`` (see the module docstring) on each of ``scenarios``;
    returns the first scenario's ``{"mean_return", "max_abs_angle_rad":
    {axis: max over episodes}, "worst_axis_max_rad": [per episode],
    "terminations", "score"}`` and, under ``"scenarios"``, that dict for
    every scenario.  ``score`` is the mean of the scenarios' scores."""
    # The evaluator scores the environment's own reward and angles (never
    # the training-only reward_scales shaping).
    per = {}
    for name in scenarios:
        policy = policy_for_model(model, spec, env_id, name="eval")
        rows = evaluate_many([policy], name, seeds=range(seed, seed + episodes), orbits=orbits,
                             transient_orbits=transient_orbits, full_state=env_id == FULL_STATE_ENV_ID)[0]
        worst = {axis: max(r.max_abs_rad[axis] for r in rows) for axis in ("yaw", "roll", "pitch")}
        terminations = sum(bool(r.terminated) for r in rows)
        per_episode = [float(max(r.max_abs_rad.values())) for r in rows]
        score = sum(per_episode) / len(rows) + terminations
        per[name] = {"mean_return": sum(r.ret for r in rows) / len(rows), "max_abs_angle_rad": worst,
                     "worst_axis_max_rad": per_episode, "terminations": int(terminations), "score": float(score)}
    first = dict(per[scenarios[0]])
    first["score"] = float(sum(r["score"] for r in per.values()) / len(per))
    if len(per) > 1:
        first["scenarios"] = per
    return first


def make_callback(run):
    """The SB3 callback driving ``run``'s (an :class:`agents.train.Run`)
    evaluations, checkpoints and stops."""
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        stopping = False

        def _on_rollout_start(self) -> None:
            t = self.model.num_timesteps
            args = run.args
            freeze = run.hp.get("actor_freeze_timesteps") or 0
            if freeze:
                # Critic warm-up after an imitation warm start (agents.imitation).
                from .imitation import set_actor_trainable

                set_actor_trainable(self.model, t >= freeze)
            if args.eval_freq and t - run.progress["last_eval"] >= args.eval_freq:
                self._evaluate()
            if run.stop_requested or t - run.progress["last_checkpoint"] >= args.checkpoint_freq:
                if run.progress.get("checkpoint_timesteps") != t:
                    run.checkpoint(self.model)
            # Stopped here, the run resumes from the checkpoint just taken.
            self.stopping = run.stop_requested

        def _on_step(self) -> bool:
            stop = run.args.stop_after
            return not (self.stopping or (stop is not None and self.model.num_timesteps >= stop))

        def _evaluate(self) -> None:
            result = record_evaluation(run, self.model)
            for axis, value in result["max_abs_angle_rad"].items():
                self.logger.record(f"eval/max_abs_{axis}", value)
            self.logger.record("eval/mean_return", result["mean_return"])
            self.logger.record("eval/terminations", result["terminations"])
            run.progress["last_eval"] = result["timesteps"]

    return TrainingCallback()


def record_evaluation(run, model, **extra) -> dict:
    """Evaluate ``model`` for ``run`` (its ``eval_*`` arguments), append the
    result (with ``extra``, e.g. an imitation round) to ``eval.jsonl``, and
    keep the model in ``best/`` when it scores lowest so far."""
    args = run.args
    result = {"timesteps": int(model.num_timesteps), **extra,
              **evaluate_model(model, run.spec, args.env, args.eval_episodes, args.eval_orbits,
                               args.eval_seed, run.eval_transient_orbits, tuple(args.eval_scenarios)),
              "wall_clock_s": run.elapsed()}
    with open(run.dir / "eval.jsonl", "a") as f:
        f.write(json.dumps(result) + "\n")
    best = run.progress.get("best_score")
    if best is None or result["score"] < best:
        run.progress["best_score"] = result["score"]
        run.progress["best_timesteps"] = result["timesteps"]
        run.save_model(model, "best")
    return result
