"""PaperBaseline and LQGBaseline under faults (issue 19), on synthetic
observations that carry the optional validity flags: absent or set flags
change no bit; an earth-sensor outage is a pure prediction; a failed wheel
gets no torque and the coils take its axis (``takeover_dipole``); and the
LQG flies a day of the ``wheel_failure`` scenario."""

import math

import numpy as np
import pytest

from baselines.lqg import LQGBaseline
from baselines.paper import FullStateBaseline, PaperBaseline
from baselines.paper_method import (CONTROL, KNOWN, P_C2_0, P_C3, P_INERTIA_2, P_INERTIA_3, P_ORBIT_RATE,
                                    PITCH, PITCH_ACCELERATION, PITCH_RATE, PREDICTED_MOMENTUM, ROLL,
                                    ROLL_ACCELERATION, ROLL_RATE, body_field, takeover_dipole)
from sat_attitude_env.config import SatelliteConfig, WheelFailure
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.field import dipole_field
from sat_attitude_env.observation import VALIDITY_NAMES, ObservationLayout
from sat_attitude_env.scenarios import get_scenario

BASE = ObservationLayout().names()
NAMES = ObservationLayout(validity=True).names()
VALID, WHEEL = NAMES.index(VALIDITY_NAMES[0]), NAMES.index(VALIDITY_NAMES[1])
CONTROLLERS = {"paper": PaperBaseline, "lqg": LQGBaseline}


def synthetic(n=3, steps=200, seed=5):
    """``(steps, n, len(NAMES))`` observations: noisy small angles (rad) and
    transverse momenta (N m s) about ``(0, 0, 12)``, the orbit phase of the
    paper's satellite, every flag set."""
    rng = np.random.default_rng(seed)
    obs = np.zeros((steps, n, len(NAMES)))
    obs[:, :, 0:2] = 1e-3 * rng.standard_normal((steps, n, 2))
    obs[:, :, 2:5] = (0.0, 0.0, 12.0) + 0.02 * rng.standard_normal((steps, n, 3))
    u = SatelliteConfig().orbit_rate * np.arange(steps)
    obs[:, :, 5], obs[:, :, 6] = np.cos(u)[:, None], np.sin(u)[:, None]
    obs[:, :, VALID:] = 1.0
    return obs


def run(policy, observations):
    policy.reset(num_envs=observations.shape[1])
    return np.stack([policy.act(o) for o in observations])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_set_flags_change_no_bit(name):
    # The recorded digests (tests/test_baselines.py, tests/test_lqg.py) pin
    # the controllers without flags; with every flag set they act the same.
    obs = synthetic()
    without = run(CONTROLLERS[name](), obs[:, :, :len(BASE)])
    with_flags = run(CONTROLLERS[name](observation_names=NAMES), obs)
    np.testing.assert_array_equal(with_flags, without)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_a_reading_that_jumps_during_an_outage_changes_nothing(name):
    obs = synthetic()
    outage = slice(80, 140)
    obs[outage, :, VALID] = 0.0
    jumped = obs.copy()
    jumped[outage, :, 0:2] += 0.02
    reference = run(CONTROLLERS[name](observation_names=NAMES), obs)
    np.testing.assert_array_equal(run(CONTROLLERS[name](observation_names=NAMES), jumped), reference)
    # Flagged valid, the same jump does move the actions.
    jumped[outage, :, VALID] = 1.0
    assert not np.array_equal(run(CONTROLLERS[name](observation_names=NAMES), jumped)[outage], reference[outage])


def test_lqg_outage_posterior_is_its_prediction():
    obs = synthetic(steps=60)
    obs[40:, :, VALID] = 0.0
    policy = LQGBaseline(observation_names=NAMES)
    run(policy, obs[:50])
    d = policy.design
    z, torque = policy._z.copy(), policy._torque.copy()
    policy.act(obs[50])
    np.testing.assert_allclose(policy._z, z @ d.transition.T + torque @ d.torque_input.T, rtol=1e-12, atol=1e-18)


def test_paper_outage_is_the_rate_filters_prediction():
    obs = synthetic(steps=60)
    obs[40:, :, VALID] = 0.0
    policy = PaperBaseline(observation_names=NAMES)
    run(policy, obs[:50])
    s, p, dt = policy._state.copy(), policy._kernel_params, policy.config.control_period
    policy.act(obs[50])
    # Roll stiffness c2 at the measured bias momentum; pitch's c3 is constant.
    c2 = p[P_C2_0] + p[P_ORBIT_RATE] * obs[50, :, 4]
    for angle, rate, acc, axis, stiffness, inertia in (
            (ROLL, ROLL_RATE, ROLL_ACCELERATION, 1, c2, p[P_INERTIA_2]),
            (PITCH, PITCH_RATE, PITCH_ACCELERATION, 2, p[P_C3], p[P_INERTIA_3])):
        total = (s[:, KNOWN + axis] - s[:, CONTROL + axis] - stiffness * s[:, angle]) / inertia + s[:, acc]
        np.testing.assert_allclose(policy._state[:, angle], s[:, angle] + dt * s[:, rate] + 0.5 * dt * dt * total,
                                   rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(policy._state[:, rate], s[:, rate] + dt * total, rtol=1e-12, atol=1e-18)
        np.testing.assert_array_equal(policy._state[:, acc], s[:, acc])


def test_takeover_dipole_gives_the_wheel_torque_across_the_field():
    rng = np.random.default_rng(2)
    for _ in range(20):
        field = 2e-5 * rng.standard_normal(3)
        wanted = 1e-3 * rng.standard_normal(3)
        for k in range(3):
            failed = [j == k for j in range(3)]
            m1, m2, m3, *tc = takeover_dipole(*wanted, *failed, 0.0, 0.0, 0.0, *field, 1e6)
            torque = np.cross([m1, m2, m3], field)
            np.testing.assert_allclose(tc, torque, rtol=1e-12, atol=1e-20)
            # A wheel torque d acts as -d on the body; the coils give it less
            # its part along the field.
            d = np.zeros(3)
            d[k] = wanted[k]
            along = field * (field @ d) / (field @ field)
            np.testing.assert_allclose(torque, -d + along, rtol=1e-9, atol=1e-12 * abs(wanted[k]))
        # Saturation keeps the direction.
        small = takeover_dipole(*wanted, True, True, True, 0.0, 0.0, 0.0, *field, 1e6)[:3]
        capped = takeover_dipole(*wanted, True, True, True, 0.0, 0.0, 0.0, *field, 1e-3 * max(map(abs, small)))[:3]
        assert max(map(abs, capped)) == pytest.approx(1e-3 * max(map(abs, small)), rel=1e-12)
        np.testing.assert_allclose(np.array(capped) / 1e-3, small, rtol=1e-9)


@pytest.mark.parametrize("wheel", [0, 1])
@pytest.mark.parametrize("name", CONTROLLERS)
def test_failed_wheel_gets_no_torque_and_the_coils_take_its_axis(name, wheel):
    # Two twins with the same history; at step t the wheel fails on one,
    # its tachometer reading what the last action predicted (so both
    # estimate the same state).  No momentum removal: the coils then carry
    # the takeover alone.
    obs = synthetic(steps=101)
    healthy = CONTROLLERS[name](observation_names=NAMES, momentum_removal=False)
    failing = CONTROLLERS[name](observation_names=NAMES, momentum_removal=False)
    run(healthy, obs[:100])
    run(failing, obs[:100])
    o = obs[100].copy()
    predicted = (failing._state[:, PREDICTED_MOMENTUM:PREDICTED_MOMENTUM + 3] if name == "paper"
                 else failing._predicted_momentum)
    o[:, 2 + wheel] = predicted[:, wheel]
    twin = healthy.act(o)
    o[:, WHEEL + wheel] = 0.0
    action = failing.act(o)
    cfg = failing.config
    assert np.all(action[:, wheel] == 0.0)
    assert np.all(np.abs(twin[:, wheel]) > 1e-5) and np.all(np.abs(action[:, 3:]) < 1.0)
    wanted = twin[:, :3].astype(np.float64) * cfg.max_wheel_torque
    dipole = action[:, 3:].astype(np.float64) * cfg.max_dipole
    inc = math.radians(cfg.inclination_deg)
    est = failing.diagnostics()
    if name == "paper":
        # Neither the coils nor the healthy yaw wheel take the decoupling's
        # roll-rate gyroscopic term of the yaw equation.
        a, b, c = cfg.inertia
        wanted[:, 0] += ((c - a - b) * cfg.orbit_rate + o[:, 4]) * est["roll_rate_estimate"]
    for i in range(o.shape[0]):
        bo = dipole_field(cfg.earth_magnetic_moment / cfg.orbit_radius**3, math.sin(inc), math.cos(inc),
                          o[i, 5], o[i, 6])
        field = np.array(body_field(*bo, est["yaw_estimate"][i], est["roll_estimate"][i],
                                    est["pitch_estimate"][i]))
        torque = np.cross(dipole[i], field)
        # The failed axis gets the body torque its wheel would have given,
        # less the part along the field.
        expected = -wanted[i, wheel] * (1.0 - field[wheel] ** 2 / (field @ field))
        assert torque[wheel] == pytest.approx(expected, rel=1e-5)
        # The healthy wheels absorb the coil torque on their axes.
        for j in set(range(3)) - {wheel}:
            assert action[i, j] * cfg.max_wheel_torque == pytest.approx(wanted[i, j] + torque[j], rel=1e-5, abs=1e-9)
        if name == "paper":
            # The body feels the gyroscopic term, and the filters know it
            # (with the coil torque and the failed wheel's wanted torque).
            gyroscopic = -((c - a - b) * cfg.orbit_rate + o[i, 4]) * est["roll_rate_estimate"][i]
            known = failing._state[i, KNOWN] - (torque[0] + wanted[i, 0] if wheel == 0 else 0.0)
            assert known == pytest.approx(gyroscopic, rel=1e-4, abs=1e-11)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_failed_wheel_with_removal_gets_no_torque(name):
    obs = synthetic()
    obs[50:, :, WHEEL] = 0.0
    obs[50:, :, 2] = 0.3 * 0.99 ** np.arange(150)[:, None]
    actions = run(CONTROLLERS[name](observation_names=NAMES), obs)
    assert np.all(actions[50:, :, 0] == 0.0) and np.all(np.isfinite(actions))
    assert np.any(actions[50:, :, 1:3] != 0.0)


def test_lqg_reads_a_failed_wheels_torque_off_its_tachometer():
    # A dead yaw wheel coasting down during an outage: the prediction's
    # yaw torque carries minus the momentum change over the period.
    obs = synthetic(steps=52)
    obs[:, :, VALID] = np.where(np.arange(52) >= 40, 0.0, 1.0)[:, None]
    obs[30:, :, WHEEL] = 0.0
    obs[30:, :, 2] = 0.3 * 0.99 ** np.arange(22)[:, None]
    policy = LQGBaseline(observation_names=NAMES)
    run(policy, obs[:51])
    d = policy.design
    z, torque = policy._z.copy(), policy._torque.copy()
    torque[:, 0] -= (obs[51, :, 2] - obs[50, :, 2]) / policy.config.control_period
    policy.act(obs[51])
    np.testing.assert_allclose(policy._z, z @ d.transition.T + torque @ d.torque_input.T, rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_told_a_command_a_failed_wheel_ignored_changes_nothing(name):
    obs = synthetic(steps=120)
    obs[60:, :, WHEEL + 1] = 0.0
    obs[60:, :, 3] = 0.2 * 0.99 ** np.arange(60)[:, None]
    plain, told = (CONTROLLERS[name](observation_names=NAMES) for _ in range(2))
    plain.reset(num_envs=3)
    told.reset(num_envs=3)
    for t, o in enumerate(obs):
        a = plain.act(o)
        b = told.act(o)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-6)
        if t >= 60:
            executed = b[:, :3].copy()
            executed[:, 1] = 0.5  # the dead roll wheel ignores it
            told.set_executed_wheel_action(executed)


def test_reconfigured_lqg_survives_a_day_with_a_failed_yaw_wheel():
    # Seed 0 of the wheel_failure scenario: the yaw wheel fails off at
    # ~22000 s.  Told by the flags, the LQG (same gains, the coils on the
    # yaw axis) flies the day; blind to them it commands the dead wheel and
    # leaves the attitude limit (measured: terminated at 52505 s).
    sc = get_scenario("wheel_failure")
    names = ObservationLayout().for_config(sc.config()).names()
    told, blind = evaluate_many([LQGBaseline(sc.nominal, observation_names=names), LQGBaseline(sc.nominal)],
                                sc, seeds=[0])
    assert told[0].faults["wheel_failure"]["wheel"] == 0
    assert not told[0].terminated and told[0].steps == sc.config().episode_steps
    # Measured 1.5e-3 rad (the fault-free day: 1.3e-3).
    assert max(told[0].max_abs_rad.values()) < 5e-3
    assert blind[0].terminated


@pytest.mark.parametrize("wheel, bound", [(0, 0.015), (1, 0.005)])
def test_paper_controllers_hold_a_day_with_a_transverse_wheel_failed_early(wheel, bound):
    # Seed 0, the wheel failing off at 2000 s: the longest time for a slow
    # divergence to grow.  While the decoupling still cancelled the yaw
    # equation's roll-rate gyroscopic term, the healthy yaw wheel turned
    # roll into momentum whose orbit-rate torque fell back on the wheel-less
    # roll axis (x1.50 per orbit without noise or disturbance; stage 1
    # terminated at 63616 s, stage 2 reached 0.0165 rad), and with the yaw
    # wheel failed the coils fought that term (x1.9 per orbit up to their
    # saturation; 0.0335 and 0.0358 rad).  Measured with the term left to
    # act: stage 1 0.00884 / 0.00169 rad, stage 2 0.00717 / 0.00248 rad
    # (yaw / roll wheel failed).
    sc = get_scenario("wheel_failure")
    failure = WheelFailure(wheels=(wheel,), time=2000.0, friction_time_constant=600.0)
    names = ObservationLayout(full_state=True).for_config(sc.config(wheel_failure=failure)).names()
    rows = evaluate_many([FullStateBaseline(sc.nominal, observation_names=names),
                          PaperBaseline(sc.nominal, observation_names=names)],
                         sc, seeds=[0], overrides=dict(wheel_failure=failure))
    for (row,) in rows:
        assert row.faults["wheel_failure"]["wheel"] == wheel
        assert not row.terminated and row.steps == sc.config().episode_steps
        assert max(row.max_abs_rad.values()) < bound


@pytest.mark.parametrize("wheel", [0, 1, 2])
def test_a_wheel_failed_from_the_first_observation_leaves_the_estimates_alone(wheel):
    # At the first step there is no last action to correct from the
    # tachometer: the estimates equal those of a healthy first step.
    obs = synthetic(n=1, steps=1)
    failed = obs.copy()
    failed[:, :, WHEEL + wheel] = 0.0
    healthy, broken = PaperBaseline(observation_names=NAMES), PaperBaseline(observation_names=NAMES)
    run(healthy, obs)
    run(broken, failed)
    for key in ("yaw_estimate", "roll_estimate", "pitch_estimate"):
        np.testing.assert_array_equal(broken.diagnostics()[key], healthy.diagnostics()[key])
