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
