"""The evaluator's metrics and checks, the scenario registry and the
controller registry (short runs)."""

import dataclasses
import io
import math
import sys

import numpy as np
import pytest

from baselines import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline, design_gains  # noqa: F401
from baselines.registry import CONTROLLERS, controllers_for, flies_on, make_controller
from sat_attitude_bench.report import markdown_table
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.evaluation import YAW_SETTLE_THRESHOLD_RAD, evaluate, evaluate_many, summarize
from sat_attitude_env.scenarios import (GENERALIZATION_SEED_OFFSET, SCENARIOS, Scenario, get_scenario,
                                        register_scenario)

LIMIT = SatelliteConfig().attitude_limit


class ZeroAction:
    """Open loop; reports a constant yaw estimate if given one."""

    def __init__(self, yaw_estimate=None):
        self.name = "zero"
        self._yaw = yaw_estimate

    def reset(self, seed=None, num_envs=1):
        self._n = num_envs

    def act(self, observation):
        return np.zeros((len(observation), 6), dtype=np.float32)

    def diagnostics(self):
        return {} if self._yaw is None else {"yaw_estimate": np.full(self._n, self._yaw)}


class ReportsZeroYaw(PaperBaseline):
    """The paper's controller with a yaw estimate of constant zero."""

    def diagnostics(self):
        return {"yaw_estimate": np.zeros_like(super().diagnostics()["yaw_estimate"])}


def test_a_zero_yaw_estimate_has_zero_skill():
    zero, paper = evaluate_many([ReportsZeroYaw(name="zero estimate"), PaperBaseline()], "paper",
                                seeds=[0, 1], orbits=0.3, transient_orbits=0.1)
    for z, p in zip(zero, paper):
        assert z.yaw_estimate_skill == 0.0
        # Same flight (the estimate does not feed back here), so RMS error = RMS true yaw.
        assert z.yaw_estimate_rms_deg == pytest.approx(math.degrees(p.rms_rad["yaw"]), rel=1e-2)
        assert p.yaw_estimate_skill is not None and p.yaw_estimate_skill != 0.0


def test_a_terminated_episode_scores_the_attitude_limit_to_the_end_of_the_window():
    # Open loop the pitch tumbles out of attitude_limit after ~2600 s.
    (r,) = evaluate(ZeroAction(), "paper", seeds=[0], orbits=1.0, transient_orbits=0.5)
    assert r.terminated and r.terminated_at_s < 0.5 * SatelliteConfig().orbit_period
    # Terminated before the window opened: every scored angle is the limit.
    assert r.max_abs_rad == {a: LIMIT for a in ("yaw", "roll", "pitch")}
    assert r.rms_rad["yaw"] == pytest.approx(LIMIT, rel=1e-12)
    (flown,) = evaluate(ZeroAction(), "paper", seeds=[0], orbits=1.0, transient_orbits=0.0)
    # Terminated inside the window: never better than the part flown.
    assert flown.max_abs_rad["yaw"] == LIMIT and flown.max_abs_rad["pitch"] > LIMIT
    assert flown.rms_rad["yaw"] > math.sqrt(0.5) * LIMIT
    row = summarize([flown])
    assert row["terminated"] == 1 and "1/1 †" in markdown_table([row])


def test_too_short_windows_are_refused():
    with pytest.raises(ValueError, match="transient window"):
        evaluate(PaperBaseline(), "paper", seeds=[0], orbits=1.0, transient_orbits=1.0)
    with pytest.raises(ValueError, match="transient window"):
        evaluate(PaperBaseline(), "paper", seeds=[0], orbits=0.5)
    with pytest.raises(ValueError, match="transient_orbits"):
        evaluate(PaperBaseline(), "paper", seeds=[0], orbits=0.5, transient_orbits=-1.0)


def test_a_controller_built_for_another_orbit_is_refused():
    with pytest.raises(ValueError, match="orbit_period=6959 s .* orbit_period=5700 s"):
        evaluate(PaperBaseline(), "other_satellite", seeds=[0], orbits=0.1, transient_orbits=0.0)
    fast = SatelliteConfig(control_period=0.5)
    with pytest.raises(ValueError, match="control_period"):
        evaluate(PaperBaseline(fast), "paper", seeds=[0], orbits=0.1, transient_orbits=0.0)
    # Built from the scenario's nominal satellite it runs.
    (policy,) = controllers_for("other_satellite", ["paper"], full_state=False)
    assert policy.config.orbit_period == 5700.0
    (r,) = evaluate(policy, "other_satellite", seeds=[0], orbits=0.1, transient_orbits=0.0)
    assert not r.terminated


def test_yaw_estimate_settling_time():
    paper, never = evaluate_many([make_controller("paper"), ZeroAction(yaw_estimate=1.0)], "yaw_observable",
                                 seeds=[0], transient_orbits=1.0)
    (r,) = paper
    # Starts 0.5 deg off, so the observer needs time; it gets there within the episode.
    assert 0 < r.yaw_estimate_settle_time_s < 3 * SatelliteConfig().orbit_period
    assert never[0].yaw_estimate_settle_time_s is None
    assert YAW_SETTLE_THRESHOLD_RAD == math.radians(0.1)
    row = summarize(paper)
    assert row["yaw_estimate_settled"] == 1
    assert "yaw est. < 0.1 deg after (s)" in markdown_table([row])


def test_scenarios_are_frozen_registered_records():
    sc = get_scenario("yaw_observable")
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.name = "x"
    with pytest.raises(TypeError):
        sc.fields["disturbance"] = True
    assert sc.reset_options["attitude"] == (math.radians(0.5), 0.0, 0.0)
    with pytest.raises(ValueError, match="already registered"):
        register_scenario(Scenario("paper", "again"))
    with pytest.raises(ValueError, match="unknown scenario 'moon'"):
        get_scenario("moon")
    assert get_scenario("other_satellite").nominal.bias_momentum == 8.0
    assert all(s.nominal.episode_orbits == 1.0 for s in SCENARIOS.values())


def test_generalization_scenario_seeds_are_disjoint_and_reproducible():
    sc = get_scenario("generalization")
    assert sc.fields["randomization"].disturbance_coefficients == 3.0
    assert min(sc.env_seeds(range(5))) == GENERALIZATION_SEED_OFFSET > 10_000 + 1000
    a = evaluate(PaperBaseline(), "generalization", seeds=[0, 1], orbits=0.05, transient_orbits=0.0)
    b = evaluate(PaperBaseline(), "generalization", seeds=[0, 1], orbits=0.05, transient_orbits=0.0)
    assert [r.as_dict() for r in a] == [r.as_dict() for r in b]
    assert a[0].max_abs_rad != a[1].max_abs_rad


def test_controller_registry():
    assert [CONTROLLERS[n].stage for n in ("full-state", "paper", "steady-state", "steady-state-raised")] \
        == [1, 2, 3, 4]
    p = make_controller("steady-state-raised", SatelliteConfig(bias_momentum=15.5))
    assert isinstance(p, SteadyStateYawBaseline) and p.raised and p.config.bias_momentum == 15.5
    assert p.name == "stage 4: SteadyStateYawBaseline(raised)"
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        make_controller("nope")


def test_igrf_scenario_flies_every_controller_on_its_onboard_dipole():
    pytest.importorskip("ppigrf", reason="the igrf extra (ppigrf) is not installed")
    from baselines import CONTROLLERS, make_controller
    from sat_attitude_env.evaluation import evaluate_many
    from sat_attitude_env.scenarios import get_scenario

    sc = get_scenario("igrf")
    assert sc.config().magnetic_field == "igrf" and sc.nominal.magnetic_field == "dipole"
    # lqg-dither uses its coils as a yaw sensor and needs the exact field:
    # on IGRF it fails by design (docs/physics.md §8, tests/test_lqg_dither.py).
    policies = [make_controller(name, sc.nominal) for name, spec in CONTROLLERS.items()
                if flies_on(spec.env_id, sc) and name != "lqg-dither"]
    for rows in evaluate_many(policies, "igrf", seeds=[0], orbits=1.5):
        (r,) = rows
        assert not r.terminated and max(r.max_abs_rad.values()) < 3e-3, (r.controller, r.max_abs_rad)


def test_a_diverged_state_scores_the_limit_not_nan():
    from sat_attitude_env.scenarios import Scenario

    class Zero:
        name = "zero"

        def reset(self, seed=None, num_envs=1):
            self.n = num_envs

        def act(self, obs):
            return np.zeros((self.n, 6), dtype=np.float32)

        def diagnostics(self):
            return {"yaw_estimate": np.zeros(self.n)}

    diverging = Scenario("diverging", "a state that overflows on the first step",
                         dict(episode_orbits=0.1), reset_options=dict(body_rate=(1e200, 1e200, 0.0)))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (r,) = evaluate(Zero(), diverging, seeds=[0], transient_orbits=0.0)
    assert r.terminated
    assert all(math.isfinite(v) for v in r.rms_rad.values()) and r.max_abs_rad["yaw"] == LIMIT
    assert r.rms_rad["yaw"] == pytest.approx(LIMIT)


def test_scenarios_fly_only_the_controllers_made_for_their_environment():
    from sat_attitude_env.maneuver import MANEUVER_ENV_ID
    from sat_attitude_env.scenarios import scenario

    on_maneuver = {p.name for p in controllers_for("maneuver")}
    on_paper = {p.name for p in controllers_for("paper")}
    labels = {spec.row_label: spec.env_id for spec in CONTROLLERS.values()}
    assert on_maneuver and on_paper and not on_maneuver & on_paper
    assert {labels[n] for n in on_maneuver} == {MANEUVER_ENV_ID}
    assert MANEUVER_ENV_ID not in {labels[n] for n in on_paper}
    with pytest.raises(ValueError, match="cannot fly scenario 'maneuver'"):
        controllers_for("maneuver", ["paper"])
    with pytest.raises(ValueError, match="no full-state"):
        scenario("maneuver", full_state=True)
    env_id, kwargs = scenario("maneuver")
    assert env_id == MANEUVER_ENV_ID and "maneuver" in kwargs


def test_a_tracking_task_is_scored_on_its_tracking_error_by_phase():
    (policy,) = controllers_for("maneuver", ["paper-maneuver"])
    (zero,) = evaluate_many([ZeroAction()], "maneuver", seeds=[3], orbits=1.3, transient_orbits=0.2)
    (row,) = evaluate(policy, "maneuver", seeds=[3], orbits=1.3, transient_orbits=0.2, record_every=50)
    for r in (row, zero[0]):
        phases = r.max_abs_by_phase_rad
        assert set(phases) == {"dwell", "slew"}
        # The overall max is the larger of the two phases' maxima.
        for axis in ("yaw", "roll", "pitch"):
            assert r.max_abs_rad[axis] == max(phases["dwell"][axis], phases["slew"][axis])
    # Open loop the body leaves the desired frame during the slews; the
    # controller follows it.
    assert max(zero[0].max_abs_by_phase_rad["slew"].values()) > 10 * max(row.max_abs_by_phase_rad["slew"].values())
    assert not row.terminated
    tr = row.trace
    assert tr["tracking_error"].shape == tr["desired_attitude"].shape == tr["attitude"].shape
    assert np.abs(tr["desired_attitude"]).max() > 1e-2  # the plan moved
    summary = summarize([row])
    assert summary["worst_axis_max_dwell_rad"] == max(row.max_abs_by_phase_rad["dwell"].values())
    assert "worst axis, dwells" in markdown_table([summary])


def test_progress_counts_every_satellite_step_also_after_an_early_end():
    steps = get_scenario("paper").config(0.02).episode_steps
    counts = []
    evaluate_many([PaperBaseline(), PaperBaseline(name="again")], "paper", seeds=[0, 1], orbits=0.02,
                  transient_orbits=0.0, progress=counts.append)
    assert counts == [4] * steps
    # Open loop every episode terminates (~2600 s): the rest is counted at once.
    counts = []
    (r,) = evaluate(ZeroAction(), "paper", seeds=[0], orbits=1.0, transient_orbits=0.0, progress=counts.append)
    assert r.terminated and len(counts) == r.steps + 1
    assert sum(counts) == get_scenario("paper").config(1.0).episode_steps


class _Stream(io.StringIO):
    """stderr that says whether it is a terminal."""

    def __init__(self, tty: bool):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


def test_progress_bar_on_a_terminal_only_unless_forced():
    pytest.importorskip("tqdm")
    from sat_attitude_bench.progress import progress_bar

    for tty, forced, shown in ((True, None, True), (False, None, False), (False, True, True), (True, False, False)):
        out = _Stream(tty)
        with progress_bar(1000, "job", "sat-step", forced, file=out) as bar:
            bar.update(500)
            bar.refresh()
        text = out.getvalue()
        assert ("500/1.00k" in text and "sat-step" in text and "<" in text) == shown, (tty, forced, text)


@pytest.mark.parametrize("argv", [
    ["evaluate", "--policy", "paper", "--seeds", "1", "--orbits", "0.01", "--transient-orbits", "0"],
    ["reproduce-paper", "--seeds", "1", "--orbits", "0.01", "--transient-orbits", "0"],
    ["benchmark", "--scenario", "paper", "--seeds", "1", "--orbits", "0.01", "--transient-orbits", "0",
     "--agents", ""],
])
def test_long_commands_show_a_bar_over_satellite_steps_on_a_terminal(argv, monkeypatch, capsys):
    pytest.importorskip("tqdm")
    from sat_attitude_bench.cli import main

    steps = get_scenario("paper").config(0.01).episode_steps
    rows = {"evaluate": 1, "reproduce-paper": len(controllers_for("paper", [
        n for n in CONTROLLERS if flies_on(CONTROLLERS[n].env_id, "paper")])), "benchmark": None}[argv[0]]
    terminal = _Stream(True)
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main(argv) == 0
    text = terminal.getvalue()
    assert "sat-step" in text and "<" in text, text
    if rows is not None:
        assert f"/{rows * steps}" in text.replace(",", "") or f"/{rows * steps / 1000:.2f}k" in text
