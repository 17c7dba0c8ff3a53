"""The linear state-space actor (agents/linear_actor.py) and its CRN policy search (agents/crn_search.py)."""

import json

import numpy as np
import pytest

from agents.crn_search import SearchConfig, curves, design_kwargs, initial_theta, search
from agents.errors import AgentLoadError, RunDirError
from agents.linear_actor import ActorParams, LinearActor, load_actor, save_actor
from baselines.lqg import LQGBaseline, design_lqg
from sat_attitude_env.scenarios import make_env

# Tolerance on normalised actions (wheel torque / 0.1 N m rating; typical wheel
# actions are ~1e-3, so this is ~1e-5 of them): the actor repeats lqg_step's
# arithmetic in the same order, so it gives the same bits on one machine (0.0
# measured on AMD EPYC); the bound is not 0 because the designs (Riccati
# solutions) may differ in the last bits between CPUs and LAPACK builds.  A 1 %
# change of the LQR gain moves the actions 1.4e-5 (test_wrong_gain_is_seen).
ACTION_TOL = 1e-8


@pytest.fixture(scope="module")
def design():
    return design_lqg()


def _fly_both(design, scenario, seeds, steps):
    """LQGBaseline drives the satellites; the actor reads the same observations.
    Returns the largest |action difference| at step 0 and over all steps."""
    n = len(seeds)
    env = make_env(scenario, n, orbits=1.0)
    obs, _ = env.reset(seed=list(seeds))
    lqg, actor = LQGBaseline(design=design), LinearActor.from_lqg(design)
    first = worst = 0.0
    for k in range(steps):
        a, b = lqg.act(obs), actor.act(obs)
        d = float(np.abs(a.astype(np.float64) - b).max())
        first = d if k == 0 else first
        worst = max(worst, d)
        obs, *_ = env.step(a)
    env.close()
    return first, worst


def test_lqg_initialised_actor_reproduces_lqg(design):
    # 600 steps: inside the time-varying start-up schedule, with removal and coils active.
    first, worst = _fly_both(design, "generalization", range(300, 304), 600)
    assert first <= ACTION_TOL
    assert worst <= ACTION_TOL


def test_past_the_start_up_schedule(design):
    # The schedule ends after design.gain_schedule.shape[0] steps; the steady gain follows.
    n_sched = design.gain_schedule.shape[0]
    short = design_lqg(transient_orbits=0.02)  # ~116 steps of schedule
    assert short.gain_schedule.shape[0] < 200 < n_sched
    first, worst = _fly_both(short, "paper", range(2), 400)
    assert worst <= ACTION_TOL


def test_wrong_gain_is_seen(design):
    # The comparison can fail: a 1 % change of the LQR gain moves the actions beyond the tolerance.
    p = ActorParams.from_design(design)
    bad = ActorParams(p.transition, p.torque_input, p.kalman_gain, p.gain_schedule, 1.01 * p.feedback,
                      p.feedforward, p.wheel_coupling, p.removal_time_constant)
    env = make_env("paper", 1, orbits=1.0)
    obs, _ = env.reset(seed=0)
    lqg, actor = LQGBaseline(design=design), LinearActor(bad, design.config)
    worst = 0.0
    for _ in range(50):
        a, b = lqg.act(obs), actor.act(obs)
        worst = max(worst, float(np.abs(a.astype(np.float64) - b).max()))
        obs, *_ = env.step(a)
    assert worst > 100 * ACTION_TOL


def test_population_rows_match_single_actors(design):
    other = design_lqg(**design_kwargs(initial_theta() + 0.3))
    pa, pb = ActorParams.from_design(design), ActorParams.from_design(other)
    env = make_env("paper", 4, orbits=1.0)
    obs, _ = env.reset(seed=[0, 1, 0, 1])
    pop = LinearActor([pa, pb], design.config, row_params=[0, 0, 1, 1])
    a_single, b_single = LinearActor(pa, design.config), LinearActor(pb, design.config)
    a_single.reset(num_envs=2)
    b_single.reset(num_envs=2)
    for _ in range(30):
        out = pop.act(obs)
        np.testing.assert_array_equal(out[:2], a_single.act(obs[:2]))
        np.testing.assert_array_equal(out[2:], b_single.act(obs[2:]))
        obs, *_ = env.step(out)


def test_save_load_roundtrip_and_corruption(tmp_path, design):
    actor = LinearActor.from_lqg(design, name="lin")
    d = save_actor(actor, tmp_path / "a", extra={"note": "test"})
    loaded = load_actor(d)
    assert loaded.name == "lin"
    for k, v in actor.params[0].arrays().items():
        np.testing.assert_array_equal(v, loaded.params[0].arrays()[k])
    obs = np.zeros((1, actor.obs_dim))
    obs[0, actor.observation_names.index("wheel_momentum_3")] = design.config.bias_momentum
    obs[0, actor.observation_names.index("cos_orbit_phase")] = 1.0
    np.testing.assert_array_equal(actor.act(obs), loaded.act(obs))
    # A changed byte is refused before anything is read.
    raw = bytearray((d / "actor.npz").read_bytes())
    raw[-10] ^= 0xFF
    (d / "actor.npz").write_bytes(bytes(raw))
    with pytest.raises(AgentLoadError, match="actor.npz"):
        load_actor(d)
    # An object array (a pickle inside the npz) is refused even unverified.
    arrays = actor.params[0].arrays()
    arrays["feedback"] = np.array([object()] * 18, dtype=object).reshape(3, 6)
    np.savez(d / "actor.npz", **arrays)
    with pytest.raises(AgentLoadError, match="actor.npz"):
        load_actor(d, verify=False)
    meta = json.loads((d / "actor.json").read_text())
    meta["format"] = "something-else"
    (d / "actor.json").write_text(json.dumps(meta))
    with pytest.raises(AgentLoadError, match="actor.json"):
        load_actor(d, verify=False)


def test_bad_inputs(design):
    p = ActorParams.from_design(design)
    with pytest.raises(ValueError, match="feedback"):
        ActorParams(p.transition, p.torque_input, p.kalman_gain, p.gain_schedule, p.feedback[:2],
                    p.feedforward, p.wheel_coupling, p.removal_time_constant)
    with pytest.raises(ValueError, match="kalman_gain"):
        ActorParams(p.transition, p.torque_input, np.full((12, 2), np.nan), p.gain_schedule, p.feedback,
                    p.feedforward, p.wheel_coupling, p.removal_time_constant)
    with pytest.raises(ValueError, match="removal_time_constant"):
        ActorParams(p.transition, p.torque_input, p.kalman_gain, p.gain_schedule, p.feedback,
                    p.feedforward, p.wheel_coupling, -1.0)
    actor = LinearActor(p, design.config)
    with pytest.raises(ValueError, match="observation"):
        actor.act(np.full((1, actor.obs_dim), np.nan))
    with pytest.raises(ValueError, match="row_params"):
        LinearActor([p], design.config, row_params=[0, 1])
    with pytest.raises(ValueError, match="pairs"):
        SearchConfig(pairs=0)
    with pytest.raises(ValueError, match="searched"):
        SearchConfig(searched=("q_bogus",))
    with pytest.raises(ValueError, match="unknown search setting"):
        SearchConfig.from_dict({"pairz": 2})


def test_initial_theta_is_the_lqg_design(design):
    # exp(log(w)) is w to round-off, so the matrices agree to round-off of their largest entry.
    d = design_lqg(**design_kwargs(initial_theta()))
    for ours, theirs in ((d.feedback, design.feedback), (d.kalman_gain, design.kalman_gain)):
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())


def test_tiny_search_run(tmp_path):
    cfg = SearchConfig(train_days=2, val_days=2, pairs=1, day_orbits=1.1, iterations=1, curve_seeds=1,
                       curve_scenarios=("paper",), curve_orbits=1.1)
    out = tmp_path / "run"
    final = search(cfg, out, log=lambda s: None)
    actor = load_actor(final)
    assert (out / "curve.jsonl").is_file() and (out / "progress.jsonl").is_file()
    first = json.loads((out / "curve.jsonl").read_text().splitlines()[0])
    assert first["iteration"] == 0 and first["env_steps"] > 0
    # The curve's step-0 point is the LQG's figure: the initial actor is the LQG.
    from sat_attitude_env.evaluation import evaluate, summarize
    lqg = summarize(evaluate(LQGBaseline(), "paper", seeds=[0], orbits=1.1))["worst_axis_max_rad"]
    assert abs(first["paper"]["worst_axis_max_rad"] - lqg) <= 1e-9
    assert actor.obs_dim > 0
    data = curves([out], str(tmp_path / "c"))
    assert (tmp_path / "c.png").is_file() and list(data.values())[0][0]["iteration"] == 0
    # A second run into the same directory is refused without --resume; nothing is deleted.
    with pytest.raises(RunDirError):
        search(cfg, out, log=lambda s: None)
    assert (out / "final" / "actor.npz").is_file()
    # Resuming a finished run changes nothing and gives the same actor.
    again = load_actor(search(cfg, out, resume=True, log=lambda s: None))
    np.testing.assert_array_equal(again.params[0].feedback, actor.params[0].feedback)
