"""The paper's method in the desired frame (baselines.maneuver): the deviation
dynamics it is built on against the simulator, the nonlinear one-way
decoupling's cancellation, bad input, batch == single, determinism, and
closed-loop runs on Maneuver-v0."""

import math
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import sat_attitude_env  # noqa: F401  (registers the environments)
from baselines.maneuver import (MANEUVER_OBSERVATION_NAMES, ManeuverBaseline, deviation_column,
                                deviation_yaw_coefficients, one_way_decoupling)
from baselines.maneuver_lqg import ManeuverLQG, PlanLQG
from baselines.gains import paper_gains
from baselines.lqg import LQGBaseline
from baselines.paper import PaperBaseline, decoupling_torque
from baselines.registry import CONTROLLERS, make_controller
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.dynamics import derivatives_array, step_array
from sat_attitude_env.frames import angles_from_dcm, dcm_from_angles, dcm_from_quaternion, quaternion_from_dcm
from sat_attitude_env.linear import linear_coefficients
from sat_attitude_env.maneuver import MANEUVER_ENV_ID, ManeuverPlan, Slew, desired_motion, desired_rate
from sat_attitude_env.params import params_from_config, satellite_row

DEG = math.pi / 180.0
#: Torque-free truth: only gravity gradient and the wheels act.
BARE = SatelliteConfig(disturbance=False, magnetic_field=None)


def _euler_rate_matrix(psi):
    """``w_bd = M(psi) psi_dot`` for the 3-2-1 angles (independent of the kernel)."""
    s1, c1, s2, c2 = math.sin(psi[0]), math.cos(psi[0]), math.sin(psi[1]), math.cos(psi[1])
    return np.array([[1.0, 0.0, -s2], [0.0, c1, s1 * c2], [0.0, -s1, c1 * c2]])


class _Desired:
    """A desired frame's state and the simulator's response about it."""

    def __init__(self, beta, beta_dot, beta_ddot, h, config=BARE):
        self.p = params_from_config(config)
        self.sat = satellite_row(config)[None]
        self.inertia = np.array(config.inertia)
        self.w, self.w_dot = (np.array(v) for v in desired_rate(tuple(beta), tuple(beta_dot),
                                                                tuple(beta_ddot), config.orbit_rate))
        self.c_do = dcm_from_angles(beta)
        self.r_d = self.c_do[:, 0]
        self.h = np.array(h, dtype=float)

    def args(self):
        return tuple(self.w), tuple(self.w_dot), tuple(self.r_d), tuple(self.h), tuple(self.inertia), self.sat

    def feedforward(self):
        return np.array(one_way_decoupling(0.0, 0.0, 0.0, 0.0, *self.args()))

    def deviation_acceleration(self, psi, psi_dot, wheel_torque):
        """``w_bd_dot`` (body axes) of the simulator at deviation ``psi``,
        Euler rates ``psi_dot``, under ``wheel_torque``."""
        c_bd = dcm_from_angles(psi)
        w_bd = _euler_rate_matrix(psi) @ psi_dot
        x = np.concatenate([quaternion_from_dcm(c_bd @ self.c_do), w_bd + c_bd @ self.w, self.h])[None]
        w_dot = derivatives_array(x, np.asarray(wheel_torque)[None], np.zeros((1, 3)), 0.0, self.p)[0, 4:7]
        return w_dot - (-np.cross(w_bd, c_bd @ self.w) + c_bd @ self.w_dot)


# A general point of a plan: off nadir on all three axes, slewing and accelerating.
GENERAL = dict(beta=(3 * DEG, 9 * DEG, -11 * DEG), beta_dot=(2e-4, -4e-4, 3e-4),
               beta_ddot=(1e-6, -2e-6, 1.5e-6), h=(-1.5, 0.7, 11.6))


def test_feedforward_keeps_the_body_on_the_desired_frame():
    d = _Desired(**GENERAL)
    acc = d.deviation_acceleration(np.zeros(3), np.zeros(3), d.feedforward())
    np.testing.assert_allclose(acc, 0.0, atol=1e-18)
    # ... which the Earth-pointing decoupling's momentum terms alone do not.
    wrong = np.array(decoupling_torque(0.0, 0.0, 0.0, tuple(d.h), tuple(d.inertia), BARE.orbit_rate))
    assert np.max(np.abs(d.deviation_acceleration(np.zeros(3), np.zeros(3), wrong))) > 1e-6


@pytest.mark.parametrize("point", [GENERAL, dict(beta=(0.0, 0.0, 0.0), beta_dot=(0.0, 0.0, 0.0),
                                                 beta_ddot=(0.0, 0.0, 0.0), h=(0.3, -0.2, 12.0))])
def test_yaw_column_is_the_simulator_linearised_along_the_plan(point):
    """``(G21, G31, K11, K21, K31)`` against central differences of the
    simulator's Euler equation about the desired motion (G11 = 0)."""
    d = _Desired(**point)
    ff, e, z = d.feedforward(), 1e-6, np.zeros(3)
    unit = np.array([e, 0.0, 0.0])
    k = -d.inertia * (d.deviation_acceleration(unit, z, ff) - d.deviation_acceleration(-unit, z, ff)) / (2 * e)
    g = -d.inertia * (d.deviation_acceleration(z, unit, ff) - d.deviation_acceleration(z, -unit, ff)) / (2 * e)
    kernel = np.array(deviation_yaw_coefficients(*d.args()))
    assert abs(g[0]) < 1e-9
    np.testing.assert_allclose(kernel, [g[1], g[2], k[0], k[1], k[2]], rtol=1e-6, atol=1e-9)
    # ... and every column (the plan-following LQG's model).
    for j in range(3):
        unit = np.zeros(3)
        unit[j] = e
        k = -d.inertia * (d.deviation_acceleration(unit, z, ff) - d.deviation_acceleration(-unit, z, ff)) / (2 * e)
        g = -d.inertia * (d.deviation_acceleration(z, unit, ff) - d.deviation_acceleration(z, -unit, ff)) / (2 * e)
        np.testing.assert_allclose(deviation_column(j, *d.args()), np.concatenate([g, k]), rtol=1e-6, atol=1e-9)
    if not any(point["beta"]):
        c = linear_coefficients(BARE, wheel_momentum=point["h"])
        np.testing.assert_allclose(kernel, [c["a2"], c["a3"], c["b1"], 0.0, c["b3"]], rtol=1e-12, atol=1e-15)


def test_a_fast_pitch_slew_against_the_orbit_rate_removes_the_yaw_stiffness():
    """The fact behind the observer's stiffness floor: ``K11 ~ (Omega + b3_dot) H``."""
    w = BARE.orbit_rate
    ks = [deviation_yaw_coefficients(*_Desired((0, 0, 0), (0, 0, rate), (0, 0, 0), (0, 0, 12)).args())[2]
          for rate in (0.0, -w)]
    assert ks[0] == pytest.approx(linear_coefficients(BARE)["b1"], rel=1e-12)
    assert abs(ks[1]) < 0.02 * ks[0]


def test_nonlinear_decoupling_cancels_every_measured_term_exactly():
    """With the yaw deviation zero, ``h_dot = h_dot_d + u`` leaves
    ``I w_bd_dot = -u``: roll/pitch inputs give no yaw acceleration about
    the desired frame.  The linear decoupling leaves terms of the plan."""
    d = _Desired(**GENERAL)
    psi, psi_dot, u = np.array([0.0, 0.03, -0.02]), np.array([0.0, 2e-4, -3e-4]), np.array([0.0, 0.01, -0.02])
    nonlinear = np.array(one_way_decoupling(psi[1], psi[2], psi_dot[1], psi_dot[2], *d.args()))
    residual = d.inertia * d.deviation_acceleration(psi, psi_dot, nonlinear + u) + u
    np.testing.assert_allclose(residual, 0.0, atol=1e-16)
    lin = d.feedforward() + (np.array(decoupling_torque(psi[1], psi_dot[1], psi_dot[2], tuple(d.h),
                                                        tuple(d.inertia), BARE.orbit_rate))
                             - np.array(decoupling_torque(0.0, 0.0, 0.0, tuple(d.h), tuple(d.inertia),
                                                          BARE.orbit_rate)))
    leak = d.inertia * d.deviation_acceleration(psi, psi_dot, lin + u) + u
    assert abs(leak[0]) > 1e-5


def _truth_fed_run(decoupling, plan, inputs, steps=1500):
    """Noise-free, torque-free except gravity gradient: wheel torque = the
    decoupling built from the *true* roll/pitch deviation and rates, plus a
    roll/pitch PD on the truth (the paper's gains, so that the run stays
    small) and, if ``inputs``, open-loop roll and pitch inputs; no yaw
    control.  Returns the true deviations ``(steps, 3)``."""
    cfg = BARE
    p, sat, rows = params_from_config(cfg), satellite_row(cfg)[None], plan.to_array()
    inertia, w = tuple(cfg.inertia), cfg.orbit_rate
    gains = paper_gains()
    x = np.zeros((1, 10))
    x[0, 0], x[0, 6], x[0, 9] = 1.0, w, cfg.bias_momentum
    out = np.empty((steps, 3))
    for k in range(steps):
        t = float(k)
        m = np.array(desired_motion(rows, t))
        w_d, w_d_dot = desired_rate(tuple(m[:3]), tuple(m[3:6]), tuple(m[6:9]), w)
        c_do = dcm_from_angles(m[:3])
        c_bd = dcm_from_quaternion(x[0, :4]) @ c_do.T
        psi = angles_from_dcm(c_bd)
        psi_dot = np.linalg.solve(_euler_rate_matrix(psi), x[0, 4:7] - c_bd @ np.array(w_d))
        out[k] = psi
        h = tuple(x[0, 7:10])
        if decoupling == "nonlinear":
            hd = np.array(one_way_decoupling(psi[1], psi[2], psi_dot[1], psi_dot[2], w_d, w_d_dot,
                                             tuple(c_do[:, 0]), h, inertia, sat))
        else:
            hd = (np.array(one_way_decoupling(0.0, 0.0, 0.0, 0.0, w_d, w_d_dot, tuple(c_do[:, 0]), h, inertia, sat))
                  + np.array(decoupling_torque(psi[1], psi_dot[1], psi_dot[2], h, inertia, w))
                  - np.array(decoupling_torque(0.0, 0.0, 0.0, h, inertia, w)))
        u = np.array([0.0, gains.k_p2 * psi[1] + gains.k_d2 * psi_dot[1],
                      gains.k_p3 * psi[2] + gains.k_d3 * psi_dot[2]])
        if inputs:
            u += [0.0, 2e-4 * math.sin(2 * math.pi * t / 400.0), -1.5e-4 * math.cos(2 * math.pi * t / 300.0)]
        action = np.concatenate([(hd + u) / cfg.max_wheel_torque, np.zeros(3)])
        x, _, _ = step_array(x, action[None], t, p)
    return out


def test_noise_free_run_roll_pitch_inputs_do_not_move_yaw():
    """Inputs on the roll and pitch wheels during a large smooth slew and
    dwell move roll and pitch by 2-4e-3 rad; the yaw deviation they cause
    (the run with inputs minus the run without) stays under 2 % of that with
    the nonlinear decoupling (what is left, ~3e-5 rad, is the 1 s hold of a
    torque computed at the period's start and the 3-2-1 kinematics' second
    order), and is more than ten times larger with the linear one (as a
    wrong term or sign in the nonlinear form would make it).  Measured:
    3.2e-5 against 5.0e-4 rad."""
    plan = ManeuverPlan(100.0, (Slew((4 * DEG, 10 * DEG, -12 * DEG), 600.0, 800.0),), True)
    runs = {d: (_truth_fed_run(d, plan, True), _truth_fed_run(d, plan, False)) for d in ("nonlinear", "linear")}
    driven, free = runs["nonlinear"]
    moved = np.abs(driven - free).max(axis=0)
    assert min(moved[1], moved[2]) > 2e-3
    assert moved[0] < 0.02 * max(moved[1], moved[2])
    driven, free = runs["linear"]
    assert np.abs(driven[:, 0] - free[:, 0]).max() > 10 * moved[0]


# The controller on its environment

def _plan():
    return ManeuverPlan(2000.0, (Slew((3 * DEG, 8 * DEG, 10 * DEG), 600.0, 1200.0),
                                 Slew((0.0, 0.0, 0.0), 600.0, 1000.0)), smooth=True)


def _run(policy, steps, seed=0, num_envs=1, plan=None, **kwargs):
    env = gym.make_vec(MANEUVER_ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    obs, info = env.reset(seed=seed, options={"plan": plan or _plan()})
    policy.reset(num_envs=num_envs)
    actions, errors = [], []
    for _ in range(steps):
        a = policy.act(obs)
        obs, _, term, trunc, info = env.step(a)
        actions.append(a.copy())
        errors.append(info["tracking_error"].copy())
    env.close()
    return np.array(actions), np.array(errors)


@pytest.mark.parametrize("decoupling", ["nonlinear", "linear"])
def test_tracks_a_smooth_plan_within_twice_earth_pointing(decoupling):
    """Over the plan's slews and dwells (after the first 1000 s) every
    tracking angle stays within 3e-3 rad: twice the paper method's worst
    Earth-pointing axis (1.5e-3 rad over one day)."""
    _, errors = _run(ManeuverBaseline(decoupling=decoupling), 5400)
    assert np.abs(errors[1000:, 0]).max() < 3e-3


def test_batch_equals_single_bit_for_bit_and_runs_are_deterministic():
    actions4, _ = _run(ManeuverBaseline(), 400, num_envs=4)
    single = ManeuverBaseline()
    env = gym.make_vec(MANEUVER_ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=0, options={"plan": _plan()})
    policies = [ManeuverBaseline() for _ in range(4)]
    for k in range(400):
        rows = [pol.act(obs[i]) for i, pol in enumerate(policies)]
        np.testing.assert_array_equal(np.array(rows), actions4[k])
        obs, *_ = env.step(actions4[k])
    env.close()
    again, _ = _run(ManeuverBaseline(), 400, num_envs=4)
    np.testing.assert_array_equal(again, actions4)
    assert single.obs_dim == len(MANEUVER_OBSERVATION_NAMES)


def test_at_nadir_the_linear_form_is_the_earth_pointing_method():
    """With no plan, the linear decoupling plus feed-forward is §5.1's torque,
    the observer's K11 is b1 and the removal target is (0, 0, H): the actions
    equal PaperBaseline's up to the second-order difference between the nadir
    angles and the tracking roll/pitch."""
    env = gym.make_vec(MANEUVER_ENV_ID, num_envs=1, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=3, options={"plan": ManeuverPlan()})
    ours = ManeuverBaseline(decoupling="linear")
    paper = PaperBaseline(observation_names=MANEUVER_OBSERVATION_NAMES)
    worst = 0.0
    for _ in range(600):
        a, b = ours.act(obs), paper.act(obs)
        worst = max(worst, float(np.abs(a - b).max()))
        obs, *_ = env.step(b)
    env.close()
    assert worst < 1e-5
    np.testing.assert_allclose(ours.diagnostics()["yaw_stiffness"], linear_coefficients(SatelliteConfig())["b1"],
                               rtol=2e-2)


def test_registered_for_the_maneuver_task():
    for name, decoupling in (("paper-maneuver", "nonlinear"), ("paper-maneuver-linear", "linear")):
        assert CONTROLLERS[name].env_id == MANEUVER_ENV_ID
        policy = make_controller(name)
        assert isinstance(policy, ManeuverBaseline) and policy.decoupling == decoupling
        assert policy.name == CONTROLLERS[name].row_label
    assert CONTROLLERS["lqg-maneuver"].env_id == MANEUVER_ENV_ID
    assert isinstance(make_controller("lqg-maneuver"), PlanLQG)


# The LQG reference in deviation coordinates

@pytest.mark.parametrize("policy, bound", [(PlanLQG, 5e-4), (ManeuverLQG, 2e-3)])
def test_lqg_in_deviation_coordinates_tracks_a_smooth_plan_without_noise(policy, bound):
    """Noise- and disturbance-free, from the plan's start (2000 s): the
    plan-following filter holds every tracking angle within 5e-4 rad
    (measured 2.5e-4), the nadir filter within 2e-3 (measured 9.2e-4: its
    model lacks the off-nadir terms)."""
    _, errors = _run(policy(), 5400, disturbance=False, earth_sensor_sigma=0.0)
    assert np.abs(errors[2000:, 0]).max() < bound


@pytest.mark.parametrize("policy", [PlanLQG, ManeuverLQG])
def test_lqg_batch_equals_single_and_is_deterministic(policy):
    actions4, _ = _run(policy(), 300, num_envs=4)
    env = gym.make_vec(MANEUVER_ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=0, options={"plan": _plan()})
    singles = [policy() for _ in range(4)]
    for k in range(300):
        np.testing.assert_array_equal(np.array([p.act(obs[i]) for i, p in enumerate(singles)]), actions4[k])
        obs, *_ = env.step(actions4[k])
    env.close()
    np.testing.assert_array_equal(_run(policy(), 300, num_envs=4)[0], actions4)


@pytest.mark.parametrize("kwargs, match", [(dict(rate_step_feedforward=1), "rate_step_feedforward=1"),
                                           (dict(momentum_removal="yes"), "momentum_removal='yes'"),
                                           (dict(observation_names=("roll_measured",)), "observation_names lack")])
def test_lqg_bad_construction_names_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlanLQG(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(decoupling="quadratic"), "decoupling='quadratic'"),
    (dict(rate_step_feedforward=1), "rate_step_feedforward=1"),
    (dict(measurement_yaw="measured"), "measurement_yaw='measured'"),
    (dict(observation_names=("roll_measured", "pitch_measured")), "observation_names lack"),
    (dict(config=SatelliteConfig(bias_momentum=0.0)), "b1"),
])
def test_bad_construction_names_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ManeuverBaseline(**kwargs)


def test_bad_observations_raise():
    policy = ManeuverBaseline()
    obs = np.zeros(len(MANEUVER_OBSERVATION_NAMES))
    with pytest.raises(ValueError, match="shape"):
        policy.act(obs[:-1])
    bad = obs.copy()
    bad[9] = np.nan
    with pytest.raises(ValueError, match="finite"):
        policy.act(bad)
    policy.act(np.zeros((2, obs.size)))
    with pytest.raises(ValueError, match="reset"):
        policy.act(np.zeros((3, obs.size)))


def test_sensor_without_reading_predicts_and_recovers():
    """``earth_sensor_valid = 0``: the filters predict and the observer holds
    its rate; the controller stays finite and takes up the readings again."""
    policy = ManeuverBaseline()
    obs = np.zeros(len(MANEUVER_OBSERVATION_NAMES))
    obs[2], obs[5], obs[6] = 1.0, 12.0, 1.0
    obs[0] = 1e-3
    policy.act(obs)
    dark = obs.copy()
    dark[:3] = 0.0
    for _ in range(20):
        assert np.all(np.isfinite(policy.act(dark)))
    before = policy.diagnostics()["roll_estimate"][0]
    policy.act(obs)
    assert policy.diagnostics()["roll_estimate"][0] != before


def test_kernel_runs_as_plain_python():
    code = ("import numpy as np; from baselines.maneuver import ManeuverBaseline, MANEUVER_OBSERVATION_NAMES;"
            "from baselines.maneuver_lqg import ManeuverLQG, PlanLQG;"
            "o = np.zeros(len(MANEUVER_OBSERVATION_NAMES)); o[2] = 1; o[5] = 12; o[6] = 1; o[9] = 0.1; o[12] = 1e-4;"
            "ps = [ManeuverBaseline(), PlanLQG(), ManeuverLQG()]; [p.act(o) for p in ps for _ in range(3)];"
            "print([p.act(o).tolist() for p in ps])")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    plain = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    compiled = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert plain.stdout == compiled.stdout


BASE_CONTROLLERS = [PaperBaseline, LQGBaseline, ManeuverBaseline, ManeuverLQG, PlanLQG]


@pytest.mark.parametrize("cls", BASE_CONTROLLERS, ids=lambda c: c.__name__)
def test_controller_base_batches_checks_and_resets(cls):
    from baselines.controller import Controller

    policy = cls()
    assert isinstance(policy, Controller)
    env = gym.make(policy.env_id).unwrapped
    obs, _ = env.reset(seed=1)
    single = cls().act(obs)
    assert single.shape == (6,) and single.dtype == np.float32
    # A fresh controller takes any batch size; each row acts as one satellite alone.
    batch = policy.act(np.stack([obs, obs, obs]))
    assert batch.shape == (3, 6)
    np.testing.assert_array_equal(batch[1], single)
    with pytest.raises(ValueError, match="call reset\\(num_envs=2\\)"):
        policy.act(np.stack([obs, obs]))
    for bad, match in ((obs[:-1], "shape"), (np.where(np.arange(obs.size) == 2, np.nan, obs), "finite"),
                       (obs.astype(complex), "real array")):
        with pytest.raises(ValueError, match=match):
            policy.act(np.stack([bad] * 3))
    with pytest.raises(ValueError, match="num_envs"):
        policy.reset(num_envs=0)
    policy.reset(num_envs=2)
    np.testing.assert_array_equal(policy.act(np.stack([obs, obs]))[0], single)


@pytest.mark.parametrize("cls", [PaperBaseline, LQGBaseline, ManeuverBaseline], ids=lambda c: c.__name__)
def test_telling_the_returned_wheel_action_changes_nothing(cls):
    env = gym.make(cls.env_id).unwrapped
    obs, _ = env.reset(seed=2)
    told, untold = cls(), cls()
    with pytest.raises(ValueError, match="before act"):
        told.set_executed_wheel_action(np.zeros(3))
    for _ in range(5):
        a = told.act(obs)
        np.testing.assert_array_equal(a, untold.act(obs))
        told.set_executed_wheel_action(a[:3])
        obs, *_ = env.step(a)
    # Another wheel action changes what the filters expect next.
    told.set_executed_wheel_action(-np.ones(3))
    assert not np.array_equal(told.act(obs), untold.act(obs))


def test_controllers_without_the_hook_refuse_an_executed_wheel_action_by_name():
    policy = ManeuverLQG()
    obs, _ = gym.make(policy.env_id).unwrapped.reset(seed=0)
    policy.act(obs)
    with pytest.raises(ValueError, match="ManeuverLQG does not take an executed wheel action"):
        policy.set_executed_wheel_action(np.zeros(3))
