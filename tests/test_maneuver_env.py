"""The maneuver task: plans, profiles and kinematics (sat_attitude_env.maneuver),
the environment on top of them, and the physics facts its sizing and
documentation rest on."""

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

import sat_attitude_env
from sat_attitude_env import ManeuverEnv, ManeuverVectorEnv
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.frames import angles_from_dcm, dcm_from_angles, nadir_angles
from sat_attitude_env.maneuver import (MAX_DESIRED_ACCELERATION, MAX_DESIRED_RATE, MAX_SLEWS, ManeuverConfig,
                                       ManeuverPlan, Slew, desired_dcm_components, desired_motion, desired_rate,
                                       draw_plan, plan_motion, tracking_from_nadir, wheel_need)
from sat_attitude_env.scenarios import get_scenario, make_env
from sat_attitude_env.task import reward_terms

DEG = math.pi / 180.0


def _plan(smooth=True):
    return ManeuverPlan(100.0, (Slew((2 * DEG, 8 * DEG, -5 * DEG), 300.0, 200.0),
                                Slew((0.0, -4 * DEG, 10 * DEG), 400.0, 0.0),
                                Slew((0.0, 0.0, 0.0), 250.0, 50.0)), smooth)


# Plans and their profiles

@pytest.mark.parametrize("smooth", [True, False])
def test_profiles_hold_move_and_differentiate(smooth):
    plan = _plan(smooth)
    rows = plan.to_array()
    assert rows.shape == (MAX_SLEWS, 11) and rows[3:].sum() == 0.0
    # Holds: nadir before the start, the target after each slew, the last one after the end.
    np.testing.assert_array_equal(desired_motion(rows, 50.0), np.zeros(9))
    np.testing.assert_allclose(desired_motion(rows, 450.0)[:3], plan.slews[0].target, atol=0)
    assert desired_motion(rows, 450.0)[3:] == (0.0,) * 6
    np.testing.assert_array_equal(desired_motion(rows, 1e6), np.zeros(9))
    assert plan.end == 100 + 300 + 200 + 400 + 250 + 50
    assert plan.windows() == [("slew", 100.0, 400.0), ("dwell", 400.0, 600.0), ("slew", 600.0, 1000.0),
                              ("slew", 1000.0, 1250.0), ("dwell", 1250.0, 1300.0)]
    # Rates are the angles' derivatives, accelerations the rates' (central differences).
    h = 1e-3
    for t in np.linspace(101.0, 1249.0, 37):
        m = np.array(desired_motion(rows, t))
        lo, hi = np.array(desired_motion(rows, t - h)), np.array(desired_motion(rows, t + h))
        np.testing.assert_allclose(m[3:6], (hi[:3] - lo[:3]) / (2 * h), atol=1e-9)
        np.testing.assert_allclose(m[6:9], (hi[3:6] - lo[3:6]) / (2 * h) if smooth else 0.0, atol=1e-9)
    phase = [plan_motion(rows, t)[9] for t in (50.0, 200.0, 500.0, 700.0, 1280.0, 5000.0)]
    assert phase == [0.0, 1.0, 0.0, 1.0, 0.0, 0.0]
    assert plan_motion(rows, 450.0)[10] == pytest.approx(50.0)
    # Smooth: rate and acceleration continuous and zero at the ends; constant rate: a jump.
    start = np.array(desired_motion(rows, 100.0 + 1e-9))
    if smooth:
        np.testing.assert_allclose(start[3:], 0.0, atol=1e-12)
        peak = np.array(desired_motion(rows, 250.0))[4]  # mid-slew: 1.875 delta / T
        assert peak == pytest.approx(1.875 * 8 * DEG / 300.0, rel=1e-12)
    else:
        np.testing.assert_allclose(start[3:6], np.array(plan.slews[0].target) / 300.0, rtol=1e-12)


def test_desired_dcm_matches_the_frames_convention():
    rng = np.random.default_rng(0)
    for b in rng.uniform(-0.6, 0.6, (20, 3)):
        np.testing.assert_allclose(np.reshape(desired_dcm_components(*b), (3, 3)), dcm_from_angles(b),
                                   atol=1e-15)


def test_desired_rate_is_the_frame_angular_velocity():
    # Independent check from the matrices: dC_do/dt = -[w_do x] C_do, and the
    # orbit frame turns at Omega about o3, so w_d = w_do + C_do (0, 0, Omega).
    omega = SatelliteConfig().orbit_rate
    plan = _plan().to_array()
    h = 1e-3
    for t in np.linspace(110.0, 1240.0, 23):
        m = np.array(desired_motion(plan, t))
        c = dcm_from_angles(m[:3])
        c_dot = (dcm_from_angles(desired_motion(plan, t + h)[:3])
                 - dcm_from_angles(desired_motion(plan, t - h)[:3])) / (2 * h)
        skew = -c_dot @ c.T
        w_do = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        w, w_dot = desired_rate(m[:3], m[3:6], m[6:9], omega)
        np.testing.assert_allclose(w, w_do + c @ np.array([0, 0, omega]), atol=1e-10)
        lo = desired_rate(*np.split(np.array(desired_motion(plan, t - h)), 3), omega)[0]
        hi = desired_rate(*np.split(np.array(desired_motion(plan, t + h)), 3), omega)[0]
        np.testing.assert_allclose(w_dot, (np.array(hi) - np.array(lo)) / (2 * h), atol=1e-10)


def test_tracking_from_nadir_inverts_the_earth_sensor():
    rng = np.random.default_rng(1)
    for _ in range(50):
        beta = rng.uniform(-1, 1, 3) * np.array([5, 10, 15]) * DEG
        psi = rng.uniform(-0.02, 0.02, 3)
        c_bo = dcm_from_angles(psi) @ dcm_from_angles(beta)
        roll_m, pitch_m = nadir_angles(c_bo[0, 0], c_bo[1, 0], c_bo[2, 0])
        psi2, psi3 = tracking_from_nadir(roll_m, pitch_m, *beta, psi[0])
        assert psi2 == pytest.approx(psi[1], abs=1e-12) and psi3 == pytest.approx(psi[2], abs=1e-12)
    # At nadir it is the measured roll and pitch.
    assert tracking_from_nadir(1e-3, -2e-3, 0.0, 0.0, 0.0, 0.0) == pytest.approx((1e-3, -2e-3), abs=1e-9)


@pytest.mark.parametrize("make, match", [
    (lambda: Slew((0.1, 0.2), 10.0), "Slew.target"),
    (lambda: Slew((0.1, np.nan, 0.0), 10.0), r"Slew.target\[1\]=nan"),
    (lambda: Slew((0.0, 1.6, 0.0), 10.0), "roll b2"),
    (lambda: Slew((0, 0, 0), 0.0), "Slew.duration=0.0"),
    (lambda: Slew((0, 0, 0), 1e-163), r"Slew.duration=1e-163: must be >= MIN_SLEW_DURATION"),
    (lambda: Slew((0.1, 0, 0), 1e-200), r"Slew.duration=1e-200: must be >= MIN_SLEW_DURATION"),
    (lambda: ManeuverConfig(slew_duration=(1e-170, 10.0)), r"ManeuverConfig.slew_duration"),
    (lambda: Slew((0, 0, 0), 10.0, -1.0), "Slew.dwell=-1.0"),
    (lambda: ManeuverPlan(-1.0), "ManeuverPlan.start=-1.0"),
    (lambda: ManeuverPlan(0.0, ((0, 0, 0),)), r"ManeuverPlan.slews\[0\]"),
    (lambda: ManeuverPlan(0.0, (), smooth=1), "ManeuverPlan.smooth=1"),
    (lambda: ManeuverPlan(0.0, (Slew((0, 0, 0), 1.0),) * (MAX_SLEWS + 1)), "at most"),
    (lambda: ManeuverConfig(slews=(0, 2)), r"ManeuverConfig.slews=\(0, 2\)"),
    (lambda: ManeuverConfig(slews=(2.5, 3)), "ManeuverConfig.slews"),
    (lambda: ManeuverConfig(max_roll=2.0), "ManeuverConfig.max_roll=2.0"),
    (lambda: ManeuverConfig(slew_duration=(0.0, 10.0)), "ManeuverConfig.slew_duration"),
    (lambda: ManeuverConfig(dwell=(10.0, 5.0)), "ManeuverConfig.dwell"),
    (lambda: ManeuverConfig(start=-5.0), "ManeuverConfig.start=-5.0"),
    (lambda: ManeuverConfig(smooth="yes"), "ManeuverConfig.smooth='yes'"),
    (lambda: ManeuverConfig(momentum_fraction=1.5), "ManeuverConfig.momentum_fraction=1.5"),
    (lambda: ManeuverConfig(tracking_tolerance=0.0), "ManeuverConfig.tracking_tolerance=0.0"),
    (lambda: ManeuverConfig(dwell_settle=math.inf), "ManeuverConfig.dwell_settle=inf"),
])
def test_bad_plans_and_configs_name_the_field(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_validate_refuses_what_no_controller_could_track():
    cfg = SatelliteConfig()
    ManeuverPlan(0.0, (Slew((0, 10 * DEG, 0), 600.0),)).validate(cfg)
    with pytest.raises(ValueError, match="earth_sensor_range"):
        ManeuverPlan(0.0, (Slew((0, 0, 30 * DEG), 600.0),)).validate(cfg)
    # 25 deg of roll moves 12 sin 25 deg ~ 5 N m s into the yaw wheel.
    with pytest.raises(ValueError, match=r"slews\[0\].*max_wheel_momentum"):
        ManeuverPlan(0.0, (Slew((0, 25 * DEG, 0), 600.0),)).validate(cfg)
    # A fast slew needs I w on top.
    with pytest.raises(ValueError, match="max_wheel_momentum"):
        ManeuverPlan(0.0, (Slew((0, 10 * DEG, 0), 600.0), Slew((0, -10 * DEG, 0), 60.0))).validate(cfg)


@pytest.mark.parametrize("man", [ManeuverConfig(), ManeuverConfig(max_yaw=18 * DEG, max_roll=18 * DEG)])
def test_draw_plan_is_seeded_and_sized(man):
    # The defaults' bounds fit the budgets (no draw is scaled); 18 deg of
    # roll and yaw do not, and the scaling keeps the plan within them.
    cfg = SatelliteConfig(episode_orbits=2.0)
    a = draw_plan(np.random.default_rng(3), cfg, man)
    assert a == draw_plan(np.random.default_rng(3), cfg, man)
    limit_h = man.momentum_fraction * cfg.max_wheel_momentum
    limit_tau = man.torque_fraction * cfg.max_wheel_torque
    counts, largest = set(), 0.0
    for seed in range(40):
        plan = draw_plan(np.random.default_rng(seed), cfg, man)
        counts.add(len(plan.slews))
        largest = max([largest] + [abs(s.target[1]) for s in plan.slews])
        assert plan.start == cfg.settle_time and plan.end <= cfg.episode_steps * cfg.control_period
        assert plan.slews[-1].target == (0.0, 0.0, 0.0)
        rows = plan.to_array()
        for s in plan.slews:
            assert all(abs(v) <= m for v, m in zip(s.target, (man.max_yaw, man.max_roll, man.max_pitch)))
            assert man.slew_duration[0] <= s.duration <= man.slew_duration[1]
            assert man.dwell[0] <= s.dwell <= man.dwell[1]
        # Wheel need (without gravity gradient, which only adds) and field of view along the plan.
        for t in np.arange(plan.start, plan.end, 20.0):
            m = np.array(desired_motion(rows, t))
            dh, h_dot, _ = wheel_need(cfg, m[:3], m[3:6], m[6:9])
            assert np.max(np.abs(dh)) <= limit_h * (1 + 1e-9)
            assert np.max(np.abs(h_dot)) <= limit_tau * 1.01
            c = dcm_from_angles(m[:3])
            assert max(map(abs, nadir_angles(c[0, 0], c[1, 0], c[2, 0]))) <= man.fov_fraction * 0.5 * 1.01
    assert counts == {2, 3, 4}
    assert 0.5 * man.max_roll < largest <= man.max_roll
    # Constant-rate plans draw the same slews (same draws), unscaled by torque.
    flat = draw_plan(np.random.default_rng(3), cfg, dataclasses.replace(man, smooth=False))
    assert [s.duration for s in flat.slews] == [s.duration for s in a.slews] and flat.smooth is False


def test_sizing_functions_refuse_bad_arguments_by_name():
    cfg, man = SatelliteConfig(), ManeuverConfig()
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator, got int"):
        draw_plan(0, cfg, man)
    with pytest.raises(TypeError, match="config must be a SatelliteConfig, got NoneType"):
        draw_plan(np.random.default_rng(0), None, man)
    with pytest.raises(TypeError, match="config must be a SatelliteConfig, got NoneType"):
        wheel_need(None, (0, 0, 0), (0, 0, 0), (0, 0, 0))
    # A NaN angle would otherwise come back as a NaN need.
    with pytest.raises(ValueError, match=r"beta=\(nan, 0, 0\)"):
        wheel_need(cfg, (math.nan, 0, 0), (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match=r"beta_dot=\(0, 0\)"):
        wheel_need(cfg, (0, 0, 0), (0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="beta_ddot='abc'"):
        wheel_need(cfg, (0, 0, 0), (0, 0, 0), "abc")


def test_draw_plan_drops_what_does_not_fit_and_check_refuses_short_episodes():
    cfg = SatelliteConfig(episode_orbits=0.5)  # 3480 s: start 2000 s, room for one slew and dwell
    plan = draw_plan(np.random.default_rng(0), cfg, ManeuverConfig(slews=(3, 3)))
    assert len(plan.slews) == 1 and plan.end <= 3480.0
    with pytest.raises(ValueError, match="episode_orbits=0.1"):
        ManeuverConfig().check(SatelliteConfig(episode_orbits=0.1))


def test_roll_and_yaw_move_the_bias_into_the_transverse_wheels():
    # The sizing rule's static part: h ~ H C_do o3, so a roll b2 puts
    # -H sin b2 on the b1 wheel, a yaw b1 puts +H sin b1 on the b2 wheel,
    # and pitch (about o3) costs nothing (the simulator check is below).
    cfg = SatelliteConfig()
    omega, (a, b, c) = cfg.orbit_rate, cfg.inertia
    big_l = cfg.bias_momentum + c * omega
    dh, _, gg = wheel_need(cfg, (0, 10 * DEG, 0), (0, 0, 0), (0, 0, 0))
    assert dh[0] == pytest.approx(-big_l * math.sin(10 * DEG) + a * omega * math.sin(10 * DEG), rel=1e-12)
    assert dh[0] < -1.9
    # Gravity gradient of a 20 deg roll: 3 Omega^2 (A - C) sin cos about b2, ~5e-4 N m.
    gg20 = wheel_need(cfg, (0, 20 * DEG, 0), (0, 0, 0), (0, 0, 0))[2]
    assert gg20[1] == pytest.approx(3 * omega**2 * (a - c) * math.sin(20 * DEG) * math.cos(20 * DEG), rel=1e-12)
    assert 5.0e-4 < gg20[1] < 5.4e-4
    dh, _, _ = wheel_need(cfg, (5 * DEG, 0, 0), (0, 0, 0), (0, 0, 0))
    assert dh[1] == pytest.approx(big_l * math.sin(5 * DEG) - b * omega * math.sin(5 * DEG), rel=1e-12)
    dh, _, gg = wheel_need(cfg, (0, 0, 15 * DEG), (0, 0, 0), (0, 0, 0))
    np.testing.assert_allclose(dh, 0.0, atol=1e-15)


# The environment

NAMES = ("roll_measured", "pitch_measured", "earth_sensor_valid", "wheel_momentum_1", "wheel_momentum_2",
         "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase", "desired_yaw", "desired_roll",
         "desired_pitch", "desired_yaw_rate", "desired_roll_rate", "desired_pitch_rate",
         "desired_yaw_acceleration", "desired_roll_acceleration", "desired_pitch_acceleration")
QUIET = dict(earth_sensor_sigma=0.0, disturbance=False, magnetic_field=None)
REST = {"attitude": (0.0, 0.0, 0.0), "body_rate": (0.0, 0.0, 0.0), "wheel_momentum": (0.0, 0.0, 12.0)}


def _track(env, info, steps, record=None):
    """Fly ``steps`` steps with a stiff PD on the true tracking error and
    rate (a test stand-in for a controller, bandwidth 0.05 rad/s; coils
    off).  Returns the last step's result."""
    cfg = env.unwrapped.config
    k, d = 850 * 0.05**2, 2 * 0.9 * 850 * 0.05
    out = None
    for _ in range(steps):
        h_dot = k * info["tracking_error"] + d * info["tracking_rate"]
        out = env.step(np.r_[h_dot / cfg.max_wheel_torque, 0.0, 0.0, 0.0])
        info = out[4]
        if record is not None:
            record.append((info["time"], info["tracking_error"].copy(), info["wheel_momentum"].copy()))
        if out[2] or out[3]:
            break
    return out


def test_make_names_and_spaces():
    env = gym.make(sat_attitude_env.MANEUVER_ENV_ID)
    assert isinstance(env.unwrapped, ManeuverEnv)
    assert env.unwrapped.observation_names == NAMES
    assert env.observation_space.shape == (17,) and env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    assert env.action_space == gym.spaces.Box(-1, 1, (6,), np.float32)
    venv = gym.make_vec(sat_attitude_env.MANEUVER_ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        maneuver=ManeuverConfig(slews=(2, 2)))
    assert isinstance(venv.unwrapped, ManeuverVectorEnv) and venv.unwrapped.maneuver.slews == (2, 2)
    obs, info = venv.reset(seed=1)
    assert obs.shape == (3, 17) and venv.observation_space.contains(obs)
    assert info["phase"].shape == (3,) and info["tracking_error"].shape == (3, 3)
    extra = ManeuverEnv(full_state=True, observe_last_action=True)
    assert extra.observation_names[:17] == NAMES and extra.observation_names[17] == "yaw_measured"
    assert extra.observation_space.contains(extra.reset(seed=0)[0])


def test_observation_is_the_sensors_and_the_plan_never_the_attitude():
    plan = _plan()
    env = ManeuverEnv(**QUIET)
    obs, info = env.reset(seed=0, options=dict(REST, plan=plan))
    assert env.plan is plan
    rows = plan.to_array()
    for _ in range(700):
        obs, _, _, _, info = env.step(np.zeros(6))
        t = info["time"]
        m = desired_motion(rows, t)
        np.testing.assert_allclose(obs[8:17], np.array(m, dtype=np.float32), rtol=0, atol=0)
        np.testing.assert_array_equal(info["desired_attitude"], m[:3])
        # Tracking error: the angles of C_bd = C_bo C_do^T (frames convention).
        c_bo = dcm_from_angles(info["attitude"])
        np.testing.assert_allclose(info["tracking_error"], angles_from_dcm(c_bo @ dcm_from_angles(m[:3]).T),
                                   atol=1e-12)
        # The earth sensor reads the nadir in body axes (not the tracking error).
        assert obs[2] == 1.0
        np.testing.assert_allclose(obs[:2], nadir_angles(c_bo[0, 0], c_bo[1, 0], c_bo[2, 0]), atol=1e-7)
        np.testing.assert_array_equal(obs[3:6], info["wheel_momentum"].astype(np.float32))
    assert info["phase"] == 1.0


def test_earth_sensor_out_of_range_reports_nothing_and_says_so():
    env = ManeuverEnv(earth_sensor_range=0.1, attitude_limit=0.3)
    for attitude, valid in (((0.0, 0.09, 0.0), 1.0), ((0.0, 0.11, 0.0), 0.0), ((0.0, 0.0, -0.12), 0.0),
                            ((0.0, -0.05, 0.05), 1.0)):
        obs, _ = env.reset(seed=0, options={"attitude": attitude})
        assert obs[2] == valid
        if valid == 0.0:
            assert obs[0] == 0.0 and obs[1] == 0.0
        assert env.observation_space.contains(obs)


def test_reward_termination_and_success_score_the_tracking_error():
    env = ManeuverEnv(**QUIET, episode_orbits=0.5, settle_time=500.0)
    plan = ManeuverPlan(200.0, (Slew((2 * DEG, 8 * DEG, 5 * DEG), 600.0, 1500.0),))
    _, info = env.reset(seed=0, options=dict(REST, plan=plan))
    obs, r, te, tr, info = _track(env, info, 10_000)
    assert tr and not te and info["is_success"] is True
    assert env._state.judged[0] == env.config.episode_steps - 800 + 1  # elapsed 800 s (the slew's end) on
    assert env._state.episode.worst[0] < 2e-3
    # The reward is reward_terms of the tracking error.
    _, info = env.reset(seed=0, options=dict(REST, plan=plan))
    for _ in range(300):
        a = np.full(6, 0.01)
        _, r, _, _, info = env.step(a)
    assert r == pytest.approx(sum(reward_terms(*info["tracking_error"], a, env._params.episode.task)), abs=1e-15)
    assert abs(info["tracking_error"][1]) > 1e-3  # the plan moved, the body did not follow
    # A tighter tolerance than what was flown fails; a body left behind terminates.
    tight = ManeuverEnv(**QUIET, episode_orbits=0.5, settle_time=500.0,
                        maneuver=ManeuverConfig(tracking_tolerance=1e-5))
    _, info = tight.reset(seed=0, options=dict(REST, plan=plan))
    assert _track(tight, info, 10_000)[4]["is_success"] is False
    lazy = ManeuverEnv(**QUIET, attitude_limit=0.1)
    lazy.reset(seed=0, options=dict(REST, plan=ManeuverPlan(10.0, (Slew((0, 10 * DEG, 0), 300.0, 100.0),))))
    for k in range(400):
        _, _, te, tr, info = lazy.step(np.zeros(6))
        if te or tr:
            break
    assert te and not tr and info["is_success"] is False and abs(info["tracking_error"][1]) > 0.1
    assert np.max(np.abs(info["attitude"])) < 0.1 + 1e-3  # the body stayed near nadir


def test_dwell_settle_excludes_the_start_of_each_hold():
    plan = ManeuverPlan(100.0, (Slew((0, 6 * DEG, 0), 300.0, 900.0),), smooth=False)
    runs = []
    for settle in (0.0, 600.0):
        env = ManeuverEnv(**QUIET, episode_orbits=0.2, settle_time=50.0,
                          maneuver=ManeuverConfig(dwell_settle=settle, start=0.0, slew_duration=(10, 10),
                                                  dwell=(10, 10)))
        _, info = env.reset(seed=0, options=dict(REST, plan=plan))
        _track(env, info, 10_000)
        runs.append((env._state.judged[0], env._state.episode.worst[0]))
    (n0, w0), (n1, w1) = runs
    steps = SatelliteConfig(episode_orbits=0.2).episode_steps
    # Judged: after settle_time (51-99 s) and from the slew's end (400 s) on;
    # with dwell_settle, 600 s into each hold (the first counts from the start).
    assert n0 == 49 + steps - 399 and n1 == steps - 999
    assert w1 < w0  # the constant-rate stop's transient is left out


@pytest.mark.parametrize("options, match", [
    ({"plan": (Slew((0, 0, 0), 10.0),)}, "'plan' must be a ManeuverPlan"),
    ({"plan": ManeuverPlan(0.0, (Slew((0, 0, 40 * DEG), 900.0),))}, "earth_sensor_range"),
    ({"plan": ManeuverPlan(0.0, (Slew((0, 10 * DEG, 0), 5.0),))}, "peak desired rate"),
    ({"spin": 1.0}, r"unknown reset option\(s\) \['spin'\].*'plan'"),
    ({"attitude": (np.nan, 0.0, 0.0)}, "attitude"),
    ("plan", "dict or None"),
])
def test_bad_reset_options_raise_and_keep_state(options, match):
    env = ManeuverEnv()
    env.reset(seed=0)
    env.step(np.zeros(6))
    before = env.time, tuple(env.state), env.plan
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)
    assert (env.time, tuple(env.state), env.plan) == before
    venv = ManeuverVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        venv.reset(options=options)


@pytest.mark.parametrize("kwargs, match", [
    (dict(maneuver=ManeuverConfig), "maneuver="),
    (dict(maneuver={"max_roll": -1.0}), "ManeuverConfig.max_roll=-1.0"),
    (dict(maneuver={"slews": (3, 1)}), r"ManeuverConfig.slews=\(3, 1\)"),
    (dict(maneuver={"roll": 0.1}), r"unknown ManeuverConfig field\(s\) \['roll'\]"),
    (dict(episode_orbits=0.2), "episode_orbits=0.2"),
    (dict(info_keys=("tracking",)), "info_keys"),
    (dict(earth_sensor_range=2.0), "earth_sensor_range=2.0"),
])
def test_bad_construction_names_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(sat_attitude_env.MANEUVER_ENV_ID, **kwargs)
    with pytest.raises(ValueError, match=match):
        ManeuverVectorEnv(num_envs=2, **kwargs)


def test_render_mode_is_refused():
    for make in (ManeuverEnv, ManeuverVectorEnv):
        with pytest.raises(ValueError, match="render_mode='rgb_array'"):
            make(render_mode="rgb_array")


def test_same_seed_same_plan_and_trajectory_bit_for_bit():
    actions = np.random.default_rng(0).uniform(-0.02, 0.02, (400, 6))

    def run(seed):
        env = ManeuverEnv(tachometer_sigma=1e-3, maneuver=ManeuverConfig(start=100.0, slew_duration=(200, 300)))
        out = [env.reset(seed=seed)[0]]
        out += [np.r_[o, r, i["tracking_error"]] for o, r, _, _, i in (env.step(a) for a in actions)]
        return env.plan, np.array(out[1:])

    (pa, a), (pb, b), (pc, c) = run(42), run(42), run(43)
    assert pa == pb and pa != pc
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


SHORT = dict(episode_orbits=0.06, settle_time=50.0, attitude_limit=0.01, initial_attitude_range=5e-3,
             maneuver=ManeuverConfig(start=20.0, slews=(1, 3), slew_duration=(30.0, 60.0), dwell=(10.0, 40.0),
                                     max_roll=0.5 * DEG, max_pitch=0.5 * DEG, max_yaw=0.5 * DEG))


def test_vector_env_plan_option_applies_to_every_episode():
    plan = _plan()
    venv = ManeuverVectorEnv(num_envs=2, **dict(SHORT, maneuver=ManeuverConfig(start=0.0, slew_duration=(10, 10),
                                                                               dwell=(10, 10))))
    venv.reset(seed=0, options={"plan": plan})
    assert venv.plans == [plan, plan]
    for _ in range(300):
        *_, info = venv.step(np.zeros((2, 6)))
    assert venv.plans == [plan, plan]
    venv.reset(seed=0)
    assert plan not in venv.plans


def test_kernels_run_as_plain_python(printed_array):
    code = (
        "import json, numpy as np, sat_attitude_env\n"
        "from sat_attitude_env.maneuver import ManeuverConfig\n"
        "env = sat_attitude_env.ManeuverEnv(maneuver=ManeuverConfig(start=0.0, slew_duration=(10, 12), "
        "dwell=(5, 6)), observe_magnetometer=True)\n"
        "env.reset(seed=3)\n"
        "rows = [np.r_[o, i['tracking_error']] for o, _, _, _, i in (env.step(np.full(6, 0.02)) for _ in range(30))]\n"
        "print(json.dumps(np.array(rows).tolist()))\n"
    )
    np.testing.assert_allclose(printed_array(code, True), printed_array(code, False), rtol=1e-12, atol=1e-15)


# Physics facts the sizing rule and docs/physics.md rest on, checked with the simulator

@pytest.mark.parametrize("target", [(0.0, 10 * DEG, 0.0), (5 * DEG, 0.0, 0.0), (0.0, 0.0, 15 * DEG),
                                    (0.0, 20 * DEG, 0.0)])
def test_tracking_moves_the_wheel_momentum_as_the_sizing_rule_says(target):
    # A stiff truth-feedback PD flies a 600 s slew, then a 1200 s dwell.
    # Early in the dwell the wheels hold wheel_need's dh (h1 ~ -H sin b2 for
    # a roll, h2 ~ +H sin b1 for a yaw, nothing for pitch) up to the
    # gravity-gradient momentum taken during the slew; over 900 s of the
    # dwell that momentum grows at nearly |T_G| (it turns between the b1 and
    # b2 wheels at the orbit rate, so its norm, not a component, is what adds
    # up; over longer dwells it is cyclic: the test after this one).
    env = ManeuverEnv(**QUIET, episode_orbits=0.3, settle_time=100.0, attitude_limit=0.5, earth_sensor_range=0.6,
                      max_wheel_momentum=8.0)
    plan = ManeuverPlan(100.0, (Slew(target, 600.0, 1200.0),))
    _, info = env.reset(seed=0, options=dict(REST, plan=plan))
    record = []
    _track(env, info, 1900, record)
    t = np.array([r[0] for r in record])
    h = np.array([r[2] for r in record]) - np.array(env.config.nominal_wheel_momentum)
    error = np.array([r[1] for r in record])
    dh, _, gg = wheel_need(env.config, target, (0, 0, 0), (0, 0, 0))
    # 100 s into the dwell, past the PD's own transient (I times its rate error).
    end = np.searchsorted(t, 800.0)
    slew_gg = sum(np.linalg.norm(wheel_need(env.config, desired_motion(plan.to_array(), s)[:3], (0, 0, 0),
                                            (0, 0, 0))[2]) for s in np.arange(100.0, 800.0))
    assert np.max(np.abs(error[end:])) < 2e-3
    np.testing.assert_allclose(h[end], dh, atol=slew_gg + 0.01)
    if target[1] > 0:
        assert h[end, 0] < -0.9 * 12 * math.sin(target[1])
    if target[0] > 0:
        assert h[end, 1] > 0.9 * 12 * math.sin(target[0])
    if np.linalg.norm(gg) > 1e-5:
        later = np.searchsorted(t, 1700.0)
        ratio = np.linalg.norm(h[later] - h[end]) / (np.linalg.norm(gg) * (t[later] - t[end]))
        assert 0.9 < ratio <= 1.0


def test_gravity_gradient_momentum_of_a_roll_dwell_is_cyclic_not_secular():
    # A roll dwell's gravity-gradient torque is about b2, in the orbit plane;
    # the body turns at Omega, so in inertial space the torque turns and the
    # momentum it adds is (2 |T_G| / Omega) |sin(Omega t / 2)|: it peaks half
    # an orbit into the dwell and is back to zero after one orbit, as the
    # sizing rule integrates it (test below).
    env = ManeuverEnv(**QUIET, episode_orbits=1.3, settle_time=100.0, attitude_limit=0.5, earth_sensor_range=0.6,
                      max_wheel_momentum=8.0)
    target = (0.0, 10 * DEG, 0.0)
    plan = ManeuverPlan(100.0, (Slew(target, 600.0, 8500.0),))
    _, info = env.reset(seed=0, options=dict(REST, plan=plan))
    record = []
    _track(env, info, 9000, record)
    t = np.array([r[0] for r in record])
    h = np.array([r[2] for r in record])
    gg = np.linalg.norm(wheel_need(env.config, target, (0, 0, 0), (0, 0, 0))[2])
    omega = env.config.orbit_rate
    start = np.searchsorted(t, 800.0)
    for later in (2000.0, 800.0 + math.pi / omega, 800.0 + 2 * math.pi / omega):
        k = np.searchsorted(t, later)
        cyclic = 2 * gg / omega * abs(math.sin(omega * (t[k] - t[start]) / 2))
        assert np.linalg.norm(h[k] - h[start]) == pytest.approx(cyclic, abs=0.01)
    assert np.linalg.norm(h[k] - h[start]) < 0.01 < 0.5 * gg * (t[k] - t[start])


def test_the_sizing_rule_integrates_the_gravity_gradient_momentum_in_inertial_axes():
    from sat_attitude_env.maneuver import _slew_budget
    from sat_attitude_env.params import satellite_row

    cfg = SatelliteConfig()
    omega, sat = cfg.orbit_rate, satellite_row(cfg)[None]
    target = np.array([0.0, 10 * DEG, 0.0])
    gg = np.linalg.norm(wheel_need(cfg, target, (0, 0, 0), (0, 0, 0))[2])
    limits = np.array([100.0, 1.0, 1.0])
    period = 2 * math.pi / omega
    # A slew of 1 s (its own share negligible), then a dwell of half an
    # orbit and of a whole one: the momentum is the cyclic 2 |T_G| / Omega
    # at its peak, then back to (nearly) zero, whatever the start time.
    for t0 in (0.0, 1234.0):
        _, half = _slew_budget(target, target, t0, 1.0, 0.5 * period, True, np.zeros(3), sat, omega, limits)
        _, whole = _slew_budget(target, target, t0, 1.0, period, True, np.zeros(3), sat, omega, limits)
        assert np.linalg.norm(half) == pytest.approx(2 * gg / omega, rel=1e-3)
        assert np.linalg.norm(whole) < 1e-3 * gg / omega
    # The budget binds on the peak, not on the dwell's end: a wheel budget
    # just under the need plus that peak refuses the whole-orbit dwell.
    need = max(abs(wheel_need(cfg, target, (0, 0, 0), (0, 0, 0))[0]))
    tight = np.array([need + 1.5 * gg / omega, 1.0, 1.0])
    assert not _slew_budget(target, target, 0.0, 1.0, period, True, np.zeros(3), sat, omega, tight)[0]
    assert _slew_budget(target, target, 0.0, 1.0, 0.2 * period, True, np.zeros(3), sat, omega, tight)[0]


def test_yaw_about_the_desired_axis_shows_in_the_earth_sensor_off_nadir():
    # Static earth-sensor response (the simulator's own sensor, noise off)
    # to a 1e-3 rad yaw deviation about d1 on a desired frame beta: with
    # theta the angle between d1 and the nadir, a pure roll or pitch offset
    # reads it as tan(theta) on the other channel; the rotation about the
    # nadir itself (psi parallel to r_d = C_do o1) still reads nothing.
    env = ManeuverEnv(earth_sensor_sigma=0.0, attitude_limit=1.0)
    eps = 1e-3

    def reading(c_bo):
        return env.reset(seed=0, options={"attitude": tuple(angles_from_dcm(c_bo))})[0][:2].astype(float)

    for beta, expected in (((0, 0, 0), (0, 0)), ((0, 10 * DEG, 0), (0, -math.tan(10 * DEG))),
                           ((0, 20 * DEG, 0), (0, -math.tan(20 * DEG))), ((0, 0, 15 * DEG), (math.tan(15 * DEG), 0))):
        c_do = dcm_from_angles(beta)
        response = (reading(dcm_from_angles((eps, 0, 0)) @ c_do) - reading(c_do)) / eps
        np.testing.assert_allclose(response, expected, atol=2e-3)  # float32 observations
        r_d = c_do[:, 0]
        about_nadir = dcm_from_angles(eps * r_d) @ c_do  # small rotation psi = eps r_d
        np.testing.assert_allclose(reading(about_nadir), reading(c_do), atol=3e-7 + 5e-6 * eps / 1e-3)


def test_maneuver_scenarios_draw_a_plan_per_seed():
    for name, smooth in (("maneuver", True), ("maneuver_nonsmooth", False)):
        sc = get_scenario(name)
        assert sc.env_id == sat_attitude_env.MANEUVER_ENV_ID and sc.env_kwargs["maneuver"].smooth is smooth
        assert sc.config().episode_steps == 86400
        venv = make_env(name, 2, orbits=1.0)
        assert isinstance(venv.unwrapped, ManeuverVectorEnv)
        venv.reset(seed=sc.env_seeds([0, 1]))
        a, b = venv.unwrapped.plans
        assert a != b and a.smooth is smooth and a.start == 2000.0


def test_drawn_plans_stay_within_the_observation_bounds():
    # Wheels big enough that the momentum and torque budgets do not bind.
    cfg = SatelliteConfig(episode_orbits=0.5, settle_time=0.0, max_wheel_momentum=1e3, max_wheel_torque=1e2,
                          substeps=2)
    for smooth in (True, False):
        man = ManeuverConfig(slew_duration=(0.5, 1.0), dwell=(1.0, 2.0), smooth=smooth, max_pitch=15 * DEG,
                             momentum_fraction=1.0, torque_fraction=1.0)
        for seed in range(5):
            plan = draw_plan(np.random.default_rng(seed), cfg, man)
            rows = plan.to_array()
            motion = np.array([desired_motion(rows, t) for t in np.arange(0.0, plan.end, 0.05)])
            assert np.abs(motion[:, 3:6]).max() <= MAX_DESIRED_RATE
            assert np.abs(motion[:, 6:9]).max() <= MAX_DESIRED_ACCELERATION
            plan.validate(cfg)


def test_tracking_rate_is_the_rate_of_the_tracking_error():
    # psi are 3-2-1 angles of C_bd, so the body's rate relative to d, in body
    # axes, is desired_rate's kinematics applied to (psi, psi_dot) with no
    # orbit rate (that function is checked against C_do above).
    env = ManeuverEnv(**QUIET)
    plan = ManeuverPlan(0.0, (Slew((1 * DEG, -1 * DEG, 2 * DEG), 200.0, 0.0),))
    _, info = env.reset(seed=0, options=dict(REST, body_rate=(1e-5, -2e-5, 3e-5), plan=plan))
    rows = [info]
    for _ in range(150):
        rows.append(env.step(np.full(6, 0.05))[4])
    for k in (20, 75, 140):
        psi_dot = (rows[k + 1]["tracking_error"] - rows[k - 1]["tracking_error"]) / 2.0
        relative, _ = desired_rate(rows[k]["tracking_error"], psi_dot, np.zeros(3), 0.0)
        np.testing.assert_allclose(rows[k]["tracking_rate"], relative, atol=1e-3 * np.abs(psi_dot).max())


def test_plan_that_starts_after_the_episode_ends_is_refused():
    cfg = SatelliteConfig()
    episode = cfg.episode_steps * cfg.control_period
    late = ManeuverPlan(episode, (Slew((0, 2 * DEG, 0), 300.0),))
    with pytest.raises(ValueError, match=rf"ManeuverPlan.start={episode!r} s: at or after the end of the"):
        late.validate(cfg)
    env = ManeuverEnv()
    with pytest.raises(ValueError, match="ManeuverPlan.start"):
        env.reset(seed=0, options={"plan": ManeuverPlan(1e6, (Slew((0, 2 * DEG, 0), 300.0),))})
    # A plan without slews is Earth pointing, whatever its start; one that starts in time is flown.
    ManeuverPlan(episode, ()).validate(cfg)
    ManeuverPlan(episode - 1.0, (Slew((0, 2 * DEG, 0), 300.0),)).validate(cfg)
