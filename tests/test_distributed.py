"""Evaluation grids in local processes and on Ray; the RLlib entry point."""

import math

import numpy as np
import pytest

import sat_attitude_env
from baselines.benchmark import _run_scenario
from baselines.grid import run_grid
from sat_attitude_env.rllib import make_rllib_env


def _job(scenario):
    # One tiny benchmark job (baselines only): scenario, seeds, orbits,
    # agents, train timesteps, train dir, record_every, transient orbits.
    return (scenario, [0, 1], 0.01, [], 0, None, 0, 0.0)


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "trace"} for r in rows]


def test_local_process_grid_matches_serial():
    jobs = [_job("paper"), _job("robust")]
    serial = run_grid(_run_scenario, jobs, workers=1)
    parallel = run_grid(_run_scenario, jobs, workers=2)
    assert _strip(parallel[0]) == _strip(serial[0]) and _strip(parallel[1]) == _strip(serial[1])
    assert [r["scenario"] for r in serial[1]] == ["robust"] * 4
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
    remote = run_grid(_run_scenario, jobs, ray_address="local")
    local = run_grid(_run_scenario, jobs, workers=1)
    assert [_strip(r) for r in remote] == [_strip(r) for r in local]


def test_rllib_env_through_rays_registry_inside_a_task(ray_local):
    from sat_attitude_env.rllib import register_rllib_env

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
