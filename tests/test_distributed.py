"""Evaluation grids in local processes and on Ray; the RLlib entry point."""

import math

import numpy as np
import pytest

import sat_attitude_env
from sat_attitude_bench.benchmark import BenchmarkJob, run_scenario
from agents.parallel import run_grid
from agents.rllib import make_rllib_env


def _job(scenario):
    # One tiny benchmark job (controllers only).
    return BenchmarkJob(scenario, (0, 1), 0.01, agents=(), record_every=0, transient_orbits=0.0)


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "trace"} for r in rows]


def test_local_process_grid_matches_serial():
    jobs = [_job("paper"), _job("robust")]
    serial = run_grid(run_scenario, jobs, workers=1)
    parallel = run_grid(run_scenario, jobs, workers=2)
    assert _strip(parallel[0]) == _strip(serial[0]) and _strip(parallel[1]) == _strip(serial[1])
    assert [r["scenario"] for r in serial[1]] == ["robust"] * len(serial[0]) and len(serial[0]) >= 4
    assert all(math.isfinite(r["max_abs_rad"]["yaw"]) for r in serial[0])


def test_make_rllib_env_builds_the_registered_env():
    env = make_rllib_env({"episode_orbits": 0.01, "env_id": sat_attitude_env.FULL_STATE_ENV_ID})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (8,) and env.unwrapped.config.episode_orbits == 0.01
    assert make_rllib_env().unwrapped.config.episode_orbits == 1.0
    with pytest.raises(TypeError, match="inertai"):
        make_rllib_env({"inertai": 1})


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.tune")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_grid_on_a_local_cluster_matches_local(ray_local):
    jobs = [_job("paper"), _job("robust")]
    remote = run_grid(run_scenario, jobs, ray_address="local")
    local = run_grid(run_scenario, jobs, workers=1)
    assert [_strip(r) for r in remote] == [_strip(r) for r in local]


def test_ray_grid_progress_reaches_the_caller(ray_local):
    def job(n):  # a closure: Ray ships it by value (the tests are no package its workers import)
        from agents.parallel import report_progress

        report_progress(total=n)
        for _ in range(n):
            report_progress(1)
        return n

    done, total = [], []
    out = run_grid(job, [3000, 5000], ray_address="local",
                   progress=lambda d, change: (done.append(d), total.append(change)), estimates=[0, 0])
    assert out == [3000, 5000] and sum(done) == 8000 and sum(total) == 8000


def test_rllib_env_through_rays_registry_inside_a_task(ray_local):
    from agents.rllib import register_rllib_env

    ids = register_rllib_env()
    assert ids == (sat_attitude_env.ENV_ID, sat_attitude_env.FULL_STATE_ENV_ID)

    @ray_local.remote(num_cpus=1)
    def build(env_id):
        from ray.tune.registry import ENV_CREATOR, _global_registry

        env = _global_registry.get(ENV_CREATOR, env_id)({"episode_orbits": 0.01})
        obs, _ = env.reset(seed=3)
        return obs

    obs = ray_local.get(build.remote(sat_attitude_env.FULL_STATE_ENV_ID))
    expected, _ = make_rllib_env({"env_id": sat_attitude_env.FULL_STATE_ENV_ID, "episode_orbits": 0.01}).reset(seed=3)
    np.testing.assert_array_equal(obs, expected)


def _tiny_train_args(tmp_path):
    pytest.importorskip("stable_baselines3")
    import yaml

    entry = {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy", "normalize": "{'norm_obs': True}",
             "env_kwargs": {"episode_orbits": 0.01}, "n_steps": 32, "batch_size": 32, "n_epochs": 1,
             "policy_kwargs": "dict(net_arch=[8])"}
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({sat_attitude_env.ENV_ID: entry}))
    return ["train", "--algo", "ppo", "--timesteps", "64", "--eval-freq", "0", "--no-progress-bar",
            "--hyperparams", str(path)]


def _final_params(run_dir):
    import torch
    from stable_baselines3 import PPO

    model = PPO.load(run_dir / "final" / "model.zip", device="cpu")
    return torch.nn.utils.parameters_to_vector(model.policy.parameters()).detach().numpy()


def test_multi_seed_training_grid_in_local_processes(tmp_path):
    from sat_attitude_bench.cli import main

    args = _tiny_train_args(tmp_path)
    assert main(args + ["--out", str(tmp_path / "grid"), "--seeds", "3", "4", "--workers", "2"]) == 0
    a, b = _final_params(tmp_path / "grid" / "seed_3"), _final_params(tmp_path / "grid" / "seed_4")
    assert not np.array_equal(a, b)
    # The grid's run equals the same seed trained alone.
    assert main(args + ["--out", str(tmp_path / "alone"), "--seed", "3"]) == 0
    np.testing.assert_array_equal(a, _final_params(tmp_path / "alone"))


def test_multi_seed_training_grid_on_ray(tmp_path, ray_local):
    from sat_attitude_bench.cli import main

    args = _tiny_train_args(tmp_path)
    assert main(args + ["--out", str(tmp_path / "grid"), "--seeds", "5", "6", "--ray-address", "local"]) == 0
    for s in (5, 6):
        assert (tmp_path / "grid" / f"seed_{s}" / "final" / "model.zip").is_file()


def _reporting_job(n):
    # Announces its total, then reports it one unit at a time.
    from agents.parallel import report_progress

    report_progress(total=n)
    for _ in range(n):
        report_progress(1)
    return n


@pytest.mark.parametrize("workers", [1, 2])
def test_grid_progress_reaches_the_caller_from_every_worker(workers):
    done, total = [], []
    out = run_grid(_reporting_job, [3000, 5000, 7000], workers=workers,
                   progress=lambda d, change: (done.append(d), total.append(change)), estimates=[1000] * 3)
    assert out == [3000, 5000, 7000]
    assert sum(done) == 15000 and sum(total) == 15000 - 3000
    assert len(done) < 100  # batched, not one message per unit


def test_benchmark_bar_sums_the_jobs_of_both_workers(monkeypatch, capsys):
    pytest.importorskip("tqdm")
    from sat_attitude_bench import benchmark as bench

    bars = []
    real = bench.progress_bar

    def keep(*args, **kwargs):
        bars.append(real(*args, **kwargs))
        return bars[-1]

    monkeypatch.setattr(bench, "progress_bar", keep)
    rows = bench.benchmark(["paper", "robust"], seeds=[0], orbits=0.002, agent_names=(), workers=2,
                           transient_orbits=0.0, progress=True)
    steps = sum(bench.get_scenario(s).config(0.002).episode_steps for s in ("paper", "robust"))
    assert bars[0].n == bars[0].total == len(rows) // 2 * steps


def test_a_worker_reuses_its_agents_within_a_run_with_the_same_rows():
    pytest.importorskip("torch")
    from sat_attitude_bench import benchmark as bench

    def rows(scenario, run):
        job = BenchmarkJob(scenario, (0, 1), 0.02, ("recurrent_ppo", "ppo_lqg_memory4"), (), None, 0, 0.0, run)
        return _strip(run_scenario(job))

    fresh = rows("paper", "first")
    loaded = bench._LOADED[(("recurrent_ppo", "ppo_lqg_memory4"), None)]
    rows("robust", "second")
    again = rows("paper", "second")
    assert again == fresh and bench._LOADED[(("recurrent_ppo", "ppo_lqg_memory4"), None)] is not loaded
    assert bench._LOADED["run"] == "second"
