"""The direct actor (agents.inference) against Stable-Baselines3's predict(): bit for bit."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from agents.inference import UnsupportedActor, extract_actor  # noqa: E402
from agents.policy import load_policy, pretrained_names  # noqa: E402

#: Every shipped agent: a new one is checked as soon as it is shipped.
SHIPPED = pretrained_names()


@pytest.mark.parametrize("name", SHIPPED)
def test_direct_actor_equals_predict(name):
    model = load_policy(name).model
    actor = extract_actor(model)
    rng = np.random.default_rng(1)
    dim = model.observation_space.shape[0]
    n = 7
    if actor.recurrent:
        state = None
        for step in range(12):
            obs = (3.0 * rng.standard_normal((n, dim))).astype(np.float32)
            starts = rng.random(n) < 0.2 if step else np.ones(n, dtype=bool)
            want, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
            got = actor.act(obs, starts)
            np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(actor.state[0].numpy(), state[0])
            np.testing.assert_array_equal(actor.state[1].numpy(), state[1])
    else:
        obs = (3.0 * rng.standard_normal((64, dim))).astype(np.float32)
        want, _ = model.predict(obs, deterministic=True)
        got = actor.act(obs)
        assert got.dtype == np.float32 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", SHIPPED)
def test_agent_policy_same_actions_both_paths(name):
    """A stretch of act() calls: the direct actor's actions == the predict path's."""
    fast = load_policy(name)
    assert fast._actor is not None
    slow = type(fast)(fast.model, fast.spec, fast.env_id, fast.env_obs_dim, obs_mean=fast._mean,
                      obs_var=fast._std**2, clip_obs=fast._clip, epsilon=0.0, name=name,
                      observation_names=fast.observation_names, direct_actor=False)
    assert slow._actor is None
    rng = np.random.default_rng(2)
    for p in (fast, slow):
        p.reset(seed=0, num_envs=3)
    for k in range(45):
        obs = (1e-3 * rng.standard_normal((3, fast.env_obs_dim))).astype(np.float32)
        np.testing.assert_array_equal(fast.act(obs), slow.act(obs))


def test_holding_call_returns_a_copy_and_checks_the_shape():
    policy = load_policy("ppo") if "ppo" in pretrained_names() else pytest.skip("ppo not shipped")
    obs = np.zeros((2, policy.env_obs_dim), dtype=np.float32)
    policy.reset(num_envs=2)
    a = policy.act(obs)
    b = policy.act(obs)
    b[:] = 5.0
    np.testing.assert_array_equal(policy.act(obs), a)
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.act(np.zeros((2, policy.env_obs_dim + 1)))


def test_unsupported_actor_falls_back_to_predict():
    from stable_baselines3 import PPO

    from agents.vec_env import make_training_env

    env = make_training_env(n_envs=1, agent=dict(history=1, decision_period=10))
    model = PPO("MlpPolicy", env, use_sde=True, n_steps=8, batch_size=8, seed=0)
    with pytest.raises(UnsupportedActor, match="gSDE"):
        extract_actor(model)
