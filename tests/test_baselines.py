"""Tests of the paper's baselines (baselines/) and the evaluation harness.

Closed-loop runs are short (about one orbit); the long runs are in
``sat-attitude reproduce-paper`` (docs/baselines.md)."""

import json
import math
import os
import pickle
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.linalg import expm

from baselines.gains import check_config, design_gains, paper_gains, raised_gains
from baselines.lqg import LQGBaseline
from baselines.observers import RateFilter, YawObserver, rate_filter_gain
from baselines.paper import (FullStateBaseline, PaperBaseline, SteadyStateYawBaseline,
                             decoupling_torque)
from baselines.registry import stage_policies
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_bench.report import markdown_table
from sat_attitude_env.evaluation import evaluate, evaluate_many, summarize
from sat_attitude_env.linear import linear_model
from sat_attitude_env.observation import ObservationLayout
from sat_attitude_env.policy import Policy
from sat_attitude_env.scenarios import scenario

CFG = SatelliteConfig()


def linear_run(policy, x0, steps, config=CFG, disturbance=(0.0, 0.0, 0.0)):
    """Closed loop of ``policy`` on the linear model of docs/physics.md §4 at the
    nominal wheel momenta, noise-free, zero-order hold at the control
    period, with a constant body ``disturbance`` torque (N m).  Coil dipoles
    act through the orbit-frame field.  Returns states (steps+1, 6) and the
    policy's diagnostics per step."""
    from sat_attitude_env.field import dipole_field

    assert config.magnetic_field == "dipole"
    inclination = math.radians(config.inclination_deg)
    strength = config.earth_magnetic_moment / config.orbit_radius**3
    lm = linear_model(config)
    dt = config.control_period
    big = np.zeros((9, 9))
    big[:6, :6] = lm.a
    big[:6, 6:] = np.eye(6)[:, 3:6] * 0 + lm.b_torque
    phi = expm(big * dt)
    f, g = phi[:6, :6], phi[:6, 6:]
    h = np.array(config.nominal_wheel_momentum)
    x = np.array(x0, dtype=float)
    xs, diags = [x.copy()], []
    policy.reset(num_envs=1)
    for k in range(steps):
        t = k * dt
        u = config.orbit_rate * t
        obs = np.array([x[1], x[2], h[0], h[1], h[2], math.cos(u), math.sin(u), x[0]])
        obs = obs[:policy.obs_dim]
        a = policy.act(obs)
        diags.append({key: float(v[0]) for key, v in policy.diagnostics().items()})
        hdot = a[:3].astype(float) * config.max_wheel_torque
        m = a[3:].astype(float) * config.max_dipole
        b = np.array(dipole_field(strength, math.sin(inclination), math.cos(inclination),
                                  math.cos(u), math.sin(u)))
        torque = np.cross(m, b) - hdot + np.asarray(disturbance)
        x = f @ x + g @ torque
        xs.append(x.copy())
    return np.array(xs), diags


QUIET = CFG.replace(earth_sensor_sigma=0.0, disturbance=False)


def test_policies_implement_the_protocol():
    for p in (PaperBaseline(), FullStateBaseline(), SteadyStateYawBaseline(),
              SteadyStateYawBaseline(raised=True)):
        assert isinstance(p, Policy)


def test_paper_preset_and_designed_gains():
    g = paper_gains()
    assert (g.k_p1, g.k_d1, g.k_p2, g.k_d2, g.k_p3) == (0.00049, 4.22, 0.0101, 2.27, 0.0094)
    assert g.k_i2 > 0 and g.k_i3 > 0 and g.k_d3 > 0
    # docs/physics.md §5: yaw w_n ~ 3.5e-3, zeta ~ 0.7; roll w_n ~ 4.7e-3, zeta ~ 0.3.
    from sat_attitude_env.linear import linear_coefficients
    k = linear_coefficients(CFG)
    a, b, _ = CFG.inertia
    w1 = math.sqrt((k["b1"] + g.k_p1) / a)
    w2 = math.sqrt((k["c2"] + g.k_p2) / b)
    assert w1 == pytest.approx(3.5e-3, rel=0.03) and g.k_d1 / (2 * a * w1) == pytest.approx(0.7, rel=0.03)
    assert w2 == pytest.approx(4.7e-3, rel=0.03) and g.k_d2 / (2 * b * w2) == pytest.approx(0.28, rel=0.05)
    r = raised_gains(g, 1.9)
    assert r.k_p2 == pytest.approx(1.9 * g.k_p2) and r.k_p1 == g.k_p1


@pytest.mark.parametrize("frequency,damping", [(3e-3, 0.7), (6e-3, 0.5)])
def test_design_gains_places_the_poles(frequency, damping):
    other = SatelliteConfig(inertia=(400.0, 380.0, 120.0), bias_momentum=8.0, orbit_period=5700.0,
                            inclination_deg=97.0)
    g = design_gains(other, yaw_frequency=frequency, yaw_damping=damping, roll_frequency=frequency,
                     roll_damping=damping, pitch_frequency=frequency, pitch_damping=damping)
    from sat_attitude_env.linear import linear_coefficients
    k = linear_coefficients(other)
    a, b, c = other.inertia
    roots = np.roots([b, g.k_d2, k["c2"] + g.k_p2, g.k_i2])
    wanted = np.sort_complex(np.roots(np.polymul([1, 2 * damping * frequency, frequency**2],
                                                 [1, 0.1 * frequency])))
    np.testing.assert_allclose(np.sort_complex(roots), wanted, rtol=1e-6)
    assert np.roots([a, g.k_d1, k["b1"] + g.k_p1]).real.max() < 0
    assert np.roots([c, g.k_d3, k["c3"] + g.k_p3, g.k_i3]).real.max() < 0


def test_one_way_decoupling_in_the_linear_model():
    # With transverse wheel momenta, the decoupling torque (true rates) makes
    # the yaw row free of roll and pitch while roll/pitch still see yaw.
    h = (0.3, -0.2, 11.5)
    lm = linear_model(CFG, wheel_momentum=h)
    # h_dot_d is affine in the state: columns by finite differences.
    def hd(x):
        return np.array(decoupling_torque(x[1], x[4], x[5], h, CFG.inertia, CFG.orbit_rate))
    zero = hd(np.zeros(6))
    d = np.stack([hd(np.eye(6)[i]) - zero for i in range(6)], axis=1)
    closed = lm.a + lm.b_wheel @ d
    offset = lm.offset + lm.b_wheel @ zero
    np.testing.assert_allclose(closed[3, [1, 2, 4, 5]], 0.0, atol=1e-15)
    assert offset[3] == pytest.approx(0.0, abs=1e-15) and offset[4] == pytest.approx(0.0, abs=1e-15)
    # Yaw still moves roll (a2 psi1_dot) and pitch (a3 psi1_dot + b3 psi1).
    assert abs(closed[4, 3]) > 1e-3 and abs(closed[5, 3]) > 1e-4 and abs(closed[5, 0]) > 1e-7
    # Yaw keeps its own stiffness b1 only.
    np.testing.assert_allclose(closed[3, [0, 3]], lm.a[3, [0, 3]])


def test_pseudo_measurement_is_true_yaw_rate_plus_the_dropped_term():
    # Noise- and disturbance-free, the pseudo-measurement (eq. 28) is the
    # true yaw rate plus the term it drops, B psi2_ddot / a2.  Tolerance: 3 %
    # of the peak yaw rate after the rate filter has settled (300 s); the
    # residual is the rate filter's error and the sampling.
    #
    # It does NOT equal the true yaw rate within a small tolerance in this
    # closed loop: roll moves at the roll loop's own bandwidth, where
    # B w_n^2 ~ K_P2, so the dropped term is as large as the rate itself
    # (the paper's argument B Omega^2 << K_P2 holds at the orbit rate only).
    # Measured here: the error's RMS is ~0.75x the peak yaw rate in every
    # window; the observer still converges (next test) because it low-passes.
    from sat_attitude_env.linear import linear_coefficients
    k = linear_coefficients(QUIET)
    xs, diags = linear_run(PaperBaseline(QUIET), [math.radians(0.5), 1e-3, -1e-3, 0, 0, 0], 4000, QUIET)
    true_rate = xs[:-1, 3]
    pseudo = np.array([d["yaw_rate_measurement"] for d in diags])
    dropped = QUIET.inertia[1] * np.gradient(xs[:, 4])[:-1] / k["a2"]
    window = slice(300, None)
    peak = np.abs(true_rate[window]).max()
    assert np.abs(pseudo - true_rate - dropped)[window].max() < 0.03 * peak
    gap = np.sqrt(np.mean((pseudo - true_rate)[window] ** 2))
    assert 0.3 * peak < gap < 1.5 * peak  # the documented size of the approximation error


@pytest.mark.parametrize("rate_filter,steps", [("kalman2", 4000), ("kalman_disturbance", 8000)])
def test_observer_converges_from_half_a_degree(rate_filter, steps):
    # With the unknown-torque state in the roll filter the last 2 % of the
    # error decays with that state's slow pole (1.8e-3 rad/s): measured,
    # the error is under 0.1 deg after ~2000 s with either filter, under 2 %
    # of 0.5 deg after ~4000 s with kalman2 and ~6000 s with
    # kalman_disturbance.
    xs, diags = linear_run(PaperBaseline(QUIET, rate_filter=rate_filter),
                           [math.radians(0.5), 0, 0, 0, 0, 0], steps, QUIET)
    err = np.array([d["yaw_estimate"] for d in diags]) - xs[:-1, 0]
    assert abs(err[0]) == pytest.approx(math.radians(0.5), rel=1e-6)
    assert np.abs(err[-500:]).max() < 0.02 * math.radians(0.5)
    # The attitude itself settles more slowly (integral poles ~5e-4 rad/s).
    assert np.abs(xs[-500:, :3]).max() < 0.15 * math.radians(0.5)


def test_yaw_observer_error_decays_at_its_design_poles():
    # Step the observer on the decoupled yaw plant A psi1'' + b1 psi1 = 0,
    # fed the exact yaw rate, from a 0.5 deg estimate error; the error must
    # follow s^2 + 2 zeta w s + w^2 (w = 7e-3 rad/s, zeta = 0.7): its
    # envelope decays at zeta w and it rings at w sqrt(1 - zeta^2).
    a_yaw, b1, w, zeta, dt = 860.0, 0.0103, 7e-3, 0.7, 1.0
    obs = YawObserver(a_yaw, w, zeta, dt)
    obs.reset(1, yaw=math.radians(0.5))
    plant = expm(np.array([[0.0, 1.0], [-b1 / a_yaw, 0.0]]) * dt)
    x = np.array([0.0, 2e-5])
    err = []
    for _ in range(3000):
        obs.update(np.array([x[1]]), b1, 0.0, 0.0)
        x = plant @ x
        err.append(obs.yaw[0] - x[0])
    err = np.array(err)
    # Discrete poles of the Euler-stepped error map, from the recorded error.
    fit = np.linalg.lstsq(np.stack([err[1:-1], err[:-2]], axis=1), err[2:], rcond=None)[0]
    poles = np.roots([1.0, -fit[0], -fit[1]])
    s_poles = np.log(poles.astype(complex)) / dt
    assert np.allclose(sorted(s_poles.real), [-zeta * w] * 2, rtol=0.05)
    assert np.abs(s_poles.imag).max() == pytest.approx(w * math.sqrt(1 - zeta**2), rel=0.05)
    # What is left is the explicit-Euler model's tracking error of the
    # moving yaw: well under 1 % of the yaw amplitude.
    amplitude = 2e-5 / math.sqrt(b1 / a_yaw)
    assert np.abs(err[-200:]).max() < 0.005 * amplitude


def test_rate_filter_tracks_a_ramp_and_rejects_noise():
    for model in ("kalman_disturbance", "kalman", "kalman2", "derivative"):
        f = RateFilter(0.03, 1.0, model, disturbance_bandwidth=0.003)
        f.reset(2)
        rng = np.random.default_rng(0)
        for k in range(2000):
            f.update(np.array([1e-5 * k, 1e-5 * k]) + 1e-4 * rng.standard_normal(2), np.zeros(2))
        assert np.abs(f.rate - 1e-5).max() < 3e-6, model
    assert rate_filter_gain(0.03, 1.0, "kalman2")[0] == pytest.approx(math.sqrt(2) * 0.03, rel=0.05)


def test_batched_equals_unbatched_and_reset_clears_state():
    rng = np.random.default_rng(1)
    seq = [np.r_[rng.normal(0, 1e-3, 2), 0.01, -0.01, 12.0, 1.0, 0.0] for _ in range(50)]
    a = PaperBaseline()
    first = [a.act(o) for o in seq]
    assert first[0].shape == (6,) and first[0].dtype == np.float32
    b = PaperBaseline()
    b.reset(num_envs=3)
    batched = [b.act(np.stack([o, o, o])) for o in seq]
    np.testing.assert_array_equal(np.stack(first), np.stack([x[1] for x in batched]))
    a.reset()
    again = [a.act(o) for o in seq]
    np.testing.assert_array_equal(np.stack(first), np.stack(again))
    with pytest.raises(ValueError, match="reset"):
        a.act(np.stack([seq[0], seq[0]]))


def test_stages_2_to_4_never_read_measured_yaw():
    names = ObservationLayout(full_state=True).names()
    for cls, kw in ((PaperBaseline, {}), (SteadyStateYawBaseline, {}), (SteadyStateYawBaseline, {"raised": True})):
        p, q = cls(observation_names=names, **kw), cls(observation_names=names, **kw)
        rng = np.random.default_rng(2)
        for _ in range(20):
            o = np.r_[rng.normal(0, 1e-3, 2), 0.01, -0.01, 12.0, 1.0, 0.0, 0.0]
            o2 = o.copy()
            o2[7] = rng.normal(0, 0.1)
            np.testing.assert_array_equal(p.act(o), q.act(o2))


def test_bad_configs_and_observations_raise():
    with pytest.raises(ValueError, match="b1"):
        PaperBaseline(SatelliteConfig(bias_momentum=0.0))
    with pytest.raises(ValueError, match="magnetic_field"):
        PaperBaseline(SatelliteConfig(magnetic_field=None))
    for onboard in ("tilted_dipole", "igrf"):  # the onboard model is the dipole, whatever is simulated
        with pytest.raises(ValueError, match="onboard field model"):
            PaperBaseline(SatelliteConfig(magnetic_field=onboard))
        with pytest.raises(ValueError, match="onboard field model"):
            LQGBaseline(SatelliteConfig(magnetic_field=onboard))
    with pytest.raises(ValueError, match="SatelliteConfig"):
        check_config({"inertia": (1, 1, 1)})
    with pytest.raises(ValueError, match="gains"):
        PaperBaseline(gains={"k_p1": 1.0})
    with pytest.raises(ValueError, match="k_d2"):
        paper_gains().replace(k_d2=-1.0)
    with pytest.raises(ValueError, match="rate_filter"):
        PaperBaseline(rate_filter="magic")
    with pytest.raises(ValueError, match="observation_names"):
        FullStateBaseline(observation_names=ObservationLayout().names())
    with pytest.raises(ValueError, match="num_envs"):
        PaperBaseline().reset(num_envs=0)
    p = PaperBaseline()
    with pytest.raises(ValueError, match="shape"):
        p.act(np.zeros(6))
    with pytest.raises(ValueError, match="shape"):
        p.act(np.zeros((2, 3, 7)))
    bad = np.zeros(7)
    bad[1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        p.act(bad)
    with pytest.raises(ValueError, match="scenario"):
        scenario("nope")


def test_closed_loop_every_stage_on_one_shared_simulation():
    stages = stage_policies()
    results = evaluate_many([p for _, p in stages], "paper", seeds=[0], orbits=1.0,
                            full_state=True, transient_orbits=0.5, record_every=100)
    for (stage, _), rows in zip(stages, results):
        r = rows[0]
        assert not r.terminated and r.steps == SatelliteConfig(episode_orbits=1.0).episode_steps
        assert max(r.max_abs_rad.values()) < 4e-3, (stage, r.max_abs_rad)
        assert r.yaw_estimate_rms_deg < 0.2
        assert r.trace["attitude"].shape[1] == 3
    table = markdown_table([summarize(r) for r in results])
    assert table.count("\n") >= 5


def test_design_gains_baseline_on_another_satellite_with_inertia_error():
    env_id, fields = scenario("other_satellite", orbits=1.0)
    true = SatelliteConfig.from_kwargs(**fields)
    nominal = true.replace(inertia=tuple(1.1 * x for x in true.inertia))
    policy = PaperBaseline(nominal, design_gains(nominal), name="designed, inertia +10 %")
    rows = evaluate(policy, "other_satellite", seeds=[0, 1], orbits=1.0, transient_orbits=0.5)
    for r in rows:
        # Stable and bounded; pitch carries T_D3 / K_P3 ~ 4e-3 rad until the
        # slow integral pole has acted (this satellite's C is small).
        assert not r.terminated
        assert max(r.max_abs_rad.values()) < 1e-2


# The compiled controllers against the numpy implementation they replace.

REFERENCE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "controller_reference.npz")
OTHER = SatelliteConfig(inertia=(400.0, 380.0, 120.0), bias_momentum=8.0, orbit_period=5700.0,
                        inclination_deg=97.0)


def reference_policy(cls_name, kwargs):
    """The controller of one case of ``tests/data/controller_reference.npz``
    (``tests/data/record_controller_reference.py`` describes the cases)."""
    cls = {"FullStateBaseline": FullStateBaseline, "PaperBaseline": PaperBaseline,
           "SteadyStateYawBaseline": SteadyStateYawBaseline}[cls_name]
    kw = {k: v for k, v in kwargs.items() if k not in ("other", "synthetic", "high_gains")}
    names = ObservationLayout(full_state=True).names()
    if kwargs.get("other"):
        return cls(OTHER, design_gains(OTHER), observation_names=names, **kw)
    if kwargs.get("high_gains"):
        g = paper_gains()
        return cls(None, g.replace(k_p2=100 * g.k_p2, k_p3=100 * g.k_p3), observation_names=names, **kw)
    return cls(observation_names=names, **kw)


def replay(policy, observations):
    """Actions ``(steps, n, 6)`` and diagnostics ``{key: (steps, n)}`` of
    ``policy`` fed ``observations`` ``(steps, n, obs_dim)``."""
    policy.reset(num_envs=observations.shape[1])
    actions, diags = [], {}
    for obs in observations:
        actions.append(policy.act(obs))
        for key, value in policy.diagnostics().items():
            diags.setdefault(key, []).append(value)
    return np.stack(actions), {key: np.stack(v) for key, v in diags.items()}


def reference_cases():
    with np.load(REFERENCE) as data:
        return list(json.loads(str(data["cases"])).items())


@pytest.mark.parametrize("case", reference_cases(), ids=lambda c: c[0])
def test_kernels_match_the_recorded_numpy_implementation(case):
    # 500 steps of 3 satellites per case (closed loop on the paper scenario,
    # or synthetic observations that drive every limit), recorded with the
    # numpy implementation the kernels replaced.  Diagnostics agree to
    # 1e-12 of their largest value (measured: bit for bit); the float32
    # actions to one float32 step at 1 (measured: equal).
    name, (cls_name, kwargs) = case
    with np.load(REFERENCE) as data:
        ref = {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith(name + "/")}
    actions, diags = replay(reference_policy(cls_name, kwargs), ref["observations"])
    np.testing.assert_allclose(actions, ref["actions"], rtol=0, atol=6e-8)
    assert set(diags) == {k[len("diag_"):] for k in ref if k.startswith("diag_")}
    for key, value in diags.items():
        expected = ref["diag_" + key]
        np.testing.assert_allclose(value, expected, rtol=0, atol=1e-12 * np.abs(expected).max(), err_msg=key)
    # One satellite at a time gives the batch's columns bit for bit.
    single, _ = replay(reference_policy(cls_name, kwargs), ref["observations"][:50, 1:2])
    np.testing.assert_array_equal(single[:, 0], actions[:50, 1])


def test_kernels_run_as_python_without_jit():
    # The same steps with NUMBA_DISABLE_JIT=1 (the kernels as plain Python)
    # in a subprocess, against the compiled kernels here.
    cases = dict(reference_cases())
    names = ("stage1", "stage2", "stage3", "saturating_high_gains", "paper_derivative")
    script = textwrap.dedent(f"""
        import json, sys
        import numpy as np
        sys.path.insert(0, {os.path.dirname(os.path.abspath(__file__))!r})
        from test_baselines import REFERENCE, reference_policy, replay
        cases = json.loads({json.dumps(json.dumps(cases))})
        out = {{}}
        with np.load(REFERENCE) as data:
            for name in {names!r}:
                actions, diags = replay(reference_policy(*cases[name]), data[name + "/observations"][:30])
                out[name] = [actions.tolist(), diags["yaw_estimate"].tolist()]
        print(json.dumps(out))
    """)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    python = json.loads(done.stdout.strip().splitlines()[-1])
    with np.load(REFERENCE) as data:
        for name in names:
            actions, diags = replay(reference_policy(*cases[name]), data[name + "/observations"][:30])
            np.testing.assert_array_equal(np.array(python[name][0], dtype=np.float32), actions, err_msg=name)
            np.testing.assert_array_equal(np.array(python[name][1]), diags["yaw_estimate"], err_msg=name)


def test_controller_pickles_mid_run():
    rng = np.random.default_rng(3)
    seq = [np.r_[rng.normal(0, 1e-3, 2), 0.01, -0.01, 12.0, 1.0, 0.0, rng.normal(0, 1e-3)]
           for _ in range(40)]
    for cls in (PaperBaseline, FullStateBaseline, SteadyStateYawBaseline):
        p = cls(observation_names=ObservationLayout(full_state=True).names())
        for o in seq[:20]:
            p.act(o)
        q = pickle.loads(pickle.dumps(p))
        for o in seq[20:]:
            np.testing.assert_array_equal(p.act(o), q.act(o))
        for key, value in p.diagnostics().items():
            np.testing.assert_array_equal(value, q.diagnostics()[key])


def test_kernel_coefficients_are_linear_coefficients():
    from baselines.paper import linear_coefficients_at
    from sat_attitude_env.linear import linear_coefficients
    rng = np.random.default_rng(4)
    for config in (CFG, OTHER, CFG.replace(gravity_gradient=False)):
        params = PaperBaseline(config, design_gains(config))._kernel_params
        for h1, h2, h3 in rng.normal([0.0, 0.0, 12.0], [0.5, 0.5, 3.0], (20, 3)):
            k = linear_coefficients(config, wheel_momentum=(h1, h2, h3))
            assert linear_coefficients_at(params, h2, h3) == (k["b1"], k["a2"], k["c2"], k["a3"], k["c3"])


def test_kalman_disturbance_filter_poles():
    # The Butterworth pair at the bandwidth (as kalman2) and a real pole at
    # the unknown-torque bandwidth, read from the discrete error dynamics.
    bandwidth, slow, dt = 0.0274, 1.8e-3, 1.0
    k = np.array(rate_filter_gain(bandwidth, dt, "kalman_disturbance", slow))
    f = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    poles = np.log(np.linalg.eigvals((np.eye(3) - np.outer(k, [1.0, 0.0, 0.0])) @ f).astype(complex)) / dt
    real = poles[np.abs(poles.imag) < 1e-9]
    pair = poles[np.abs(poles.imag) >= 1e-9]
    assert real.real == pytest.approx([-slow], rel=0.01)
    np.testing.assert_allclose(np.abs(pair), bandwidth, rtol=0.05)
    np.testing.assert_allclose(-pair.real / np.abs(pair), math.sqrt(0.5), rtol=0.05)
    for bad in (None, 0.0, bandwidth, math.inf):
        with pytest.raises(ValueError, match="disturbance_bandwidth"):
            rate_filter_gain(bandwidth, dt, "kalman_disturbance", bad)


def test_rate_filter_bias_under_constant_unknown_torque():
    # A constant acceleration the filter is not told of: kalman2's rate is
    # biased by sqrt(2) a / bandwidth (its documented bias), the filter with
    # an unknown-torque state is not.
    a, bandwidth = 1e-8, 0.0274
    t = np.arange(20000.0)
    for model, bias in (("kalman2", math.sqrt(2) * a / bandwidth), ("kalman_disturbance", 0.0)):
        f = RateFilter(bandwidth, 1.0, model, disturbance_bandwidth=1.8e-3)
        f.reset(1)
        for tk in t:
            f.update(np.array([0.5 * a * tk * tk]), np.zeros(1))
        assert f.rate[0] - a * t[-1] == pytest.approx(-bias, abs=0.02 * math.sqrt(2) * a / bandwidth), model


def test_stage1_yaw_offset_under_constant_torque_is_the_loop_stiffness_one():
    # Linear model, constant yaw torque T1 = -5e-6 N m (the paper's a0):
    # with the unknown-torque state in the rate filters the steady yaw is
    # T1 / (b1 + K_P1) (docs/physics.md §8); kalman2's rate bias, through K_D1,
    # makes it about 25 % larger.
    from sat_attitude_env.linear import linear_coefficients
    quiet = QUIET
    k, g = linear_coefficients(quiet), paper_gains(quiet)
    expected = -5e-6 / (k["b1"] + g.k_p1)
    names = ObservationLayout(full_state=True).names()
    offsets = {}
    for model in ("kalman_disturbance", "kalman2"):
        xs, _ = linear_run(FullStateBaseline(quiet, observation_names=names, rate_filter=model,
                                             momentum_removal=False),
                           np.zeros(6), 12000, quiet, disturbance=(-5e-6, 0.0, 0.0))
        offsets[model] = xs[-2000:, 0].mean()
    assert offsets["kalman_disturbance"] == pytest.approx(expected, rel=0.02)
    assert offsets["kalman2"] / expected > 1.15


def test_design_gains_rejects_a_bool_integral_ratio():
    with pytest.raises(ValueError, match="integral_ratio=True"):
        design_gains(integral_ratio=True)
    with pytest.raises(ValueError, match="integral_ratio=False"):
        design_gains(integral_ratio=False)
    assert design_gains(integral_ratio=0).k_i2 == 0.0
    with pytest.raises(ValueError, match="rate_filter_disturbance_bandwidth"):
        paper_gains().replace(rate_filter_disturbance_bandwidth=1.0)


def test_closed_loop_matrix_predicts_the_linear_run():
    # The linear map from the kernel's own finite differences against the
    # step-by-step closed loop of linear_run (whose actions are float32).
    from baselines.margins import closed_loop_matrix
    names = ObservationLayout(full_state=True).names()
    for cls in (PaperBaseline, FullStateBaseline):
        policy = cls(QUIET, observation_names=names, momentum_removal=False)
        m, states = closed_loop_matrix(policy)
        x0 = np.array([2e-3, 1e-3, -1e-3, 0.0, 0.0, 0.0])
        # The map holds once the filters have started: from the first step on.
        first, _ = linear_run(policy, x0, 1, QUIET)
        z = np.r_[first[1], policy._state[0]][states]
        xs, _ = linear_run(policy, x0, 301, QUIET)
        for _ in range(300):
            z = m @ z
        np.testing.assert_allclose(z[:6], xs[301], rtol=0, atol=1e-6 * np.abs(xs).max())  # measured 1.2e-8


def test_rate_filters_keep_the_loop_stability_margin():
    # Linear analysis (baselines.margins), stage 2 without removal: the
    # default filter is stable at the design bandwidth with a wheel-torque
    # gain margin within a few percent of kalman2's, and, like kalman2, not
    # at 4x the bandwidth (docs/baselines.md: the sweep).
    from baselines.margins import wheel_torque_gain_margin
    g = paper_gains()
    new = wheel_torque_gain_margin(PaperBaseline(momentum_removal=False))
    old = wheel_torque_gain_margin(PaperBaseline(momentum_removal=False, rate_filter="kalman2"))
    assert new[0] < 1.0 < new[1] and old[0] < 1.0 < old[1]
    assert new[1] - 1.0 > 0.85 * (old[1] - 1.0)
    fast = g.replace(rate_filter_bandwidth=4 * g.rate_filter_bandwidth)
    for model in ("kalman_disturbance", "kalman2"):
        assert wheel_torque_gain_margin(PaperBaseline(gains=fast, momentum_removal=False,
                                                      rate_filter=model)) is None


def test_sweep_rate_filter_rows_and_arguments():
    from baselines.sweep_rate_filter import main, rows
    cases = rows()
    chosen = [c for c in cases if c[0] == "kalman_disturbance" and c[1] == paper_gains()]
    assert len(chosen) == 1
    assert {c[0] for c in cases} == {"kalman_disturbance", "kalman", "kalman2", "derivative"}
    with pytest.raises(SystemExit):
        main(["--orbits", "1"])


def test_one_satellite_equals_any_row_of_4096():
    with np.load(REFERENCE) as data:
        obs = data["stage2/observations"][:20]
    cases = dict(reference_cases())
    big = np.repeat(obs[:, 1:2], 4096, axis=1)
    many, _ = replay(reference_policy(*cases["stage2"]), big)
    one, _ = replay(reference_policy(*cases["stage2"]), obs[:, 1:2])
    np.testing.assert_array_equal(many, np.repeat(one, 4096, axis=1))


def test_yaw_estimate_is_the_diagnostics_yaw_without_a_copy():
    p = FullStateBaseline()
    for o in np.random.default_rng(5).normal(0, 1e-3, (5, 8)) + [0, 0, 0, 0, 12.0, 1.0, 0.0, 0]:
        p.act(o)
        view = p.yaw_estimate()
        np.testing.assert_array_equal(view, p.diagnostics()["yaw_estimate"])
        with pytest.raises(ValueError):
            view[0] = 1.0


@pytest.mark.parametrize("make", [PaperBaseline, LQGBaseline], ids=["paper", "lqg"])
@pytest.mark.parametrize("observation, dtype", [
    (np.zeros(7, dtype=complex), "complex128"),
    ([0.0, 0.0, 0.0, 0.0, 12.0, 1.0, 1j], "complex128"),
    (np.zeros((2, 7), dtype=bool), "bool"),
    (np.array(["0"] * 7), "<U1"),
])
def test_observations_that_are_not_real_are_refused_by_name(make, observation, dtype):
    policy = make()
    with pytest.raises(ValueError, match=rf"observation must be a real array .* got dtype {dtype}"):
        policy.act(observation)
    if hasattr(policy, "set_executed_wheel_action"):
        with pytest.raises(ValueError, match="wheel_action must be a real array"):
            policy.set_executed_wheel_action(np.zeros(3, dtype=complex))
    # Nothing was consumed: a real observation afterwards acts as on a fresh controller.
    obs = np.array([1e-3, -1e-3, 0.0, 0.0, 12.0, 1.0, 0.0])
    np.testing.assert_array_equal(policy.act(obs), make().act(obs))


def test_paper_gains_on_a_huge_satellite_say_what_is_wrong_with_it():
    config = SatelliteConfig(inertia=(1e9, 1e9, 1e9))
    with pytest.raises(ValueError, match=r"paper's fixed gains .* inertia=\(1000000000.0, .* kg m\^2 .*"
                                         r"too slow beside the orbit rate .* design_gains\(config\)") as info:
        paper_gains(config)
    assert "bandwidth" not in str(info.value)
    design_gains(config)  # the designed gains do work there
