"""The agent's low-pass filter bank (``AgentSpec.filters``): the filter
states follow their recursion, reset per episode and per satellite, reach
the actor identically in training and at evaluation, are saved with the
agent, and train through the imitation warm start."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")
torch = pytest.importorskip("torch")

from agents.policy import AgentPolicy, load_policy  # noqa: E402
from agents.spec import ACTION_DIM, AgentSpec, HistoryBuffer  # noqa: E402
from agents.train import TrainArgs, train  # noqa: E402
from agents.vec_env import make_training_env, vector_env_class  # noqa: E402
from sat_attitude_env import ENV_ID  # noqa: E402

torch.set_num_threads(1)

TAUS = [300.0, 1000.0, 3000.0]
SPEC = {"history": 4, "include_actions": True, "decision_period": 10, "wheel_scale": 0.01, "coil_scale": 0.15,
        "privileged": ["attitude"], "filters": TAUS}


def test_filter_states_follow_the_first_order_recursion_and_reset_per_row():
    spec = AgentSpec.from_dict(SPEC)
    n, d, period = 3, 5, 2.0
    buf = HistoryBuffer(n, d, spec, control_period=period)
    rng = np.random.default_rng(0)
    obs = [rng.standard_normal((n, d)) for _ in range(30)]
    act = [rng.uniform(-1, 1, (n, ACTION_DIM)) for _ in range(30)]
    buf.reset(obs[0])
    # Independent reference: y_k = exp(-T/tau) y_{k-1} + (1 - exp(-T/tau)) u_k
    # per satellite and filter, T = 10 decisions' worth of 2-s periods.
    decay = [math.exp(-10 * period / tau) for tau in TAUS]
    ref_o = [[obs[0][i].astype(np.float32).astype(float) for _ in TAUS] for i in range(n)]
    ref_a = [[np.zeros(ACTION_DIM) for _ in TAUS] for i in range(n)]
    for k in range(1, 30):
        buf.push(obs[k], act[k])
        restart = k == 12
        if restart:  # satellite 1 starts a new episode
            mask = np.array([False, True, False])
            buf.reset(obs[k], mask)
        for i in range(n):
            for j, c in enumerate(decay):
                if restart and i == 1:
                    ref_o[i][j] = obs[k][i].astype(np.float32).astype(float)
                    ref_a[i][j] = np.zeros(ACTION_DIM)
                else:
                    u = obs[k][i].astype(np.float32).astype(float)
                    ref_o[i][j] = c * ref_o[i][j] + (1 - c) * u
                    ref_a[i][j] = c * ref_a[i][j] + (1 - c) * act[k][i].astype(np.float32).astype(float)
        np.testing.assert_allclose(buf.filt_obs, np.array(ref_o), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(buf.filt_act, np.array(ref_a), rtol=1e-12, atol=1e-15)
    x = buf.stacked()
    base = 4 * (d + ACTION_DIM)
    assert x.shape == (n, spec.actor_dim(d)) == (n, base + 3 * (d + ACTION_DIM)) and x.dtype == np.float32
    np.testing.assert_array_equal(x[:, base:base + 3 * d], buf.filt_obs.reshape(n, -1).astype(np.float32))
    np.testing.assert_array_equal(x[:, base + 3 * d:], buf.filt_act.reshape(n, -1).astype(np.float32))
    # Without filters nothing is appended and no filter state exists.
    plain = HistoryBuffer(n, d, AgentSpec(history=4, include_actions=True))
    plain.reset(obs[0])
    assert plain.stacked().shape == (n, base) and plain.filt_obs is None


def test_filter_settings_are_checked_and_round_trip():
    spec = AgentSpec.from_dict(SPEC)
    assert spec.filters == tuple(TAUS)
    assert AgentSpec.from_dict(spec.to_dict()) == spec
    assert json.loads(json.dumps(spec.to_dict()))["filters"] == TAUS
    # Without filters the manifest is the one written before they existed.
    assert "filters" not in AgentSpec(history=2).to_dict()
    np.testing.assert_allclose(spec.filter_gains(1.0), [1 - math.exp(-10 / t) for t in TAUS], rtol=1e-12)
    for bad in ([0.0], [-300.0], [float("inf")], [300.0, 300.0], "300", [True], ["x"]):
        with pytest.raises(ValueError, match="AgentSpec.filters"):
            AgentSpec(filters=bad)
    with pytest.raises(ValueError, match="control_period"):
        HistoryBuffer(1, 7, spec)
    with pytest.raises(ValueError, match="control_period"):
        spec.filter_gains(0.0)
    space = spec.observation_space(vector_env_class(ENV_ID)(1).single_observation_space)
    assert space.shape == (spec.actor_dim(7) + 3,)


class _Recorder:
    """A stand-in model: records what the actor would read, plays set actions."""

    def __init__(self, actions):
        self.actions, self.seen = list(actions), []

    def predict(self, x, deterministic=True):
        self.seen.append(np.array(x))
        return self.actions[len(self.seen) - 1], None


def test_training_path_equals_evaluation_path_bit_for_bit():
    """The stacked observation (history and filter states) the training
    environment gives equals the one AgentPolicy builds from the 1-s
    observations of the same simulation, for every decision of an episode
    and every satellite; at the episode's end training restarts the
    filters at the new first observation."""
    n, decisions = 2, 40
    spec = AgentSpec.from_dict(SPEC)
    env_kwargs = {"episode_orbits": 0.05, "randomization": {"sensor_noise_scale": [1.0, 2.0]}}
    rng = np.random.default_rng(3)
    actions = [rng.uniform(-1, 1, (n, ACTION_DIM)).astype(np.float32) for _ in range(decisions)]
    venv = make_training_env(n_envs=n, env_kwargs=env_kwargs, agent=spec.to_dict(), seed=7, monitor=False)
    actor_dim, history = spec.actor_dim(7), 4 * 13
    train_obs = [venv.reset()[:, :actor_dim]]
    end = None
    for k, a in enumerate(actions[:-1]):
        obs, _, dones, _ = venv.step(a)
        train_obs.append(obs[:, :actor_dim])
        if dones.any() and end is None:
            end = k + 1
            # Filter-major: 3 x 7 observation states, then 3 x 6 action states.
            f_obs = obs[:, history:history + 21].reshape(n, 3, 7)
            f_act = obs[:, history + 21:actor_dim].reshape(n, 3, 6)
            for i in range(n):
                if dones[i]:  # restarted: observation states = the new first observation, actions 0
                    np.testing.assert_array_equal(f_obs[i], np.tile(obs[i, 3 * 7:4 * 7], (3, 1)))
                    np.testing.assert_array_equal(f_act[i], 0.0)
            assert dones.all()  # equal episode lengths (the per-row reset: the first test)
    assert end is not None and end > 20, "the episode should end inside the run (0.05 orbit)"

    from agents.vec_env import agent_sat_vec_env

    sim = agent_sat_vec_env(n, ENV_ID, env_kwargs, AgentSpec()).sim  # 1-s steps, same randomisation
    obs, _ = sim.reset(seed=[7, 8])
    model = _Recorder(actions)
    policy = AgentPolicy(model, spec, ENV_ID, 7, direct_actor=False, control_period=1.0)
    policy.reset(num_envs=n)
    for _ in range((end - 1) * 10 + 1):
        obs, *_ = sim.step(policy.act(obs))
    assert len(model.seen) == end
    for k, (want, got) in enumerate(zip(train_obs, model.seen)):
        # predict() is given the training layout, the privileged columns zero.
        np.testing.assert_array_equal(got[:, :actor_dim], want, err_msg=f"decision {k}")
    assert not np.array_equal(train_obs[end - 1][:, history:], train_obs[1][:, history:])


def test_checkpoint_state_carries_the_filters():
    venv = make_training_env(n_envs=2, env_kwargs={"episode_orbits": 0.05}, agent=SPEC, seed=0, monitor=False)
    venv.reset()
    for _ in range(5):
        venv.step(np.full((2, 6), 0.3, dtype=np.float32))
    state = venv.get_state()
    other = make_training_env(n_envs=2, env_kwargs={"episode_orbits": 0.05}, agent=SPEC, seed=1, monitor=False)
    other.reset()
    other.set_state(state)
    np.testing.assert_array_equal(other.history.filt_obs, venv.history.filt_obs)
    np.testing.assert_array_equal(other.history.filt_act, venv.history.filt_act)


def test_warm_start_with_filters_trains_saves_and_replays(tmp_path):
    entry = {"n_envs": 2, "n_timesteps": 0, "policy": "AsymmetricMlpPolicy",
             "normalize": "{'norm_obs': True, 'norm_reward': True}",
             "env_wrapper": [{"agents.wrappers.AgentWrapper": {"spec": SPEC}}],
             "env_kwargs": {"episode_orbits": 0.05}, "gamma": 0.99, "n_steps": 64, "batch_size": 64,
             "n_epochs": 1, "policy_kwargs": "dict(net_arch=dict(pi=[16], vf=[16]), log_std_init=-3.0)",
             "warm_start": {"expert": "lqg", "n_envs": 2, "orbits": 0.1, "epochs": 5, "batch_size": 32,
                            "dagger_iterations": 1, "dagger_epochs": 1, "noise": 0.05}}
    path = tmp_path / "h.yml"
    path.write_text(yaml.safe_dump({ENV_ID: entry}))
    run = tmp_path / "mem"
    model = train(TrainArgs(algo="ppo", hyperparams=str(path), timesteps=0, out=str(run), eval_freq=0,
                            progress_bar=False))
    actor_dim = (4 + 3) * 13
    assert model.policy.mlp_extractor.policy_net[0].in_features == actor_dim
    manifest = json.loads((run / "run.json").read_text())
    assert manifest["agent"]["filters"] == TAUS
    loaded = load_policy(run)
    assert loaded.spec == AgentSpec.from_dict(SPEC) and loaded._actor_dim == actor_dim
    assert loaded._actor is not None and loaded.control_period == 1.0
    # Built without a control period, a policy takes its environment's.
    assert AgentPolicy(loaded.model, loaded.spec, ENV_ID, 7).control_period == 1.0
    # The loaded agent acts on 1-s observations of a batch, each satellite its own filters.
    loaded.reset(num_envs=3)
    obs = np.zeros((3, 7), dtype=np.float32)
    obs[:, 3:5] = 0.0
    obs[:, 5] = 1.0
    obs[1, 0] = 1e-3
    for _ in range(30):
        a = loaded.act(obs)
    assert a.shape == (3, 6) and np.all(np.isfinite(a))
    f = loaded._history.filt_obs
    assert f[1, 0, 0] == pytest.approx(1e-3) and f[0, 0, 0] == 0.0 and np.all(np.isfinite(f))


def test_rl_zoo_wrapper_gives_the_batched_paths_filter_states():
    """AgentWrapper (one 1-s environment, the RL Zoo path) builds the same
    agent observation, filters included, as the batched training path."""
    from agents.vec_env import agent_sat_vec_env
    from agents.wrappers import AgentWrapper, VecAgentWrapper
    from sat_attitude_env import EarthPointingEnv

    spec = AgentSpec.from_dict(SPEC | {"privileged": []})
    kwargs = {"episode_orbits": 0.05}
    venv = VecAgentWrapper(agent_sat_vec_env(1, ENV_ID, kwargs, spec), spec)
    zoo = AgentWrapper(EarthPointingEnv(**kwargs), spec)
    venv.seed(4)
    got_v = venv.reset()
    got_z, _ = zoo.reset(seed=4)
    assert zoo.observation_space.shape == got_z.shape == (spec.actor_dim(7),)
    rng = np.random.default_rng(1)
    for _ in range(20):
        # The single environment's observations can differ from the vector
        # environment's in the last float32 bit; the layout and the filters agree.
        np.testing.assert_allclose(got_z, got_v[0], rtol=1e-5, atol=1e-9)
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        got_v, *_ = venv.step(a[None])
        got_z, *_ = zoo.step(a)
    assert np.abs(got_z[4 * 13:]).max() > 0
