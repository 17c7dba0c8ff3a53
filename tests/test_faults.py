"""Faults and sensor realism (docs/faults.md): each fault's effect on the
physics against a hand calculation, the draws, the refusals, and that every
fault is off by default.  Vector-equals-single with every fault on runs in
tests/test_env_contracts.py (the ``every_fault`` variants of conftest)."""

import math

import numpy as np
import pytest

from sat_attitude_env import EarthPointingEnv, EarthPointingVectorEnv, ManeuverConfig, ManeuverEnv
from sat_attitude_env.config import DomainRandomization, SatelliteConfig
from sat_attitude_env.faults import SensorOutages, WheelFailure
from sat_attitude_env.observation import VALIDITY_NAMES, ObservationLayout
from sat_attitude_env.scenarios import get_scenario

QUIET = dict(disturbance=False, earth_sensor_sigma=0.0, initial_attitude_range=0.0, initial_rate_range=0.0,
             initial_wheel_range=0.0, episode_orbits=0.1)


def _run(env, actions, seed=0, options=None):
    """Observations, states and infos over ``actions`` from a reset."""
    obs, info = env.reset(seed=seed, options=options)
    observations, states, infos = [obs], [env.unwrapped.state], [info]
    for a in actions:
        obs, _, term, trunc, info = env.step(a)
        assert not term
        observations.append(obs)
        states.append(env.unwrapped.state)
        infos.append(info)
    return np.array(observations), np.array(states), infos


def test_every_fault_is_off_by_default():
    config = SatelliteConfig()
    assert not config.has_faults and not config.has_validity_flags
    assert EarthPointingEnv().observation_names == ObservationLayout().names()
    for name in ("paper", "robust", "generalization", "igrf", "maneuver"):
        assert not get_scenario(name).config().has_faults


def test_the_flags_are_appended_only_with_outages_or_a_wheel_failure():
    biased = EarthPointingEnv(earth_sensor_bias=(1e-3, 0.0))
    assert biased.observation_names == ObservationLayout().names()
    failing = EarthPointingEnv(wheel_failure=WheelFailure(time=10.0))
    assert failing.observation_names == ObservationLayout().names() + VALIDITY_NAMES
    assert failing.observation_space.shape == (7 + 4,)
    maneuver = ManeuverEnv(earth_sensor_outages=SensorOutages(intervals=((10.0, 5.0),)))
    names = maneuver.observation_names
    assert names.count("earth_sensor_valid") == 1 and names[-3:] == VALIDITY_NAMES[1:]


# The bias wheel's coast-down torque turns the satellite: a longer time constant.
@pytest.mark.parametrize("wheel, h0, tau", [(0, 0.4, 200.0), (1, -0.3, 200.0), (2, 12.0, 2e4)])
def test_a_failed_off_wheel_coasts_down_by_its_friction_time_constant(wheel, h0, tau):
    t_fail = 40.0
    env = EarthPointingEnv(wheel_failure=WheelFailure(wheels=wheel, time=t_fail, friction_time_constant=tau),
                           **QUIET)
    h_start = [0.0, 0.0, 12.0]
    h_start[wheel] = h0
    # Commands on every wheel: the failed one ignores its command.
    actions = np.zeros((150, 6))
    actions[:, wheel] = 0.02
    obs, states, infos = _run(env, actions, options=dict(wheel_momentum=tuple(h_start)))
    t = np.array([i["time"] for i in infos])
    h = states[:, 7 + wheel]
    before = t <= t_fail
    # Before the failure the command acts (0.02 * 0.1 N m for 1 s each step).
    np.testing.assert_allclose(h[before], h0 + 0.002 * t[before], rtol=0, atol=1e-12)
    h_fail = h0 + 0.002 * t_fail
    after = t >= t_fail
    np.testing.assert_allclose(h[after], h_fail * np.exp(-(t[after] - t_fail) / tau), rtol=1e-12, atol=1e-15)
    # The flag drops from the failure time on, for that wheel only.
    flags = obs[:, -3:]
    assert np.all(flags[before & (t < t_fail), :] == 1.0)
    assert np.all(flags[after, wheel] == 0.0)
    assert np.all(np.delete(flags[after], wheel, axis=1) == 1.0)
    # The truth reports the friction torque as the wheel's torque.
    torque = np.array([i["wheel_torque"][wheel] for i in infos[1:]])
    expected = h[:-1] * (math.exp(-1.0 / tau) - 1.0)  # over control_period = 1 s
    np.testing.assert_allclose(torque[t[:-1] >= t_fail], expected[t[:-1] >= t_fail], rtol=1e-12)


def test_a_stuck_wheel_gives_its_torque_for_its_duration_then_coasts():
    env = EarthPointingEnv(wheel_failure=WheelFailure(wheels=1, time=20.0, mode="stuck", stuck_torque=-0.03,
                                                      stuck_duration=50.0, friction_time_constant=100.0), **QUIET)
    _, states, infos = _run(env, np.zeros((150, 6)))
    t = np.array([i["time"] for i in infos[1:]]) - 1.0  # each step's start
    torque = np.array([i["wheel_torque"][1] for i in infos[1:]])
    assert np.all(torque[t < 20.0] == 0.0)
    assert np.all(torque[(t >= 20.0) & (t < 70.0)] == -0.03)
    h = states[:-1, 8]
    late = t >= 70.0
    np.testing.assert_allclose(torque[late], h[late] * (math.exp(-0.01) - 1.0), rtol=1e-12)
    np.testing.assert_allclose(states[70, 8], -0.03 * 50.0, rtol=1e-12)


def test_the_reading_holds_during_an_outage_and_the_flag_drops():
    env = EarthPointingEnv(earth_sensor_outages=SensorOutages(intervals=((50.0, 20.0), (100.0, 1.0))),
                           episode_orbits=0.03)
    obs, _, infos = _run(env, np.zeros((150, 6)))
    t = np.array([i["time"] for i in infos])
    valid = obs[:, -4]
    outage = ((t >= 50.0) & (t < 70.0)) | ((t >= 100.0) & (t < 101.0))
    assert np.all(valid[outage] == 0.0) and np.all(valid[~outage] == 1.0)
    np.testing.assert_array_equal(obs[(t >= 50.0) & (t < 70.0), :2], np.tile(obs[t == 49.0, :2], (20, 1)))
    np.testing.assert_array_equal(obs[t == 100.0, :2], obs[t == 99.0, :2])
    assert not np.array_equal(obs[t == 70.0, :2], obs[t == 49.0, :2])
    # Outside the outages the readings, and all along the rest of the
    # observation, are those of the same episode without them (the faults
    # draw from their own stream).
    plain, _, _ = _run(EarthPointingEnv(episode_orbits=0.03), np.zeros((150, 6)))
    np.testing.assert_array_equal(obs[~outage, :2], plain[~outage, :2])
    np.testing.assert_array_equal(obs[:, 2:7], plain[:, 2:7])


def test_drawn_outages_stay_within_their_ranges():
    outages = SensorOutages(per_day=4.0, duration=(30.0, 600.0))
    env = EarthPointingEnv(earth_sensor_outages=outages, episode_orbits=12.4)
    counts, lengths = [], []
    for seed in range(200):
        env.reset(seed=seed)
        drawn = env.satellite.get("faults", {}).get("earth_sensor_outages", [])
        counts.append(len(drawn))
        lengths += [end - start for start, end in drawn]
        assert all(1.0 <= start < 12.4 * 6959.0 for start, _ in drawn)
    assert 3.5 < np.mean(counts) < 4.5
    assert 30.0 <= min(lengths) and max(lengths) <= 600.0 and max(lengths) - min(lengths) > 500.0


def test_a_bias_shifts_the_reading_by_its_value():
    bias = (1.5e-3, -2.5e-3)
    tach_bias, tach_scale = (0.01, -0.02, 0.05), (0.02, -0.01, 0.001)
    biased = EarthPointingEnv(earth_sensor_bias=bias, tachometer_bias=tach_bias, tachometer_scale_error=tach_scale,
                              episode_orbits=0.03)
    plain = EarthPointingEnv(episode_orbits=0.03)
    actions = np.random.default_rng(1).uniform(-0.2, 0.2, (100, 6))
    ob, sb, infos = _run(biased, actions)
    op, sp, _ = _run(plain, actions)
    # The sensors do not act on the physics; the noise is the same draw.
    np.testing.assert_array_equal(sb, sp)
    np.testing.assert_allclose(ob[:, :2] - op[:, :2], np.tile(bias, (len(ob), 1)), atol=1e-9)
    h = np.array([i["wheel_momentum"] for i in infos])
    np.testing.assert_allclose(ob[:, 2:5], (1.0 + np.array(tach_scale)) * h + tach_bias, rtol=1e-7)
    described = biased.satellite["faults"]
    np.testing.assert_allclose(described["earth_sensor_bias"], bias)
    np.testing.assert_allclose(described["tachometer_scale_error"], tach_scale, rtol=1e-12)


def test_drawn_biases_lie_about_the_configured_ones():
    dr = DomainRandomization(earth_sensor_bias=1e-3, tachometer_bias=0.02, tachometer_scale_error=0.01,
                             residual_dipole=2.0)
    env = EarthPointingEnv(earth_sensor_bias=(5e-4, 0.0), randomization=dr)
    draws = []
    for seed in range(100):
        env.reset(seed=seed)
        f = env.satellite["faults"]
        draws.append(f["earth_sensor_bias"] + f["tachometer_bias"] + f["tachometer_scale_error"]
                     + f["residual_dipole"])
    d = np.array(draws)
    centre = np.array([5e-4, 0.0] + [0.0] * 9)
    half = np.array([1e-3] * 2 + [0.02] * 3 + [0.01] * 3 + [2.0] * 3)
    assert np.all(np.abs(d - centre) <= half * (1 + 1e-12))
    assert np.all(np.abs(d - centre).max(axis=0) > 0.9 * half)


def test_a_residual_dipole_acts_as_a_commanded_one():
    residual = (15.0, -7.5, 3.75)  # a commanded 0.5, -0.25, 0.125 of max_dipole = 30 A m^2, exactly
    with_residual = EarthPointingEnv(residual_dipole=residual, **QUIET)
    commanded = EarthPointingEnv(**QUIET)
    steps = 200
    _, s1, infos = _run(with_residual, np.zeros((steps, 6)))
    _, s2, _ = _run(commanded, np.tile([0, 0, 0, 0.5, -0.25, 0.125], (steps, 1)))
    np.testing.assert_array_equal(s1, s2)
    # The truth's dipole is the coils' command, not the residual.
    assert np.all(np.array([i["dipole"] for i in infos[1:]]) == 0.0)


def test_a_command_delay_acts_each_command_one_period_late():
    actions = np.random.default_rng(2).uniform(-0.3, 0.3, (120, 6))
    late = EarthPointingEnv(command_delay=True, **QUIET)
    now = EarthPointingEnv(**QUIET)
    _, s1, _ = _run(late, actions)
    _, s2, _ = _run(now, np.vstack([np.zeros((1, 6)), actions[:-1]]))
    np.testing.assert_array_equal(s1, s2)


def test_the_vector_env_reports_each_satellites_faults():
    fields = dict(wheel_failure=WheelFailure(wheels=(0, 1), time=(100.0, 600.0)), episode_orbits=0.2)
    venv = EarthPointingVectorEnv(num_envs=3, **fields)
    venv.reset(seed=[5, 6, 7])
    for seed, described in zip([5, 6, 7], venv.satellites):
        env = EarthPointingEnv(**fields)
        env.reset(seed=seed)
        assert described == env.satellite
        failure = described["faults"]["wheel_failure"]
        assert failure["wheel"] in (0, 1) and 100.0 <= failure["time"] <= 600.0


@pytest.mark.parametrize("fields, match", [
    (dict(wheel_failure=WheelFailure(wheels=(0,), time=800.0)), r"wheel_failure=.*time=800 s is after the episode ends"),
    (dict(wheel_failure=dict(wheels=(1,), time=(10.0, 1e9))), r"time=1e\+09 s is after the episode ends"),
    (dict(wheel_failure=dict(stuck_torque=0.5, mode="stuck")), r"stuck_torque=0.5 N m exceeds max_wheel_torque"),
    (dict(wheel_failure=dict(friction_time_constant=0.5)), r"friction_time_constant=0.5 s is shorter than"),
    (dict(wheel_failure="wheel 0"), r"SatelliteConfig.wheel_failure='wheel 0': must be a WheelFailure"),
    (dict(earth_sensor_outages=dict(intervals=((900.0, 10.0),))), r"intervals\[0\] starts at 900 s, after"),
    (dict(earth_sensor_outages=dict(per_day=3000.0)), r"per_day=3000 expects .* at most 16"),
    (dict(earth_sensor_bias=(1e-3,)), r"earth_sensor_bias=\(0.001,\): must be a pair"),
    (dict(earth_sensor_bias=(0.6, 0.0)), r"earth_sensor_bias=\(0.6, 0.0\): component 0 must be within"),
    (dict(tachometer_scale_error=(0.0, 1.0, 0.0)), r"tachometer_scale_error=.*each must be within \(-1, 1\)"),
    (dict(residual_dipole=(0.0, math.nan, 0.0)), r"residual_dipole=.*component 1 must be a finite"),
    (dict(command_delay=1), r"command_delay=1: must be True or False"),
    (dict(tachometer_scale_error=(-0.9, 0.0, 0.0), randomization=DomainRandomization(tachometer_scale_error=0.5)),
     r"randomization.tachometer_scale_error=0.5: draws up to 1.4 .* must stay below 1"),
    (dict(randomization=DomainRandomization(earth_sensor_bias=0.5)),
     r"randomization.earth_sensor_bias=0.5: draws up to 0.5 .* must stay below 0.5"),
    (dict(residual_dipole=(1e7, 0.0, 0.0)), r"residual_dipole=\(10000000.0, 0.0, 0.0\): gives up to .* keep residual"),
    (dict(randomization=DomainRandomization(residual_dipole=1e8)), r"randomization.residual_dipole=1.*keep randomization"),
    (dict(earth_sensor_outages=dict(per_day=500.0, intervals=tuple((10.0 * k + 10.0, 1.0) for k in range(10)))),
     r"expects 4.03 drawn outages .* beside 10 fixed ones; .* keep the expectation <= 3"),
])
def test_bad_fault_settings_are_refused_by_name(fields, match):
    with pytest.raises(ValueError, match=match):
        SatelliteConfig(episode_orbits=0.1, **fields)


@pytest.mark.parametrize("build, match", [
    (lambda: WheelFailure(wheels=3), r"wheel_failure.wheels=3: wheel index 3 out of range"),
    (lambda: WheelFailure(wheels=(0, -1)), r"wheel index -1 out of range"),
    (lambda: WheelFailure(wheels=(1, 1)), r"lists a wheel twice"),
    (lambda: WheelFailure(wheels=()), r"needs at least one wheel"),
    (lambda: WheelFailure(time=-5.0), r"wheel_failure.time=-5.0: must be >= 0"),
    (lambda: WheelFailure(time=(50.0, 10.0)), r"wheel_failure.time=\(50.0, 10.0\): needs lo <= hi"),
    (lambda: WheelFailure(mode="slow"), r"wheel_failure.mode='slow': must be one of \('off', 'stuck'\)"),
    (lambda: SensorOutages(intervals=((10.0, -5.0),)), r"intervals\[0\] length=-5.0: must be > 0 s"),
    (lambda: SensorOutages(intervals=((0.0, 5.0),)), r"intervals\[0\] start=0.0: must be > 0"),
    (lambda: SensorOutages(duration=(-1.0, 5.0)), r"duration\[0\]=-1.0: must be > 0"),
    (lambda: SensorOutages(per_day=-1.0), r"per_day=-1.0: must be >= 0"),
    (lambda: DomainRandomization(earth_sensor_bias=-1e-3), r"randomization.earth_sensor_bias=-0.001: must be >= 0"),
    (lambda: DomainRandomization(tachometer_scale_error=1.0), r"tachometer_scale_error=1.0: must be < 1"),
])
def test_bad_fault_records_are_refused_by_name(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_the_rows_say_what_failed_and_when():
    from baselines import LQGBaseline
    from sat_attitude_bench.report import fault_text, markdown_table
    from sat_attitude_env.evaluation import evaluate, summarize
    from sat_attitude_env.scenarios import Scenario

    faulty = Scenario("faulty", "a failed roll wheel at 400 s, an outage", dict(
        wheel_failure=WheelFailure(wheels=1, time=400.0),
        earth_sensor_outages=SensorOutages(intervals=((600.0, 50.0),)), earth_sensor_bias=(1e-3, 0.0)))
    rows = evaluate(LQGBaseline(), faulty, seeds=[3, 4], orbits=0.15, transient_orbits=0.0)
    assert rows[0].faults == {"wheel_failure": {"wheel": 1, "time": 400.0},
                              "earth_sensor_outages": [(600.0, 650.0)], "earth_sensor_bias": [1e-3, 0.0]}
    summary = summarize(rows)
    assert [f["seed"] for f in summary["faults"]] == [3, 4]
    assert fault_text(summary["faults"][0]) == ("seed 3: wheel 1 (roll) fails at 400 s; 1 earth-sensor outage "
                                                "(600-650 s); earth-sensor bias roll +0.057, pitch +0.000 deg")
    assert "* seed 4: wheel 1 (roll) fails at 400 s" in markdown_table([summary])
    plain = summarize(evaluate(LQGBaseline(), "paper", seeds=[0], orbits=0.02, transient_orbits=0.0))
    assert "faults" not in plain


def test_a_biased_row_gives_each_seeds_floor_from_its_drawn_biases():
    from baselines import LQGBaseline
    from baselines.limits import bias_floor
    from sat_attitude_bench.report import markdown_table
    from sat_attitude_env.evaluation import evaluate, summarize

    summary = summarize(evaluate(LQGBaseline(), "biased_sensors", seeds=[0, 1], orbits=0.05, transient_orbits=0.0))
    table = markdown_table([summary])
    for drawn in summary["faults"]:
        floor = bias_floor(SatelliteConfig(), drawn["earth_sensor_bias"], drawn["tachometer_bias"],
                           drawn["tachometer_scale_error"])
        assert f"yaw-blind floor with these biases: worst axis {max(floor.values()):.4g} rad" in table


def test_a_randomization_of_fault_ranges_only_shifts_no_other_draw():
    dr = DomainRandomization(earth_sensor_bias=1e-3, tachometer_bias=0.02, tachometer_scale_error=0.01)
    biased, plain = EarthPointingEnv(randomization=dr, episode_orbits=0.03), EarthPointingEnv(episode_orbits=0.03)
    actions = np.random.default_rng(3).uniform(-0.2, 0.2, (60, 6))
    ob, sb, _ = _run(biased, actions)
    op, sp, _ = _run(plain, actions)
    np.testing.assert_array_equal(sb, sp)
    np.testing.assert_allclose(ob[:, :2] - op[:, :2], np.tile(biased.satellite["faults"]["earth_sensor_bias"],
                                                              (len(ob), 1)), atol=1e-9)
    # A wheel failure added draws from its own stream: the biases stay.
    failing = EarthPointingEnv(randomization=dr, episode_orbits=0.03, wheel_failure=WheelFailure(time=(5.0, 9.0)))
    failing.reset(seed=0)
    drawn = failing.satellite["faults"]
    assert drawn["earth_sensor_bias"] == biased.satellite["faults"]["earth_sensor_bias"]
    assert 5.0 <= drawn["wheel_failure"]["time"] <= 9.0


def test_an_outage_on_the_maneuver_task_holds_the_last_reading_in_view():
    # A sensor range so small that the Earth is out of view at the start.
    plan = ManeuverConfig(start=20.0, slews=(2, 2), slew_duration=(30.0, 40.0), dwell=(10.0, 20.0),
                          max_roll=math.radians(0.5), max_pitch=math.radians(0.5), max_yaw=math.radians(0.5))
    env = ManeuverEnv(earth_sensor_range=0.004, initial_attitude_range=0.0035, episode_orbits=0.03,
                      maneuver=plan, earth_sensor_outages=SensorOutages(intervals=((6.0, 6.0), (40.0, 5.0))))
    # Roll starts beyond the sensor's range: no reading in view before the first outage.
    obs, _, infos = _run(env, np.zeros((50, 6)), seed=2, options=dict(attitude=(0.0, 0.0045, 0.0)))
    names = env.observation_names
    roll, pitch, valid = (names.index(k) for k in ("roll_measured", "pitch_measured", "earth_sensor_valid"))
    in_view = [i for i in range(len(obs)) if obs[i, valid] == 1.0]
    for t0, t1 in ((6, 12), (40, 45)):
        before = [i for i in in_view if i < t0]
        held = obs[before[-1], [roll, pitch]] if before else np.zeros(2)
        np.testing.assert_array_equal(obs[t0:t1][:, [roll, pitch]], np.tile(held, (t1 - t0, 1)))
        assert np.all(obs[t0:t1, valid] == 0.0)
    assert obs[0, valid] == 0.0 and np.all(obs[6:12, [roll, pitch]] == 0.0)
