"""Imitation of ManeuverBaseline on Maneuver-v0 (agents/imitation.py's
``paper-maneuver`` expert) and the baseline's executed-action hook."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import yaml

from agents.imitation import EXPERT_ENV_IDS, EXPERTS, FROZEN_COUNT, WarmStart, collect_expert_data, make_expert
from agents.spec import AgentSpec
from agents.train import TrainArgs, train
from baselines.maneuver import MANEUVER_OBSERVATION_NAMES, ManeuverBaseline
from sat_attitude_env import ENV_ID, MANEUVER_ENV_ID, ManeuverVectorEnv

torch.set_num_threads(1)

# Short plans (2-3 slews of 40-60 s from 20 s) in 0.05-orbit (348 s) episodes.
MANEUVER = {"start": 20.0, "slew_duration": [40.0, 60.0], "dwell": [20.0, 40.0], "slews": [2, 3]}
ENV_KWARGS = {"episode_orbits": 0.05, "maneuver": MANEUVER}
SPEC = {"history": 3, "include_actions": True, "decision_period": 5, "wheel_scale": 0.2, "coil_scale": 0.15,
        "reward_scales": [1e-3, 1e-2, 0.1]}


def _fly(tell: bool, sigma: float, steps: int = 900):
    """Four satellites on 2-3-slew plans driven by ManeuverBaseline's action
    plus Gaussian noise of ``sigma`` (normalised) on the wheels, the
    controller told the executed wheel action or not.  Returns the RMS over
    time of the error of its roll and pitch rate estimates against the true
    tracking rate (rad/s), after the first 200 s."""
    kwargs = {"episode_orbits": 0.3, "maneuver": {"start": 100.0, "slew_duration": [200.0, 300.0],
                                                  "dwell": [200.0, 300.0], "slews": [2, 3]}}
    env = ManeuverVectorEnv(4, **kwargs)
    obs, _ = env.reset(seed=0)
    controller = ManeuverBaseline()
    controller.reset(num_envs=4)
    rng = np.random.default_rng(5)
    errors = []
    for t in range(steps):
        action = controller.act(obs)
        executed = action.copy()
        executed[:, :3] = np.clip(action[:, :3] + sigma * rng.standard_normal((4, 3)), -1.0, 1.0)
        if tell:
            controller.set_executed_wheel_action(executed[:, :3])
        obs, _, terminated, _, info = env.step(executed)
        assert not terminated.any()
        if t >= 200:
            d, rate = controller.diagnostics(), info["tracking_rate"]
            errors.append([d["roll_rate_estimate"] - rate[:, 1], d["pitch_rate_estimate"] - rate[:, 2]])
    return float(np.sqrt(np.mean(np.square(errors))))


def test_told_executed_wheel_action_the_rate_estimates_follow_the_noise():
    """Told the wheel torque that really acted (DART, DAgger), the filters
    predict with it: the roll/pitch rate estimates stay several times closer
    to the truth than when they take the difference for a disturbance
    (measured 3.8e-6 against 1.1e-5 rad/s)."""
    told, untold = _fly(True, 0.005), _fly(False, 0.005)
    assert told < 0.4 * untold


def test_telling_the_returned_action_changes_nothing_and_bad_input_is_refused():
    env = ManeuverVectorEnv(3, **ENV_KWARGS)
    obs, _ = env.reset(seed=2)
    plain, told = ManeuverBaseline(), ManeuverBaseline()
    for c in (plain, told):
        c.reset(num_envs=3)
    with pytest.raises(ValueError, match="before act"):
        told.set_executed_wheel_action(np.zeros((3, 3)))
    for _ in range(120):
        a = plain.act(obs)
        b = told.act(obs)
        np.testing.assert_array_equal(a, b)
        told.set_executed_wheel_action(b[:, :3])
        np.testing.assert_array_equal(plain._state, told._state)
        obs, *_ = env.step(a)
    with pytest.raises(ValueError, match=r"must be \(3, 3\)"):
        told.set_executed_wheel_action(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        told.set_executed_wheel_action(np.full((3, 3), np.nan))
    one = ManeuverBaseline()
    one.act(obs[0])
    one.set_executed_wheel_action(np.zeros(3))  # (3,) for one satellite


def test_the_maneuver_expert_is_the_registrys_at_the_decision_period():
    assert "paper-maneuver" in EXPERTS and EXPERT_ENV_IDS["paper-maneuver"] == MANEUVER_ENV_ID
    expert = make_expert("paper-maneuver", 10.0, MANEUVER_OBSERVATION_NAMES)
    assert isinstance(expert, ManeuverBaseline) and expert.decoupling == "nonlinear"
    assert expert.config.control_period == 10.0
    with pytest.raises(ValueError, match="warm_start.expert"):
        WarmStart(expert="paper-maneuver-linear")


@pytest.mark.parametrize("expert, env_id", [("lqg", MANEUVER_ENV_ID), ("paper-maneuver", ENV_ID)])
def test_an_expert_of_another_environment_is_refused(expert, env_id):
    spec = AgentSpec.from_dict(SPEC)
    with pytest.raises(ValueError, match=f"warm_start.expert='{expert}' is made for"):
        collect_expert_data(spec, env_id, {"episode_orbits": 0.05}, WarmStart(expert=expert, n_envs=1, orbits=0.01),
                            0)


def test_expert_data_on_the_maneuver_task_flies_the_plans():
    """The expert at the 5-s decision period flies the short plans without a
    termination, DART noise included, and its labels are within the scale."""
    spec = AgentSpec.from_dict(SPEC)
    x, y, stats = collect_expert_data(spec, MANEUVER_ENV_ID, ENV_KWARGS,
                                      WarmStart(expert="paper-maneuver", n_envs=2, orbits=0.1, noise=0.02), 0)
    assert stats["terminations"] == 0 and stats["episodes_ended"] == 4  # two 348-s episodes each
    assert x.shape == (stats["samples"], spec.actor_dim(len(MANEUVER_OBSERVATION_NAMES))) and y.shape[1] == 6
    assert np.abs(y).max() <= 1.0 and np.abs(y[:, :3]).max() > 1e-3


def test_tiny_warm_start_on_the_maneuver_task(tmp_path):
    """Behaviour cloning of ``paper-maneuver`` plus one DAgger round on
    Maneuver-v0, no RL: the fit explains most of the expert's actions, the
    normalisation is frozen, each round is evaluated on the ``maneuver``
    scenario, and the saved model loads and flies it."""
    from agents.policy import load_policy
    from sat_attitude_env.evaluation import evaluate_many

    ws = {"expert": "paper-maneuver", "n_envs": 2, "orbits": 0.1, "epochs": 40, "batch_size": 32,
          "log_std": -3.0, "dagger_iterations": 1, "dagger_epochs": 2, "noise": 0.02}
    entry = {"n_envs": 2, "n_timesteps": 0, "policy": "MlpPolicy",
             "normalize": "{'norm_obs': True, 'norm_reward': True}",
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": SPEC}}],
             "env_kwargs": ENV_KWARGS, "warm_start": ws, "gamma": 0.99, "n_steps": 32, "batch_size": 32,
             "n_epochs": 2, "policy_kwargs": "dict(net_arch=dict(pi=[32], vf=[16]), log_std_init=-3.0)"}
    path = tmp_path / "bc.yml"
    path.write_text(yaml.safe_dump({MANEUVER_ENV_ID: entry}))
    run = tmp_path / "bc"
    model = train(TrainArgs(algo="ppo", env=MANEUVER_ENV_ID, hyperparams=str(path), timesteps=0, out=str(run),
                            eval_episodes=2, eval_orbits=0.45, eval_transient_orbits=0.0,
                            eval_scenarios=("maneuver",), progress_bar=False))
    manifest = json.loads((run / "run.json").read_text())
    assert manifest["status"] == "finished"
    summary = manifest["progress"]["warm_start"]
    assert summary["settings"]["expert"] == "paper-maneuver"
    # 0.1 orbit of 5-s decisions on 2 satellites, per round.
    assert [r["samples"] for r in summary["rounds"]] == [2 * 140, 2 * 140]
    assert [r["terminations"] for r in summary["rounds"]] == [0, 0]
    assert summary["rounds"][0]["mse"] < 0.3 * summary["target_rms"] ** 2
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.rundir import find_layer

    assert find_layer(model.get_env(), VecNormalize).obs_rms.count >= FROZEN_COUNT
    evals = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert [e.get("imitation_decisions") for e in evals] == [280, 560]
    policy = load_policy(run)
    assert policy.env_id == MANEUVER_ENV_ID
    rows = evaluate_many([policy], "maneuver", seeds=[10_000], orbits=0.45, transient_orbits=0.0)[0]
    assert np.isfinite(max(rows[0].max_abs_rad.values()))


def _linear_entry(policy_kwargs: str, dagger: int = 0) -> dict:
    ws = {"expert": "paper-maneuver", "n_envs": 2, "orbits": 0.1, "noise": 0.02, "dagger_iterations": dagger,
          "fit": "linear"}
    return {"n_envs": 2, "n_timesteps": 0, "policy": "AsymmetricMlpPolicy",
            "normalize": "{'norm_obs': True, 'norm_reward': True}",
            "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": SPEC | {"privileged": ["tracking_error"]}}}],
            "env_kwargs": ENV_KWARGS, "warm_start": ws, "gamma": 0.99, "n_steps": 32, "batch_size": 32,
            "n_epochs": 2, "policy_kwargs": policy_kwargs}


def test_linear_fit_is_the_least_squares_map_on_the_skip_path(tmp_path):
    """``fit: linear``: the actor's mean is numpy's least-squares linear map
    of the expert's data (same seed, same data), the MLP's share of the
    action net zero; without the skip path it is refused."""
    from agents.policy import load_policy
    from agents.rundir import find_layer
    from stable_baselines3.common.vec_env import VecNormalize

    entry = _linear_entry("dict(net_arch=dict(pi=[8], vf=[8]), log_std_init=-3.0, actor_skip=True)")
    path = tmp_path / "lin.yml"
    path.write_text(yaml.safe_dump({MANEUVER_ENV_ID: entry}))
    model = train(TrainArgs(algo="ppo", env=MANEUVER_ENV_ID, hyperparams=str(path), timesteps=0,
                            out=str(tmp_path / "lin"), eval_freq=0, seed=3, progress_bar=False))
    spec = AgentSpec.from_dict(entry["env_wrapper"][0]["agents.wrappers.AgentWrapper"]["spec"])
    x, y, _ = collect_expert_data(spec, MANEUVER_ENV_ID, ENV_KWARGS, WarmStart(**entry["warm_start"]), 3)
    norm = find_layer(model.get_env(), VecNormalize)
    d = spec.actor_dim(len(MANEUVER_OBSERVATION_NAMES))
    z = np.clip((x[:, :d] - norm.obs_rms.mean[:d]) / np.sqrt(norm.obs_rms.var[:d] + norm.epsilon),
                -norm.clip_obs, norm.clip_obs).astype(np.float32)
    design = np.hstack([z.astype(np.float64), np.ones((len(z), 1))])
    best = np.mean((design @ np.linalg.lstsq(design, y.astype(np.float64), rcond=None)[0] - y) ** 2)
    policy = model.policy
    weight = policy.action_net.weight.detach().numpy()
    assert not weight[:, d:].any()
    with torch.no_grad():
        mine = policy.action_net(policy.mlp_extractor.forward_actor(torch.as_tensor(z))).numpy()
    # These 280 samples of 69 nearly collinear columns (a 15-s history of
    # slowly varying entries) are ill-conditioned, so the ridge term moves the
    # fit off numpy's minimum-norm solution: within 30 % of its squared error
    # (measured 1.23x), and far below the targets' mean square.
    assert best <= np.mean((mine - y) ** 2) < 1.3 * best < 0.1 * np.mean(y ** 2)
    assert load_policy(tmp_path / "lin").env_id == MANEUVER_ENV_ID

    path.write_text(yaml.safe_dump({MANEUVER_ENV_ID: _linear_entry("dict(net_arch=dict(pi=[8], vf=[8]))")}))
    with pytest.raises(ValueError, match="actor_skip=True"):
        train(TrainArgs(algo="ppo", env=MANEUVER_ENV_ID, hyperparams=str(path), timesteps=0,
                        out=str(tmp_path / "nolin"), eval_freq=0, progress_bar=False))
    with pytest.raises(ValueError, match="warm_start.fit"):
        WarmStart(expert="paper-maneuver", fit="sgd")
