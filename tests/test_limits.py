"""The limits of baselines.limits against the figures of docs/physics.md §8 and
against independent checks (the free motion of the augmented model)."""

import argparse
import json

import numpy as np
import pytest
import scipy.linalg

from baselines.gains import paper_gains
from baselines.limits import (
    add_parser, augmented_model, decoupled_loop_floor, limits, parse_overrides, perfect_yaw_floor,
    unobservable_modes, yaw_blind_floor,
)
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.linear import linear_coefficients


def test_perfect_yaw_floor_of_the_paper_gains():
    floor = perfect_yaw_floor()
    assert floor["yaw"] == pytest.approx(1.118e-3, rel=0.01)
    assert floor["pitch"] == pytest.approx(6.6e-4, rel=0.01)
    # Roll against its own torque alone; with the yaw term a2 psi1_dot of
    # eq. 20 the yaw swing partly cancels it (the pair is the unobservable one).
    assert decoupled_loop_floor()["roll"] == pytest.approx(3.6e-4, rel=0.01)
    assert floor["roll"] < decoupled_loop_floor()["roll"]


def test_perfect_yaw_floor_by_hand():
    """The yaw loop A s^2 + K_D1 s + b1 + K_P1 against -5e-6 - 7.07e-6 sin:
    offset plus swing, written out independently of the state-space code."""
    cfg = SatelliteConfig()
    g = paper_gains(cfg)
    b1 = linear_coefficients(cfg)["b1"]
    w = cfg.orbit_rate
    stiffness = b1 + g.k_p1
    offset = 5e-6 / stiffness
    swing = 7.07e-6 / abs(stiffness - cfg.inertia[0] * w * w + 1j * g.k_d1 * w)
    assert perfect_yaw_floor(cfg)["yaw"] == pytest.approx(offset + swing, rel=1e-9)


def test_yaw_blind_floor_and_its_scaling_with_bias():
    assert yaw_blind_floor()["yaw"] == pytest.approx(1.221e-3, rel=0.01)
    assert yaw_blind_floor(SatelliteConfig(bias_momentum=15.5))["yaw"] == pytest.approx(9.25e-4, rel=0.01)
    # (substeps only keep the RK4 step valid for the fast nutation of a large
    # wheel; the linear floors do not depend on it.)
    floor = {h: yaw_blind_floor(SatelliteConfig(bias_momentum=h, substeps=4))
             for h in (12.0, 24.0, 192.0, 384.0)}
    for h in floor:
        assert floor[h]["roll"] == 0.0 and floor[h]["pitch"] == 0.0
    # 1 / (Omega H): exact up to the inertia terms of b1 and a2, which fade as H grows.
    assert floor[12.0]["yaw"] * 12.0 / (floor[24.0]["yaw"] * 24.0) == pytest.approx(1.0, abs=0.05)
    assert floor[192.0]["yaw"] * 192.0 / (floor[384.0]["yaw"] * 384.0) == pytest.approx(1.0, abs=0.005)
    big = SatelliteConfig(bias_momentum=384.0, substeps=4)
    assert floor[384.0]["yaw"] * big.orbit_rate * 384.0 == pytest.approx(5e-6 + 7.07e-6, rel=0.01)


def test_yaw_blind_floor_follows_the_disturbance():
    cfg = SatelliteConfig()
    # Only observable terms (roll constant, pitch): nothing a controller cannot fix.
    observable = cfg.replace(disturbance_a0=(0.0, 4e-6, -2e-5), disturbance_a1=(0.0, 0.0, 5e-6),
                             disturbance_a2=(0.0, 0.0, -5e-6))
    assert yaw_blind_floor(observable) == {"yaw": 0.0, "roll": 0.0, "pitch": 0.0}
    assert yaw_blind_floor(cfg.replace(disturbance=False))["yaw"] == 0.0
    assert yaw_blind_floor(cfg.replace(disturbance_scale=3.0))["yaw"] == pytest.approx(
        3.0 * yaw_blind_floor(cfg)["yaw"], rel=1e-9)
    # An orbit-rate yaw torque alone projects half onto the pair.
    yaw_only = cfg.replace(disturbance_a0=(0.0, 0.0, 0.0), disturbance_a1=(0.0, 0.0, 0.0),
                           disturbance_a2=(-7.07e-6, 0.0, 0.0))
    assert yaw_blind_floor(yaw_only)["yaw"] == pytest.approx(0.5 * 7.07e-6 / abs(
        linear_coefficients(cfg)["a2"] * cfg.orbit_rate), rel=1e-6)


@pytest.mark.parametrize("config", [SatelliteConfig(),
                                    SatelliteConfig(inertia=(400.0, 380.0, 120.0), bias_momentum=8.0,
                                                    orbit_period=5700.0, inclination_deg=97.0)])
def test_unobservable_modes(config):
    modes = unobservable_modes(config)
    assert [m.phase for m in modes] == ["constant", "cos", "sin"]
    const, cos, sin = modes
    assert const.torque == ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)) or \
        const.torque == ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert const.attitude_amplitude[0] == pytest.approx(1.0 / linear_coefficients(config)["b1"], rel=1e-9)
    # The orbit-rate pair: yaw and roll torques of equal size, nothing on pitch
    # (b1 - A Omega^2 = -a2 Omega).
    for mode in (cos, sin):
        a0, a1, a2 = (np.array(v) for v in mode.torque)
        assert not a0.any() and a1[2] == 0.0 and a2[2] == 0.0
        assert abs(a1[0]) + abs(a2[0]) == pytest.approx(1.0) and abs(a1[1]) + abs(a2[1]) == pytest.approx(1.0)
        assert mode.attitude_amplitude[1:] == (0.0, 0.0)
        assert mode.frequency == config.orbit_rate
    # The paper's pair (a1_roll = -a2_yaw) is the sin phase.
    assert sin.torque[1][1] == pytest.approx(-sin.torque[2][0])
    assert "yaw" in const.description() and "roll" in sin.description()


def test_unobservable_motion_is_invisible_and_gives_the_floor():
    """Independent of the PBH code: the free motion of the augmented model
    from the paper's unobservable disturbance part (its yaw constant and the
    yaw/roll orbit-rate pair, with the steady-state attitude that goes with
    them) keeps roll, pitch and the wheel momenta at zero, and its largest
    yaw is the floor."""
    cfg = SatelliteConfig()
    model = augmented_model(cfg)
    k = linear_coefficients(cfg)
    w = cfg.orbit_rate
    eps = 7.07e-6 / (k["a2"] * w)  # psi1 = eps sin(w t) under the pair
    z0 = np.zeros(18)
    z0[0] = -5e-6 / k["b1"]        # constant yaw torque -> constant yaw
    z0[3] = eps * w                # psi1_dot(0)
    z0[9] = -5e-6                  # yaw constant
    z0[13] = 7.07e-6               # roll cos term
    z0[11] = -7.07e-6              # yaw sin term
    times = np.linspace(0.0, cfg.orbit_period, 400)
    traj = np.array([scipy.linalg.expm(model.a * t) @ z0 for t in times])
    assert np.abs(traj @ model.c.T).max() < 1e-12
    assert np.abs(traj[:, 0]).max() == pytest.approx(yaw_blind_floor(cfg)["yaw"], rel=1e-3)
    # And a roll torque alone is seen.
    z1 = np.zeros(18)
    z1[13] = 7.07e-6
    assert np.abs(np.array([scipy.linalg.expm(model.a * t) @ z1 for t in times]) @ model.c.T).max() > 1e-5


def test_parse_overrides():
    assert parse_overrides(["bias_momentum=15.5", "disturbance=false", "inertia=(900, 850, 200)",
                            "magnetic_field=tilted_dipole", "randomization=None"]) == {
        "bias_momentum": 15.5, "disturbance": False, "inertia": (900, 850, 200),
        "magnetic_field": "tilted_dipole", "randomization": None}
    # Not evaluated: stays a string, which the config then rejects.
    assert parse_overrides(["bias_momentum=__import__('os').getcwd()"])["bias_momentum"] == \
        "__import__('os').getcwd()"
    with pytest.raises(ValueError, match="field=value"):
        parse_overrides(["bias_momentum"])
    with pytest.raises(ValueError, match="nonsense"):
        parse_overrides(["nonsense=1"])


def test_cli_writes_json(tmp_path, capsys):
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    path = tmp_path / "limits.json"
    args = parser.parse_args(["limits", "--json", str(path), "--set", "bias_momentum=15.5"])
    assert args.func(args) == 0
    data = json.loads(path.read_text())
    assert set(data) >= {"perfect_yaw_floor_rad", "yaw_blind_floor_rad", "unobservable_modes"}
    assert data["yaw_blind_floor_rad"]["yaw"] == pytest.approx(9.25e-4, rel=0.01)
    assert len(data["unobservable_modes"]) == 3
    assert data == json.loads(json.dumps(limits(SatelliteConfig(bias_momentum=15.5))))
    assert "without a yaw measurement" in capsys.readouterr().out
    bad = parser.parse_args(["limits", "--set", "bias_momentum=-1"])
    assert bad.func(bad) == 2
    assert "bias_momentum" in capsys.readouterr().err


def test_roll_pitch_split():
    """Rejecting roll and pitch torque leaves yaw's own torque acting on the
    gyroscopic stiffness with roll at rest: the paper's disturbance gives the
    orthogonal floor, a lone orbit-rate yaw torque twice it."""
    cfg = SatelliteConfig()
    assert yaw_blind_floor(cfg, split="roll_pitch") == pytest.approx(yaw_blind_floor(cfg), rel=1e-9)
    yaw_only = cfg.replace(disturbance_a0=(2e-6, 4e-6, 0.0), disturbance_a1=(3e-6, 1e-6, 5e-6),
                           disturbance_a2=(-7.07e-6, 0.0, 0.0))
    k = linear_coefficients(cfg)
    held = 2e-6 / k["b1"] + abs(3e-6 + 7.07e-6j) / abs(k["a2"] * cfg.orbit_rate)
    assert yaw_blind_floor(yaw_only, split="roll_pitch")["yaw"] == pytest.approx(held, rel=1e-9)
    no_constant = yaw_only.replace(disturbance_a0=(0.0, 0.0, 0.0), disturbance_a1=(0.0, 0.0, 0.0))
    assert yaw_blind_floor(no_constant, split="roll_pitch")["yaw"] == pytest.approx(
        2.0 * yaw_blind_floor(no_constant)["yaw"], rel=1e-9)
    with pytest.raises(ValueError, match="split"):
        yaw_blind_floor(cfg, split="nearest")


def _bias_index(name):
    from baselines.limits import BIAS_NAMES
    return BIAS_NAMES.index(name)


def _alone(modes, name):
    """The mode headed by bias ``name`` with every other bias coefficient 0, or None."""
    k = _bias_index(name)
    for m in modes:
        others = [c for j, c in enumerate(m.bias) if j != k]
        if m.bias[k] == 1.0 and not any(others):
            return m
    return None


def test_bias_pbh_with_and_without_the_constant_torque():
    """With the constant torques unknown every bias alone is invisible, the
    earth-sensor ones as an attitude offset held by a constant torque; with
    the torques known the earth-sensor biases are seen and only the
    roll- and pitch-wheel tachometers (and a roll pair) stay invisible."""
    from baselines.limits import bias_modes

    cfg = SatelliteConfig()
    k = linear_coefficients(cfg)
    w = cfg.orbit_rate
    modes = bias_modes(cfg)
    assert len(modes) == 6 and modes[0].bias == (0.0,) * 5 and modes[0].yaw_torque == 1.0
    roll, pitch = _alone(modes, "earth_sensor_roll"), _alone(modes, "earth_sensor_pitch")
    assert roll.attitude == (0.0, -1.0, 0.0) and roll.torque[1] == pytest.approx(-k["c2"], rel=1e-9)
    assert pitch.attitude == (0.0, 0.0, -1.0) and pitch.torque[2] == pytest.approx(-k["c3"], rel=1e-9)
    yaw_wheel = _alone(modes, "tachometer_1")   # reads as a constant roll torque, attitude at rest
    assert yaw_wheel.attitude == (0.0, 0.0, 0.0) and yaw_wheel.torque[1] == pytest.approx(-w, rel=1e-9)
    roll_wheel = _alone(modes, "tachometer_2")  # true h2 = -b: the satellite yaws by Omega h2 / b1
    assert roll_wheel.torque == (0.0, 0.0, 0.0)
    assert roll_wheel.attitude[0] == pytest.approx(-w / k["b1"], rel=1e-9)
    assert _alone(modes, "tachometer_3").attitude == (0.0, 0.0, 0.0)

    known = bias_modes(cfg, constant_torque=False)
    assert len(known) == 3
    assert _alone(known, "earth_sensor_roll") is None and _alone(known, "earth_sensor_pitch") is None
    assert all(not m.bias[_bias_index("earth_sensor_pitch")] for m in known)
    assert _alone(known, "tachometer_2") is not None and _alone(known, "tachometer_3") is not None
    # Roll held at -b by the yaw wheel's momentum instead of a torque: c2 b = -Omega b1.
    pair = next(m for m in known if m.bias[_bias_index("earth_sensor_roll")] == 1.0)
    assert pair.bias[_bias_index("tachometer_1")] == pytest.approx(-k["c2"] / w, rel=1e-9)


def test_earth_sensor_bias_motion_is_invisible():
    """Independent of the PBH code: the free motion from roll at -b, the
    bias b and the constant roll torque -c2 b keeps every output at zero."""
    from baselines.limits import biased_model

    cfg = SatelliteConfig()
    model = biased_model(cfg)
    z0 = np.zeros(model.a.shape[0])
    b = 8.7e-4
    z0[model.state_names.index("roll")] = -b
    z0[model.state_names.index("bias_earth_sensor_roll")] = b
    z0[model.state_names.index("const_roll")] = -linear_coefficients(cfg)["c2"] * b
    for t in (0.0, 1000.0, cfg.orbit_period):
        assert np.abs(model.c @ scipy.linalg.expm(model.a * t) @ z0).max() < 1e-15
    z0[model.state_names.index("const_roll")] = 0.0  # without the torque it shows
    assert np.abs(model.c @ scipy.linalg.expm(model.a * 1000.0) @ z0).max() > 1e-4


def _hand_bias_floor(cfg, earth, tach, scale):
    pitch = (cfg.bias_momentum - tach[2]) / (1.0 + scale[2])
    k = linear_coefficients(cfg, wheel_momentum=(0.0, 0.0, pitch))
    h2 = -tach[1] / (1.0 + scale[1])
    a0, a1, a2 = cfg.disturbance_a0[0], cfg.disturbance_a1[0], cfg.disturbance_a2[0]
    yaw = abs(a0 + cfg.orbit_rate * h2) / k["b1"] + abs(a1 - 1j * a2) / abs(k["a2"] * cfg.orbit_rate)
    return {"yaw": yaw, "roll": abs(earth[0]), "pitch": abs(earth[1])}


@pytest.mark.parametrize("earth, tach, scale", [
    ((0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((8e-4, -5e-4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((-3e-4, 2e-4), (0.015, -0.02, 0.01), (0.005, -0.01, 0.01)),
    ((0.0, 0.0), (0.0, 0.02, -0.02), (0.0, 0.01, -0.01)),
])
def test_bias_floor_by_hand(earth, tach, scale):
    from baselines.limits import bias_floor

    cfg = SatelliteConfig()
    got = bias_floor(cfg, earth, tach, scale)
    want = _hand_bias_floor(cfg, earth, tach, scale)
    for axis in want:
        assert got[axis] == pytest.approx(want[axis], rel=1e-9, abs=1e-15)
    if not any(tach) and not any(scale):
        assert got["yaw"] == pytest.approx(yaw_blind_floor(cfg)["yaw"], rel=1e-9)


def test_bias_draw_floor_by_hand():
    from baselines.limits import bias_draw_floor

    cfg = SatelliteConfig()
    floor = yaw_blind_floor(cfg)["yaw"]
    # Earth-sensor bias only: +-0.05 deg stays under the yaw floor, so the
    # worst axis keeps it; roll and pitch average a / 2.
    a = np.deg2rad(0.05)
    only = bias_draw_floor(cfg, earth_sensor_bias=a)
    assert only["expected_rad"]["worst_axis"] == pytest.approx(floor, rel=1e-9)
    assert only["expected_rad"]["roll"] == pytest.approx(a / 2, rel=1e-9)
    assert only["worst_rad"]["pitch"] == pytest.approx(a, rel=1e-9)
    # A larger bias: E max(Y, |b_r|, |b_p|) = e - (e^3 - Y^3) / (3 e^2).
    e = 2e-3
    big = bias_draw_floor(cfg, earth_sensor_bias=e)["expected_rad"]["worst_axis"]
    assert big == pytest.approx(e - (e ** 3 - floor ** 3) / (3 * e * e), rel=1e-3)
    # Tachometer bias: E|m + r u| over u uniform on [-1, 1] is (m^2 + r^2) / (2 r)
    # for |m| < r, averaged over the same 4 midpoint nodes of the pitch-wheel bias.
    w = 0.02
    got = bias_draw_floor(cfg, tachometer_bias=w)
    want = []
    for b3 in w * (np.arange(4) * 2 + 1 - 4) / 4:
        k = linear_coefficients(cfg, wheel_momentum=(0.0, 0.0, cfg.bias_momentum - b3))
        m, r = -5e-6 / k["b1"], cfg.orbit_rate * w / k["b1"]
        want.append((m * m + r * r) / (2 * r) + 7.07e-6 / abs(k["a2"] * cfg.orbit_rate))
    assert got["expected_rad"]["yaw"] == pytest.approx(np.mean(want), rel=1e-3)
    corner = _hand_bias_floor(cfg, (0.0, 0.0), (0.0, w, w), (0.0, 0.0, 0.0))["yaw"]
    assert got["worst_rad"]["yaw"] == pytest.approx(corner, rel=1e-9)
    # The biased_sensors draw: twice the nodes move the mean by < 1e-3.
    full = [bias_draw_floor(cfg, a, w, 0.01, nodes=n)["expected_rad"]["worst_axis"] for n in (24, 48)]
    assert full[0] == pytest.approx(full[1], rel=1e-3)
    with pytest.raises(ValueError, match="tachometer_bias"):
        bias_draw_floor(cfg, tachometer_bias=-0.01)
    with pytest.raises(ValueError, match="tachometer_scale_error"):
        bias_draw_floor(cfg, tachometer_scale_error=1.0)


def test_bias_floor_refuses_bad_values():
    from baselines.limits import bias_floor

    with pytest.raises(ValueError, match="earth_sensor_bias"):
        bias_floor(None, (np.nan, 0.0))
    with pytest.raises(ValueError, match="tachometer_bias"):
        bias_floor(None, (0.0, 0.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="tachometer_scale_error"):
        bias_floor(None, (0.0, 0.0), (0.0, 0.0, 0.0), (0.0, -1.0, 0.0))


def test_failed_wheel_constant_torque_by_hand():
    """A constant torque on a transverse axis is stored by the other
    transverse wheel (the orbit turns its momentum into torque): with the
    yaw wheel gone the roll torque is held by the roll stiffness, with the
    roll wheel gone the yaw torque by the yaw stiffness."""
    from baselines.limits import _failed_wheel, failed_wheel_floor

    cfg = SatelliteConfig()
    k = linear_coefficients(cfg)
    w = cfg.orbit_rate
    const = cfg.replace(disturbance_a1=(0.0, 0.0, 0.0), disturbance_a2=(0.0, 0.0, 0.0))
    no_yaw_wheel = _failed_wheel(const, 0, yaw_measured=True)
    assert no_yaw_wheel["floor"] == pytest.approx({"yaw": 0.0, "roll": 4e-6 / k["c2"], "pitch": 0.0}, rel=1e-9)
    assert no_yaw_wheel["remaining_wheel_momentum_N_m_s"]["constant"] == pytest.approx(5e-6 / w, rel=1e-9)
    no_roll_wheel = _failed_wheel(const, 1, yaw_measured=True)
    assert no_roll_wheel["floor"] == pytest.approx({"yaw": 5e-6 / k["b1"], "roll": 0.0, "pitch": 0.0}, rel=1e-9)
    assert no_roll_wheel["remaining_wheel_momentum_N_m_s"]["constant"] == pytest.approx(4e-6 / w, rel=1e-9)
    # Without a yaw measurement the yaw constant a0 / b1 stays either way.
    for wheel in (0, 1):
        assert failed_wheel_floor(const, wheel)["yaw"] == pytest.approx(5e-6 / k["b1"], rel=1e-9)
    assert failed_wheel_floor(const, 0)["roll"] == pytest.approx(4e-6 / k["c2"], rel=1e-9)
    assert failed_wheel_floor(const, 1)["roll"] == 0.0


def test_failed_wheel_floor_of_the_paper_disturbance():
    """The paper's orbit-rate yaw/roll pair is the one a single wheel's
    momentum swing (7.07e-6 / Omega) stores, and the one yaw-blind sensors
    cannot see: one wheel fewer changes the yaw-blind worst axis not at all."""
    from baselines.limits import _failed_wheel, failed_wheel_floor

    cfg = SatelliteConfig()
    k = linear_coefficients(cfg)
    blind = yaw_blind_floor(cfg)["yaw"]
    for wheel in (0, 1):
        measured = _failed_wheel(cfg, wheel, yaw_measured=True)
        assert measured["swing"] == {"yaw": 0.0, "roll": 0.0, "pitch": 0.0} and measured["exact"]
        assert measured["remaining_wheel_momentum_N_m_s"]["amplitude"] == pytest.approx(
            7.07e-6 / cfg.orbit_rate, rel=1e-9)
        assert failed_wheel_floor(cfg, wheel)["yaw"] == pytest.approx(blind, rel=1e-9)
    assert failed_wheel_floor(cfg, 0)["roll"] == pytest.approx(4e-6 / k["c2"], rel=1e-9)
    assert failed_wheel_floor(cfg, 1)["roll"] == 0.0
    for bad in (2, -1, 0.0, True):
        with pytest.raises(ValueError, match="wheel"):
            failed_wheel_floor(cfg, bad)


def _limits_parser():
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    return parser


def test_cli_bias_and_failed_wheel(tmp_path, capsys):
    from baselines.limits import bias_floor, failed_wheel_floor

    parser = _limits_parser()
    path = tmp_path / "bias.json"
    args = parser.parse_args(["limits", "--bias", "0.0008", "-0.0003", "--tachometer-bias", "0", "0.02", "0",
                              "--json", str(path)])
    assert args.func(args) == 0
    assert json.loads(path.read_text())["bias_floor_rad"] == pytest.approx(
        bias_floor(None, (8e-4, -3e-4), (0.0, 0.02, 0.0)), rel=1e-12)
    assert "roll-wheel tachometer bias" in capsys.readouterr().out
    args = parser.parse_args(["limits", "--failed-wheel", "1", "--json", str(path)])
    assert args.func(args) == 0
    assert json.loads(path.read_text())["yaw_blind"]["floor"] == pytest.approx(failed_wheel_floor(None, 1))
    assert "roll wheel (1) failed" in capsys.readouterr().out


@pytest.mark.parametrize("argv, option", [
    (["--failed-wheel", "2"], "--failed-wheel"),
    (["--bias", "nan", "0"], "--bias"),
    (["--tachometer-bias", "0", "inf", "0"], "--tachometer-bias"),
    (["--tachometer-scale-error", "0", "-1", "0"], "--tachometer-scale-error"),
    (["--bias-draw", "-0.001", "0.02", "0.01"], "--bias-draw"),
    (["--bias-draw", "0.001", "0.02", "1.5"], "--bias-draw"),
    (["--bias", "0", "0", "--failed-wheel", "0"], "--failed-wheel"),
])
def test_cli_refuses_bad_fault_options(argv, option, capsys):
    args = _limits_parser().parse_args(["limits", *argv])
    assert args.func(args) == 2
    assert option in capsys.readouterr().err


def test_cli_bias_from_an_evaluation(tmp_path, capsys):
    """Each episode's floor from the biases it drew (the faults of
    sat-attitude evaluate --json), next to its max |angle|."""
    from baselines.limits import bias_floor

    faults = {"earth_sensor_bias": [3e-4, -6e-4], "tachometer_bias": [0.01, -0.015, 0.005],
              "tachometer_scale_error": [0.0, 0.005, -0.002]}
    episodes = [{"controller": "LQGBaseline", "seed": 0, "faults": faults, "terminated": False,
                 "max_abs_rad": {"yaw": 2e-3, "roll": 4e-4, "pitch": 7e-4}},
                {"controller": "LQGBaseline", "seed": 1, "faults": None, "terminated": False,
                 "max_abs_rad": {"yaw": 1e-3, "roll": 1e-4, "pitch": 2e-4}}]
    source, out = tmp_path / "eval.json", tmp_path / "floors.json"
    source.write_text(json.dumps({"summary": {}, "episodes": episodes}))
    args = _limits_parser().parse_args(["limits", "--bias-from", str(source), "--json", str(out)])
    assert args.func(args) == 0
    rows = json.loads(out.read_text())["episodes"]
    assert len(rows) == 1  # the episode without biases is left out
    floor = bias_floor(None, *faults.values())
    assert rows[0]["bias_floor_rad"] == pytest.approx(floor, rel=1e-12)
    assert rows[0]["worst_axis_ratio"] == pytest.approx(2e-3 / max(floor.values()), rel=1e-12)
    assert "LQGBaseline" in capsys.readouterr().out
    source.write_text(json.dumps({"rows": []}))
    assert args.func(args) == 2
    assert "--bias-from" in capsys.readouterr().err
