"""The benchmark, the paper reproduction and the ``sat-attitude`` command
line, on tiny budgets."""

import json
import shutil
import sys

import pytest

from baselines.registry import CONTROLLERS, flies_on
from sat_attitude_bench import commands
from sat_attitude_bench.benchmark import benchmark
from sat_attitude_bench.cli import build_parser, main
from sat_attitude_bench.report import markdown_table

SUMMARY_KEYS = {"controller", "scenario", "seeds", "orbits", "max_abs_rad", "max_abs_rad_std", "rms_rad",
                "yaw_estimate_rms_deg", "yaw_estimate_skill", "wheel_effort", "coil_effort", "return",
                "terminated", "worst_axis_max_rad", "stage", "sees_yaw"}
# The registered controllers that fly Earth pointing (the maneuver task's do not).
STAGE_LABELS = [s.row_label for s in CONTROLLERS.values() if flies_on(s.env_id, "paper")]


def _shipped():
    pytest.importorskip("stable_baselines3")
    from agents.policy import PRETRAINED_DIR, pretrained_names

    # Stable-Baselines3 agents first: the tests that take the first name fly
    # the torch-trained path (the linear actor has its own tests).
    names = sorted(pretrained_names(), key=lambda n: (PRETRAINED_DIR / n / "actor.json").is_file())
    if not names:
        pytest.skip("no agent shipped")
    return names


def test_benchmark_rows_table_and_json(tmp_path):
    pytest.importorskip("matplotlib")
    out, fig = tmp_path / "bench.json", tmp_path / "bench.png"
    assert main(["benchmark", "--scenario", "paper", "--seeds", "2", "--orbits", "0.01", "--agents", "",
                 "--transient-orbits", "0", "--workers", "1", "--json", str(out), "--figure", str(fig)]) == 0
    rows = json.loads(out.read_text())
    assert [r["controller"] for r in rows] == STAGE_LABELS
    for r in rows:
        assert SUMMARY_KEYS <= set(r)
        assert r["scenario"] == "paper" and r["seeds"] == 2 and r["terminated"] == 0
        assert 0 < r["max_abs_rad"]["yaw"] < 0.05 and r["max_abs_rad_std"]["yaw"] >= 0
        assert r["sees_yaw"] == (r["stage"] == 1)
    assert fig.stat().st_size > 10_000


def test_registered_controller_gets_a_row_everywhere():
    from baselines.paper import PaperBaseline
    from baselines.registry import ControllerSpec, register

    register(ControllerSpec("paper-derivative", "PaperBaseline(derivative)",
                            lambda config, **kw: PaperBaseline(config, rate_filter="derivative", **kw)))
    try:
        with pytest.raises(ValueError, match="already registered"):
            register(ControllerSpec("paper", "again", PaperBaseline))
        rows = benchmark(["paper"], seeds=[0], orbits=0.005, agent_names=[], workers=1, record_every=0,
                         transient_orbits=0.0)
    finally:
        del CONTROLLERS["paper-derivative"]
    assert rows[-1]["controller"] == "PaperBaseline(derivative)" and rows[-1]["stage"] is None
    assert "PaperBaseline(derivative)" in markdown_table(rows)


def test_benchmark_with_a_shipped_agent_and_the_robust_scenario():
    names = _shipped()
    rows = benchmark(["paper", "robust"], seeds=[0], orbits=0.005, agent_names=names[:1], workers=1,
                     record_every=0, transient_orbits=0.0)
    k = len(STAGE_LABELS) + 1
    assert [r["scenario"] for r in rows] == ["paper"] * k + ["robust"] * k
    assert rows[k - 1]["controller"] == names[0] and rows[k - 1]["stage"] is None
    table = markdown_table(rows)
    assert names[0] in table and "± " in table and "Scenario `robust`" in table


def test_benchmark_agents_run_dir_after_a_shipped_name(tmp_path, monkeypatch):
    """A model directory scores as itself; a shipped name stays the shipped
    agent even when a directory of that name is in the way (a name given
    twice is refused: tests/test_agents_safety.py)."""
    names = _shipped()
    from agents.checksums import write_checksums
    from agents.policy import PRETRAINED_DIR

    run = tmp_path / "my_run"
    shutil.copytree(PRETRAINED_DIR / names[0], run)
    write_checksums(run, [p.name for p in run.iterdir() if p.name != "run.json"])
    monkeypatch.chdir(tmp_path)
    (tmp_path / names[0]).mkdir()  # an empty directory named like the shipped agent
    rows = benchmark(["paper"], seeds=[0], orbits=0.002, agent_names=[names[0], str(run)],
                     workers=1, record_every=0, transient_orbits=0.0, controllers=[])
    assert [r["controller"] for r in rows] == [names[0], str(run)]


def test_agent_load_error_is_one_line(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "model.zip").write_bytes(b"not a zip")
    assert main(["benchmark", "--scenario", "paper", "--seeds", "1", "--orbits", "0.002", "--transient-orbits",
                 "0", "--agents", str(bad), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("sat-attitude benchmark: ") and "Traceback" not in "".join(err)


def test_benchmark_rejects_unknown_names_and_short_windows(capsys):
    with pytest.raises(ValueError, match="unknown scenario"):
        benchmark(["moon"], seeds=[0], orbits=0.001)
    with pytest.raises(ValueError, match="transient window"):
        benchmark(["paper"], seeds=[0], orbits=0.5)
    with pytest.raises(ValueError, match="unknown controller"):
        benchmark(["paper"], seeds=[0], orbits=0.01, transient_orbits=0.0, controllers=["nope"])
    for argv in (["benchmark", "--orbits", "1"], ["evaluate", "--orbits", "1"],
                 ["reproduce-paper", "--orbits", "0.5"], ["evaluate", "--policy", "nope", "--orbits", "2"]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith(f"sat-attitude {argv[0]}: "), err
    pytest.importorskip("stable_baselines3")
    with pytest.raises(ValueError, match="unknown shipped agent"):
        benchmark(["paper"], seeds=[0], orbits=0.001, agent_names=["nope"], workers=1, transient_orbits=0.0)


@pytest.mark.parametrize("argv", [
    ["benchmark", "--orbits", "0.01", "--transient-orbits", "0", "--figure", "x.png"],
    ["reproduce-paper", "--orbits", "0.01", "--transient-orbits", "0", "--figures", "figs"],
])
def test_figure_without_matplotlib_fails_before_the_run(argv, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError

    def never(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(commands, "benchmark", never)
    monkeypatch.setattr(commands, "reproduce", never)
    assert main(argv) == 2
    assert "plot" in capsys.readouterr().err


def test_reproduce_paper_table_and_figures(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r.json"
    assert main(["reproduce-paper", "--orbits", "0.02", "--seeds", "1", "--transient-orbits", "0",
                 "--json", str(out), "--figures", str(tmp_path / "figs")]) == 0
    rows = json.loads(out.read_text())
    assert [r["stage"] for r in rows if r["stage"] is not None] == [1, 2, 3, 4]
    assert [r["controller"] for r in rows] == [s.row_label for s in sorted(
        (s for s in CONTROLLERS.values() if flies_on(s.env_id, "paper")),
        key=lambda s: (s.stage is None, s.stage or 0))]
    assert rows[1]["paper_reported"].startswith("max abs yaw")
    assert "| paper reports |" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [f"stage{k}.png" for k in (1, 2, 3, 4)]


def test_simulate_says_why_it_stopped_and_runs_a_controller(capsys):
    assert main(["simulate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stop"].startswith("terminated at step ") and "pitch exceeded attitude_limit" in out["stop"]
    assert out["max_abs_rad"]["pitch"] > 0.35 and out["steps"] < 6959
    assert main(["simulate", "--json", "--policy", "full-state", "--orbits", "0.05"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env"].endswith("FullState-v0") and out["stop"].startswith("truncated")
    assert max(out["max_abs_rad"].values()) < 0.01


def test_simulate_on_the_maneuver_task_reports_the_tracking_error(capsys):
    assert main(["simulate", "--json", "--env", "sat_attitude_env/Maneuver-v0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "tracking error exceeded attitude_limit" in out["stop"]
    assert max(out["max_abs_tracking_error_rad"].values()) > 0.35
    assert main(["simulate", "--json", "--policy", "paper-maneuver"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["env"] == "sat_attitude_env/Maneuver-v0" and out["stop"].startswith("truncated")
    # The body follows the plan away from nadir; it stays on the desired frame.
    assert max(out["max_abs_rad"].values()) > 0.05 > 0.01 > max(out["max_abs_tracking_error_rad"].values())


def test_list_names_every_registered_controller_and_scenario(capsys):
    from sat_attitude_env.scenarios import SCENARIOS

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert all(f"  {name} " in out for name in list(CONTROLLERS) + list(SCENARIOS))


def test_simulate_bad_env_is_one_line(capsys):
    assert main(["simulate", "--env", "bogus"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bogus" in err and "Traceback" not in err


def test_every_option_of_our_commands_has_help_and_shows_its_default():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("simulate", "evaluate", "reproduce-paper", "benchmark"):
        p = sub.choices[name]
        for action in p._actions:
            if action.dest != "help":
                assert action.help, (name, action.dest)
        assert "(default: " in p.format_help(), name


@pytest.mark.parametrize("argv, flag", [
    (["benchmark", "--seeds", "0"], "--seeds"),
    (["benchmark", "--orbits", "nan"], "--orbits"),
    (["benchmark", "--transient-orbits", "-1"], "--transient-orbits"),
    (["simulate", "--orbits", "-2"], "--orbits"),
    (["reproduce-paper", "--seeds", "x"], "--seeds"),
    (["evaluate", "--scenario", "moon"], "--scenario"),
])
def test_cli_rejects_bad_flags_naming_them(argv, flag, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert flag in capsys.readouterr().err


def test_every_registered_subcommand_documents_every_option():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    missing = [f"{name} --{action.dest.replace('_', '-')}" for name, p in sub.choices.items()
               for action in p._actions if action.dest != "help" and not action.help]
    assert not missing, f"options without help text: {missing}"


@pytest.mark.parametrize("argv", [
    ["benchmark", "--json", "/nonexistent-dir/rows.json"],
    ["benchmark", "--figure", "/nonexistent-dir/f.png"],
    ["evaluate", "--json", "/nonexistent-dir/rows.json"],
    ["reproduce-paper", "--figures", __file__],
    ["limits", "--json", "/nonexistent-dir/limits.json"],
    ["simulate", "--seed", "-1"],
])
def test_unwritable_outputs_and_bad_seeds_fail_before_the_run(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    assert "error: argument" in capsys.readouterr().err
