"""Agents: the SB3 VecEnv adapter, agent wrappers, training, resume, loading."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")
pytest.importorskip("yaml")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402

from agents.policy import AgentLoadError, load_policy  # noqa: E402
from agents.train import ChecksumError, RunDirError, TrainArgs, load_hyperparams, train  # noqa: E402
from agents.vec_env import SatVecEnv  # noqa: E402
from agents.wrappers import AgentSpec, AgentWrapper, VecAgentWrapper, training_env_kwargs  # noqa: E402
from sat_attitude_env import ENV_ID, FULL_STATE_ENV_ID, EarthPointingEnv  # noqa: E402

torch.set_num_threads(1)

SPEC = {"history": 3, "include_actions": True, "decision_period": 5, "wheel_scale": 0.01, "coil_scale": 0.05,
        "reward_scales": [1e-3, 1e-2, 0.1]}
ENV_KWARGS = {"episode_orbits": 0.02, "initial_attitude_range": 0.01}

TINY = {
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 2, "policy_kwargs": {"net_arch": [16]}},
    "sac": {"learning_starts": 100, "batch_size": 32, "buffer_size": 2000, "train_freq": 1,
            "gradient_steps": 1, "policy_kwargs": {"net_arch": [16]}},
    "recurrent_ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 2,
                      "policy_kwargs": {"net_arch": [16], "lstm_hidden_size": 8}},
}


def tiny_hyperparams(tmp_path, algo, normalize="{'norm_obs': True, 'norm_reward': True}"):
    import yaml

    entry = {"n_envs": 2, "n_timesteps": 400,
             "policy": "MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy",
             "normalize": normalize,
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": SPEC}}],
             "env_kwargs": ENV_KWARGS, "gamma": 0.99, **TINY[algo]}
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump({ENV_ID: entry}))
    return str(path)


def tiny_args(tmp_path, algo, out="run", **kw):
    base = dict(algo=algo, out=str(tmp_path / out), hyperparams=tiny_hyperparams(tmp_path, algo),
                timesteps=400, checkpoint_freq=128, eval_freq=128, eval_episodes=2, eval_orbits=0.01,
                progress_bar=False)
    return TrainArgs(**(base | kw))


def params(model):
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy().copy()


# The environment as SB3 sees it


def test_check_env_single_and_agent_wrapper():
    check_env(gym.make(ENV_ID, **ENV_KWARGS).unwrapped)
    check_env(AgentWrapper(EarthPointingEnv(**ENV_KWARGS), AgentSpec(**SPEC)))


def test_shipped_hyperparams_parse():
    for algo in ("ppo", "sac", "recurrent_ppo"):
        for env_id in (ENV_ID, FULL_STATE_ENV_ID):
            hp = load_hyperparams(algo, env_id)
            AgentSpec.from_dict(hp["agent"])
            assert hp["n_timesteps"] > 0 and hp["normalize"] is not None


def test_vec_env_matches_single_env_and_reseeds_deterministically():
    venv = SatVecEnv(3, **ENV_KWARGS)
    venv.seed(7)
    obs = venv.reset()
    for i in range(3):
        single, _ = EarthPointingEnv(**ENV_KWARGS).reset(seed=7 + i)
        np.testing.assert_array_equal(obs[i], single)
    # A reset without a new seed continues deterministically (not from OS entropy).
    again = SatVecEnv(3, **ENV_KWARGS)
    again.seed(7)
    again.reset()
    np.testing.assert_array_equal(venv.reset(), again.reset())


def test_vec_env_autoreset_truncation_and_termination():
    n_steps = EarthPointingEnv(**ENV_KWARGS).config.episode_steps
    venv = SatVecEnv(2, **ENV_KWARGS)
    venv.seed(3)
    venv.reset()
    single = EarthPointingEnv(**ENV_KWARGS)
    single_obs, _ = single.reset(seed=3)
    zero = np.zeros((2, 6), dtype=np.float32)
    for t in range(n_steps):
        obs, rewards, dones, infos = venv.step(zero)
        single_obs, r, term, trunc, _ = single.step(zero[0])
        assert rewards.dtype == np.float32 and rewards[0] == pytest.approx(r)
        assert dones[0] == (term or trunc)
    assert dones.all()
    assert all(info["TimeLimit.truncated"] for info in infos)
    np.testing.assert_array_equal(infos[0]["terminal_observation"], single_obs)
    assert "is_success" in infos[0]
    assert not np.array_equal(obs[0], single_obs)  # already the next episode's first observation
    # Termination: full wheel torque tips the satellite past the attitude limit.
    push = np.zeros((2, 6), dtype=np.float32)
    push[:, 2] = 1.0
    for _ in range(n_steps):
        obs, _, dones, infos = venv.step(push)
        if dones.any():
            break
    i = int(np.flatnonzero(dones)[0])
    assert not infos[i]["TimeLimit.truncated"]
    assert "terminal_observation" in infos[i]


def test_vec_agent_wrapper_history_and_terminal_observation():
    spec = AgentSpec(**(SPEC | {"reward_scales": ()}))
    kwargs = training_env_kwargs(ENV_KWARGS, spec)
    venv = VecAgentWrapper(SatVecEnv(2, **kwargs), spec)
    assert venv.observation_space.shape == (3 * 7 + 3 * 6,)
    venv.seed(0)
    obs = venv.reset()
    np.testing.assert_array_equal(obs[:, 0:7], obs[:, 14:21])  # history filled with the first observation
    assert not obs[:, 21:].any()
    a = np.full((2, 6), 0.5, dtype=np.float32)
    obs, _, dones, infos = venv.step(a)
    np.testing.assert_array_equal(obs[:, -6:], a)
    while not dones.any():
        obs, _, dones, infos = venv.step(a)
    term = infos[0]["terminal_observation"]
    assert term.shape == venv.observation_space.shape
    np.testing.assert_array_equal(term[-6:], a[0])
    assert not obs[0, 21:].any()  # the new episode's history starts afresh


def test_decision_period_in_simulator_equals_holding_actions():
    """Training's coarse control period is the same physics as holding each
    action for decision_period steps of the 1-s environment."""
    spec = AgentSpec(**SPEC)
    coarse = EarthPointingEnv(**training_env_kwargs(ENV_KWARGS, spec))
    fine = AgentWrapper(EarthPointingEnv(**ENV_KWARGS), spec)
    coarse.reset(seed=5)
    fine.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        _, _, _, _, info_c = coarse.step(a * spec.action_scale)
        _, _, _, _, info_f = fine.step(a)
        np.testing.assert_allclose(info_c["attitude"], info_f["attitude"], rtol=0, atol=1e-9)  # quaternion renormalisation only
        assert info_c["time"] == info_f["time"]


# Training through the project's own code


@pytest.mark.parametrize("algo", ["ppo", "sac", "recurrent_ppo"])
def test_learn_save_load_round_trip(tmp_path, algo):
    model = train(tiny_args(tmp_path, algo))
    run = tmp_path / "run"
    manifest = json.loads((run / "run.json").read_text())
    assert manifest["status"] == "finished" and manifest["num_timesteps"] >= 400
    for name in ("final/model.zip", "final/vecnormalize.pkl", "final/SHA256SUMS", "best/model.zip",
                 "eval.jsonl", "checkpoints/latest.txt"):
        assert (run / name).is_file(), name
    assert list((run / "tb").iterdir())
    assert not np.isnan(params(model)).any()

    policy = load_policy(run)
    assert policy.env_id == ENV_ID
    policy.reset(num_envs=2)
    env = SatVecEnv(2, **ENV_KWARGS)
    env.seed(1)
    obs = env.reset()
    actions = [policy.act(obs) for _ in range(7)]
    # Actions are held for decision_period calls and scaled to the environment's units.
    np.testing.assert_array_equal(actions[0], actions[4])
    assert np.abs(np.stack(actions)[..., :3]).max() <= 0.01 + 1e-7
    # A second load gives identical deterministic actions.
    again = load_policy(run)
    again.reset(num_envs=2)
    for a in actions:
        np.testing.assert_array_equal(again.act(obs), a)
    with pytest.raises(ValueError, match="finite"):
        again.act(np.full_like(obs, np.nan))


def test_resume_repeats_an_uninterrupted_run(tmp_path):
    whole = train(tiny_args(tmp_path, "ppo", out="whole", timesteps=512))
    train(tiny_args(tmp_path, "ppo", out="killed", timesteps=512, stop_after=400))
    manifest = json.loads((tmp_path / "killed" / "run.json").read_text())
    assert manifest["status"] == "interrupted"
    resumed = train(tiny_args(tmp_path, "ppo", out="killed", timesteps=512, resume=True))
    assert resumed.num_timesteps == whole.num_timesteps
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)


def test_sac_resume_restores_replay_buffer(tmp_path):
    whole = train(tiny_args(tmp_path, "sac", out="whole", timesteps=300))
    train(tiny_args(tmp_path, "sac", out="killed", timesteps=300, stop_after=250))
    latest = (tmp_path / "killed" / "checkpoints" / "latest.txt").read_text().strip()
    assert (tmp_path / "killed" / "checkpoints" / latest / "replay_buffer.pkl").is_file()
    resumed = train(tiny_args(tmp_path, "sac", out="killed", timesteps=300, resume=True))
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)


def test_output_dir_rules(tmp_path):
    args = tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0)
    train(args)
    with pytest.raises(RunDirError, match="not empty"):
        train(args)
    train(tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0, overwrite=True))
    with pytest.raises(RunDirError, match="another run"):
        train(tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0, seed=1, resume=True))
    with pytest.raises(RunDirError, match="holds no run"):
        train(tiny_args(tmp_path, "ppo", out="empty", resume=True))


def test_corrupt_files_fail_clearly(tmp_path):
    train(tiny_args(tmp_path, "ppo", timesteps=256, eval_freq=0))
    run = tmp_path / "run"
    # Corrupt checkpoint: resume refuses before unpickling.
    latest = run / "checkpoints" / (run / "checkpoints" / "latest.txt").read_text().strip()
    with open(latest / "state.pkl", "r+b") as f:
        f.write(b"garbage")
    with pytest.raises(ChecksumError, match="state.pkl.*SHA-256"):
        train(tiny_args(tmp_path, "ppo", timesteps=512, eval_freq=0, resume=True))
    # Corrupt model.
    good = tmp_path / "good"
    shutil.copytree(run, good)
    with open(run / "final" / "model.zip", "r+b") as f:
        f.write(b"garbage")
    with pytest.raises(AgentLoadError, match="model.zip does not match"):
        load_policy(run)
    # Missing normalisation statistics.
    bad = tmp_path / "nonorm"
    shutil.copytree(good, bad)
    (bad / "final" / "vecnormalize.pkl").unlink()
    with pytest.raises(AgentLoadError, match="vecnormalize.pkl is missing"):
        load_policy(bad)
    # No checksums: refuse unless told.
    bad = tmp_path / "nosums"
    shutil.copytree(good, bad)
    (bad / "final" / "SHA256SUMS").unlink()
    with pytest.raises(AgentLoadError, match="SHA256SUMS is missing"):
        load_policy(bad)
    load_policy(bad, verify=False)
    # Made for another observation space.
    manifest = json.loads((good / "run.json").read_text())
    manifest["agent"]["history"] = 5
    (good / "run.json").write_text(json.dumps(manifest))
    with pytest.raises(AgentLoadError, match="expects observations of shape"):
        load_policy(good)
    with pytest.raises(AgentLoadError, match="no agent at"):
        load_policy(tmp_path / "nowhere")


def test_cli_train_and_help(tmp_path, capsys):
    from sat_attitude_bench.cli import main

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "--resume" in capsys.readouterr().out
    out = tmp_path / "cli"
    rc = main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out), "--no-progress-bar",
               "--hyperparams", tiny_hyperparams(tmp_path, "ppo"), "--eval-freq", "0"])
    assert rc == 0 and (out / "final" / "model.zip").is_file()
    assert main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out),
                 "--hyperparams", tiny_hyperparams(tmp_path, "ppo")]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_reward_shaping_same_in_vec_and_single_wrappers():
    spec = AgentSpec(**(SPEC | {"reward_scales": (1e-3, 1e-2, 0.1), "decision_period": 1}))
    venv = VecAgentWrapper(SatVecEnv(1, info_keys=("attitude", "effort_reward"), **ENV_KWARGS), spec)
    single = AgentWrapper(EarthPointingEnv(**ENV_KWARGS), spec)
    venv.seed(2)
    venv.reset()
    single.reset(seed=2)
    a = np.full(6, 0.3, dtype=np.float32)
    for _ in range(EarthPointingEnv(**ENV_KWARGS).config.episode_steps):
        _, r_vec, dones, infos = venv.step(a[None])
        _, r_single, term, trunc, info = single.step(a)
        assert r_vec[0] == pytest.approx(r_single, rel=1e-6)
        psi2 = float(np.sum(np.square(info["attitude"])))
        expected = np.mean([1 / (1 + psi2 / s**2) for s in spec.reward_scales])
        assert r_single == pytest.approx(expected + info["reward_terms"]["wheel_effort"]
                                         + info["reward_terms"]["coil_effort"])
    assert dones[0] and trunc


def test_row_reset_controller_matches_a_fresh_controller():
    pytest.importorskip("baselines.paper")
    from agents.residual import RowResetController, make_base_controller
    from sat_attitude_env import EarthPointingVectorEnv

    env = EarthPointingVectorEnv(3, autoreset_mode="SameStep")
    obs, _ = env.reset(seed=0)
    batched = RowResetController(lambda: make_base_controller("paper"), 3)
    restart, fresh = np.ones(3, dtype=bool), None
    for t in range(120):
        if t == 60:
            restart = np.array([False, True, False])
            fresh = make_base_controller("paper")
            fresh.reset(num_envs=1)
        action = batched.act(obs, restart)
        if fresh is not None:
            np.testing.assert_allclose(action[1], fresh.act(obs[1:2])[0], rtol=0, atol=1e-7)
        restart = np.zeros(3, dtype=bool)
        obs, *_ = env.step(action.astype(np.float32))


def test_residual_agent_trains_and_replays(tmp_path):
    pytest.importorskip("baselines.paper")
    import yaml

    from agents.vec_env import make_training_env

    spec = SPEC | {"residual": "paper"}
    venv = make_training_env(ENV_ID, 2, ENV_KWARGS, spec, None, seed=4)
    obs = venv.reset()
    zero = np.zeros((2, 6), dtype=np.float32)
    steps = 0
    while True:  # a zero correction is the paper's controller: no termination
        obs, _, dones, infos = venv.step(zero)
        steps += 1
        if dones.any():
            break
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert steps == -(-EarthPointingEnv(**ENV_KWARGS).config.episode_steps // SPEC["decision_period"])

    hp = yaml.safe_load(open(tiny_hyperparams(tmp_path, "ppo")))
    hp[ENV_ID]["env_wrapper"] = [{"agents.wrappers.AgentWrapper": {"spec": spec}}]
    path = tmp_path / "residual.yml"
    path.write_text(yaml.safe_dump(hp))
    train(tiny_args(tmp_path, "ppo", hyperparams=str(path), timesteps=128, eval_freq=64))
    policy = load_policy(tmp_path / "run")
    assert policy.spec.residual == "paper" and "yaw_estimate" in policy.diagnostics()


def test_ship_to_pretrained_and_load_by_name(tmp_path, monkeypatch):
    import agents.policy as agent_policy
    from agents.ship import ship

    train(tiny_args(tmp_path, "ppo", timesteps=256, eval_freq=0))
    pretrained = tmp_path / "pretrained"
    monkeypatch.setattr(agent_policy, "PRETRAINED_DIR", pretrained)
    ship(tmp_path / "run", "tiny", pretrained=pretrained)
    sums = (pretrained / "SHA256SUMS").read_text()
    assert "tiny/model.zip" in sums and "tiny/run.json" in sums
    policy = load_policy("tiny")
    assert policy.name == "ppo"
    latest = (tmp_path / "run" / "checkpoints" / "latest.txt").read_text().strip()
    load_policy(tmp_path / "run" / "checkpoints" / latest)
    with open(pretrained / "tiny" / "run.json", "a") as f:
        f.write(" ")
    with pytest.raises(AgentLoadError, match="run.json does not match"):
        load_policy("tiny")
