"""The Gymnasium interface: spaces, checks, seeding, bad input, vectorisation."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import sat_attitude_env
from sat_attitude_env import DomainRandomization, EarthPointingEnv, EarthPointingVectorEnv

def test_module_prefix_make_and_make_vec():
    env = gym.make("sat_attitude_env:sat_attitude_env/EarthPointing-v0")
    assert isinstance(env.unwrapped, EarthPointingEnv)
    venv = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=4, vectorization_mode="vector_entry_point",
                        episode_orbits=0.5)
    assert isinstance(venv.unwrapped, EarthPointingVectorEnv)
    assert venv.unwrapped.config.episode_orbits == 0.5
    obs, info = venv.reset(seed=1)
    assert obs.shape == (4, 7) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)


def test_spaces_and_names():
    env = gym.make(sat_attitude_env.ENV_ID)
    names = env.unwrapped.observation_names
    assert names == ("roll_measured", "pitch_measured", "wheel_momentum_1", "wheel_momentum_2",
                     "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase")
    assert env.observation_space.shape == (7,) and env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    assert env.action_space == gym.spaces.Box(-1, 1, (6,), np.float32)
    full = gym.make(sat_attitude_env.FULL_STATE_ENV_ID)
    assert full.unwrapped.observation_names[7] == "yaw_measured"
    extra = EarthPointingEnv(observe_last_action=True, observe_magnetometer=True)
    assert extra.observation_space.shape == (16,)
    obs, _ = extra.reset(seed=0)
    assert extra.observation_space.contains(obs)


def test_full_state_observes_yaw():
    env = EarthPointingEnv(full_state=True, earth_sensor_sigma=0.0)
    obs, _ = env.reset(seed=0, options={"attitude": (0.1, 0.0, 0.0)})
    assert obs[7] == pytest.approx(0.1, abs=1e-7)


def test_reset_options_set_the_state_exactly():
    env = EarthPointingEnv()
    obs, info = env.reset(seed=0, options={"attitude": (0.01, -0.02, 0.03), "body_rate": (1e-5, 2e-5, -3e-5),
                                           "wheel_momentum": (0.1, 0.2, 11.0), "time": 500.0})
    np.testing.assert_allclose(info["attitude"], (0.01, -0.02, 0.03), atol=1e-15)
    np.testing.assert_allclose(info["body_rate"], (1e-5, 2e-5, -3e-5), atol=1e-18)
    np.testing.assert_array_equal(info["wheel_momentum"], (0.1, 0.2, 11.0))
    assert info["time"] == 500.0
    cu = np.cos(env.config.orbit_rate * 500.0)
    assert obs[5] == pytest.approx(cu, abs=1e-7)


def test_out_of_range_actions_give_exactly_the_clipped_result():
    rng = np.random.default_rng(2)
    env, ref = EarthPointingEnv(), EarthPointingEnv()
    env.reset(seed=9)
    ref.reset(seed=9)
    for _ in range(20):
        a = rng.uniform(-5, 5, 6)
        x, y = env.step(a), ref.step(np.clip(a, -1, 1))
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
        np.testing.assert_array_equal(x[4]["wheel_torque"], y[4]["wheel_torque"])
        assert np.all(np.abs(x[4]["wheel_torque"]) <= env.config.max_wheel_torque)
        assert np.all(np.abs(x[4]["dipole"]) <= env.config.max_dipole)


def test_wheel_momentum_saturates_exactly_at_the_limit():
    env = EarthPointingEnv(max_wheel_momentum=0.05, attitude_limit=1.5, initial_wheel_range=0.0)
    env.reset(seed=0, options={"wheel_momentum": (0.0, 0.0, 12.0)})
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([1, -1, 1, 0, 0, 0], dtype=np.float32))
    np.testing.assert_allclose(info["wheel_momentum"], (0.05, -0.05, 12.05), atol=1e-15)
    np.testing.assert_allclose(info["wheel_torque"], 0.0, atol=1e-14)
    obs = env.step(np.array([-1, 1, -1, 0, 0, 0], dtype=np.float32))[0]
    assert obs[2] == pytest.approx(0.05 - 0.1, abs=1e-6)


def test_reward_terms_bounds_and_truncation():
    env = EarthPointingEnv(episode_orbits=0.01)
    env.reset(seed=0)
    steps, last = 0, None
    while True:
        obs, r, te, tr, info = env.step(np.full(6, 0.01))
        steps += 1
        t = info["reward_terms"]
        assert r == pytest.approx(t["attitude"] + t["wheel_effort"] + t["coil_effort"])
        assert -0.02 <= r <= 1.0
        assert ("is_success" in info) == (te or tr)
        if te or tr:
            last = (te, tr, info)
            break
    assert steps == env.config.episode_steps == 70
    assert last[1] and not last[0]
    assert t["wheel_effort"] == pytest.approx(-0.01 * 1e-4)


def test_termination_and_success():
    env = EarthPointingEnv(attitude_limit=0.02, episode_orbits=1.0)
    env.reset(seed=0, options={"attitude": (0.0, 0.0, 0.019)})
    for k in range(5000):
        _, _, te, tr, info = env.step(np.array([0, 0, -1, 0, 0, 0], dtype=np.float32))
        if te or tr:
            break
    assert te and not tr and info["is_success"] is False
    assert abs(info["attitude"][2]) > 0.02
    # A perfect satellite with no torques and no error succeeds.
    env = EarthPointingEnv(gravity_gradient=False, disturbance=False, magnetic_field=None,
                           episode_orbits=0.4, settle_time=100.0)
    env.reset(seed=0, options={"attitude": (0, 0, 0), "body_rate": (0, 0, 0), "wheel_momentum": (0, 0, 12)})
    while True:
        _, _, te, tr, info = env.step(np.zeros(6))
        if te or tr:
            break
    assert tr and info["is_success"] is True


def test_settle_window_counts_from_the_episode_start():
    # Torque-free pitch drift from 3e-3 rad through zero: above the 2e-3 rad
    # tolerance only before settle_time.  A late start time must not make
    # the early part count.
    env = EarthPointingEnv(gravity_gradient=False, disturbance=False, magnetic_field=None,
                           earth_sensor_sigma=0.0, episode_orbits=0.2, settle_time=1000.0)
    env.reset(seed=0, options={"time": 1e5, "attitude": (0.0, 0.0, 3e-3), "body_rate": (0.0, 0.0, -3e-6),
                               "wheel_momentum": (0.0, 0.0, 12.0)})
    while True:
        _, _, te, tr, info = env.step(np.zeros(6))
        if te or tr:
            break
    assert tr and info["is_success"] is True
    assert 1e-3 < env._state.worst[0] < 2e-3


def test_render_rgb_array():
    pytest.importorskip("matplotlib")
    env = gym.make(sat_attitude_env.ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(6, dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0


def test_domain_randomisation_draws_within_ranges():
    dr = DomainRandomization(inertia=0.1, bias_momentum=0.05, disturbance_scale=(1, 3),
                             sensor_noise_scale=(2, 2))
    env = EarthPointingEnv(randomization=dr)
    draws = []
    for seed in range(20):
        env.reset(seed=seed)
        sat = env.satellite
        scale = sat["disturbance_a0"][2] / env.config.disturbance_a0[2]
        draws.append(sat["inertia"] + (sat["bias_momentum"], scale, sat["earth_sensor_sigma"]))
    d = np.array(draws)
    nominal = np.array([860, 850, 200])
    assert np.all(np.abs(d[:, :3] / nominal - 1) <= 0.1) and d[:, :3].std(0).min() > 0
    assert np.all(np.abs(d[:, 3] / 12 - 1) <= 0.05)
    assert np.all((d[:, 4] >= 1) & (d[:, 4] <= 3))
    np.testing.assert_allclose(d[:, 5], 2 * env.config.earth_sensor_sigma)
    # Off by default.
    plain = EarthPointingEnv()
    plain.reset(seed=0)
    assert plain.satellite["inertia"] == (860.0, 850.0, 200.0)


def test_vector_env_unseeded_reset_continues_like_single_envs():
    n = 3
    venv = EarthPointingVectorEnv(num_envs=n)
    singles = [EarthPointingEnv() for _ in range(n)]
    venv.reset(seed=7)
    for i, env in enumerate(singles):
        env.reset(seed=7 + i)
    for _ in range(3):
        vobs, _ = venv.reset()
        np.testing.assert_array_equal(vobs, np.stack([env.reset()[0] for env in singles]))
    fresh = EarthPointingVectorEnv(num_envs=n)
    a, _ = fresh.reset()
    b, _ = EarthPointingVectorEnv(num_envs=n).reset()
    assert not np.array_equal(a, b)  # first unseeded reset: OS entropy


def test_step_after_the_end_warns():
    env = EarthPointingEnv(episode_orbits=0.001)
    env.reset(seed=0)
    while not any(env.step(np.zeros(6))[2:4]):
        pass
    with pytest.warns(UserWarning, match="after the episode ended"):
        env.step(np.zeros(6))


def test_vector_env_bad_seed_names_it():
    venv = EarthPointingVectorEnv(num_envs=2)
    for seed in ("x", [0, "y"], [1], 1.5):
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=seed)


def test_no_success_without_a_settled_window():
    # An episode no longer than settle_time has nothing to judge.
    env = EarthPointingEnv(episode_orbits=0.1, settle_time=1000.0, earth_sensor_sigma=0.0)
    assert env.config.episode_steps * env.config.control_period <= 1000.0
    env.reset(seed=0, options={"attitude": (0.0, 0.0, 0.0), "body_rate": (0.0, 0.0, 0.0)})
    while True:
        _, _, te, tr, info = env.step(np.zeros(6))
        if te or tr:
            break
    assert tr and info["is_success"] is False


def test_disturbance_randomisation_is_seeded_and_within_its_ranges():
    dr = DomainRandomization.generalization_scenario()
    env = EarthPointingEnv(randomization=dr)
    cfg = env.config
    a0, a1, a2 = (np.array(v) for v in (cfg.disturbance_a0, cfg.disturbance_a1, cfg.disturbance_a2))
    draws = []
    for seed in range(40):
        env.reset(seed=seed)
        sat = env.satellite
        d0, d1, d2 = (np.array(sat[f"disturbance_a{k}"]) for k in range(3))
        assert np.all(np.abs(d0) <= 3.0 * np.abs(a0) + 1e-18)
        assert np.all(np.hypot(d1, d2) <= 3.0 * np.hypot(a1, a2) * (1 + 1e-12))
        draws.append(np.concatenate([d0, d1, d2]))
    draws = np.array(draws)
    # Signs and phases vary: every coefficient takes both signs over 40 episodes.
    assert np.all(draws.max(0) > 0) and np.all(draws.min(0) < 0)
    # Same seed, same draw, same trajectory, bit for bit.
    env2 = EarthPointingEnv(randomization=dr)
    env.reset(seed=7)
    env2.reset(seed=7)
    assert env.satellite == env2.satellite
    for _ in range(50):
        a, b = env.step(np.full(6, 0.01)), env2.step(np.full(6, 0.01))
        np.testing.assert_array_equal(a[0], b[0])
    # The drawn torque is what acts (info reports the applied disturbance).
    u = cfg.orbit_rate * env.time
    sat = env.satellite
    expected = (np.array(sat["disturbance_a0"]) + np.array(sat["disturbance_a1"]) * np.cos(u)
                + np.array(sat["disturbance_a2"]) * np.sin(u))
    np.testing.assert_allclose(a[4]["disturbance_torque"], expected, rtol=1e-12)
    # Off by default, and the paper's scenario draws nothing extra: its seeds are unchanged.
    plain = EarthPointingEnv()
    plain.reset(seed=0)
    assert plain.satellite["disturbance_a0"] == cfg.disturbance_a0


def test_info_keys_select_what_info_holds():
    env = EarthPointingEnv(info_keys=("attitude",))
    _, info = env.reset(seed=0)
    assert set(info) == {"attitude"}
    _, _, _, _, info = env.step(np.zeros(6))
    assert set(info) == {"attitude"}
    full = EarthPointingEnv()
    full.reset(seed=0)
    np.testing.assert_array_equal(info["attitude"], full.step(np.zeros(6))[4]["attitude"])
    venv = EarthPointingVectorEnv(num_envs=2, info_keys=())
    venv.reset(seed=0)
    assert venv.step(np.zeros((2, 6)))[4] == {}
    for bad in (("yaw",), b"attitude", "attitude", (1, 2)):
        with pytest.raises(ValueError, match="info_keys"):
            EarthPointingEnv(info_keys=bad)


def test_kernels_run_as_plain_python(printed_array):
    # NUMBA_DISABLE_JIT=1 runs the kernels as the Python they are written
    # in: same numbers (to libm's last bit) on a short case.
    code = (
        "import json, numpy as np, sat_attitude_env\n"
        "env = sat_attitude_env.EarthPointingEnv(magnetic_field='tilted_dipole', observe_magnetometer=True,"
        " randomization=sat_attitude_env.DomainRandomization.generalization_scenario(field_error=False))\n"
        "env.reset(seed=3)\n"
        "rows = [np.r_[o, i['attitude']] for o, _, _, _, i in (env.step(np.full(6, 0.02)) for _ in range(20))]\n"
        "print(json.dumps(np.array(rows).tolist()))\n"
    )
    np.testing.assert_allclose(printed_array(code, True), printed_array(code, False), rtol=1e-12, atol=1e-15)


def test_igrf_field_is_the_igrf_along_the_orbit():
    # With the body on the orbit frame the body field is the orbit-frame IGRF
    # field of sat_attitude_env.igrf (tested there against ppigrf).
    pytest.importorskip("ppigrf", reason="the igrf extra (ppigrf) is not installed")
    from sat_attitude_env.igrf import earth_rotation_angle, igrf_field_orbit, igrf_model

    env = EarthPointingEnv(magnetic_field="igrf", raan_deg=40.0, igrf_epoch=2021.3, gravity_gradient=False,
                           disturbance=False)
    cfg = env.config
    _, info = env.reset(seed=0, options={"attitude": (0.0, 0.0, 0.0), "time": 1234.0})
    inc, raan = np.radians(cfg.inclination_deg), np.radians(cfg.raan_deg)
    expected = igrf_field_orbit(1234.0, cfg.orbit_radius, cfg.orbit_rate, np.cos(inc), np.sin(inc),
                                np.cos(raan), np.sin(raan), earth_rotation_angle(2021.3),
                                7.2921159e-5, igrf_model(2021.3))
    np.testing.assert_allclose(info["magnetic_field"], expected, rtol=1e-12)
    assert 1e-5 < np.linalg.norm(expected) < 6e-5
    # Fewer degrees: close to the full field (the dipole dominates), not equal.
    low = EarthPointingEnv(magnetic_field="igrf", raan_deg=40.0, igrf_epoch=2021.3, igrf_degree=1)
    _, info1 = low.reset(seed=0, options={"attitude": (0.0, 0.0, 0.0), "time": 1234.0})
    diff = np.linalg.norm(info1["magnetic_field"] - expected) / np.linalg.norm(expected)
    assert 1e-3 < diff < 0.5


def test_observing_more_does_not_change_the_earth_sensor_noise():
    # Every sensor draws from its own stream: a full-state, magnetometer or
    # noisy-tachometer layout sees the same roll and pitch (and flies the
    # same trajectory under the same actions) as the yaw-blind one.
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (300, 6)) * np.array([1e-3, 1e-3, 1e-3, 0.1, 0.1, 0.1])
    envs = [EarthPointingEnv(**kw) for kw in (dict(), dict(full_state=True),
                                                  dict(observe_magnetometer=True, tachometer_sigma=1e-3))]
    for env in envs:
        env.reset(seed=21)
    for a in actions:
        (o0, *_, i0), (o1, *_, i1), (o2, *_, i2) = (env.step(a) for env in envs)
        np.testing.assert_array_equal(o0[:2], o1[:2])
        np.testing.assert_array_equal(o0[:2], o2[:2])
        np.testing.assert_array_equal(i0["attitude"], i1["attitude"])
        np.testing.assert_array_equal(i0["attitude"], i2["attitude"])


def test_same_step_final_info_masks_name_the_ended_episodes():
    venv = EarthPointingVectorEnv(num_envs=8, autoreset_mode="SameStep", episode_orbits=0.05,
                                  attitude_limit=0.006, initial_attitude_range=5e-3)
    venv.reset(seed=100)
    for _ in range(400):
        _, _, te, tr, info = venv.step(np.zeros((8, 6)))
        ended = te | tr
        if ended.any() and not ended.all():
            final = info["final_info"]
            for key in ("_attitude", "_wheel_effort", "_coil_effort"):
                np.testing.assert_array_equal(final["reward_terms"][key], ended)
            np.testing.assert_array_equal(final["_attitude"], ended)
            with pytest.raises(ValueError):
                info["_attitude"][0] = False  # the shared mask is read-only
            return
    pytest.fail("no step ended some episodes but not all")


@pytest.mark.parametrize("field, value", [("max_dipole", 1e30), ("disturbance_scale", 1e30),
                                          ("max_wheel_torque", 1e30)])
def test_torques_too_large_to_integrate_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=rf"SatelliteConfig\.{field}=1e\+30: .*RK4 step.*keep {field} <="):
        gym.make(sat_attitude_env.ENV_ID, **{field: value})
    with pytest.raises(ValueError, match=field):
        sat_attitude_env.SatelliteConfig(**{field: value})
    # A hundred times the default still integrates.
    sat_attitude_env.SatelliteConfig(**{field: 100.0 * getattr(sat_attitude_env.SatelliteConfig(), field)})


def test_degenerate_quaternion_is_not_reported_as_a_valid_state():
    from sat_attitude_env.params import P_MAX_DIPOLE

    # What max_dipole=1e30 did before the config refused it: the step's
    # rates stay finite (~1e254 rad/s) and the renormalised quaternion
    # underflows to zeros.
    for env in (EarthPointingVectorEnv(num_envs=2), EarthPointingEnv()):
        n = getattr(env, "num_envs", 1)
        env._params.phys[P_MAX_DIPOLE] = 1e30
        env.reset(seed=0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, r, te, _, info = env.step(np.ones((n, 6)) if n > 1 else np.ones(6))
        x = np.atleast_2d(env.state)
        assert np.isfinite(x).all() and (x[:, 0:4] == 0.0).all()
        assert np.all(te) and not np.any(info["state_finite"])
        assert np.isfinite(obs).all() and np.isfinite(r).all()
    # Stepping on from the invalid state is refused, not divided by zero.
    with pytest.raises(RuntimeError, match="invalid state.*reset"):
        env.step(np.ones(6))


def test_reset_time_where_the_clock_would_stall_is_refused():
    from sat_attitude_env.task import CLOCK_RESOLUTION, max_start_time

    env = EarthPointingEnv()
    with pytest.raises(ValueError, match=r"reset option 'time'=1e\+20"):
        env.reset(options={"time": 1e20})
    venv = EarthPointingVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match=r"reset option 'time'=-1e\+20"):
        venv.reset(options={"time": -1e20})
    limit = max_start_time(env.config)
    with pytest.raises(ValueError, match="time"):
        env.reset(options={"time": limit})
    # Just inside the bound the clock still advances by control_period at every step.
    start = float(np.nextafter(limit, 0.0))
    env.reset(seed=0, options={"time": start})
    end = start + env.config.episode_steps * env.config.control_period
    assert np.spacing(end) <= CLOCK_RESOLUTION * env.config.control_period
    env.step(np.zeros(6))
    assert env.time - start == pytest.approx(env.config.control_period, abs=1e-5)


def test_observation_layout_is_read_by_name():
    from sat_attitude_env.observation import DESIRED_NAMES, VALID_NAME, WHEEL_NAMES, ObservationLayout

    ep = ObservationLayout(full_state=True, magnetometer=True)
    man = ObservationLayout(full_state=True, magnetometer=True, maneuver=True)
    assert EarthPointingEnv(full_state=True, observe_magnetometer=True).observation_names == ep.names()
    assert sat_attitude_env.ManeuverEnv(full_state=True, observe_magnetometer=True).observation_names == man.names()
    assert man.columns(WHEEL_NAMES) == tuple(range(man.index(WHEEL_NAMES[0]), man.index(WHEEL_NAMES[0]) + 3))
    assert man.index(VALID_NAME) == man.index("pitch_measured") + 1
    assert man.columns(DESIRED_NAMES) == tuple(range(man.index("sin_orbit_phase") + 1,
                                                     man.index("sin_orbit_phase") + 10))
    # The measured part lands in the task's layout by name.
    assert [man.names()[k] for k in man.placement()] == list(ep.names())
    assert man.measured() == ep
    low, high = man.bounds(sat_attitude_env.SatelliteConfig())
    assert low.shape == high.shape == (len(man.names()),)
    with pytest.raises(ValueError, match="no column 'desired_yaw'"):
        ep.index("desired_yaw")
