"""SatelliteConfig validation: every bad value names its field and value."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sat_attitude_env  # noqa: F401
from sat_attitude_env import DomainRandomization, SatelliteConfig

BAD = [
    ("inertia", (860.0, -850.0, 200.0)),
    ("inertia", (860.0, 0.0, 200.0)),
    ("inertia", (100.0, 100.0, 300.0)),  # triangle inequality
    ("inertia", (860.0, 850.0)),
    ("inertia", (860.0, math.nan, 200.0)),
    ("inertia", "860"),
    ("bias_momentum", -1.0),
    ("bias_momentum", math.inf),
    ("orbit_period", 0.0),
    ("orbit_period", 3000.0),  # inside the Earth
    ("orbit_period", math.nan),
    ("inclination_deg", 200.0),
    ("gravity_gradient", "yes"),
    ("disturbance", 1),
    ("magnetic_field", "igrf13"),
    ("earth_sensor_sigma", -1e-4),
    ("earth_sensor_sigma", math.nan),
    ("max_wheel_torque", 0.0),
    ("max_wheel_momentum", -4.0),
    ("max_dipole", -1.0),
    ("control_period", 0.0),
    ("control_period", -1.0),
    ("substeps", 0),
    ("substeps", 1.5),
    ("substeps", 10**9),
    ("control_period", 300.0),  # one RK4 step of 300 s integrates garbage
    ("orbit_period", 1e300),
    ("reward_angle_scale", 1e-200),
    ("igrf_epoch", 1850.0),
    ("igrf_degree", 14),
    ("raan_deg", 360.0),
    ("initial_rate_range", 1.0),  # 1 rad/s: far too fast for 1-s RK4 steps
    ("episode_orbits", 0.0),
    ("attitude_limit", 2.0),
    ("disturbance_a0", (1.0, 2.0)),
    ("disturbance_scale", -1.0),
    ("initial_attitude_range", 1.0),
    ("randomization", "on"),
    ("tachometer_sigma", -1.0),
    ("magnetometer_sigma", math.inf),
    ("reward_angle_scale", 0.0),
    ("success_tolerance", -1e-3),
    ("settle_time", -1.0),
    ("earth_sensor_range", 2.0),
    ("dipole_tilt_deg", 190.0),
    ("disturbance_a1", (0.0, math.nan, 0.0)),
    ("disturbance_a2", "abc"),
    ("earth_magnetic_moment", 0.0),
    ("wheel_effort_weight", -0.1),
    ("coil_effort_weight", math.nan),
    ("initial_rate_range", -1e-5),
    ("initial_wheel_range", 5.0),  # beyond max_wheel_momentum
]


@pytest.mark.parametrize("field, value", BAD)
def test_bad_value_names_field_and_value(field, value):
    with pytest.raises(ValueError) as e:
        SatelliteConfig(**{field: value})
    assert field in str(e.value)
    assert repr(value)[:10] in str(e.value) or str(value)[:6] in str(e.value)


@pytest.mark.parametrize("field, value", BAD[:3])
def test_bad_value_through_gym_make(field, value):
    with pytest.raises(ValueError, match=field):
        gym.make("sat_attitude_env/EarthPointing-v0", **{field: value})


def test_unknown_field_is_named():
    with pytest.raises(TypeError, match="inertai"):
        gym.make("sat_attitude_env/EarthPointing-v0", inertai=(1, 1, 1))


def test_defaults_are_the_papers_satellite():
    c = SatelliteConfig()
    assert c.inertia == (860.0, 850.0, 200.0)
    assert c.bias_momentum == 12.0
    assert c.orbit_rate == pytest.approx(9.0288e-4, rel=1e-4)
    assert c.orbit_radius == pytest.approx(7.878e6, rel=1e-3)
    assert 3 * c.earth_sensor_sigma == pytest.approx(math.radians(0.1))
    assert c.disturbance_a0 == (-5e-6, 4e-6, -20e-6)
    assert c.episode_steps == 6959


def test_lists_and_numpy_values_are_normalised():
    c = SatelliteConfig(inertia=[100, np.float64(90), 50], bias_momentum=np.int64(5))
    assert c.inertia == (100.0, 90.0, 50.0) and isinstance(c.inertia[1], float)
    assert c.bias_momentum == 5.0
    assert hash(c) == hash(SatelliteConfig(inertia=(100.0, 90.0, 50.0), bias_momentum=5.0))


def test_numpy_integer_substeps_accepted():
    assert SatelliteConfig(substeps=np.int64(2)).substeps == 2


def test_frozen():
    with pytest.raises(Exception):
        SatelliteConfig().inertia = (1, 1, 1)


def test_randomization_validation():
    with pytest.raises(ValueError, match="randomization.inertia"):
        DomainRandomization(inertia=1.5)
    with pytest.raises(ValueError, match="disturbance_scale"):
        DomainRandomization(disturbance_scale=(3.0, 1.0))
    c = SatelliteConfig(randomization={"inertia": 0.1})
    assert c.randomization == DomainRandomization(inertia=0.1)
