"""Environment torques and field models against hand values."""

import math

import numpy as np
import pytest

from sat_attitude_env import SatelliteConfig
from sat_attitude_env.dynamics import derivatives_array
from sat_attitude_env.field import field_orbit
from sat_attitude_env.params import params_from_config
from sat_attitude_env.torques import disturbance_torque, gravity_gradient_torque, magnetic_torque

P = params_from_config(SatelliteConfig())
SAT = P.sat[None]  # one satellite's row, as the kernels index it
OMEGA = SatelliteConfig().orbit_rate


def _field(t, params):
    """Orbit-frame field (3, len(t)) of ``params`` at times ``t``."""
    t = np.atleast_1d(t)
    return np.array([field_orbit(float(x), math.cos(OMEGA * x), math.sin(OMEGA * x), params.phys, params.igrf)
                     for x in t]).T


def test_dipole_field_at_the_ascending_node_and_its_strength():
    k = 7.96e15 / SatelliteConfig().orbit_radius**3
    assert k == pytest.approx(1.63e-5, rel=0.01)
    b = field_orbit(0.0, 1.0, 0.0, P.phys, P.igrf)
    np.testing.assert_allclose(b, (0.0, k * math.sin(math.radians(60)), k * math.cos(math.radians(60))))
    # A quarter orbit later, over the highest latitude, the field is radial-heavy.
    b = field_orbit(0.0, 0.0, 1.0, P.phys, P.igrf)
    np.testing.assert_allclose(b, (-2 * k * math.sin(math.radians(60)), 0.0, k * math.cos(math.radians(60))),
                               atol=1e-20)


def test_tilted_dipole_without_tilt_is_the_dipole_and_with_tilt_is_not_orbit_periodic():
    flat = params_from_config(SatelliteConfig(magnetic_field="tilted_dipole", dipole_tilt_deg=0.0))
    t = np.linspace(0, 20000, 50)
    np.testing.assert_allclose(_field(t, flat), _field(t, P), atol=1e-20)
    tilted = params_from_config(SatelliteConfig(magnetic_field="tilted_dipole"))
    period = SatelliteConfig().orbit_period
    assert np.abs(_field(100.0 + period, tilted) - _field(100.0, tilted)).max() > 1e-7
    # Still a dipole's strength: between k and 2k.
    k = 7.96e15 / SatelliteConfig().orbit_radius**3
    norms = np.linalg.norm(_field(t, tilted), axis=0)
    assert np.all((norms >= k * 0.99) & (norms <= 2 * k * 1.01))


def test_disturbance_is_the_papers_formula():
    t = 1234.5
    u = OMEGA * t
    expected = (np.array([-5, 4, -20]) + np.array([0, 7.07, 5]) * math.cos(u)
                + np.array([-7.07, 0, -5]) * math.sin(u)) * 1e-6
    np.testing.assert_allclose(disturbance_torque(SAT, 0, math.cos(u), math.sin(u)), expected, rtol=1e-12)
    scaled = params_from_config(SatelliteConfig(disturbance_scale=3.0))
    np.testing.assert_allclose(disturbance_torque(scaled.sat[None], 0, math.cos(u), math.sin(u)), 3 * expected,
                               rtol=1e-12)
    # Switched off, neither disturbance nor field acts: a body at rest in
    # inertial space with zero wheel momentum stays at rest.
    off = params_from_config(SatelliteConfig(disturbance=False, magnetic_field=None, gravity_gradient=False))
    x = np.zeros((1, 10))
    x[0, 0] = 1.0
    d = derivatives_array(x, np.zeros(3), np.full(3, 50.0), t, off)
    np.testing.assert_array_equal(d[0, 4:], 0.0)


def test_gravity_gradient_and_magnetic_torque():
    assert gravity_gradient_torque(SAT, 0, 1.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
    # Pitch error psi3 puts r = (cos, -sin, 0): with B < A the torque pushes pitch further (unstable).
    psi3 = 1e-3
    t = gravity_gradient_torque(SAT, 0, math.cos(psi3), -math.sin(psi3), 0.0)
    assert t[2] == pytest.approx(3 * OMEGA**2 * (850 - 860) * -psi3, rel=1e-6)
    assert t[2] > 0
    np.testing.assert_allclose(magnetic_torque(1.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    np.testing.assert_allclose(magnetic_torque(*np.random.default_rng(0).normal(size=6)),
                               np.cross(*np.random.default_rng(0).normal(size=6).reshape(2, 3)))


def test_an_igrf_physics_array_without_its_model_gives_nan_not_a_wrong_field():
    pytest.importorskip("ppigrf")  # the igrf extra
    p = params_from_config(SatelliteConfig(magnetic_field="igrf"))
    assert p.igrf is not None and P.igrf is None
    assert all(math.isfinite(v) for v in field_orbit(10.0, 1.0, 0.0, p.phys, p.igrf))
    assert all(math.isnan(v) for v in field_orbit(10.0, 1.0, 0.0, p.phys, None))
