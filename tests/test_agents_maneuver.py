"""Agents on the maneuver task (sat_attitude_env/Maneuver-v0): the SB3
adapter over its vector env, the training reward and privileged truth of the
tracking error, residual agents on ManeuverBaseline, training, loading and
replay through the evaluator."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from agents.policy import load_policy
from agents.residual import RowResetController, make_base_controller
from agents.train import TrainArgs, train
from agents.vec_env import SatVecEnv, agent_sat_vec_env, env_kwargs_for, make_training_env, vector_env_class
from agents.wrappers import AgentSpec, AgentWrapper
from baselines.registry import flies_on, make_controller
from sat_attitude_env import (ENV_ID, MANEUVER_ENV_ID, EarthPointingVectorEnv, ManeuverEnv,
                              ManeuverVectorEnv)
from sat_attitude_env.evaluation import evaluate_many

torch.set_num_threads(1)

# Short plans (2-3 slews of 40-60 s from 20 s) in 0.05-orbit (348 s) episodes.
MANEUVER = {"start": 20.0, "slew_duration": [40.0, 60.0], "dwell": [20.0, 40.0], "slews": [2, 3]}
ENV_KWARGS = {"episode_orbits": 0.05, "maneuver": MANEUVER}
SPEC = {"history": 3, "include_actions": True, "decision_period": 5, "wheel_scale": 0.15, "coil_scale": 0.05,
        "reward_scales": [1e-3, 1e-2, 0.1]}
PRIVILEGED = ["tracking_error", "tracking_rate", "body_rate"]


def test_environment_ids_and_their_vector_envs():
    assert env_kwargs_for(MANEUVER_ENV_ID, {"episode_orbits": 2.0}) == {"episode_orbits": 2.0}
    assert vector_env_class(MANEUVER_ENV_ID) is ManeuverVectorEnv
    assert vector_env_class(ENV_ID) is EarthPointingVectorEnv
    assert SatVecEnv(1, MANEUVER_ENV_ID, **ENV_KWARGS).error_key == "tracking_error"
    assert SatVecEnv(1, ENV_ID).error_key == "attitude"
    with pytest.raises(ValueError, match="not a sat_attitude_env environment"):
        env_kwargs_for("CartPole-v1")
    with pytest.raises(ValueError, match="unknown environment id"):
        SatVecEnv(1, "sat_attitude_env/Nothing-v0")


def test_vec_env_is_the_maneuver_vector_env_with_sb3_conventions():
    """SatVecEnv (hold 1) gives the maneuver vector env's observations,
    rewards and truth, with same-step autoreset, terminal observations,
    truncation flags and is_success as SB3 wants them."""
    env = SatVecEnv(2, MANEUVER_ENV_ID, info_keys=("tracking_error", "phase"), **ENV_KWARGS)
    sim = ManeuverVectorEnv(2, autoreset_mode="SameStep", **ENV_KWARGS)
    env.seed(3)
    obs = env.reset()
    obs_sim, _ = sim.reset(seed=[3, 4])
    np.testing.assert_array_equal(obs, obs_sim)
    assert env.observation_space.shape == (17,)
    rng = np.random.default_rng(0)
    steps = env.config.episode_steps
    slewed = False
    for t in range(steps + 3):
        a = rng.uniform(-0.02, 0.02, (2, 6)).astype(np.float32)
        env.step_async(a)
        obs, reward, dones, infos = env.step_wait()
        obs_sim, reward_sim, term, trunc, info = sim.step(a)
        np.testing.assert_array_equal(obs, obs_sim)
        np.testing.assert_array_equal(reward, reward_sim.astype(np.float32))
        slewed |= bool(np.any(info["phase"] > 0.5))
        if t == steps - 1:
            assert dones.all() and trunc.all()
            for i in range(2):
                np.testing.assert_array_equal(infos[i]["terminal_observation"], info["final_obs"][i])
                np.testing.assert_array_equal(infos[i]["tracking_error"], info["final_info"]["tracking_error"][i])
                assert infos[i]["TimeLimit.truncated"] is True
                assert infos[i]["is_success"] == bool(info["final_info"]["is_success"][i])
        else:
            assert not dones.any()
            np.testing.assert_array_equal(infos[1]["tracking_error"], info["tracking_error"][1])
    assert slewed


@pytest.mark.parametrize("residual", ["", "paper-maneuver"])
def test_training_reward_scores_the_tracking_error_on_both_paths(residual):
    """The batched hold (SatVecEnv) and the RL Zoo path (AgentWrapper on one
    ManeuverEnv) give the same rewards: the mean over the held periods of
    the shaped reward of the tracking error (body against the desired
    frame), not of the attitude against the orbit frame."""
    spec = AgentSpec(**(SPEC | {"residual": residual}))
    batched = agent_sat_vec_env(1, MANEUVER_ENV_ID, ENV_KWARGS, spec, info_keys=("tracking_error",))
    zoo = AgentWrapper(ManeuverEnv(**ENV_KWARGS), spec)
    single = AgentWrapper(ManeuverEnv(**ENV_KWARGS), AgentSpec(**(SPEC | {"residual": residual,
                                                                          "decision_period": 1})))
    batched.seed(5)
    batched.reset()
    zoo.reset(seed=5)
    single.reset(seed=5)
    rng = np.random.default_rng(1)
    scale = spec.action_scale
    differs = False
    for _ in range(int(0.05 * 6959 / 5) + 3):
        a = rng.uniform(-0.2, 0.2, 6).astype(np.float32)
        batched.step_async((a * scale).astype(np.float32)[None])
        _, reward_b, done_b, infos = batched.step_wait()
        _, reward_z, term, trunc, info_z = zoo.step(a)
        np.testing.assert_allclose(reward_b[0], reward_z, rtol=1e-6)
        np.testing.assert_allclose(infos[0]["tracking_error"], info_z["tracking_error"], rtol=0, atol=1e-12)
        # The decision's reward from its periods' truth, one period at a time.
        rewards = []
        for _ in range(spec.decision_period):
            _, r, _, _, info = single.step(a)
            terms = info["reward_terms"]
            effort = terms["wheel_effort"] + terms["coil_effort"]
            assert r == pytest.approx(float(spec.shaped_reward(info["tracking_error"], effort)), rel=1e-12)
            differs |= not np.allclose(spec.shaped_reward(info["attitude"], effort), r, rtol=1e-6)
            rewards.append(r)
            if info.get("is_success") is not None:
                break
        assert reward_z == pytest.approx(np.mean(rewards), rel=1e-9)
        if term or trunc:
            break
    assert bool(done_b[0]) and trunc
    assert differs  # the plan moved the desired frame: the attitude is not the error


def test_privileged_truth_of_the_maneuver_task():
    """An asymmetric critic's columns hold the tracking error and rate of
    the same instant; Earth pointing has no tracking error to give."""
    spec = SPEC | {"privileged": PRIVILEGED}
    venv = make_training_env(MANEUVER_ENV_ID, 2, ENV_KWARGS, spec, None, seed=2)
    obs = venv.reset()
    actor = AgentSpec(**spec).actor_dim(17)
    assert obs.shape == (2, actor + 9)
    zero = np.zeros((2, 6), dtype=np.float32)
    for _ in range(12):
        obs, _, _, _ = venv.step(zero)
    sim = venv.venv.last_info
    np.testing.assert_array_equal(obs[:, actor:actor + 3], sim["tracking_error"].astype(np.float32))
    np.testing.assert_array_equal(obs[:, actor + 3:actor + 6], sim["tracking_rate"].astype(np.float32))
    with pytest.raises(ValueError, match="tracking_error"):
        make_training_env(ENV_ID, 1, {"episode_orbits": 0.02}, SPEC | {"privileged": ["tracking_error"]}, None)


def test_residual_base_controllers_fly_their_own_environment():
    with pytest.raises(ValueError, match="made for sat_attitude_env/Maneuver-v0, not"):
        agent_sat_vec_env(1, ENV_ID, {}, AgentSpec(residual="paper-maneuver"))
    with pytest.raises(ValueError, match=r"for sat_attitude_env/Maneuver-v0: \['paper-maneuver'\]"):
        agent_sat_vec_env(1, MANEUVER_ENV_ID, ENV_KWARGS, AgentSpec(residual="paper"))
    # A zero correction is the base controller: the maneuver is flown without termination.
    venv = make_training_env(MANEUVER_ENV_ID, 2, ENV_KWARGS, SPEC | {"residual": "paper-maneuver"}, None, seed=4)
    venv.reset()
    zero = np.zeros((2, 6), dtype=np.float32)
    while True:
        _, _, dones, infos = venv.step(zero)
        if dones.any():
            break
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)


def test_row_reset_controller_restarts_one_row_of_the_maneuver_base():
    env = ManeuverVectorEnv(3, autoreset_mode="SameStep", **ENV_KWARGS)
    obs, _ = env.reset(seed=0)
    batched = RowResetController(lambda: make_base_controller("paper-maneuver"), 3)
    restart, fresh = np.ones(3, dtype=bool), None
    for t in range(120):
        if t == 60:
            restart = np.array([False, True, False])
            fresh = make_base_controller("paper-maneuver")
            fresh.reset(num_envs=1)
        action = batched.act(obs, restart)
        if fresh is not None:
            np.testing.assert_allclose(action[1], fresh.act(obs[1:2])[0], rtol=0, atol=1e-7)
        restart = np.zeros(3, dtype=bool)
        obs, *_ = env.step(action.astype(np.float32))


def tiny_hyperparams(tmp_path, residual: str) -> str:
    spec = SPEC | ({"residual": residual, "wheel_scale": 0.01} if residual else {"privileged": PRIVILEGED})
    entry = {"n_envs": 2, "n_timesteps": 256, "policy": "MlpPolicy" if residual else "AsymmetricMlpPolicy",
             "normalize": "{'norm_obs': True, 'norm_reward': True}",
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": spec}}],
             "env_kwargs": ENV_KWARGS, "gamma": 0.99, "n_steps": 32, "batch_size": 32, "n_epochs": 2,
             "policy_kwargs": {"net_arch": [16]}}
    path = tmp_path / f"maneuver{residual}.yml"
    path.write_text(yaml.safe_dump({MANEUVER_ENV_ID: entry}))
    return str(path)


@pytest.mark.parametrize("residual", ["", "paper-maneuver"])
def test_learn_save_load_and_replay_on_the_maneuver_scenario(tmp_path, residual):
    """A short run through the maneuver path: trained, evaluated on the
    ``maneuver`` scenario during training (the best model's recorded score
    is the evaluator's), saved, loaded twice to the same actions, the direct
    actor acting as predict(), and flown by the evaluator on that scenario
    only."""
    run = tmp_path / "run"
    train(TrainArgs(algo="ppo", env=MANEUVER_ENV_ID, hyperparams=tiny_hyperparams(tmp_path, residual),
                    out=str(run), timesteps=256, checkpoint_freq=128, eval_freq=128, eval_episodes=2,
                    eval_orbits=0.45, eval_transient_orbits=0.0, eval_scenarios=("maneuver",),
                    progress_bar=False))
    manifest = json.loads((run / "run.json").read_text())
    assert manifest["status"] == "finished" and manifest["env"] == MANEUVER_ENV_ID
    policy = load_policy(run)
    assert policy.env_id == MANEUVER_ENV_ID and policy.spec.residual == residual
    assert tuple(policy.observation_names) == ManeuverEnv().observation_names
    assert flies_on(policy.env_id, "maneuver") and not flies_on(policy.env_id, "paper")

    best = load_policy(run, which="best")
    rows = evaluate_many([best], "maneuver", seeds=[10_000, 10_001], orbits=0.45, transient_orbits=0.0)[0]
    score = np.mean([max(r.max_abs_rad.values()) for r in rows]) + sum(r.terminated for r in rows)
    assert score == manifest["progress"]["best_score"]
    assert all(set(r.max_abs_by_phase_rad) == {"dwell", "slew"} for r in rows)

    # The same actions from a second load, and from predict() (no direct actor).
    slow = type(policy)(policy.model, policy.spec, policy.env_id, policy.env_obs_dim, obs_mean=policy._mean,
                        obs_var=policy._std**2, clip_obs=policy._clip, epsilon=0.0, name="slow",
                        observation_names=policy.observation_names, direct_actor=False)
    assert policy._actor is not None and slow._actor is None
    again = load_policy(run)
    env = SatVecEnv(2, MANEUVER_ENV_ID, **ENV_KWARGS)
    env.seed(1)
    obs = env.reset()
    for p in (policy, slow, again):
        p.reset(seed=0, num_envs=2)
    for _ in range(23):
        a = policy.act(obs)
        # predict() is float32 torch, the compiled actor float64 (tests/test_agents_inference.py: 1e-5).
        np.testing.assert_allclose(a, slow.act(obs), rtol=0, atol=1e-5)
        np.testing.assert_array_equal(a, again.act(obs))
        env.step_async(a)
        obs, *_ = env.step_wait()
    if residual:
        assert "yaw_stiffness" in policy.diagnostics()
        # With a zero correction the agent flies exactly its base controller.
        with torch.no_grad():
            policy.model.policy.action_net.weight.zero_()
            policy.model.policy.action_net.bias.zero_()
        # (The compiled actor copies the now zeroed weights at reset.)
        mine, theirs = evaluate_many([policy, make_controller("paper-maneuver")], "maneuver", seeds=[3],
                                     orbits=0.45, transient_orbits=0.0)
        assert mine[0].max_abs_rad == theirs[0].max_abs_rad and mine[0].wheel_effort == theirs[0].wheel_effort


def test_training_refuses_an_evaluation_on_another_environment(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=r"\['paper'\] do not simulate sat_attitude_env/Maneuver-v0"):
        train(TrainArgs(algo="ppo", env=MANEUVER_ENV_ID, hyperparams=tiny_hyperparams(tmp_path, ""),
                        out=str(out), timesteps=64, progress_bar=False))
    assert not out.exists()
