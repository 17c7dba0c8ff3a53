"""Agents: the SB3 VecEnv adapter, agent wrappers, training, resume, loading."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")
pytest.importorskip("yaml")

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from stable_baselines3.common.env_checker import check_env  # noqa: E402

from agents.errors import ChecksumError, HyperparamsError, RunDirError, TrainingInterrupted  # noqa: E402
from agents.hyperparameters import HYPERPARAMS_DIR, load_hyperparams, parse_policy_kwargs  # noqa: E402
from agents.policy import AgentLoadError, load_policy  # noqa: E402
from agents.train import TrainArgs, train  # noqa: E402
from agents.vec_env import SatVecEnv  # noqa: E402
from agents.vec_env import agent_sat_vec_env, make_training_env  # noqa: E402
from agents.wrappers import AgentSpec, AgentWrapper, VecAgentWrapper  # noqa: E402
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
                eval_transient_orbits=0.0, progress_bar=False)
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
    # A reset without a new seed continues each satellite's generator
    # deterministically (not from OS entropy, not the same draw again).
    again = SatVecEnv(3, **ENV_KWARGS)
    again.seed(7)
    again.reset()
    second = venv.reset()
    np.testing.assert_array_equal(second, again.reset())
    assert not np.array_equal(second, obs)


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
    venv = VecAgentWrapper(agent_sat_vec_env(2, ENV_ID, ENV_KWARGS, spec), spec)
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


@pytest.mark.parametrize("residual", ["", "paper"])
@pytest.mark.parametrize("shaped", [True, False])
def test_one_action_repeat_rule_rl_zoo_and_batched_paths(residual, shaped):
    """The RL Zoo path (AgentWrapper on one 1-s environment) and the batched
    training path (SatVecEnv's hold) give the same rewards, states and
    episode ends for the same actions: the mean over the held periods."""
    spec = AgentSpec(**(SPEC | {"residual": residual} | ({} if shaped else {"reward_scales": []})))
    kwargs = ENV_KWARGS | {"episode_orbits": 0.05}
    batched = agent_sat_vec_env(1, ENV_ID, kwargs, spec, info_keys=("attitude",))
    zoo = AgentWrapper(EarthPointingEnv(**kwargs), spec)
    batched.seed(5)
    batched.reset()
    zoo.reset(seed=5)
    rng = np.random.default_rng(0)
    scale = spec.action_scale
    ends = 0
    for _ in range(2 * int(0.05 * 6959 / 5) + 3):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        batched.step_async((a * scale).astype(np.float32)[None])
        _, reward_b, done_b, infos = batched.step_wait()
        _, reward_z, term, trunc, info_z = zoo.step(a)
        np.testing.assert_allclose(reward_b[0], reward_z, rtol=1e-6)
        np.testing.assert_allclose(infos[0]["attitude"], info_z["attitude"], rtol=0, atol=1e-12)
        assert bool(done_b[0]) == (term or trunc)
        if term or trunc:
            ends += 1
            assert infos[0]["TimeLimit.truncated"] == (trunc and not term)
            zoo.reset()
            break
    assert ends == 1
    # Not just the last period's reward: a hold whose periods differ averages them.
    single = EarthPointingEnv(**kwargs)
    single.reset(seed=5)
    rewards = [single.step(np.zeros(6, dtype=np.float32))[1] for _ in range(spec.decision_period)]
    assert max(rewards) > min(rewards)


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
    # Rows are labelled by the directory, not the algorithm.
    assert policy.name == "run" and load_policy(run, which="best").name == "run/best"
    if algo == "ppo":
        # Training-time evaluation is the evaluator's score of the best model.
        from sat_attitude_env.evaluation import evaluate_many

        rows = evaluate_many([load_policy(run, which="best")], "paper", seeds=[10_000, 10_001], orbits=0.01,
                             transient_orbits=0.0)[0]
        score = np.mean([max(r.max_abs_rad.values()) for r in rows]) + sum(r.terminated for r in rows)
        assert score == manifest["progress"]["best_score"]


def count_env_steps(monkeypatch) -> dict:
    """Count the training simulator's steps from now on."""
    counter = {"steps": 0}
    original = SatVecEnv.step_wait

    def counted(self):
        counter["steps"] += 1
        return original(self)

    monkeypatch.setattr(SatVecEnv, "step_wait", counted)
    return counter


def assert_resume_repeats(tmp_path, monkeypatch, algo, timesteps, stop_after):
    """Stop a run, resume it, and check it is the uninterrupted run: the same
    parameters, reached by simulating only the timesteps after the
    checkpoint (a fresh model with the same seed would simulate them all)."""
    whole = train(tiny_args(tmp_path, algo, out="whole", timesteps=timesteps))
    train(tiny_args(tmp_path, algo, out="killed", timesteps=timesteps, stop_after=stop_after))
    manifest = json.loads((tmp_path / "killed" / "run.json").read_text())
    assert manifest["status"] == "interrupted"
    saved = manifest["progress"]["checkpoint_timesteps"]
    assert 0 < saved < stop_after
    steps = count_env_steps(monkeypatch)
    resumed = train(tiny_args(tmp_path, algo, out="killed", timesteps=timesteps, resume=True, trust_pickles=True))
    assert resumed.num_timesteps == whole.num_timesteps
    assert steps["steps"] == (whole.num_timesteps - saved) // 2  # two satellites
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)
    return resumed


def test_resume_repeats_an_uninterrupted_run(tmp_path, monkeypatch):
    assert_resume_repeats(tmp_path, monkeypatch, "ppo", 512, 400)


def test_sac_resume_restores_replay_buffer(tmp_path, monkeypatch):
    resumed = assert_resume_repeats(tmp_path, monkeypatch, "sac", 300, 250)
    assert resumed.replay_buffer.size() == 150  # 300 timesteps of two satellites, none lost


def test_recurrent_ppo_resume_restores_lstm_state(tmp_path, monkeypatch):
    resumed = assert_resume_repeats(tmp_path, monkeypatch, "recurrent_ppo", 256, 200)
    assert resumed._last_lstm_states is not None


@pytest.fixture
def default_stop_signals():
    """SIGINT and SIGTERM at Python's defaults for the test.  A process
    started in the background by a non-interactive shell (nohup, CI
    runners) inherits SIGINT ignored, and training, rightly, leaves an
    ignored signal alone: the tests of its handling need the default."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


@pytest.mark.usefixtures("default_stop_signals")
def test_ctrl_c_checkpoints_at_the_next_rollout_and_resumes(tmp_path, monkeypatch, capsys):
    whole = train(tiny_args(tmp_path, "ppo", out="whole", timesteps=512))
    calls = {"n": 0}
    original = SatVecEnv.step_wait

    def interrupted_at_step_100(self):
        calls["n"] += 1
        if calls["n"] == 100:  # 200 timesteps: inside the rollout of timesteps 192-255
            os.kill(os.getpid(), signal.SIGINT)
        return original(self)

    monkeypatch.setattr(SatVecEnv, "step_wait", interrupted_at_step_100)
    # No periodic checkpoint: the only one is the interrupt's.
    args = tiny_args(tmp_path, "ppo", timesteps=512, checkpoint_freq=10**6)
    with pytest.raises(TrainingInterrupted, match=r"checkpoint at 256 timesteps.*--resume|resume"):
        train(args)
    assert "stopping at the next rollout boundary" in capsys.readouterr().err
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["progress"]["checkpoint_timesteps"] == 256
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    monkeypatch.setattr(SatVecEnv, "step_wait", original)
    resumed = train(tiny_args(tmp_path, "ppo", timesteps=512, checkpoint_freq=10**6, resume=True, trust_pickles=True))
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)


def test_sigterm_checkpoints_like_ctrl_c_and_resumes(tmp_path):
    """A run killed by SIGTERM (a scheduler's or a shutdown's stop) checkpoints
    at the next rollout boundary, says "interrupted" and resumes to the
    uninterrupted run.  In a child process: unhandled, SIGTERM would kill the test run."""
    hp = tiny_hyperparams(tmp_path, "ppo")
    whole = train(tiny_args(tmp_path, "ppo", out="whole", timesteps=512))
    out = tmp_path / "run"
    child = f"""
import os, signal, sys
from agents.vec_env import SatVecEnv
from sat_attitude_bench.cli import main
original, calls = SatVecEnv.step_wait, [0]
def step_wait(self):
    calls[0] += 1
    if calls[0] == 100:  # 200 timesteps: inside the rollout of timesteps 192-255
        os.kill(os.getpid(), signal.SIGTERM)
    return original(self)
SatVecEnv.step_wait = step_wait
rc = main(["train", "--algo", "ppo", "--timesteps", "512", "--out", {str(out)!r}, "--no-progress-bar",
           "--hyperparams", {hp!r}, "--checkpoint-freq", "1000000", "--eval-freq", "128",
           "--eval-episodes", "2", "--eval-orbits", "0.01", "--eval-transient-orbits", "0"])
assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL, "SIGTERM's handler not restored"
sys.exit(rc)
"""
    proc = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1])))
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr and "--resume" in proc.stderr
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["status"] == "interrupted" and manifest["progress"]["checkpoint_timesteps"] == 256
    resumed = train(tiny_args(tmp_path, "ppo", timesteps=512, checkpoint_freq=10**6, resume=True, trust_pickles=True))
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)


@pytest.mark.usefixtures("default_stop_signals")
def test_a_stop_signal_during_the_warm_start_marks_the_run_interrupted(tmp_path, monkeypatch):
    import agents.imitation

    def interrupted_warm_start(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        raise AssertionError("the signal should have stopped the warm start")

    monkeypatch.setattr(agents.imitation, "warm_start", interrupted_warm_start)
    with pytest.raises(TrainingInterrupted, match="during the lqg warm start: nothing to resume"):
        train(tiny_args(tmp_path, "ppo", timesteps=512, warm_start="lqg"))
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "interrupted"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL

def test_hard_interrupt_marks_the_run_and_cli_prints_one_line(tmp_path, monkeypatch, capsys):
    from sat_attitude_bench.cli import main

    original = SatVecEnv.step_wait
    calls = {"n": 0}

    def interrupt(self):
        calls["n"] += 1
        if calls["n"] == 100:  # a second Ctrl-C: no time for a checkpoint
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(SatVecEnv, "step_wait", interrupt)
    out = tmp_path / "run"
    rc = main(["train", "--algo", "ppo", "--timesteps", "512", "--out", str(out), "--no-progress-bar",
               "--hyperparams", tiny_hyperparams(tmp_path, "ppo"), "--eval-freq", "0", "--checkpoint-freq", "128"])
    err = capsys.readouterr().err
    assert rc == 130 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "resumes from the checkpoint at 128 timesteps" in err and "--resume" in err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


def test_corrupt_latest_checkpoint_falls_back_to_the_previous(tmp_path, monkeypatch, capsys):
    from agents.checksums import write_checksums

    whole = train(tiny_args(tmp_path, "ppo", out="whole", timesteps=512))
    train(tiny_args(tmp_path, "ppo", out="killed", timesteps=512, stop_after=400))
    root = tmp_path / "killed" / "checkpoints"
    latest = root / (root / "latest.txt").read_text().strip()
    assert latest.name == "step_000000000384"
    # Garbage re-hashed: the checksums pass, unpickling fails.
    (latest / "state.pkl").write_bytes(b"garbage")
    write_checksums(latest, ["model.zip", "state.pkl", "vecnormalize.pkl"])
    resumed = train(tiny_args(tmp_path, "ppo", out="killed", timesteps=512, resume=True, trust_pickles=True))
    err = capsys.readouterr().err
    assert "warning: checkpoint step_000000000384 is unusable" in err and "resuming from step_000000000256" in err
    assert (root / "step_000000000384.unusable").is_dir()
    np.testing.assert_allclose(params(resumed), params(whole), rtol=0, atol=1e-6)


def test_overwrite_deletes_only_a_run(tmp_path):
    args = tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0)
    train(args)
    with pytest.raises(RunDirError, match="not empty"):
        train(args)
    train(tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0, overwrite=True))  # a run of ours: replaced
    # Not a run: nothing is deleted, whatever --overwrite says.
    work = tmp_path / "work"
    work.mkdir()
    (work / "notes.txt").write_text("keep")
    with pytest.raises(RunDirError, match="--overwrite refused.*no run.json"):
        train(tiny_args(tmp_path, "ppo", out="work", timesteps=64, eval_freq=0, overwrite=True))
    (work / "run.json").write_text('{"status": "finished"}')
    with pytest.raises(RunDirError, match="not written by agents.train"):
        train(tiny_args(tmp_path, "ppo", out="work", timesteps=64, eval_freq=0, overwrite=True))
    (tmp_path / "run" / "mine.txt").write_text("keep")
    with pytest.raises(RunDirError, match="entries a run does not make.*mine.txt"):
        train(tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0, overwrite=True))
    assert (work / "notes.txt").read_text() == "keep" and (tmp_path / "run" / "mine.txt").is_file()
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunDirError, match="not a directory"):
        train(tiny_args(tmp_path, "ppo", out="file", timesteps=64, eval_freq=0, overwrite=True))
    with pytest.raises(RunDirError, match="cannot create the run directory"):
        train(tiny_args(tmp_path, "ppo", out="file/run", timesteps=64, eval_freq=0))
    (tmp_path / "run" / "mine.txt").unlink()
    with pytest.raises(RunDirError, match="another run"):
        train(tiny_args(tmp_path, "ppo", timesteps=64, eval_freq=0, seed=1, resume=True))
    with pytest.raises(RunDirError, match="holds no run"):
        train(tiny_args(tmp_path, "ppo", out="empty", resume=True))


def test_corrupt_files_fail_clearly(tmp_path):
    train(tiny_args(tmp_path, "ppo", timesteps=256, eval_freq=0))
    run = tmp_path / "run"
    # Every checkpoint corrupt: resume refuses before unpickling, in one line.
    good = tmp_path / "good"
    shutil.copytree(run, good)
    for checkpoint in (run / "checkpoints").glob("step_*"):
        with open(checkpoint / "state.pkl", "r+b") as f:
            f.write(b"garbage")
    with pytest.raises(RunDirError, match="no usable checkpoint.*state.pkl does not match its SHA-256"):
        train(tiny_args(tmp_path, "ppo", timesteps=512, eval_freq=0, resume=True, trust_pickles=True))
    # Corrupt model (the pickle-free files are what load_policy reads).
    with open(run / "final" / "policy.safetensors", "r+b") as f:
        f.write(b"garbage")
    with pytest.raises(AgentLoadError, match="policy.safetensors does not match"):
        load_policy(run)
    # Unverified garbage still fails as one AgentLoadError, not a raw traceback.
    with pytest.raises(AgentLoadError, match="policy.safetensors does not hold this policy's weights"):
        load_policy(run, verify=False)
    bad = tmp_path / "badnorm"
    shutil.copytree(good, bad)
    (bad / "final" / "normalize.json").write_bytes(b"\x80\x04garbage")
    with pytest.raises(AgentLoadError, match="normalize.json is not valid JSON"):
        load_policy(bad, verify=False)
    # Missing normalisation statistics.
    bad = tmp_path / "nonorm"
    shutil.copytree(good, bad)
    (bad / "final" / "normalize.json").unlink()
    with pytest.raises(AgentLoadError, match="normalize.json is missing"):
        load_policy(bad)
    # No checksums: refuse unless told.
    bad = tmp_path / "nosums"
    shutil.copytree(good, bad)
    (bad / "final" / "SHA256SUMS").unlink()
    with pytest.raises(AgentLoadError, match="SHA256SUMS is missing"):
        load_policy(bad)
    load_policy(bad, verify=False)
    # A file where a directory is expected.
    with pytest.raises(AgentLoadError, match="holds no agent"):
        load_policy(good / "checkpoints" / "latest.txt")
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

    from agents.algorithms import ALGORITHMS

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    help_text = capsys.readouterr().out
    assert "--resume" in help_text and all(name in help_text for name in ALGORITHMS)
    out = tmp_path / "cli"
    rc = main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out), "--no-progress-bar",
               "--hyperparams", tiny_hyperparams(tmp_path, "ppo"), "--eval-freq", "0"])
    assert rc == 0 and (out / "final" / "model.zip").is_file()
    assert f"model in {out / 'final'}" in capsys.readouterr().out
    assert main(["train", "--algo", "ppo", "--timesteps", "64", "--out", str(out),
                 "--hyperparams", tiny_hyperparams(tmp_path, "ppo")]) == 2
    assert "--overwrite" in capsys.readouterr().err
    # User errors are one line, never a traceback.
    (tmp_path / "file").write_text("x")
    for argv, message in ((["--out", str(tmp_path / "file")], "is not a directory"),
                          (["--out", str(tmp_path / "x"), "--hyperparams", str(tmp_path)], "is not a file"),
                          (["--out", str(tmp_path / "x"), "--hyperparams", "nope.yml"], "no such file")):
        assert main(["train", "--timesteps", "64", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1


# Hyperparameter files


def test_policy_kwargs_are_data_not_code(tmp_path):
    import yaml

    parsed = parse_policy_kwargs("dict(net_arch=dict(pi=[64, 64], vf=[64]), activation_fn=nn.Tanh, "
                                 "optimizer_class=th.optim.Adam, ortho_init=False, log_std_init=-1.5, "
                                 "features=(1, 2), extra={'a': None})")
    assert parsed == {"net_arch": {"pi": [64, 64], "vf": [64]}, "activation_fn": torch.nn.Tanh,
                      "optimizer_class": torch.optim.Adam, "ortho_init": False, "log_std_init": -1.5,
                      "features": (1, 2), "extra": {"a": None}}
    marker = tmp_path / "pwned"
    attacks = [f"__import__('os').system('touch {marker}')",
               f"dict(net_arch=__import__('os').system('touch {marker}'))",
               "().__class__.__bases__[0].__subclasses__()",
               "dict(activation_fn=nn.Module.__subclasses__)",
               "dict(activation_fn=nn.Tanh.__init__.__globals__)",
               "dict(a=(lambda: 1)())", "dict(**{'a': 1})", "dict(a=[x for x in range(3)])",
               "dict(a='x' * 10**9)", "dict(a=os)", "dict(a=-'x')", "{[1]: 2}"]
    for text in attacks:
        with pytest.raises(HyperparamsError, match="is not allowed"):
            parse_policy_kwargs(text)
    with pytest.raises(HyperparamsError, match="not an expression"):
        parse_policy_kwargs("import os")
    # Through a hyperparameter file, as training reads it.
    path = tmp_path / "evil.yml"
    entry = yaml.safe_load(open(tiny_hyperparams(tmp_path, "ppo")))
    entry[ENV_ID]["policy_kwargs"] = f"dict(net_arch=[8], x=__import__('os').system('touch {marker}'))"
    path.write_text(yaml.safe_dump(entry))
    with pytest.raises(HyperparamsError, match=r"evil.yml.*policy_kwargs.*__import__.*is not allowed"):
        load_hyperparams("ppo", ENV_ID, str(path))
    assert not marker.exists()


def test_packaged_hyperparams_resolve_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for given in ("agents/hyperparams/ppo_residual.yml", "ppo_residual", "ppo_residual.yml"):
        hp = load_hyperparams("ppo", ENV_ID, given)
        assert Path(hp["path"]) == HYPERPARAMS_DIR / "ppo_residual.yml" and hp["agent"]["residual"] == "paper"
    with pytest.raises(HyperparamsError, match="no such file.*packaged: .*ppo_residual.yml"):
        load_hyperparams("ppo", ENV_ID, "agents/hyperparams/nope.yml")
    with pytest.raises(HyperparamsError, match="no such file"):
        load_hyperparams("ppo", ENV_ID, "agents/hyperparams/../../pyproject.toml")
    # A file that exists here is that file, not the packaged one.
    Path("ppo_residual.yml").write_text(Path(tiny_hyperparams(tmp_path, "ppo")).read_text())
    assert load_hyperparams("ppo", ENV_ID, "ppo_residual.yml")["path"] == "ppo_residual.yml"
    Path("broken.yml").write_text("a: [")
    with pytest.raises(HyperparamsError, match="cannot be read as YAML"):
        load_hyperparams("ppo", ENV_ID, "broken.yml")


def test_reward_shaping_same_in_vec_and_single_wrappers():
    spec = AgentSpec(**(SPEC | {"reward_scales": (1e-3, 1e-2, 0.1), "decision_period": 1}))
    venv = VecAgentWrapper(agent_sat_vec_env(1, ENV_ID, ENV_KWARGS, spec), spec)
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
    assert "tiny/policy.safetensors" in sums and "tiny/run.json" in sums
    policy = load_policy("tiny")
    assert policy.name == "tiny"
    latest = (tmp_path / "run" / "checkpoints" / "latest.txt").read_text().strip()
    assert load_policy(tmp_path / "run" / "checkpoints" / latest).name == f"run/{latest}"
    with open(pretrained / "tiny" / "run.json", "a") as f:
        f.write(" ")
    with pytest.raises(AgentLoadError, match="run.json does not match"):
        load_policy("tiny")
    # A shipped agent's directory given as a path is checked against the
    # package's manifest too (it has none of its own).
    with pytest.raises(AgentLoadError, match="run.json does not match"):
        load_policy(pretrained / "tiny")



def test_ship_replaces_only_a_shipped_agent(tmp_path, capsys):
    from agents.ship import main, ship

    train(tiny_args(tmp_path, "ppo", timesteps=256, eval_freq=0))
    pretrained = tmp_path / "pretrained"
    ship(tmp_path / "run", "tiny", pretrained=pretrained)
    ship(tmp_path / "run", "tiny", pretrained=pretrained)  # a shipped agent is replaced
    assert sorted(p.name for p in (pretrained / "tiny").iterdir()) == ["normalize.json", "policy.json", "policy.safetensors", "run.json"]
    # Anything else named like the agent is left alone, with one line saying why.
    (pretrained / "notes").mkdir()
    (pretrained / "notes" / "todo.txt").write_text("mine")
    with pytest.raises(SystemExit, match=r"agents.ship: .*notes is not a shipped agent.*not replacing it"):
        main([str(tmp_path / "run"), "notes", "--pretrained", str(pretrained)])
    assert (pretrained / "notes" / "todo.txt").read_text() == "mine"
    # A run.json that agents.ship did not write, or files it never ships, are not a shipped agent either.
    (pretrained / "notes" / "run.json").write_text("{}")
    with pytest.raises(ValueError, match="not a shipped agent"):
        ship(tmp_path / "run", "notes", pretrained=pretrained)
    (pretrained / "tiny" / "extra.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"not a shipped agent.*extra.txt"):
        ship(tmp_path / "run", "tiny", pretrained=pretrained)
    (pretrained / "file").write_text("mine")
    with pytest.raises(ValueError, match="not a shipped agent"):
        ship(tmp_path / "run", "file", pretrained=pretrained)
    assert (pretrained / "file").read_text() == "mine" and (pretrained / "tiny" / "extra.txt").exists()


def test_manifests_record_hyperparameter_files_relative_to_the_repository(tmp_path, monkeypatch):
    from agents.hyperparameters import manifest_path, resolve_hyperparams_file
    from agents.policy import PRETRAINED_DIR, pretrained_names
    from agents.ship import ship

    packaged = HYPERPARAMS_DIR / "ppo_lqg.yml"
    assert manifest_path(packaged) == "agents/hyperparams/ppo_lqg.yml"
    monkeypatch.chdir(tmp_path)  # what a manifest records resolves from anywhere
    assert resolve_hyperparams_file(manifest_path(packaged)) == packaged
    own = Path(tiny_hyperparams(tmp_path, "ppo"))
    assert manifest_path(own) == str(own)  # a run's own file, outside the repository: as given
    for name in pretrained_names():
        manifest = json.loads((PRETRAINED_DIR / name / "run.json").read_text())
        recorded = manifest.get("hyperparams_file")
        assert recorded is None or not Path(recorded).is_absolute(), (name, recorded)
        if recorded is not None:
            assert resolve_hyperparams_file(recorded).parent == HYPERPARAMS_DIR
    assert load_policy("ppo_lqg").name == "ppo_lqg"  # the re-hashed manifest verifies
    # Shipping records a file outside the repository by its name (its contents are in the manifest).
    train(tiny_args(tmp_path, "ppo", timesteps=256, eval_freq=0))
    target = ship(tmp_path / "run", "tiny", pretrained=tmp_path / "pretrained")
    shipped = json.loads((target / "run.json").read_text())
    assert shipped["hyperparams_file"] == "ppo.yml" and shipped["hyperparams"]["n_envs"] == 2

def test_shipped_agents_are_labelled_and_not_shadowed_by_directories(tmp_path, monkeypatch):
    train(tiny_args(tmp_path, "ppo", out="ppo", timesteps=64, eval_freq=0))
    shutil.copytree(tmp_path / "ppo", tmp_path / "myrun")
    monkeypatch.chdir(tmp_path)
    shipped = load_policy("ppo")  # the shipped agent, although ./ppo is a run directory
    assert shipped.name == "ppo" and shipped.spec.history == 16
    for path in ("./ppo", Path("ppo"), tmp_path / "ppo"):
        local = load_policy(path)
        assert local.spec.history == SPEC["history"] and local.name == "ppo"
    with pytest.raises(AgentLoadError, match=r"'myrun' is not a shipped agent.*write './myrun'"):
        load_policy("myrun")
    assert load_policy("./myrun").name == "myrun"
    assert load_policy("ppo_residual").name == "ppo_residual"  # not its algorithm, "ppo"


def test_package_imports_cheaply_and_exposes_the_api():
    import agents
    from agents import TrainArgs as PackageTrainArgs
    from agents import load_policy as package_load_policy
    from agents import train as package_train

    assert package_load_policy is load_policy and PackageTrainArgs is TrainArgs
    assert callable(package_train) and package_train.train is train  # agents.train, the module, trains
    code = ("import sys, agents\n"
            "from agents import AgentLoadError, TrainingInterrupted\n"
            "import agents.algorithms, agents.hyperparameters, agents.checksums, agents.errors\n"
            "heavy = sorted(m for m in ('torch', 'stable_baselines3', 'sb3_contrib') if m in sys.modules)\n"
            "assert not heavy, heavy\n"
            "from agents import load_policy, train\n"
            "assert callable(train) and callable(load_policy)\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(agents.__file__).parent.parent)


def test_algorithm_registry():
    from agents.algorithms import ALGORITHMS, Algorithm, get_algorithm, register_algorithm

    assert tuple(ALGORITHMS) == ("ppo", "sac", "recurrent_ppo")
    assert get_algorithm("recurrent_ppo").recurrent and not get_algorithm("ppo").recurrent
    assert get_algorithm("sac").load_class().__name__ == "SAC"
    for algo in ALGORITHMS.values():
        assert (HYPERPARAMS_DIR / algo.hyperparams).is_file()
    with pytest.raises(ValueError, match=r"algo='a2c': must be one of \('ppo', 'sac', 'recurrent_ppo'\)"):
        get_algorithm("a2c")
    with pytest.raises(ValueError, match="already registered"):
        register_algorithm(Algorithm("ppo", lambda: None, "ppo.yml"))
