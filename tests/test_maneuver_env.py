"""The maneuver task: plans, profiles and kinematics (sat_attitude_env.maneuver),
the environment on top of them, and the physics facts its sizing and
documentation rest on."""

import math

import numpy as np
import pytest

from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.frames import angles_from_dcm, dcm_from_angles, nadir_angles
from sat_attitude_env.maneuver import (MAX_SLEWS, ManeuverConfig, ManeuverPlan, Slew, desired_dcm_components,
                                       desired_motion, desired_rate, draw_plan, plan_motion,
                                       tracking_from_nadir, wheel_need)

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
        c_dot = (dcm_from_angles(desired_motion(plan, t + h)[:3]) - dcm_from_angles(desired_motion(plan, t - h)[:3])) / (2 * h)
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


def test_draw_plan_is_seeded_and_sized():
    cfg = SatelliteConfig(episode_orbits=2.0)
    man = ManeuverConfig()
    a = draw_plan(np.random.default_rng(3), cfg, man)
    assert a == draw_plan(np.random.default_rng(3), cfg, man)
    limit_h = man.momentum_fraction * cfg.max_wheel_momentum
    limit_tau = man.torque_fraction * cfg.max_wheel_torque
    counts = set()
    for seed in range(40):
        plan = draw_plan(np.random.default_rng(seed), cfg, man)
        counts.add(len(plan.slews))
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
    # Constant-rate plans draw the same slews (same draws), unscaled by torque.
    flat = draw_plan(np.random.default_rng(3), cfg, ManeuverConfig(smooth=False))
    assert [s.duration for s in flat.slews] == [s.duration for s in a.slews] and flat.smooth is False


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
