"""The compiled IGRF-14 field (sat_attitude_env.igrf) against ppigrf, against
published calculator values, and along the orbit against the dipole limit."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

ppigrf = pytest.importorskip("ppigrf", reason="the igrf extra (ppigrf) is not installed")
from ppigrf import ppigrf as ppigrf_module  # noqa: E402

from sat_attitude_env.igrf import (
    IGRF_REFERENCE_RADIUS,
    earth_rotation_angle,
    gauss_coefficients,
    igrf_field_ecef,
    igrf_field_orbit,
    igrf_model,
)

EARTH_RATE = 7.2921159e-5  # rad/s


def _spherical(b, theta, phi):
    """(B_r, B_theta, B_phi) of an Earth-fixed Cartesian vector at colatitude
    ``theta`` and longitude ``phi`` (rad)."""
    st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
    return np.array([
        b[0] * st * cp + b[1] * st * sp + b[2] * ct,
        b[0] * ct * cp + b[1] * ct * sp - b[2] * st,
        -b[0] * sp + b[1] * cp,
    ])


def _position(r, theta, phi):
    return r * math.sin(theta) * math.cos(phi), r * math.sin(theta) * math.sin(phi), r * math.cos(theta)


def test_coefficients_are_the_published_igrf14_values():
    # IGRF-14, epoch 2025.0 (nT): g10, g11, h11, g20 as published.
    g, h = gauss_coefficients(2025.0)
    assert (g[1, 0], g[1, 1], h[1, 1], g[2, 0]) == (-29350.0, -1410.3, 4545.5, -2556.2)
    assert np.all(h[:, 0] == 0.0)
    # Halfway between two model epochs: the mean of the two (linear in time).
    g_mid, _ = gauss_coefficients(2022.5)
    g20, g25 = gauss_coefficients(2020.0)[0], g
    assert abs(g_mid[1, 0] - 0.5 * (g20[1, 0] + g25[1, 0])) < 0.05


@pytest.mark.parametrize("epoch", [1899.9, 2030.5, float("nan"), "2025", True])
def test_epoch_outside_the_model_raises(epoch):
    with pytest.raises(ValueError, match="epoch"):
        gauss_coefficients(epoch)


@pytest.mark.parametrize("epoch", [2010.0, 2025.5])
def test_matches_ppigrf_at_many_points(epoch):
    model = igrf_model(epoch)
    (date,) = ppigrf_module.yearfrac_to_datetime(np.array([epoch]))
    rng = np.random.default_rng(1)
    n = 300
    r_km = rng.uniform(6371.2, 8500.0, n)
    theta_deg = np.degrees(np.arccos(rng.uniform(-1.0, 1.0, n)))
    phi_deg = rng.uniform(-180.0, 180.0, n)
    b_r, b_theta, b_phi = ppigrf.igrf_gc(r_km, theta_deg, phi_deg, date)
    worst = 0.0
    for k in range(n):
        theta, phi = math.radians(theta_deg[k]), math.radians(phi_deg[k])
        b = igrf_field_ecef(*_position(r_km[k] * 1e3, theta, phi), model)
        mine = _spherical(b, theta, phi) * 1e9  # nT
        ref = np.array([b_r[0, k], b_theta[0, k], b_phi[0, k]])
        worst = max(worst, np.linalg.norm(mine - ref) / np.linalg.norm(ref))
    assert worst < 1e-12


def test_truncated_expansion_matches_ppigrf():
    model = igrf_model(2025.0, max_degree=6)
    assert model.shape == (4, 7, 7)
    (date,) = ppigrf_module.yearfrac_to_datetime(np.array([2025.0]))
    theta, phi, r = math.radians(63.0), math.radians(-21.0), 7.2e6
    b = _spherical(igrf_field_ecef(*_position(r, theta, phi), model), theta, phi) * 1e9
    ref = np.array([float(np.ravel(c)[0]) for c in ppigrf.igrf_gc(r / 1e3, 63.0, -21.0, date, max_degree=6)])
    assert np.linalg.norm(b - ref) < 1e-12 * np.linalg.norm(ref)


@pytest.mark.parametrize("max_degree", [0, 14, 2.0, True])
def test_bad_degree_raises(max_degree):
    with pytest.raises(ValueError, match="max_degree"):
        igrf_model(2025.0, max_degree=max_degree)


# NOAA's geomagnetic calculator (IGRF, 2010-01-01, 5 km above the WGS84
# ellipsoid), as shipped in ppigrf's test data: geodetic latitude (deg),
# longitude (deg), then north, east, down (nT).
PUBLISHED = [
    (0.0, 0.0, (27462.3, -2940.1, -15388.1)),
    (45.0, -100.0, (17693.3, 1948.9, 52871.5)),
    (-60.0, 140.0, (3899.5, 1543.6, -66648.1)),
]


@pytest.mark.parametrize("latitude, longitude, north_east_down", PUBLISHED)
def test_published_calculator_values(latitude, longitude, north_east_down):
    model = igrf_model(2010.0)
    # WGS84 geodetic to geocentric (ppigrf's conversions), then back for the components.
    theta_deg, r_km, _, _ = ppigrf_module.geod2geoc(np.array([latitude]), np.array([5.0]),
                                                    np.array([0.0]), np.array([0.0]))
    theta, phi = math.radians(theta_deg[0]), math.radians(longitude)
    b = igrf_field_ecef(*_position(r_km[0] * 1e3, theta, phi), model)
    b_r, b_theta, b_phi = _spherical(b, theta, phi) * 1e9
    _, _, north, up = ppigrf_module.geoc2geod(theta_deg, r_km, np.array([b_theta]), np.array([b_r]))
    mine = np.array([north[0], b_phi, -up[0]])
    ref = np.array(north_east_down)
    assert np.linalg.norm(mine - ref) / np.linalg.norm(ref) < 1e-3


def test_finite_and_continuous_on_the_poles():
    model = igrf_model(2025.0)
    for z in (7.0e6, -7.0e6):
        on_axis = np.array(igrf_field_ecef(0.0, 0.0, z, model))
        near = np.array(igrf_field_ecef(1e-3, 0.0, z, model))
        assert np.all(np.isfinite(on_axis))
        assert np.linalg.norm(on_axis - near) < 1e-9 * np.linalg.norm(on_axis)


def _dipole_only(g10=0.0, g11=0.0, h11=0.0):
    model = igrf_model(2025.0)
    model[0] = 0.0
    model[1] = 0.0
    model[0, 1, 0], model[0, 1, 1], model[1, 1, 1] = g10, g11, h11
    return model


def test_orbit_frame_of_the_axial_dipole():
    """With g10 alone the field along any circular orbit is the project's
    non-tilted dipole ``(M/a^3)(-2 sin i sin u, sin i cos u, cos i)``,
    ``M = -g10 R^3``, whatever the node and the Earth's rotation."""
    g10 = -29350e-9
    model = _dipole_only(g10=g10)
    a, rate, inc, raan = 7.878e6, 9.0288e-4, math.radians(60.0), math.radians(35.0)
    k = -g10 * IGRF_REFERENCE_RADIUS**3 / a**3
    for t in np.linspace(0.0, 6959.0, 23):
        u = rate * t
        b = igrf_field_orbit(t, a, rate, math.cos(inc), math.sin(inc), math.cos(raan), math.sin(raan),
                             1.3, EARTH_RATE, model)
        ref = k * np.array([-2.0 * math.sin(inc) * math.sin(u), math.sin(inc) * math.cos(u), math.cos(inc)])
        assert np.linalg.norm(np.array(b) - ref) < 1e-13 * k


def test_orbit_frame_of_a_tilted_dipole():
    """An equatorial dipole (g11, h11) turning with the Earth, against the
    dipole formula ``B = (3 r^ (r^ . c) - c) (R/r)^3`` in inertial axes."""
    g11, h11 = -2000e-9, 5000e-9
    model = _dipole_only(g11=g11, h11=h11)
    a, rate, inc, raan, angle0 = 7.2e6, 1.05e-3, math.radians(97.0), math.radians(-40.0), 0.7
    ci, si, cr, sr = math.cos(inc), math.sin(inc), math.cos(raan), math.sin(raan)
    for t in np.linspace(0.0, 20000.0, 31):
        u = rate * t
        # Orbit axes: R3(-raan) R1(-inc) R3(-u) applied to the orbit-plane axes.
        rot = (np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
               @ np.array([[1.0, 0.0, 0.0], [0.0, ci, -si], [0.0, si, ci]])
               @ np.array([[math.cos(u), -math.sin(u), 0.0], [math.sin(u), math.cos(u), 0.0], [0.0, 0.0, 1.0]]))
        axes = rot.T  # rows: radial, along-track, normal (inertial components)
        lam = angle0 + EARTH_RATE * t
        c_inertial = np.array([g11 * math.cos(lam) - h11 * math.sin(lam),
                               g11 * math.sin(lam) + h11 * math.cos(lam), 0.0])
        r_hat = axes[0]
        b_inertial = (3.0 * r_hat * (r_hat @ c_inertial) - c_inertial) * (IGRF_REFERENCE_RADIUS / a) ** 3
        b = igrf_field_orbit(t, a, rate, ci, si, cr, sr, angle0, EARTH_RATE, model)
        assert np.linalg.norm(np.array(b) - axes @ b_inertial) < 1e-13 * np.linalg.norm(b_inertial)


@pytest.mark.parametrize("model_name", ["dipole", "tilted_dipole"])
def test_dipole_terms_reproduce_the_simulators_dipole_fields(model_name):
    """The orbit helper with only the dipole coefficients of the simulator's
    dipole (``c = -(M_e/R^3) d``, Greenwich and the node at right ascension 0
    at t = 0) gives the simulator's own orbit-frame field."""
    import gymnasium as gym

    import sat_attitude_env  # noqa: F401  (registers the environments)
    from sat_attitude_env.config import EARTH_ROTATION_RATE

    env = gym.make("sat_attitude_env/EarthPointing-v0", magnetic_field=model_name)
    cfg = env.unwrapped.config
    b0 = cfg.earth_magnetic_moment / IGRF_REFERENCE_RADIUS**3
    tilt = math.radians(cfg.dipole_tilt_deg) if model_name == "tilted_dipole" else 0.0
    model = _dipole_only(g10=-b0 * math.cos(tilt), g11=-b0 * math.sin(tilt))
    inc = math.radians(cfg.inclination_deg)
    for t in np.linspace(0.0, 30000.0, 41):
        # At zero attitude the body frame is the orbit frame.
        _, info = env.reset(seed=0, options={"time": float(t), "attitude": (0.0, 0.0, 0.0)})
        b = igrf_field_orbit(float(t), cfg.orbit_radius, cfg.orbit_rate, math.cos(inc), math.sin(inc),
                             1.0, 0.0, 0.0, EARTH_ROTATION_RATE, model)
        assert np.linalg.norm(np.array(b) - info["magnetic_field"]) < 1e-12 * np.linalg.norm(b)


def test_along_the_orbit_matches_ppigrf():
    """The orbit helper's Earth-fixed position and rotation, checked through
    ppigrf: the field magnitude is frame-independent."""
    epoch = 2025.0
    model = igrf_model(epoch)
    (date,) = ppigrf_module.yearfrac_to_datetime(np.array([epoch]))
    a, rate, inc, raan, angle0 = 7.878e6, 9.0288e-4, math.radians(60.0), math.radians(20.0), 2.0
    for t in np.linspace(0.0, 6959.0, 9):
        u, lam = rate * t, angle0 + EARTH_RATE * t
        # Inertial position, then Earth-fixed longitude and colatitude.
        x = a * (math.cos(raan) * math.cos(u) - math.sin(raan) * math.sin(u) * math.cos(inc))
        y = a * (math.sin(raan) * math.cos(u) + math.cos(raan) * math.sin(u) * math.cos(inc))
        z = a * math.sin(u) * math.sin(inc)
        lon = math.atan2(y, x) - lam
        colat = math.acos(z / a)
        ref = np.array([float(np.ravel(c)[0]) for c in ppigrf.igrf_gc(a / 1e3, math.degrees(colat), math.degrees(lon), date)])
        b = igrf_field_orbit(t, a, rate, math.cos(inc), math.sin(inc), math.cos(raan), math.sin(raan),
                             angle0, EARTH_RATE, model)
        assert abs(np.linalg.norm(b) * 1e9 - np.linalg.norm(ref)) < 1e-12 * np.linalg.norm(ref)
        assert abs(b[0] * 1e9 - ref[0]) < 1e-12 * np.linalg.norm(ref)  # radial is radial in both


def test_earth_rotation_angle_at_j2000():
    # 2000-01-01 12:00 UT is 2000.0 + 0.5 day / 366 days; ERA there is 0.7790572732640 turns.
    epoch = 2000.0 + 0.5 / 366.0
    assert abs(earth_rotation_angle(epoch) - 2.0 * math.pi * 0.7790572732640) < 1e-9


def test_plain_python_matches_compiled():
    """The kernels also run as plain Python (NUMBA_DISABLE_JIT=1)."""
    point = (6.9e6, -1.2e6, 2.7e6)
    code = (
        "import json; from sat_attitude_env.igrf import igrf_field_ecef, igrf_model;"
        f"print(json.dumps(list(igrf_field_ecef(*{point!r}, igrf_model(2025.0)))))"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    plain = np.array(json.loads(out.stdout))
    compiled = np.array(igrf_field_ecef(*point, igrf_model(2025.0)))
    assert np.linalg.norm(plain - compiled) <= 1e-14 * np.linalg.norm(compiled)
