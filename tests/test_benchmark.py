"""``sat-attitude benchmark`` on a tiny budget."""

import json

import pytest

from baselines.benchmark import benchmark, benchmark_table
from sat_attitude_env.cli import main

REPRODUCE_KEYS = {"stage", "controller", "seeds", "orbits", "max_abs_rad", "rms_rad", "yaw_estimate_rms_deg",
                  "wheel_effort", "coil_effort", "terminated"}


def test_benchmark_rows_table_and_json(tmp_path):
    pytest.importorskip("matplotlib")
    out, fig = tmp_path / "bench.json", tmp_path / "bench.png"
    assert main(["benchmark", "--scenario", "paper", "--seeds", "2", "--orbits", "0.01", "--agents", "",
                 "--transient-orbits", "0", "--workers", "1", "--json", str(out), "--figure", str(fig)]) == 0
    rows = json.loads(out.read_text())
    assert [r["controller"] for r in rows] == [
        "stage 1: FullStateBaseline", "stage 2: PaperBaseline", "stage 3: SteadyStateYawBaseline",
        "stage 4: SteadyStateYawBaseline(raised)"]
    for r in rows:
        assert REPRODUCE_KEYS | {"scenario"} <= set(r)
        assert r["scenario"] == "paper" and r["seeds"] == 2 and r["terminated"] == 0
        assert 0 < r["max_abs_rad"]["yaw"] < 0.05 and r["max_abs_rad_std"]["yaw"] >= 0
    assert fig.stat().st_size > 10_000


def test_benchmark_with_a_shipped_agent_and_the_robust_scenario():
    pytest.importorskip("stable_baselines3")
    from agents.policy import pretrained_names

    names = pretrained_names()
    if not names:
        pytest.skip("no agent shipped")
    rows = benchmark(["paper", "robust"], seeds=[0], orbits=0.005, agent_names=names[:1], workers=1,
                     record_every=0, transient_orbits=0.0)
    assert [r["scenario"] for r in rows] == ["paper"] * 5 + ["robust"] * 5
    assert rows[4]["controller"] == names[0] and rows[4]["stage"] is None
    table = benchmark_table(rows)
    assert names[0] in table and "± " in table and "Scenario `robust`" in table


def test_benchmark_rejects_unknown_names():
    with pytest.raises(ValueError, match="unknown scenario"):
        benchmark(["moon"], seeds=[0], orbits=0.001)
    with pytest.raises(ValueError, match="transient_orbits"):
        benchmark(["paper"], seeds=[0], orbits=0.5)
    assert main(["benchmark", "--orbits", "1"]) == 2
    pytest.importorskip("stable_baselines3")
    with pytest.raises(ValueError, match="unknown shipped agent"):
        benchmark(["paper"], seeds=[0], orbits=0.001, agent_names=["nope"], workers=1, transient_orbits=0.0)


def test_benchmark_train_retrains_from_the_shipped_manifest(tmp_path):
    pytest.importorskip("stable_baselines3")
    from agents.policy import pretrained_names

    names = pretrained_names()
    if not names:
        pytest.skip("no agent shipped")
    rows = benchmark(["paper"], seeds=[0], orbits=0.002, agent_names=names[:1], workers=1, record_every=0,
                     transient_orbits=0.0, train_timesteps=1, train_dir=str(tmp_path))
    assert rows[4]["controller"].startswith(f"{names[0]} (retrained")
    manifest = json.loads((tmp_path / names[0] / "run.json").read_text())
    assert manifest["status"] == "finished" and manifest["args"]["timesteps"] == 1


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
