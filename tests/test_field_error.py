"""The drawn onboard field-model error (DomainRandomization.field_tilt_deg,
field_strength): validation, bounds, what the satellite flies through,
single and vector envs alike."""

import math

import numpy as np
import pytest

from sat_attitude_env import EarthPointingEnv, EarthPointingVectorEnv
from sat_attitude_env.config import DomainRandomization, SatelliteConfig
from sat_attitude_env.field import DRAWN_FIELD, dipole_field, field_orbit, true_field
from sat_attitude_env.params import params_from_config, satellite_row
from sat_attitude_env.scenarios import get_scenario

GEN = DomainRandomization.generalization_scenario()


@pytest.mark.parametrize("kwargs, match", [
    (dict(field_tilt_deg=(5.0,)), r"field_tilt_deg=\(5.0,\): must be a pair"),
    (dict(field_tilt_deg=(12.0, 10.0)), r"field_tilt_deg=\(12.0, 10.0\): needs 0 <= lo <= hi <= 90"),
    (dict(field_tilt_deg=(10.0, 95.0)), r"needs 0 <= lo <= hi <= 90"),
    (dict(field_tilt_deg=(-1.0, 10.0)), r"field_tilt_deg\[0\]=-1.0: must be >= 0"),
    (dict(field_tilt_deg=(1.0, math.nan)), r"field_tilt_deg\[1\]=nan: must be finite"),
    (dict(field_tilt_deg=(1.0, 2.0), field_strength=1.0), r"field_strength=1.0: must be < 1"),
    (dict(field_tilt_deg=(1.0, 2.0), field_strength=-0.1), r"field_strength=-0.1: must be >= 0"),
    (dict(field_strength=0.05), r"field_strength=0.05: draws the true dipole's strength only with field_tilt_deg"),
])
def test_bad_field_error_ranges_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DomainRandomization(**kwargs)


def test_a_field_error_needs_the_dipole_field():
    with pytest.raises(ValueError, match="field_tilt_deg=.*needs magnetic_field='dipole', got 'tilted_dipole'"):
        EarthPointingEnv(randomization=GEN, magnetic_field="tilted_dipole")


def test_the_generalization_draw_stays_within_its_stated_bounds():
    assert GEN.field_tilt_deg == (10.0, 15.0) and GEN.field_strength == 0.1
    env = EarthPointingEnv(randomization=GEN)
    draws = []
    for seed in range(200):
        env.reset(seed=seed)
        e = env.satellite["field_error"]
        draws.append((e["strength_factor"], e["tilt_deg"], e["right_ascension_deg"]))
    d = np.array(draws)
    assert np.all((d[:, 0] >= 0.9) & (d[:, 0] <= 1.1))
    assert np.all((d[:, 1] >= 10.0 - 1e-12) & (d[:, 1] <= 15.0 + 1e-12))
    assert np.all((d[:, 2] >= 0.0) & (d[:, 2] < 360.0))
    # The draws fill their ranges.
    assert d[:, 0].min() < 0.92 and d[:, 0].max() > 1.08
    assert d[:, 1].min() < 10.3 and d[:, 1].max() > 14.7
    assert d[:, 2].min() < 10.0 and d[:, 2].max() > 350.0
    # Without the error the row says so and the field is the configured one.
    exact = EarthPointingEnv(**get_scenario("generalization_exact_field").env_fields())
    exact.reset(seed=0)
    assert "field_error" not in exact.satellite


def test_the_true_field_is_the_drawn_tilted_dipole_and_the_onboard_model_is_not():
    cfg = SatelliteConfig()
    params = params_from_config(cfg)
    tilt, ra, scale = math.radians(12.0), 1.1, 1.07
    sat = np.stack([satellite_row(cfg), satellite_row(cfg, field_error=(scale, tilt, ra))])
    omega, earth = cfg.orbit_rate, 7.2921159e-5
    k = cfg.earth_magnetic_moment / cfg.orbit_radius**3
    inc = math.radians(cfg.inclination_deg)
    angles = []
    for t in np.linspace(0.0, 86400.0, 97):
        c, s = math.cos(omega * t), math.sin(omega * t)
        onboard = np.array(dipole_field(k, math.sin(inc), math.cos(inc), c, s))
        # No error: exactly the configured field.
        np.testing.assert_array_equal(true_field(t, c, s, sat, 0, params.phys, DRAWN_FIELD),
                                      field_orbit(t, c, s, params.phys, None))
        # Kernels of scenarios without the draw (igrf None) never read the rows.
        np.testing.assert_array_equal(true_field(t, c, s, sat, 1, params.phys, None),
                                      field_orbit(t, c, s, params.phys, None))
        # The error: the dipole -M_e d, d tilted by `tilt` at right ascension ra + earth t,
        # as B = (M / r^3) (3 r (r.d) - d) from first principles, in orbit axes.
        a = ra + earth * t
        d = np.array([math.sin(tilt) * math.cos(a), math.sin(tilt) * math.sin(a), math.cos(tilt)])
        r_hat = np.array([c, s * math.cos(inc), s * math.sin(inc)])
        along = np.array([-s, c * math.cos(inc), c * math.sin(inc)])
        normal = np.array([0.0, -math.sin(inc), math.cos(inc)])
        b_inertial = -scale * k * (3.0 * r_hat * (r_hat @ d) - d)
        expected = np.array([b_inertial @ r_hat, b_inertial @ along, b_inertial @ normal])
        got = np.array(true_field(t, c, s, sat, 1, params.phys, DRAWN_FIELD))
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * k)
        angles.append(math.degrees(math.acos(got @ onboard / np.linalg.norm(got) / np.linalg.norm(onboard))))
    # A flight-sized model error: up to ~2 tilts in direction along the day.
    assert 10.0 < max(angles) < 30.0
    # Tilt 0, factor 1: the configured dipole again (to rounding).
    plain = np.stack([satellite_row(cfg, field_error=(1.0, 0.0, 2.0))])
    for t in (0.0, 1234.5, 40000.0):
        c, s = math.cos(omega * t), math.sin(omega * t)
        np.testing.assert_allclose(true_field(t, c, s, plain, 0, params.phys, DRAWN_FIELD),
                                   field_orbit(t, c, s, params.phys, None), rtol=1e-15, atol=1e-22)


def test_the_satellite_flies_through_and_measures_the_true_field():
    env = EarthPointingEnv(randomization=GEN, observe_magnetometer=True, magnetometer_sigma=0.0)
    env.reset(seed=3)
    e = env.satellite["field_error"]
    cfg = env.config
    row = np.stack([satellite_row(cfg, field_error=(e["strength_factor"], math.radians(e["tilt_deg"]),
                                                    math.radians(e["right_ascension_deg"])))])
    params = params_from_config(cfg)
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(6))
    t = info["time"]
    u = cfg.orbit_rate * t
    b_o = np.array(true_field(t, math.cos(u), math.sin(u), row, 0, params.phys, DRAWN_FIELD))
    # |B| is frame-free: the truth's body field has the drawn dipole's magnitude.
    assert np.linalg.norm(info["magnetic_field"]) == pytest.approx(np.linalg.norm(b_o), rel=1e-12)
    onboard = np.array(field_orbit(t, math.cos(u), math.sin(u), params.phys, None))
    assert abs(np.linalg.norm(b_o) - np.linalg.norm(onboard)) > 1e-9


def test_single_and_vector_envs_draw_and_fly_the_same_field_error_bit_for_bit():
    n, seed = 3, 50_000
    common = dict(episode_orbits=0.02, randomization=GEN, observe_magnetometer=True)
    venv = EarthPointingVectorEnv(num_envs=n, **common)
    singles = [EarthPointingEnv(**common) for _ in range(n)]
    vobs, _ = venv.reset(seed=seed)
    sobs = np.stack([env.reset(seed=seed + i)[0] for i, env in enumerate(singles)])
    np.testing.assert_array_equal(vobs, sobs)
    np.testing.assert_array_equal(venv._state.sat, np.stack([env._state.sat[0] for env in singles]))
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = rng.uniform(-0.5, 0.5, (n, 6))
        vobs = venv.step(a)[0]
        sobs = np.stack([env.step(a[i])[0] for i, env in enumerate(singles)])
        np.testing.assert_array_equal(vobs, sobs)


def test_only_environments_that_draw_the_field_compile_its_branch():
    from sat_attitude_env.episode import EpisodeParams
    from sat_attitude_env.observation import ObservationLayout

    layout = ObservationLayout()
    assert EpisodeParams.build(SatelliteConfig(randomization=GEN), layout).igrf is DRAWN_FIELD
    assert EpisodeParams.build(SatelliteConfig(), layout).igrf is None
