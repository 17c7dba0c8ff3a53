"""LQGBaseline: design on two satellites, the time-varying filter gains, the
closed loop in the nonlinear environment, batching, pickling and the
compiled kernel against plain Python."""

import os
import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg

import sat_attitude_env
from baselines.limits import yaw_blind_floor
from baselines.lqg import LQGBaseline, _discretise, design_lqg
from baselines.paper import removal_dipole
from baselines.paper import PaperBaseline
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.evaluation import evaluate_many
from sat_attitude_env.field import dipole_field
from sat_attitude_env.policy import Policy
from sat_attitude_env.scenarios import get_scenario

OTHER = get_scenario("other_satellite").nominal


@pytest.fixture(scope="module")
def paper_design():
    return design_lqg()


@pytest.mark.parametrize("model", ["roll_pitch", "orthogonal"])
@pytest.mark.parametrize("config", [SatelliteConfig(), OTHER])
def test_design_is_stable(config, model):
    design = design_lqg(config, disturbance_model=model)
    assert np.abs(design.regulator_poles()).max() < 1.0
    assert np.abs(design.estimator_poles()).max() < 1.0
    # The nominal closed loop as the kernel wires it (update, feedback and
    # feed-forward, prediction): separation gives the union of the two sets.
    closed = np.linalg.eigvals(design.closed_loop_matrix())
    assert np.abs(closed).max() < 1.0
    expected = np.concatenate([design.regulator_poles(), design.estimator_poles()])
    assert np.sort(np.abs(closed)) == pytest.approx(np.sort(np.abs(expected)), abs=1e-9)


def test_gain_schedule_is_the_time_varying_kalman_filter(paper_design):
    """Against the covariance recursion of the time-varying filter (Joseph
    form), written out here as an independent check of the closed form."""
    d = paper_design
    f, h = d.transition, d.measurement
    _, _, _, qd = _discretise(d.config, d.weights["torque_noise"], d.weights["disturbance_noise"],
                              d.disturbance_torque)
    r = d.sigma**2 * np.eye(2)
    p_inf = scipy.linalg.solve_discrete_are(f.T, h.T, qd, r)
    cfg = d.config
    d0 = np.diag([cfg.initial_attitude_range**2 / 3] * 3 + [cfg.initial_rate_range**2 / 3] * 3
                 + [d.weights["initial_disturbance_sigma"] ** 2] * 6)
    p = p_inf + d0
    eye = np.eye(12)
    schedule = d.gain_schedule
    for k in range(schedule.shape[0]):
        gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        if k % 500 == 0 or k == schedule.shape[0] - 1:
            assert np.abs(schedule[k] - gain).max() <= 1e-6 * np.abs(gain).max(), k
        post = (eye - gain @ h) @ p @ (eye - gain @ h).T + gain @ r @ gain.T
        p = f @ post @ f.T + qd
    # It hands over to the steady-state gain within the design tolerance,
    # before transient_orbits.
    assert np.abs(schedule[-1] - d.kalman_gain).max() > d.weights["schedule_tolerance"] * np.abs(d.kalman_gain).max()
    assert 100 < schedule.shape[0] < d.weights["transient_orbits"] * cfg.orbit_period


def test_bad_arguments():
    with pytest.raises(ValueError, match="measurement_sigma"):
        design_lqg(SatelliteConfig(earth_sensor_sigma=0.0))
    with pytest.raises(ValueError, match="state_weights"):
        design_lqg(state_weights=(1.0, 1.0))
    with pytest.raises(ValueError, match="disturbance_model"):
        design_lqg(disturbance_model="yaw")
    with pytest.raises(ValueError, match="control_weight"):
        design_lqg(control_weight=-1.0)
    with pytest.raises(ValueError, match="design"):
        LQGBaseline(design="lqg")
    with pytest.raises(ValueError, match="observation_names"):
        LQGBaseline(observation_names=("roll_measured",))


def test_policy_protocol_batching_and_pickle(paper_design):
    policy = LQGBaseline(design=paper_design)
    assert isinstance(policy, Policy)
    rng = np.random.default_rng(3)
    obs = np.zeros((40, 4, 7))
    obs[:, :, 0:2] = 1e-3 * rng.standard_normal((40, 4, 2))
    obs[:, :, 2:5] = (0.0, 0.0, 12.0) + 0.05 * rng.standard_normal((40, 4, 3))
    u = 9.0288e-4 * np.arange(40)
    obs[:, :, 5], obs[:, :, 6] = np.cos(u)[:, None], np.sin(u)[:, None]
    policy.reset(num_envs=4)
    batch = np.array([policy.act(o) for o in obs[:20]])
    clone = pickle.loads(pickle.dumps(policy))
    batch = np.concatenate([batch, [policy.act(o) for o in obs[20:]]])
    assert np.array_equal(np.array([clone.act(o) for o in obs[20:]]), batch[20:])
    assert set(policy.diagnostics()) >= {"yaw_estimate", "yaw_rate_estimate", "disturbance_estimate"}
    assert policy.diagnostics()["disturbance_estimate"].shape == (4, 3)
    # One satellite at a time gives the same bits as the batch.
    single = LQGBaseline(design=paper_design)
    for j in (0, 3):
        single.reset()
        assert np.array_equal(np.array([single.act(o[j]) for o in obs]), batch[:, j])
    with pytest.raises(ValueError, match="reset"):
        policy.act(obs[0, :2])


def test_removal_is_the_paper_law():
    """PaperBaseline's coils are removal_dipole (the law LQGBaseline calls)
    of its own estimates, field model and removal time constant."""
    paper = PaperBaseline()
    cfg = paper.config
    obs = np.array([1e-3, -2e-3, 0.05, -0.03, 12.1, np.cos(0.3), np.sin(0.3)])
    action = paper.act(obs)
    est = paper.diagnostics()
    strength = cfg.earth_magnetic_moment / cfg.orbit_radius**3
    inc = np.radians(cfg.inclination_deg)
    bo = dipole_field(strength, np.sin(inc), np.cos(inc), obs[5], obs[6])
    m = removal_dipole(obs[2], obs[3], obs[4], cfg.bias_momentum, est["yaw_estimate"][0],
                       est["roll_estimate"][0], est["pitch_estimate"][0], *bo, cfg.orbit_period,
                       cfg.max_dipole)[:3]
    assert np.any(action[3:] != 0.0)
    assert np.array_equal((np.array(m) / cfg.max_dipole).astype(np.float32), action[3:])


def test_closed_loop_in_the_environment(paper_design):
    """Three orbits of the paper scenario: at the yaw-blind floor, roll and
    pitch well inside 3e-4 rad, with less wheel effort than the paper's method."""
    lqg, paper = evaluate_many([LQGBaseline(design=paper_design), PaperBaseline()], "paper", [0, 1],
                               orbits=3.0)
    floor = yaw_blind_floor()["yaw"]
    for r in lqg:
        assert not r.terminated
        assert r.max_abs_rad["yaw"] <= 1.15 * floor
        assert r.max_abs_rad["roll"] <= 3e-4 and r.max_abs_rad["pitch"] <= 3e-4
    assert sum(r.wheel_effort for r in lqg) < sum(r.wheel_effort for r in paper)


def test_closed_loop_with_inertia_error():
    """Designed for the other satellite with every moment 10 % off, it flies it."""
    nominal = OTHER.replace(inertia=tuple(1.1 * x for x in OTHER.inertia))
    rows, = evaluate_many([LQGBaseline(nominal)], "other_satellite", [0, 1], orbits=3.0)
    for r in rows:
        assert not r.terminated
        assert max(r.max_abs_rad.values()) < 2.0 * yaw_blind_floor(OTHER)["yaw"]


_SCRIPT = """
import sys
import numpy as np
from baselines.lqg import LQGBaseline, design_lqg
obs = np.load(sys.argv[1])
policy = LQGBaseline(design=design_lqg(transient_orbits=0.01))
policy.reset(num_envs=obs.shape[1])
np.save(sys.argv[2], np.array([policy.act(o) for o in obs]))
"""


def test_kernel_equals_plain_python(tmp_path):
    """The same recorded observations through the compiled kernel and,
    in a fresh interpreter, through the kernel as plain Python."""
    env = gym.make_vec(sat_attitude_env.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=[4, 5])
    # A short time-varying schedule (70 steps), so the run also uses the steady gain.
    policy = LQGBaseline(design=design_lqg(transient_orbits=0.01))
    assert policy.design.gain_schedule.shape[0] < 100
    policy.reset(num_envs=2)
    recorded, actions = [], []
    for _ in range(150):
        recorded.append(obs)
        actions.append(policy.act(obs))
        obs, *_ = env.step(actions[-1])
    env.close()
    obs_path, out_path = tmp_path / "obs.npy", tmp_path / "python.npy"
    np.save(obs_path, np.array(recorded))
    subprocess.run([sys.executable, "-c", _SCRIPT, str(obs_path), str(out_path)], check=True,
                   env=dict(os.environ, NUMBA_DISABLE_JIT="1"))
    jit = np.array(actions)
    assert np.abs(jit).max() > 0.0
    assert np.array_equal(jit, np.load(out_path))


def test_noiseless_yaw_is_the_floor_of_its_disturbance_model(paper_design):
    """Without sensor noise the steady yaw is the floor the theory predicts
    (baselines.limits): on the paper's disturbance the yaw-blind floor for
    both disturbance models; on a lone orbit-rate yaw torque (plus a roll
    constant) the roll/pitch model leaves the yaw torque's whole response,
    the orthogonal model half of it."""
    orthogonal = design_lqg(disturbance_model="orthogonal")
    rp, orth = evaluate_many([LQGBaseline(design=paper_design), LQGBaseline(design=orthogonal)],
                             "noiseless", [0], orbits=3.0)
    for rows in (rp, orth):
        assert rows[0].max_abs_rad["yaw"] == pytest.approx(yaw_blind_floor()["yaw"], rel=0.02)
    fields = dict(disturbance_a0=(0.0, 4e-6, 0.0), disturbance_a1=(0.0, 0.0, 0.0),
                  disturbance_a2=(-7.07e-6, 0.0, 0.0))
    cfg = SatelliteConfig(**fields)
    rp, orth = evaluate_many([LQGBaseline(design=paper_design), LQGBaseline(design=orthogonal)],
                             "noiseless", [0], orbits=3.0, overrides=fields)
    assert rp[0].max_abs_rad["yaw"] == pytest.approx(yaw_blind_floor(cfg, split="roll_pitch")["yaw"], rel=0.02)
    assert orth[0].max_abs_rad["yaw"] == pytest.approx(yaw_blind_floor(cfg)["yaw"], rel=0.02)
    for rows in (rp, orth):
        assert max(rows[0].max_abs_rad["roll"], rows[0].max_abs_rad["pitch"]) < 2e-5


def _synthetic_observations(n=4, steps=300, seed=11):
    rng = np.random.default_rng(seed)
    obs = np.zeros((steps, n, 7))
    obs[:, :, 0:2] = 1e-3 * rng.standard_normal((steps, n, 2))
    obs[:, :, 2:5] = (0.0, 0.0, 12.0) + 0.05 * rng.standard_normal((steps, n, 3))
    u = 9.0288e-4 * np.arange(steps)
    obs[:, :, 5], obs[:, :, 6] = np.cos(u)[:, None], np.sin(u)[:, None]
    return obs


LQG_REFERENCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "lqg_reference.npz")


def _replay_lqg(obs, tell):
    policy = LQGBaseline()
    policy.reset(num_envs=obs.shape[1])
    actions, diagnostics = [], {}
    for o in obs:
        action = policy.act(o)
        if tell:
            policy.set_executed_wheel_action(action[:, :3])
            policy.set_executed_wheel_action(action[:, :3])  # twice: still nothing
        actions.append(action)
        for key, value in policy.diagnostics().items():
            diagnostics.setdefault(key, []).append(np.array(value))
    return np.array(actions), {k: np.array(v) for k, v in diagnostics.items()}


def test_results_are_bit_identical_with_or_without_being_told_its_own_action():
    """Telling LQGBaseline the action it returned changes none of the bits of
    its actions and estimates (one code path: exact), and both match the
    recording in ``tests/data/lqg_reference.npz``.

    The recording was made with the code before ``set_executed_wheel_action``
    existed (checked on the machine that re-recorded it: the same SHA-256 of
    actions and estimates before and after).  Against it the comparison has a
    tolerance, because the design's Riccati solutions come from LAPACK, whose
    kernels differ in the last bits between CPUs (Intel and AMD x86-64 give
    different digests); 1e-9 of each quantity's scale is ~1e6 times that
    difference and far below any change of the controller's law."""
    obs = _synthetic_observations()
    actions, diagnostics = _replay_lqg(obs, tell=False)
    told_actions, told_diagnostics = _replay_lqg(obs, tell=True)
    assert np.array_equal(actions, told_actions)
    assert diagnostics.keys() == told_diagnostics.keys()
    for key in diagnostics:
        assert np.array_equal(diagnostics[key], told_diagnostics[key]), key
    ref = np.load(LQG_REFERENCE, allow_pickle=False)
    assert set(ref.files) == {"actions"} | {f"diag_{k}" for k in diagnostics}
    for key, value in [("actions", actions)] + [(f"diag_{k}", v) for k, v in diagnostics.items()]:
        scale = max(float(np.max(np.abs(ref[key]))), 1e-300)
        np.testing.assert_allclose(value, ref[key], rtol=1e-9, atol=1e-9 * scale, err_msg=key)


def test_told_the_executed_wheel_action_the_filter_does_not_take_it_for_a_disturbance():
    """Satellites driven off the LQG's own action (an agent's deviation of
    3e-4 N m, as in DAgger) with no disturbance and no sensor noise: told
    the executed wheel action, the filter's yaw and disturbance estimates
    stay near the truth; not told, it explains the deviation as a torque."""
    from sat_attitude_env import EarthPointingVectorEnv

    def worst_errors(tell):
        env = EarthPointingVectorEnv(1, earth_sensor_sigma=0.0, disturbance=False, info_keys=("attitude",))
        obs, _ = env.reset(seed=0)
        policy = LQGBaseline()
        policy.reset()
        yaw_error = disturbance = 0.0
        for t in range(1500):
            executed = policy.act(obs)
            executed[:, :3] += 0.003 * np.sin(t / 60.0 + np.arange(3))
            if tell:
                policy.set_executed_wheel_action(executed[:, :3])
            obs, _, _, _, info = env.step(executed)
            if t >= 500:
                d = policy.diagnostics()
                yaw_error = max(yaw_error, abs(d["yaw_estimate"][0] - info["attitude"][0, 0]))
                disturbance = max(disturbance, float(np.abs(d["disturbance_estimate"]).max()))
        return yaw_error, disturbance

    told, untold = worst_errors(True), worst_errors(False)
    assert told[0] < 0.1 * untold[0] and told[1] < 0.1 * untold[1], (told, untold)
    assert told[0] < 2e-3  # the yaw-blind filter's own error, nothing of the deviation's


def test_set_executed_wheel_action_refuses_bad_input():
    policy = LQGBaseline()
    policy.reset(num_envs=2)
    with pytest.raises(ValueError, match="before act"):
        policy.set_executed_wheel_action(np.zeros((2, 3)))
    policy.act(_synthetic_observations(n=2, steps=1)[0])
    with pytest.raises(ValueError, match=r"shape \(2, 6\).*\(2, 3\)"):
        policy.set_executed_wheel_action(np.zeros((2, 6)))
    with pytest.raises(ValueError, match="finite"):
        policy.set_executed_wheel_action(np.array([[0.0, np.nan, 0.0], [0.0, 0.0, 0.0]]))


def test_yaw_estimate_is_a_read_only_view_of_the_diagnostics_yaw():
    from sat_attitude_env import EarthPointingEnv

    env, policy = EarthPointingEnv(), LQGBaseline()
    obs, _ = env.reset(seed=1)
    policy.reset()
    for _ in range(30):
        obs, *_ = env.step(policy.act(obs))
    view = policy.yaw_estimate()
    np.testing.assert_array_equal(view, policy.diagnostics()["yaw_estimate"])
    with pytest.raises(ValueError):
        view[0] = 1.0
