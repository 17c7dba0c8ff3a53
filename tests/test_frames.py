"""Rotations, the angle convention and the earth sensor."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sat_attitude_env.frames import (
    angles_from_dcm,
    angles_from_quaternion_components,
    attitude_and_nadir_angles,
    dcm_components,
    nadir_angles,
    angles_from_quaternion,
    dcm_from_angles,
    dcm_from_quaternion,
    elementary_rotation,
    quaternion_from_angles,
    quaternion_from_dcm,
)
from sat_attitude_env.sensors import earth_sensor

angle = st.floats(-3.0, 3.0)
roll_angle = st.floats(-1.5, 1.5)


@settings(max_examples=200, deadline=None)
@given(angle, roll_angle, angle)
def test_round_trips(yaw, roll, pitch):
    a = np.array([yaw, roll, pitch])
    c = dcm_from_angles(a)
    np.testing.assert_allclose(angles_from_dcm(c), a, atol=1e-9)
    q = quaternion_from_angles(a)
    np.testing.assert_allclose(np.linalg.norm(q), 1.0, atol=1e-15)
    np.testing.assert_allclose(dcm_from_quaternion(q), c, atol=1e-14)
    q2 = quaternion_from_dcm(c)
    # Same rotation up to the quaternion's sign.
    assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-12
    np.testing.assert_allclose(angles_from_quaternion(q), a, atol=1e-9)


def test_dcm_is_the_paper_sequence_and_orthonormal():
    a = np.array([0.3, -0.2, 0.1])
    c = dcm_from_angles(a)
    expected = elementary_rotation(1, 0.3) @ elementary_rotation(2, -0.2) @ elementary_rotation(3, 0.1)
    np.testing.assert_allclose(c, expected)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(c) > 0
    # Passive R3: the body x axis seen from the orbit frame turns towards +o2.
    np.testing.assert_allclose(elementary_rotation(3, 0.1)[0], [np.cos(0.1), np.sin(0.1), 0])


def test_small_angle_dcm():
    psi = np.array([1e-4, -2e-4, 3e-4])
    skew = np.array([[0, -psi[2], psi[1]], [psi[2], 0, -psi[0]], [-psi[1], psi[0], 0]])
    np.testing.assert_allclose(dcm_from_angles(psi), np.eye(3) - skew, atol=1e-7)
    np.testing.assert_allclose(quaternion_from_angles(psi)[1:], psi / 2, rtol=1e-3)


def test_batched_shapes():
    a = np.random.default_rng(0).uniform(-1, 1, (7, 3))
    assert dcm_from_angles(a).shape == (7, 3, 3)
    assert quaternion_from_dcm(dcm_from_angles(a)).shape == (7, 4)
    assert angles_from_quaternion(quaternion_from_angles(a)).shape == (7, 3)


def _sensor(c):
    return nadir_angles(float(c[0, 0]), float(c[1, 0]), float(c[2, 0]))


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-3, 3))
def test_earth_sensor_is_blind_to_rotation_about_nadir(yaw, roll, pitch, about_nadir):
    c = dcm_from_angles(np.array([yaw, roll, pitch]))
    # A rotation about the orbit radial o1 (applied first) leaves the nadir in body axes alone.
    turned = c @ elementary_rotation(1, about_nadir)
    np.testing.assert_allclose(_sensor(turned), _sensor(c), atol=1e-14)


def test_earth_sensor_reads_roll_and_pitch_not_yaw():
    for yaw in (-0.2, 0.0, 0.2):
        roll, pitch = _sensor(dcm_from_angles(np.array([yaw, 0.0, 0.0])))
        assert roll == 0.0 and abs(pitch) < 1e-17
    roll, pitch = _sensor(dcm_from_angles(np.array([0.0, 0.01, -0.02])))
    np.testing.assert_allclose([roll, pitch], [0.01, -0.02], rtol=1e-3)
    # With roll and pitch, yaw enters only at second order.
    r0 = np.array(_sensor(dcm_from_angles(np.array([0.0, 1e-3, 1e-3]))))
    r1 = np.array(_sensor(dcm_from_angles(np.array([1e-3, 1e-3, 1e-3]))))
    assert np.abs(r1 - r0).max() < 2e-6


def test_earth_sensor_noise_and_saturation():
    roll, pitch = earth_sensor(0.0, 0.0, 2.0, -1.0, 0.01, 0.5)
    assert (roll, pitch) == (0.02, -0.01)
    roll, pitch = earth_sensor(*nadir_angles(0.8, -0.6, 0.0), 0.0, 0.0, 0.0, 0.5)
    assert pitch == 0.5


@settings(max_examples=100, deadline=None)
@given(angle, roll_angle, angle)
def test_fused_angles_match_their_definitions(yaw, roll, pitch):
    q = quaternion_from_angles(np.array([yaw, roll, pitch]))
    c = dcm_from_quaternion(q)
    c11, c12, c13, c21, _, c23, c31, _, c33 = dcm_components(*q.tolist())
    fused = attitude_and_nadir_angles(c11, c12, c13, c21, c23, c31, c33)
    # numpy's arctan2 (the analysis path) and libm's (the compiled one) may
    # differ in the last bit.
    np.testing.assert_allclose(fused[:3], angles_from_quaternion_components(*q.tolist()), rtol=1e-15, atol=1e-17)
    np.testing.assert_array_equal(fused[3:], nadir_angles(*c[:, 0].tolist()))
