"""Short learn() runs through the training methods beyond plain SB3: the
asymmetric critic, the imitation warm start (behaviour cloning, DAgger,
DART noise), training on the disturbance randomisation, and the
learning-curve command on the runs they leave."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")
torch = pytest.importorskip("torch")

from agents.curves import learning_curves  # noqa: E402
from agents.imitation import FROZEN_COUNT, WarmStart  # noqa: E402
from agents.inference import extract_actor  # noqa: E402
from agents.policy import load_policy  # noqa: E402
from agents.train import TrainArgs, train  # noqa: E402
from agents.vec_env import make_training_env  # noqa: E402
from sat_attitude_env import ENV_ID  # noqa: E402

torch.set_num_threads(1)

PRIVILEGED = ["attitude", "body_rate", "wheel_momentum", "disturbance_torque"]
SPEC = {"history": 4, "include_actions": True, "decision_period": 10, "wheel_scale": 0.01, "coil_scale": 0.15,
        "reward_scales": [5e-4, 2e-3, 1e-2], "privileged": PRIVILEGED}
ENV_KWARGS = {"episode_orbits": 0.05,
              "randomization": {"disturbance_coefficients": 3.0, "inertia": 0.1, "sensor_noise_scale": [1.0, 2.0]}}


def hyperparams(tmp_path, warm_start=None, freeze=0, name="h.yml"):
    entry = {"n_envs": 2, "n_timesteps": 256, "policy": "AsymmetricMlpPolicy",
             "normalize": "{'norm_obs': True, 'norm_reward': True}",
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": SPEC}}],
             "env_kwargs": ENV_KWARGS, "gamma": 0.99, "n_steps": 64, "batch_size": 64, "n_epochs": 2,
             "policy_kwargs": "dict(net_arch=dict(pi=[16], vf=[16]), log_std_init=-3.0)"}
    if warm_start is not None:
        entry["warm_start"] = warm_start
    if freeze:
        entry["actor_freeze_timesteps"] = freeze
    path = tmp_path / name
    path.write_text(yaml.safe_dump({ENV_ID: entry}))
    return str(path)


def test_training_env_appends_the_privileged_truth_and_randomises():
    venv = make_training_env(n_envs=2, env_kwargs=ENV_KWARGS, agent=SPEC, seed=0)
    obs = venv.reset()
    actor_dim = 4 * (7 + 6)
    assert obs.shape == (2, actor_dim + 12)
    sat = venv.venv.venv
    np.testing.assert_array_equal(obs[:, actor_dim:actor_dim + 3], sat.last_info["attitude"].astype(np.float32))
    # A new disturbance every episode: the two satellites' torques differ.
    torque = sat.last_info["disturbance_torque"]
    assert not np.allclose(torque[0], torque[1])


def test_asymmetric_ppo_learns_and_its_actor_never_reads_the_truth(tmp_path):
    run = tmp_path / "asym"
    model = train(TrainArgs(algo="ppo", hyperparams=hyperparams(tmp_path), timesteps=256, out=str(run),
                            eval_freq=128, eval_orbits=0.5, eval_transient_orbits=0.2, eval_episodes=2,
                            eval_scenarios=("paper", "generalization"), progress_bar=False))
    policy_net = model.policy
    actor_dim = 4 * 13
    assert policy_net.mlp_extractor.policy_net[0].in_features == actor_dim
    assert policy_net.mlp_extractor.value_net[0].in_features == actor_dim + 12
    x = torch.randn(5, actor_dim + 12)
    y = x.clone()
    y[:, actor_dim:] = 1e3
    with torch.no_grad():
        assert torch.equal(policy_net.get_distribution(x).distribution.mean,
                           policy_net.get_distribution(y).distribution.mean)
        assert not torch.equal(policy_net.predict_values(x), policy_net.predict_values(y))
    evals = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert set(evals[-1]["scenarios"]) == {"paper", "generalization"}
    # At run time the agent is given its observation alone (7 per step), and
    # the direct actor's actions equal predict()'s on the padded layout.
    policy = load_policy(run)
    assert policy._actor is not None and policy._actor_dim == actor_dim
    policy.reset(num_envs=3)
    rng = np.random.default_rng(0)
    obs = (1e-3 * rng.standard_normal((3, 7))).astype(np.float32)
    a = policy.act(obs)
    assert a.shape == (3, 6)
    xa = rng.standard_normal((3, actor_dim)).astype(np.float32)
    padded = np.concatenate([xa, np.zeros((3, 12), dtype=np.float32)], axis=1)
    want, _ = policy.model.predict(padded, deterministic=True)
    np.testing.assert_allclose(extract_actor(policy.model).act(xa), want, rtol=0, atol=1e-5)  # float64 vs float32


def test_warm_start_imitates_the_lqg_then_fine_tunes_with_a_frozen_actor(tmp_path):
    ws = {"expert": "lqg", "n_envs": 2, "orbits": 0.1, "epochs": 40, "batch_size": 32, "log_std": -3.0,
          "dagger_iterations": 1, "dagger_epochs": 1, "noise": 0.05}
    run = tmp_path / "warm"
    model = train(TrainArgs(algo="ppo", hyperparams=hyperparams(tmp_path, ws, freeze=10_000), timesteps=256,
                            out=str(run), eval_freq=128, eval_orbits=0.5, eval_transient_orbits=0.2,
                            eval_episodes=2, progress_bar=False))
    manifest = json.loads((run / "run.json").read_text())
    summary = manifest["progress"]["warm_start"]
    assert [r["samples"] for r in summary["rounds"]] == [2 * 70, 2 * 70]  # 0.1 orbit of 10-s decisions
    # The fit explains most of the expert's actions (the mean square of the targets).
    assert summary["rounds"][0]["mse"] < 0.3 * summary["target_rms"] ** 2
    # Normalisation statistics were set from the expert's data and stay put.
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.rundir import find_layer

    assert find_layer(model.get_env(), VecNormalize).obs_rms.count >= FROZEN_COUNT
    # The imitated actor is evaluated after each imitation round, then after the rollouts.
    evals = [json.loads(line) for line in (run / "eval.jsonl").read_text().splitlines()]
    assert [e.get("imitation_decisions") for e in evals[:2]] == [140, 280]
    assert evals[2]["timesteps"] > 0 and "phase" not in evals[2]
    curve = learning_curves([run])["ppo/h"]["paper"]
    assert curve["env_steps"][:3] == [1400.0, 2800.0, (280 + evals[2]["timesteps"]) * 10.0]
    # The actor stayed frozen (actor_freeze_timesteps not reached), the critic learned.
    again = train(TrainArgs(algo="ppo", hyperparams=hyperparams(tmp_path, ws, freeze=10_000), timesteps=1,
                            out=str(tmp_path / "warm0"), eval_freq=0, progress_bar=False))
    pi = [p.detach().clone() for p in model.policy.mlp_extractor.policy_net.parameters()]
    pi0 = [p.detach().clone() for p in again.policy.mlp_extractor.policy_net.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(pi, pi0))  # same seed, same imitation, no actor update
    vf = list(model.policy.mlp_extractor.value_net.parameters())[0]
    vf0 = list(again.policy.mlp_extractor.value_net.parameters())[0]
    assert not torch.equal(vf, vf0)


def test_warm_start_flag_and_settings_are_checked(tmp_path):
    assert WarmStart.from_dict("lqg").expert == "lqg"
    for bad in ({"expert": "pid"}, {"n_envs": 0}, {"orbits": -1.0}, {"noise": -0.1}, {"dagger_iterations": -1}):
        with pytest.raises(ValueError, match="warm_start"):
            WarmStart.from_dict(bad)
    from agents.cli import register
    import argparse

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["train", "--out", "x", "--warm-start", "lqg", "--eval-scenarios", "paper",
                              "generalization"])
    assert args.warm_start == "lqg" and args.eval_scenarios == ["paper", "generalization"]
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--out", "x", "--warm-start", "pid"])


def test_learning_curves_on_tiny_runs(tmp_path):
    runs = []
    for seed in (0, 1):
        run = tmp_path / f"seed_{seed}"
        train(TrainArgs(algo="ppo", hyperparams=hyperparams(tmp_path), timesteps=384, seed=seed, out=str(run),
                        eval_freq=128, eval_orbits=0.5, eval_transient_orbits=0.2, eval_episodes=2,
                        eval_scenarios=("paper", "generalization"), progress_bar=False))
        runs.append(run)
    png, out = tmp_path / "fig" / "curves.png", tmp_path / "fig" / "curves.json"
    result = learning_curves(runs, str(png), str(out), reference={"LQGBaseline": {"paper": 2e-3}})
    assert png.stat().st_size > 10_000
    saved = json.loads(out.read_text())
    assert saved["methods"] == json.loads(json.dumps(result))
    (label, per), = result.items()
    assert label == "ppo/h" and set(per) == {"paper", "generalization"}
    c = per["paper"]
    assert c["seeds"] == 2 and len(c["env_steps"]) == len(c["mean"]) >= 2
    # Environment steps are 1-s periods: timesteps x decision period.
    first = [json.loads(line) for line in (runs[0] / "eval.jsonl").read_text().splitlines()]
    assert c["env_steps"][0] == first[0]["timesteps"] * 10
    lo, mid, hi = map(np.array, (c["min"], c["mean"], c["max"]))
    assert (lo <= mid).all() and (mid <= hi).all()
    # LABEL=DIR names the method; one run alone has no band.
    named = learning_curves([f"mine={runs[0]}"])
    assert list(named) == ["mine"] and named["mine"]["paper"]["seeds"] == 1
    with pytest.raises(ValueError, match="no evaluations"):
        (tmp_path / "empty").mkdir()
        (tmp_path / "empty" / "run.json").write_text("{}")
        learning_curves([tmp_path / "empty"])


def test_asymmetric_actor_with_a_linear_skip_path(tmp_path):
    """``actor_skip``: the actor's mean is a linear map of its observation plus
    the MLP's output (linear outright once the MLP's part of the action net is
    zero), saved and loaded with the model, and the direct actor is predict()'s."""
    path = hyperparams(tmp_path)
    text = Path(path).read_text().replace("log_std_init=-3.0)", "log_std_init=-3.0, actor_skip=True)")
    Path(path).write_text(text)
    run = tmp_path / "skip"
    model = train(TrainArgs(algo="ppo", hyperparams=path, timesteps=128, out=str(run), eval_freq=0,
                            progress_bar=False))
    actor_dim = 4 * 13
    policy = model.policy
    assert policy.action_net.in_features == actor_dim + 16
    with torch.no_grad():
        policy.action_net.weight[:, actor_dim:] = 0.0
        x1, x2 = torch.randn(3, actor_dim + 12), torch.randn(3, actor_dim + 12)
        mean = lambda x: policy.get_distribution(x).distribution.mean  # noqa: E731
        torch.testing.assert_close(mean(x1 + x2) - mean(torch.zeros_like(x1)), mean(x1) + mean(x2)
                                   - 2 * mean(torch.zeros_like(x1)), rtol=0, atol=1e-5)
    loaded = load_policy(run)
    assert loaded.model.policy.actor_skip and loaded.model.policy.action_net.in_features == actor_dim + 16
    xa = np.random.default_rng(1).standard_normal((3, actor_dim)).astype(np.float32)
    padded = np.concatenate([xa, np.zeros((3, 12), dtype=np.float32)], axis=1)
    want, _ = loaded.model.predict(padded, deterministic=True)
    np.testing.assert_allclose(extract_actor(loaded.model).act(xa), want, rtol=0, atol=1e-5)  # float64 vs float32
