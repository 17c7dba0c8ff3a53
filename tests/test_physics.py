"""The simulator against independent references (docs/physics.md §3-§4)."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from sat_attitude_env import SatelliteConfig
from sat_attitude_env.dynamics import derivatives_array, step_array
from sat_attitude_env.params import params_from_config
from sat_attitude_env.frames import (
    angles_from_quaternion,
    dcm_from_quaternion,
    elementary_rotation,
    quaternion_from_angles,
)
from sat_attitude_env.linear import linear_model

PAPER = SatelliteConfig()
QUIET = SatelliteConfig(magnetic_field=None, disturbance=False)


def initial_state(config, attitude, rate_orbit=(0.0, 0.0, 0.0), wheel=None):
    """State row (q, inertial w, h) from angles and body rate relative to the orbit frame."""
    q = quaternion_from_angles(np.array(attitude, dtype=float))
    c = dcm_from_quaternion(q)
    w = np.array(rate_orbit) + config.orbit_rate * c[:, 2]
    h = np.array(config.nominal_wheel_momentum if wheel is None else wheel, dtype=float)
    return np.concatenate([q, w, h])


def simulate(config, state, steps, action=np.zeros(6), t0=0.0):
    """Angles (steps + 1, 3) of the environment's integrator, zero-order-held action."""
    p = params_from_config(config)
    x = state[None].copy()
    out = [angles_from_quaternion(x[0, :4])]
    for k in range(steps):
        x, _, _ = step_array(x, action[None], t0 + k * config.control_period, p)
        out.append(angles_from_quaternion(x[0, :4]))
    return np.array(out), x[0]


def test_rk4_matches_dop853_over_one_orbit():
    # Every torque on, a held command: compare with a tight-tolerance DOP853 run.
    config = PAPER
    p = params_from_config(config)
    x0 = initial_state(config, (0.01, -0.02, 0.015), (1e-5, -2e-5, 5e-6), (0.1, -0.2, 12.3))
    action = np.array([2e-4, -1e-4, 5e-5, 0.05, -0.1, 0.08])  # tiny torques, real dipoles
    tau = action[:3] * config.max_wheel_torque
    dip = action[3:] * config.max_dipole
    steps = int(config.orbit_period)

    def rhs(t, x):
        return derivatives_array(x[None], tau[None], dip[None], t, p)[0]

    ref = solve_ivp(rhs, (0.0, steps * config.control_period), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    assert ref.success
    _, x = simulate(config, x0, steps, action)
    x_ref = ref.y[:, -1]
    x_ref[:4] /= np.linalg.norm(x_ref[:4])
    err_angle = np.abs(angles_from_quaternion(x[:4]) - angles_from_quaternion(x_ref[:4])).max()
    assert err_angle < 1e-7, err_angle
    assert np.abs(x[4:7] - x_ref[4:7]).max() < 1e-10
    assert np.abs(x[7:] - x_ref[7:]).max() < 1e-10
    # The run moved far enough for the comparison to mean something.
    assert np.abs(angles_from_quaternion(x[:4]) - angles_from_quaternion(x0[:4])).max() > 1e-2


@pytest.mark.parametrize("wheel", [(0.0, 0.0, 12.0), (0.3, -0.2, 11.5)])
def test_nonlinear_agrees_with_linear_model_over_600_s(wheel):
    config = QUIET
    x0 = initial_state(config, (0.0, 1e-3, 0.0), wheel=wheel)
    angles, _ = simulate(config, x0, 600)
    lm = linear_model(config, wheel_momentum=wheel)
    # Exact discretisation of the affine linear model.
    aug = np.zeros((7, 7))
    aug[:6, :6] = lm.a
    aug[:6, 6] = lm.offset
    phi = expm(aug * 1.0)
    z = np.zeros(7)
    z[1], z[6] = 1e-3, 1.0
    lin = [z[:3].copy()]
    for _ in range(600):
        z = phi @ z
        lin.append(z[:3].copy())
    lin = np.array(lin)
    scale = np.abs(lin).max()
    assert np.abs(angles - lin).max() < 0.03 * scale, (np.abs(angles - lin).max(), scale)


def _zero_crossing_frequency(signal, dt):
    s = np.sign(signal)
    idx = np.flatnonzero(s[1:] * s[:-1] < 0)
    # Linear interpolation of each crossing.
    t = (idx + signal[idx] / (signal[idx] - signal[idx + 1])) * dt
    assert len(t) >= 4
    return math.pi * (len(t) - 1) / (t[-1] - t[0])


@pytest.mark.parametrize("mode, expected, duration", [("nutation", 0.0133, 4000), ("orbital", 8.3e-4, 20000)])
def test_roll_yaw_modes_from_simulation(mode, expected, duration):
    # Gravity gradient and bias only: excite one roll/yaw mode and time it.
    config = SatelliteConfig(magnetic_field=None, disturbance=False)
    lm = linear_model(config)
    sub = lm.a[np.ix_([0, 1, 3, 4], [0, 1, 3, 4])]
    values, vectors = np.linalg.eig(sub)
    k = np.argmax(np.abs(values.imag)) if mode == "nutation" else np.argmin(
        np.where(np.abs(values.imag) > 0, np.abs(values.imag), np.inf))
    v = vectors[:, k].real
    v *= 1e-4 / np.abs(v[:2]).max()
    x0 = initial_state(config, (v[0], v[1], 0.0), (v[2], v[3], 0.0))
    angles, _ = simulate(config, x0, duration)
    measured = _zero_crossing_frequency(angles[:, 1], config.control_period)
    assert measured == pytest.approx(expected, rel=0.02)


def test_pitch_gravity_gradient_growth_rate():
    config = SatelliteConfig(magnetic_field=None, disturbance=False)
    a, b, c = config.inertia
    expected = config.orbit_rate * math.sqrt(3 * (a - b) / c)
    # Start on the growing mode (psi3_dot = lambda psi3) so no decaying part
    # blurs the measured rate.
    x0 = initial_state(config, (0.0, 0.0, 1e-6), (0.0, 0.0, expected * 1e-6))
    angles, _ = simulate(config, x0, 8000)
    pitch = angles[:, 2]
    rate = math.log(pitch[8000] / pitch[2000]) / 6000.0
    assert expected == pytest.approx(3.5e-4, rel=0.01)
    assert rate == pytest.approx(expected, rel=0.01)


def test_inertial_angular_momentum_conserved_without_external_torque():
    config = SatelliteConfig(gravity_gradient=False, magnetic_field=None, disturbance=False)
    p = params_from_config(config)
    rng = np.random.default_rng(1)
    x = initial_state(config, (0.2, -0.1, 0.3), (1e-3, -2e-3, 5e-4), (0.5, -0.3, 12.0))[None]
    inertia = np.array(config.inertia)

    def inertial_momentum(x, t):
        c_bo = dcm_from_quaternion(x[0, :4])
        c_oi = elementary_rotation(3, config.orbit_rate * t)
        return (c_bo @ c_oi).T @ (inertia * x[0, 4:7] + x[0, 7:])

    h0 = inertial_momentum(x, 0.0)
    for k in range(3000):
        action = np.concatenate([rng.uniform(-0.5, 0.5, 3), np.zeros(3)])
        x, _, _ = step_array(x, action[None], float(k), p)
    drift = np.abs(inertial_momentum(x, 3000.0) - h0).max() / np.linalg.norm(h0)
    assert drift < 1e-9, drift
    # The wheels did exchange momentum with the body.
    assert np.abs(x[0, 7:] - np.array([0.5, -0.3, 12.0])).max() > 1.0


def test_substeps_converge():
    # Halving the step changes a one-orbit result by far less than the
    # integrator error budget the environment claims (1e-7 rad).
    x0 = initial_state(PAPER, (0.01, -0.02, 0.015), (1e-5, -2e-5, 5e-6))
    a1, _ = simulate(PAPER, x0, 2000)
    a4, _ = simulate(dataclasses.replace(PAPER, substeps=4), x0, 2000)
    assert np.abs(a1 - a4).max() < 1e-8


def test_one_satellite_equals_a_batch_bit_for_bit():
    # The integrator loops over satellites in compiled code: a satellite's
    # result does not depend on the batch around it.
    p = params_from_config(PAPER)
    x0 = initial_state(PAPER, (0.01, -0.02, 0.015), (1e-5, -2e-5, 5e-6), (0.1, -0.2, 12.3))
    rng = np.random.default_rng(1)
    batch = np.concatenate([x0[None], initial_state(PAPER, (0.0, 0.0, 0.0))[None].repeat(63, 0)])
    actions = np.concatenate([np.array([[1e-3, -2e-4, 3e-4, 0.2, -0.1, 0.03]]), rng.uniform(-1, 1, (63, 6))])
    one, _, _ = step_array(x0[None], actions[:1], 100.0, p)
    many, _, _ = step_array(batch, actions, 100.0, p)
    np.testing.assert_array_equal(one[0], many[0])


def test_gravity_gradient_sign_restores_roll():
    # With A > C the bare gravity-gradient roll stiffness 3 (C - A) W^2 is
    # destabilising; the bias term W H makes c2 > 0 (docs/physics.md §4).
    lm = linear_model(PAPER)
    assert lm.a[4, 1] < 0  # -c2 / B
    no_bias = linear_model(PAPER.replace(bias_momentum=0.0))
    assert no_bias.a[4, 1] > 0
