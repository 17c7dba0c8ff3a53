"""The environment contracts, run over every registered task
(``tests/conftest.py``): Gymnasium's and SB3's checkers, the vector
environment equal to single environments bit for bit (autoreset in both
modes), bad input refused with nothing changed, same seed same trajectory."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env


def single(case, **kwargs):
    return gym.make(case.env_id, **kwargs).unwrapped


def vector(case, num_envs, **kwargs):
    return gym.make_vec(case.env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs).unwrapped


def same_info(vinfo, i, info):
    """Sub-environment ``i`` of the batched ``vinfo`` is the single ``info``."""
    for key, value in info.items():
        if key == "reward_terms":
            assert vinfo["_reward_terms"][i]
            for name, v in value.items():
                assert vinfo["reward_terms"][name][i] == v, name
        elif np.ndim(value) == 0:
            assert vinfo[key][i] == value, key
        else:
            np.testing.assert_array_equal(vinfo[key][i], value, err_msg=key)


def test_every_registered_task_has_a_case(task):
    assert task.env_id in gym.registry and task.short, f"add {task.env_id} to tests/conftest.py CASES"


def test_gymnasium_check_env_without_warnings(task):
    env = single(task)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, skip_render_check=True)


def test_sb3_check_env_without_warnings(task):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(gym.make(task.env_id), warn=True)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_env_matches_single_envs(task_variant, mode):
    case, kwargs = task_variant
    n, seed = 3, 100
    common = dict(case.short, **kwargs)
    venv = vector(case, n, autoreset_mode=mode, **common)
    singles = [single(case, **common) for _ in range(n)]
    rng = np.random.default_rng(0)
    vobs, vinfo = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=seed + i)
        np.testing.assert_array_equal(vobs[i], obs)
        same_info(vinfo, i, info)
    pending = [False] * n
    ends = 0
    for _ in range(case.steps):
        actions = rng.uniform(-0.03, 0.03, (n, 6))
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if mode == "NextStep" and pending[i]:
                obs, info = env.reset()
                rew, term, trunc = 0.0, False, False
                pending[i] = False
            else:
                obs, rew, term, trunc, info = env.step(actions[i])
                if term or trunc:
                    ends += 1
                    if mode == "NextStep":
                        pending[i] = True
                    else:
                        assert vinfo["_final_obs"][i]
                        np.testing.assert_array_equal(vinfo["final_obs"][i], obs)
                        same_info(vinfo["final_info"], i, info)
                        obs, info = env.reset()
            np.testing.assert_array_equal(vobs[i], obs, err_msg=f"env {i}")
            assert vrew[i] == rew and vterm[i] == term and vtrunc[i] == trunc
            same_info(vinfo, i, info)
        if hasattr(venv, "plans"):
            assert venv.plans == [env.plan for env in singles]
    assert ends >= 4


def test_yaw_is_observed_only_where_measured(task):
    # A yaw about the nadir at the start changes no observed column but
    # the measured yaw (full-state tasks).
    a, b = single(task, earth_sensor_sigma=0.0), single(task, earth_sensor_sigma=0.0)
    oa, _ = a.reset(seed=3, options={"attitude": (0.0, 0.0, 0.0)})
    ob, _ = b.reset(seed=3, options={"attitude": (0.2, 0.0, 0.0)})
    differ = [name for name, x, y in zip(a.observation_names, oa, ob) if x != y]
    assert differ == (["yaw_measured"] if "yaw_measured" in a.observation_names else [])


def test_same_seed_same_trajectory_bit_for_bit(task):
    actions = np.random.default_rng(0).uniform(-0.02, 0.02, (300, 6))

    def run(seed):
        env = single(task, tachometer_sigma=1e-3)
        out = [env.reset(seed=seed)[0]]
        for a in actions:
            obs, r, term, trunc, _ = env.step(a)
            out.append(np.r_[obs, r, env.state])
            if term or trunc:
                out.append(env.reset()[0])
        return np.concatenate(out)

    a, b, c = run(42), run(42), run(43)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("action", [np.array([np.nan, 0, 0, 0, 0, 0]), np.array([0, 0, np.inf, 0, 0, 0]),
                                    np.zeros(5), np.zeros((1, 6)), "go", ["0.1", "0", "0", "0", "0", "0"],
                                    np.ones(6, dtype=bool), np.full(6, 0.1 + 0.2j), [0.1, None, 0, 0, 0, 0]])
def test_bad_action_raises_and_leaves_state_unchanged(task, action):
    env, ref = single(task), single(task)
    env.reset(seed=5)
    ref.reset(seed=5)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    np.testing.assert_array_equal(env.state, ref.state)
    a, b = env.step(np.full(6, 0.01)), ref.step(np.full(6, 0.01))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1:4] == b[1:4]


def test_vector_env_bad_input(task):
    venv = vector(task, 2)
    venv.reset(seed=0)
    before = venv.state
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 6)))
    bad = np.zeros((2, 6))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match=r"finite.*\(1, 4\)"):
        venv.step(bad)
    np.testing.assert_array_equal(before, venv.state)
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"spin": 1})
    for kwargs, match in ((dict(num_envs=0), "num_envs"), (dict(num_envs=2, autoreset_mode="sometimes"),
                                                           "autoreset_mode")):
        with pytest.raises(ValueError, match=match):
            gym.make_vec(task.env_id, vectorization_mode="vector_entry_point", **kwargs)


@pytest.mark.parametrize("options, match", [
    ({"yaw": 0.1}, "unknown reset option"),
    ({"attitude": (0.1, 0.2)}, "'attitude'"),
    ({"attitude": (np.nan, 0.0, 0.0)}, "'attitude'"),
    ({"attitude": (1.0, 0.0, 0.0)}, "attitude_limit"),
    ({"body_rate": "fast"}, "'body_rate'"),
    ({"body_rate": (1e-5 + 1j, 0.0, 0.0)}, "'body_rate'"),
    ({"wheel_momentum": (True, False, 12)}, "'wheel_momentum'"),
    ({"wheel_momentum": (100.0, 0.0, 12.0)}, "max_wheel_momentum"),
    ({"time": np.inf}, "'time'"),
    ({"time": 1e20}, "'time'"),
    ("attitude", "dict or None"),
])
def test_bad_reset_options_raise_and_keep_state(task, options, match):
    env = single(task)
    env.reset(seed=0)
    env.step(np.zeros(6))
    before = env.time, tuple(env.state)
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)
    assert (env.time, tuple(env.state)) == before


def test_nonfinite_state_terminates_with_an_observation_in_the_space(task):
    env, venv = single(task), vector(task, 2)
    env.reset(seed=0, options={"body_rate": (1e200, 1e200, 0.0)})
    venv.reset(seed=0, options={"body_rate": (1e200, 1e200, 0.0)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        obs, r, te, _, info = env.step(np.zeros(6))
        vobs, vr, vte, _, vinfo = venv.step(np.zeros((2, 6)))
    assert te and info["state_finite"] is False and np.isfinite(r)
    assert vte.all() and not vinfo["state_finite"].any() and np.isfinite(vr).all()
    # The stand-in observation lies in the observation space, as every other does.
    assert env.observation_space.contains(obs)
    assert all(venv.single_observation_space.contains(o) for o in vobs)


def test_pickle_round_trip_continues_identically(task):
    env = single(task)
    env.reset(seed=11)
    for _ in range(10):
        env.step(np.full(6, 0.01))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(200):
        a, b = env.step(np.full(6, -0.01)), clone.step(np.full(6, -0.01))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
