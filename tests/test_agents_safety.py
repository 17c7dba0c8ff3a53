"""Training and its command line refuse bad input before touching anything,
and delete nothing the project did not make (issue 16); hyperparameter
files inherit with ``base:`` (issue 17)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

import yaml  # noqa: E402

from agents.errors import HyperparamsError, RunDirError  # noqa: E402
from agents.hyperparameters import HYPERPARAMS_DIR, load_hyperparams, read_hyperparams_table  # noqa: E402
from agents.rundir import PRODUCER, holds_our_run, prepare_run_dir  # noqa: E402
from agents.train import TrainArgs, train  # noqa: E402
from sat_attitude_env import ENV_ID  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"


def fake_run(root: Path) -> Path:
    """A run directory laid out as agents.train leaves one (files empty)."""
    run = root / "run"
    for name in ("final", "best", "checkpoints/step_000000000128", "checkpoints/step_000000000256.tmp",
                 "tb/ppo_1"):
        (run / name).mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"format": 2, "producer": PRODUCER, "status": "finished"}))
    (run / "eval.jsonl").write_text("")
    (run / "checkpoints" / "latest.txt").write_text("step_000000000128\n")
    for agent in ("final", "best", "checkpoints/step_000000000128"):
        for name in ("model.zip", "vecnormalize.pkl", "SHA256SUMS"):
            (run / agent / name).write_text("")
    (run / "checkpoints/step_000000000128/state.pkl").write_text("")
    (run / "checkpoints/step_000000000256.tmp/model.zip").write_text("")
    (run / "tb/ppo_1/events.out.tfevents.1797781000.vm.7776.0").write_text("")
    return run


def test_a_run_as_the_trainer_leaves_it_is_ours(tmp_path):
    run = fake_run(tmp_path)
    ours, _ = holds_our_run(run)
    assert ours
    prepare_run_dir(run, resume=False, overwrite=True)
    assert run.is_dir() and not any(run.iterdir())


@pytest.mark.parametrize("stray", ["checkpoints/notes.txt", "checkpoints/step_000000000128/data.csv",
                                   "final/mine.npz", "tb/ppo_1/keep.txt", "tb/other", "best/sub/model.zip",
                                   "checkpoints/step_000000000256.tmp/thesis.tex"])
def test_overwrite_refuses_a_user_file_at_any_depth_naming_it(tmp_path, stray):
    run = fake_run(tmp_path)
    path = run / stray
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("keep")
    # Named down to the first entry that is not ours (best/sub for best/sub/model.zip).
    named = "best/sub" if stray.startswith("best/sub") else stray
    with pytest.raises(RunDirError, match=f"--overwrite refused.*holds {named}, which a run does not make"):
        prepare_run_dir(run, resume=False, overwrite=True)
    assert path.read_text() == "keep" and (run / "run.json").is_file()


def test_overwrite_refuses_a_symbolic_link_inside_the_run(tmp_path):
    run = fake_run(tmp_path)
    outside = tmp_path / "precious"
    outside.mkdir()
    (outside / "data").write_text("keep")
    (run / "checkpoints" / "step_000000000512").symlink_to(outside)
    with pytest.raises(RunDirError, match="step_000000000512"):
        prepare_run_dir(run, resume=False, overwrite=True)
    assert (outside / "data").read_text() == "keep"


def test_a_file_listed_in_an_agent_directorys_checksums_is_ours(tmp_path):
    run = fake_run(tmp_path)
    (run / "final" / "extra_weights.bin").write_text("")
    assert not holds_our_run(run)[0]
    (run / "final" / "SHA256SUMS").write_text(f"{'0' * 64}  extra_weights.bin\n")
    assert holds_our_run(run)[0]


# Bad arguments: refused naming them, before a directory or model exists.

@pytest.mark.parametrize("field, value", [("timesteps", -5), ("seed", -1), ("n_envs", 0), ("checkpoint_freq", 0),
                                          ("eval_orbits", float("nan")), ("eval_episodes", 0), ("timesteps", 1.5),
                                          ("verbose", 7), ("eval_scenarios", ("nowhere",)),
                                          ("eval_scenarios", "paper"), ("algo", "a2c"), ("env", "CartPole-v1")])
def test_train_args_refuse_bad_values_naming_them(tmp_path, field, value):
    with pytest.raises(ValueError, match=field if field != "algo" else "algo='a2c'"):
        TrainArgs(out=str(tmp_path / "run"), **{field: value})
    assert not (tmp_path / "run").exists()


def test_train_refuses_what_is_not_train_args():
    with pytest.raises(TypeError, match="args must be a TrainArgs, got str 'ppo'"):
        train("ppo")


def _entry(**changes):
    entry = {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy",
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": {"history": 2, "decision_period": 5}}}],
             "env_kwargs": {"episode_orbits": 0.02}, "n_steps": 32, "batch_size": 32, "n_epochs": 1,
             "policy_kwargs": {"net_arch": [8]}}
    return entry | changes


@pytest.mark.parametrize("changes, message", [
    ({"gamma": 5}, r"gamma=5: must be a number in \[0, 1\]"),
    ({"tensorboard_log": None}, "tensorboard_log=None: agents.train sets tensorboard_log itself"),
    ({"env_kwargs": {"foo": 1}}, r"env_kwargs=\{'foo': 1\}.*foo"),
    ({"env_kwargs": [1]}, r"env_kwargs=\[1\]: must be a mapping"),
    ({"learning_rate": -1}, "learning_rate=-1"),
    ({"n_steps": 0}, "n_steps=0: must be an integer >= 1"),
    ({"policy_kwargs": {"activation_fn": "os.system"}}, "activation_fn='os.system' is not one of"),
    ({"policy_kwargs": {"net_arch": [8], "no_such_argument": 1}}, "refuses the hyperparameters.*no_such_argument"),
])
def test_bad_hyperparameters_are_refused_before_a_run_directory_exists(tmp_path, changes, message):
    path = tmp_path / "hp.yml"
    path.write_text(yaml.safe_dump({ENV_ID: _entry(**changes)}))
    out = tmp_path / "run"
    with pytest.raises(HyperparamsError, match=message):
        train(TrainArgs(out=str(out), hyperparams=str(path), eval_freq=0, progress_bar=False))
    assert not out.exists()


def test_policy_kwargs_as_a_yaml_mapping_train(tmp_path):
    path = tmp_path / "hp.yml"
    path.write_text(yaml.safe_dump({ENV_ID: _entry(policy_kwargs={"net_arch": [8], "activation_fn": "nn.Tanh"})}))
    model = train(TrainArgs(out=str(tmp_path / "run"), hyperparams=str(path), timesteps=64, eval_freq=0,
                            progress_bar=False))
    import torch

    assert model.policy.activation_fn is torch.nn.Tanh
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "finished"


def test_a_failure_mid_run_marks_the_run_failed(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    def broken(self, *args, **kwargs):
        raise FloatingPointError("the loss is NaN")

    monkeypatch.setattr(PPO, "learn", broken)
    path = tmp_path / "hp.yml"
    path.write_text(yaml.safe_dump({ENV_ID: _entry()}))
    with pytest.raises(FloatingPointError):
        train(TrainArgs(out=str(tmp_path / "run"), hyperparams=str(path), timesteps=64, eval_freq=0,
                        progress_bar=False))
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["status"] == "failed" and "the loss is NaN" in manifest["progress"]["error"]
    # A failed run is ours: --overwrite may replace it.
    assert holds_our_run(tmp_path / "run")[0]


# Hyperparameter files inherit with base:

def test_variants_resolve_to_exactly_what_their_full_files_held():
    # tests/data/hyperparams_before_base.json: the variants' tables as
    # yaml.safe_load read them before they inherited (git show 22617ae:agents/hyperparams/X.yml).
    before = json.loads((DATA / "hyperparams_before_base.json").read_text())
    assert before
    for name, table in before.items():
        text = (HYPERPARAMS_DIR / name).read_text()
        assert "base:" in text, name
        assert read_hyperparams_table(HYPERPARAMS_DIR / name) == table, name
        for env_id in table:
            assert load_hyperparams("ppo", env_id, name)["raw"] == table[env_id]


def test_base_merges_mappings_replaces_the_rest_and_refuses_cycles(tmp_path):
    (tmp_path / "a.yml").write_text(yaml.safe_dump({ENV_ID: {"n_envs": 2, "env_kwargs": {"x": 1, "y": 2},
                                                             "net": [1, 2]}}))
    (tmp_path / "b.yml").write_text(yaml.safe_dump({"base": "a.yml", ENV_ID: {"env_kwargs": {"y": 3}, "net": [4]}}))
    assert read_hyperparams_table(tmp_path / "b.yml") == {ENV_ID: {"n_envs": 2, "env_kwargs": {"x": 1, "y": 3},
                                                                   "net": [4]}}
    (tmp_path / "a.yml").write_text(yaml.safe_dump({"base": "b.yml", ENV_ID: {}}))
    with pytest.raises(HyperparamsError, match="cycle.*b.yml -> a.yml -> b.yml"):
        read_hyperparams_table(tmp_path / "b.yml")
    for base, message in (("../a.yml", "same directory"), ("nope.yml", "no such file"), (3, "same directory")):
        (tmp_path / "c.yml").write_text(yaml.safe_dump({"base": base, ENV_ID: {}}))
        with pytest.raises(HyperparamsError, match=message):
            read_hyperparams_table(tmp_path / "c.yml")


# The command line: sat-attitude train, benchmark, simulate, learning-curves

def test_train_refuses_a_seed_given_twice(tmp_path, capsys):
    from sat_attitude_bench.cli import main

    assert main(["train", "--seeds", "0", "0", "--out", str(tmp_path / "grid")]) == 2
    assert "seed 0 is given twice" in capsys.readouterr().err
    assert not (tmp_path / "grid").exists()


@pytest.mark.parametrize("kwargs, message", [
    ({"controllers": ["paper", "paper"]}, "controller 'paper' is named twice"),
    ({"scenarios": ["paper", "paper"]}, "scenario 'paper' is named twice"),
    ({"agent_names": ["ppo", "ppo"]}, "agent 'ppo' is named twice"),
    ({"controllers": ["paper-maneuver"]}, "controller 'paper-maneuver' is made for sat_attitude_env/Maneuver-v0 "
                                          r"and flies none of the scenarios \['paper'\]"),
    ({"controllers": []}, "no controllers and no agents: nothing to benchmark"),
])
def test_benchmark_refuses_rows_it_would_drop_or_repeat(kwargs, message):
    from sat_attitude_bench.benchmark import benchmark

    kwargs = {"scenarios": ["paper"], "agent_names": []} | kwargs
    with pytest.raises(ValueError, match=message):
        benchmark(seeds=[0], orbits=0.01, transient_orbits=0.0, workers=1, **kwargs)


def test_benchmark_refuses_an_agent_that_flies_none_of_the_scenarios(capsys):
    from agents.policy import pretrained_names
    from sat_attitude_bench.cli import main

    if "ppo_maneuver" not in pretrained_names():
        pytest.skip("ppo_maneuver is not shipped")
    assert main(["benchmark", "--scenario", "paper", "--controllers", "", "--agents", "ppo_maneuver",
                 "--seeds", "1", "--orbits", "0.01", "--transient-orbits", "0"]) == 2
    assert "['ppo_maneuver'] fly none of the scenarios ['paper']" in capsys.readouterr().err


def test_benchmark_train_keeps_an_existing_run_without_overwrite_and_labels_what_it_trained(tmp_path):
    from agents.policy import pretrained_names
    from sat_attitude_bench.benchmark import benchmark

    if "ppo" not in pretrained_names():
        pytest.skip("ppo is not shipped")
    run = dict(scenarios=["paper"], seeds=[0], orbits=0.01, transient_orbits=0.0, agent_names=["ppo"],
               controllers=[], train_timesteps=64, train_dir=str(tmp_path), workers=1)
    rows = benchmark(**run)
    manifest = json.loads((tmp_path / "ppo" / "run.json").read_text())
    # PPO trains whole rollouts: 64 asked for, n_envs * n_steps trained, and the row says so.
    assert manifest["num_timesteps"] > 64
    assert [r["controller"] for r in rows] == [f"ppo (retrained, {manifest['num_timesteps']} timesteps)"]
    before = (tmp_path / "ppo" / "run.json").read_bytes()
    with pytest.raises(RunDirError, match="--train: .*pass --overwrite"):
        benchmark(**run)
    keep = tmp_path / "ppo" / "checkpoints" / "mine.txt"
    keep.parent.mkdir(exist_ok=True)
    keep.write_text("keep")
    with pytest.raises(RunDirError, match="--overwrite refused.*checkpoints/mine.txt"):
        benchmark(**run, overwrite=True)
    assert (tmp_path / "ppo" / "run.json").read_bytes() == before and keep.read_text() == "keep"


def test_benchmark_cli_overwrite_needs_train(capsys):
    from sat_attitude_bench.cli import main

    assert main(["benchmark", "--overwrite", "--scenario", "paper", "--orbits", "0.01"]) == 2
    assert "--overwrite replaces runs of --train only" in capsys.readouterr().err


@pytest.mark.parametrize("policy, env", [("paper", "sat_attitude_env/Maneuver-v0"),
                                         ("paper-maneuver", "sat_attitude_env/EarthPointing-v0"),
                                         ("full-state", "sat_attitude_env/EarthPointing-v0")])
def test_simulate_refuses_a_controller_made_for_another_task(policy, env, capsys):
    from sat_attitude_bench.cli import main

    assert main(["simulate", "--policy", policy, "--env", env]) == 2
    err = capsys.readouterr().err
    assert f"--policy {policy!r} is made for" in err and f"cannot fly --env {env!r}" in err


def _curve_run(root: Path, name="run", lines=None) -> Path:
    run = root / name
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"algo": "ppo", "hyperparams_file": "agents/hyperparams/ppo.yml",
                                              "simulated_seconds_per_timestep": 10.0}))
    if lines is None:
        lines = [json.dumps({"timesteps": t, "wall_clock_s": t / 10, "worst_axis_max_rad": [1e-3, 2e-3],
                             "max_abs_angle_rad": {"yaw": 2e-3}, "terminations": 0}) for t in (100, 200)]
    (run / "eval.jsonl").write_text("\n".join(lines) + "\n")
    return run


def test_learning_curves_need_out_and_never_overwrite_without_the_flag(tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    from sat_attitude_bench.cli import main

    run = _curve_run(tmp_path)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit):
        main(["learning-curves", str(run)])  # no default --out: nothing lands in docs/figures/
    assert "--out" in capsys.readouterr().err and not (tmp_path / "docs").exists()
    out = tmp_path / "curves.png"
    assert main(["learning-curves", str(run), "--out", str(out)]) == 0
    png, doc = out.read_bytes(), json.loads(out.with_suffix(".json").read_text())
    assert doc["methods"]["ppo/ppo"]["paper"]["runs"] == [Path(os.path.relpath(run, ROOT)).as_posix()]
    assert main(["learning-curves", str(run), "--out", str(out)]) == 2
    assert "curves.png exists: pass --overwrite" in capsys.readouterr().err and out.read_bytes() == png
    assert main(["learning-curves", str(run), "--out", str(out), "--overwrite"]) == 0


def test_learning_curves_json_in_the_repository_names_no_machine_path():
    text = (ROOT / "docs" / "figures" / "learning_curves.json").read_text()
    runs = [r for per in json.loads(text)["methods"].values() for c in per.values() for r in c["runs"]]
    assert runs and not any(Path(r).is_absolute() for r in runs)


@pytest.mark.parametrize("lines, message", [
    (['{"wall_clock_s": 1, "max_abs_angle_rad": {"yaw": 1}, "terminations": 0}'],
     "eval.jsonl:1: an evaluation without the key 'timesteps'"),
    (["{not json"], "eval.jsonl:1: not an evaluation line"),
])
def test_learning_curves_name_the_bad_line(tmp_path, lines, message, capsys):
    from sat_attitude_bench.cli import main

    run = _curve_run(tmp_path, lines=lines)
    assert main(["learning-curves", str(run), "--out", str(tmp_path / "c.png")]) == 2
    assert message in capsys.readouterr().err


def test_learning_curves_name_a_bad_reference_file(tmp_path, capsys):
    from sat_attitude_bench.cli import main

    run = _curve_run(tmp_path)
    (tmp_path / "bad.json").write_text("{")
    (tmp_path / "list.json").write_text("[1]")
    for reference, message in (("missing.json", "--reference missing.json: cannot be read"),
                               ("bad.json", "cannot be read as JSON"), ("list.json", "must be a JSON object")):
        path = reference if reference == "missing.json" else str(tmp_path / reference)
        assert main(["learning-curves", str(run), "--out", str(tmp_path / "c.png"), "--reference", path]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


# The agents use the registry's controllers and names

def test_base_controllers_and_experts_are_the_registrys():
    import numpy as np

    from agents.imitation import EXPERT_ENV_IDS, make_expert
    from agents.residual import BASE_ENV_IDS, check_base_controller, make_base_controller
    from baselines.registry import CONTROLLERS, make_controller
    from sat_attitude_env import MANEUVER_ENV_ID

    assert BASE_ENV_IDS["paper-maneuver"] == BASE_ENV_IDS["maneuver"] == CONTROLLERS["paper-maneuver"].env_id
    assert EXPERT_ENV_IDS == {n: CONTROLLERS[n].env_id for n in ("lqg", "paper-maneuver")}
    with pytest.raises(ValueError, match=f"'paper' is made for {ENV_ID}, not {MANEUVER_ENV_ID}.*'paper-maneuver'"):
        check_base_controller("paper", MANEUVER_ENV_ID)
    # The old name of a shipped agent's base is the registry's controller, act for act.
    from sat_attitude_env import ManeuverVectorEnv

    env = ManeuverVectorEnv(4)
    obs, _ = env.reset(seed=0)
    ours, old, registered = (make_base_controller("paper-maneuver"), make_base_controller("maneuver"),
                             make_controller("paper-maneuver"))
    for c in (ours, old, registered):
        c.reset(num_envs=4)
    for _ in range(5):
        a = registered.act(obs)
        np.testing.assert_array_equal(ours.act(obs), a)
        np.testing.assert_array_equal(old.act(obs), a)
        obs, *_ = env.step(a.astype(np.float32))
    assert type(make_expert("lqg", 10.0, None)).__name__ == CONTROLLERS["lqg"].factory.__name__


def test_resume_unpickles_only_when_trusted_and_says_how(tmp_path):
    path = tmp_path / "hp.yml"
    path.write_text(yaml.safe_dump({ENV_ID: _entry()}))
    args = dict(out=str(tmp_path / "run"), hyperparams=str(path), timesteps=256, checkpoint_freq=64, eval_freq=0,
                progress_bar=False, command="sat-attitude train --out run --timesteps 256")
    train(TrainArgs(**args, stop_after=150))
    with pytest.raises(RunDirError, match="pass --trust-pickles"):
        train(TrainArgs(**args, resume=True))
    from agents.train import Run

    assert Run(TrainArgs(**args)).resume_command().endswith("--resume --trust-pickles")
    model = train(TrainArgs(**args, resume=True, trust_pickles=True))
    assert model.num_timesteps == 256
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "finished"
