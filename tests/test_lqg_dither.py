"""The active-sensing controller (baselines/lqg_dither.py) and its bound
(baselines/active_sensing.py)."""

import math

import numpy as np
import pytest

from baselines.lqg import LQGBaseline
from baselines.lqg_dither import LQGDitherBaseline, bilinear_coil_matrix, dither_dipole
from baselines.registry import make_controller
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.frames import dcm_components, quaternion_from_angles
from sat_attitude_env.linear import linear_model
from sat_attitude_env.torques import magnetic_torque


def test_the_bilinear_coil_term_is_the_simulators_torque_to_first_order():
    rng = np.random.default_rng(0)
    for _ in range(20):
        m = rng.uniform(-30.0, 30.0, 3)
        b_o = rng.uniform(-2e-5, 2e-5, 3)
        psi = rng.uniform(-1e-5, 1e-5, 3)
        c = np.array(dcm_components(*quaternion_from_angles(psi))).reshape(3, 3)
        exact = np.array(magnetic_torque(*m, *(c @ b_o))) - np.cross(m, b_o)
        np.testing.assert_allclose(bilinear_coil_matrix(m, b_o) @ psi, exact, rtol=1e-3,
                                   atol=1e-3 * np.abs(exact).max())
    # The yaw column (docs/physics.md §8): (-(m2 B2 + m3 B3), m1 B2, m1 B3).
    m, b = np.array([25.0, 2.0, -3.0]), np.array([-1e-5, 1.4e-5, 8e-6])
    np.testing.assert_allclose(bilinear_coil_matrix(m, b)[:, 0],
                               [-(m[1] * b[1] + m[2] * b[2]), m[0] * b[1], m[0] * b[2]], rtol=1e-14)


def test_the_filter_model_is_the_linear_model_at_the_measured_wheel_momenta():
    cfg = SatelliteConfig()
    policy = LQGDitherBaseline(cfg)
    h = np.array([[0.0, 0.0, 12.0], [0.3, -0.2, 11.5], [-1.0, 0.7, 13.0]])
    m, b_o = np.array([25.0, 1.0, -2.0]), np.array([-1e-5, 1.4e-5, 8e-6])
    coil = np.stack([np.zeros((3, 3)), bilinear_coil_matrix(m, b_o), np.zeros((3, 3))])
    got = policy.continuous_model(h, coil)
    inertia = np.array(cfg.inertia)
    for k, (row, a) in enumerate(zip(h, got)):
        expected = linear_model(cfg, wheel_momentum=tuple(row)).a.copy()
        expected[3:6, 0:3] += coil[k] / inertia[:, None]
        np.testing.assert_allclose(a[:6, :6], expected, rtol=1e-13, atol=1e-18)
        # Each disturbance state's torque (constant + oscillator p) drives its axis.
        for j in range(3):
            assert a[3 + j, 6 + 3 * j] == a[3 + j, 7 + 3 * j] == 1.0 / inertia[j]
    # The discretisation is the matrix exponential (to the Taylor truncation).
    import scipy.linalg
    f, g = policy.discrete_model(got)
    exact = scipy.linalg.expm(got[1] * cfg.control_period)
    # The fifth-order terms left out are ~0.0134^4 / 120 = 3e-10 (the fastest mode, 1-s step).
    assert np.abs(f[1] - exact).max() < 1e-9


def test_the_dither_is_a_square_wave_starting_positive():
    np.testing.assert_array_equal(dither_dipole([0.0, 999.0, 1000.0, 1999.0, 2000.0], 25.0, 2000.0),
                                  [25.0, 25.0, -25.0, -25.0, 25.0])


@pytest.mark.parametrize("kwargs, match", [
    (dict(dither_amplitude=31.0), r"dither_amplitude=31.0 A m\^2 exceeds max_dipole=30"),
    (dict(dither_amplitude=0.0), r"dither_amplitude=0.0: must be a finite number > 0"),
    (dict(dither_period=math.inf), r"dither_period=inf"),
    (dict(dither_axis=3), r"dither_axis=3: must be 0, 1 or 2"),
    (dict(field_error=[[1.0, 0.0, 0.0]]), r"field_error of shape \(1, 3\)"),
    (dict(field_error=[[0.0, 0.0]]), r"field_error strength factors \[0.0\] must be > 0"),
])
def test_bad_arguments_are_refused_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LQGDitherBaseline(**kwargs)


def test_a_field_error_table_fixes_the_batch_size():
    policy = LQGDitherBaseline(field_error=[[1.0, 0.0], [1.01, 0.0]])
    with pytest.raises(ValueError, match="field_error has 2 rows for a batch of 3 satellites"):
        policy.reset(num_envs=3)


def test_registered_and_its_actions_are_bounded():
    policy = make_controller("lqg-dither")
    assert isinstance(policy, LQGDitherBaseline) and policy.name == "LQGDitherBaseline"
    obs = np.zeros((2, policy.obs_dim))
    obs[:, policy.observation_names.index("wheel_momentum_3")] = 12.0
    obs[:, policy.observation_names.index("cos_orbit_phase")] = 1.0
    a = policy.act(obs)
    assert a.shape == (2, 6) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    # The dither on the radial coil: +25 of 30 A m^2 at the start.
    assert a[0, 3] == pytest.approx(25.0 / 30.0, abs=0.05)


def test_the_dither_holds_yaw_below_the_lqg_on_paper():
    # Two orbits, scored over the second: the dither controller has found yaw by then.
    dither, lqg = evaluate_many([LQGDitherBaseline(), LQGBaseline()], "paper", seeds=[0], orbits=2.0,
                                transient_orbits=1.0)
    assert not dither[0].terminated and not lqg[0].terminated
    assert dither[0].max_abs_rad["yaw"] < lqg[0].max_abs_rad["yaw"]


def test_the_yaw_bound_falls_with_the_dither_and_its_amplitude():
    from baselines.active_sensing import format_bound, yaw_information_bound

    rows = yaw_information_bound(amplitudes=(5.0, 25.0), periods=(1000.0,), axes=(0,), orbits=(0.3,))
    none, small, large = (r["yaw_sigma_rad"][0] for r in rows)
    assert rows[0]["amplitude"] == 0.0 and rows[1]["amplitude"] == 5.0 and rows[2]["amplitude"] == 25.0
    # No dither: yaw stays at what its prior and the observable part allow; the dither measures it.
    assert large < small < none
    assert "| m1 | 25 | 1000 |" in format_bound(rows)


def test_the_limits_command_refuses_mixed_active_sensing_flags(capsys):
    from sat_attitude_bench.cli import main

    assert main(["limits", "--sensing-bound", "--fragility"]) == 2
    assert "--sensing-bound and --fragility are separate runs" in capsys.readouterr().err
    assert main(["limits", "--fragility", "--set", "bias_momentum=15"]) == 2
    assert "--fragility flies the scenario's satellite" in capsys.readouterr().err


def test_the_kernel_runs_as_plain_python(printed_array):
    # NUMBA_DISABLE_JIT=1 runs dither_step as the Python it is written in:
    # the same actions and filter state on a short closed loop.
    code = (
        "import json, numpy as np\n"
        "from baselines.lqg_dither import LQGDitherBaseline\n"
        "from sat_attitude_env import EarthPointingVectorEnv\n"
        "env = EarthPointingVectorEnv(num_envs=2)\n"
        "pol = LQGDitherBaseline(observation_names=env.observation_names)\n"
        "obs, _ = env.reset(seed=5)\n"
        "rows = []\n"
        "for _ in range(30):\n"
        "    a = pol.act(obs)\n"
        "    rows.append(np.r_[a.ravel(), pol.diagnostics()['yaw_estimate'], pol.diagnostics()['yaw_sigma']])\n"
        "    obs = env.step(a)[0]\n"
        "print(json.dumps(np.array(rows).tolist()))\n"
    )

    np.testing.assert_allclose(printed_array(code, True), printed_array(code, False), rtol=1e-9, atol=1e-12)
