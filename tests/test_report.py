"""The benchmark's report: the below-floor mark (table, JSON, best learned
row) and the benchmark figure."""

import json

import pytest

from baselines.limits import yaw_blind_floor
from baselines.registry import make_controller
from sat_attitude_bench.report import (BELOW_FLOOR, BELOW_FLOOR_MARK, best_learned_row, json_rows,
                                       mark_below_floor, markdown_table, summary_table, to_json,
                                       yaw_blind_floor_rad)
from sat_attitude_env.evaluation import evaluate, summarize
from sat_attitude_env.scenarios import get_scenario

DAY = get_scenario("paper").config().episode_orbits


def _row(controller, yaw, worst=None, scenario="paper", orbits=DAY, terminated=0, sees_yaw=False, stage=None):
    worst = yaw if worst is None else worst
    axes = {"yaw": yaw, "roll": worst, "pitch": worst / 2}
    return {"controller": controller, "scenario": scenario, "seeds": 5, "orbits": orbits, "stage": stage,
            "sees_yaw": sees_yaw, "max_abs_rad": axes, "max_abs_rad_std": dict.fromkeys(axes, 0.0),
            "rms_rad": axes, "rms_rad_std": dict.fromkeys(axes, 0.0), "yaw_estimate_rms_deg": None,
            "yaw_estimate_rms_deg_std": None, "yaw_estimate_skill": None, "yaw_estimate_skill_std": None,
            "yaw_estimate_settled": None, "wheel_effort": 1.0, "wheel_effort_std": 0.0, "coil_effort": 1.0,
            "coil_effort_std": 0.0, "return": -1.0, "return_std": 0.0, "terminated": terminated,
            "worst_axis_max_rad": worst, "worst_axis_max_rad_std": worst / 10}


def test_floors_are_the_limits_modules_where_one_disturbance_is_flown():
    assert yaw_blind_floor_rad("paper") == yaw_blind_floor(get_scenario("paper").config())["yaw"]
    assert 3.5e-3 < yaw_blind_floor_rad("robust") < 3 * yaw_blind_floor_rad("paper")  # x3, inertia drawn
    for name in ("generalization", "yaw_observable", "igrf", "maneuver", "quiet"):
        assert yaw_blind_floor_rad(name) is None, name


@pytest.fixture(scope="module")
def lqg_row():
    # One day, as the benchmark flies it (the floor is a periodic steady
    # state: a shorter episode's max says nothing about it).
    cfg = get_scenario("paper").nominal
    rows = evaluate(make_controller("lqg", cfg), "paper", seeds=[0])
    return summarize(rows, stage=None, sees_yaw=False)


def test_the_below_floor_mark_is_set_on_a_memorising_row_and_not_on_the_lqgs(lqg_row, tmp_path):
    floor = yaw_blind_floor_rad("paper")
    memorised = _row("memoriser", 0.5 * floor, worst=0.9 * floor)
    honest = _row("honest agent", 1.2 * floor, worst=1.5 * floor)
    rows = [lqg_row, memorised, honest]
    marked = {r["controller"]: r for r in mark_below_floor(rows)}
    assert marked["memoriser"]["below_yaw_blind_floor"] == BELOW_FLOOR
    assert marked[lqg_row["controller"]]["below_yaw_blind_floor"] is False
    assert lqg_row["max_abs_rad"]["yaw"] > floor
    assert marked["honest agent"]["below_yaw_blind_floor"] is False
    assert all(r["yaw_blind_floor_rad"] == floor for r in marked.values())
    # The JSON carries the mark and the floor.
    to_json(json_rows(rows), tmp_path / "rows.json")
    saved = {r["controller"]: r for r in json.loads((tmp_path / "rows.json").read_text())}
    assert saved["memoriser"]["below_yaw_blind_floor"] == BELOW_FLOOR
    assert saved[lqg_row["controller"]]["below_yaw_blind_floor"] is False
    # The table marks the max yaw and explains it; the best learned row is
    # the honest agent, not the memoriser (better on the worst axis).
    table = markdown_table(rows)
    line = next(x for x in table.splitlines() if x.startswith("| memoriser"))
    assert BELOW_FLOOR_MARK in line.split("|")[3]
    assert BELOW_FLOOR_MARK not in next(x for x in table.splitlines() if x.startswith("| LQGBaseline"))
    assert BELOW_FLOOR in table and "Best learned row (no termination, not below the floor): honest agent" in table
    assert best_learned_row(rows, "paper")["controller"] == "honest agent"


def test_no_mark_without_a_floor_for_a_yaw_sensor_or_a_short_episode():
    floor = yaw_blind_floor_rad("paper")
    rows = mark_below_floor([_row("a", 0.1 * floor, scenario="generalization"),
                             _row("b", 0.1 * floor, sees_yaw=True),
                             _row("c", 0.1 * floor, orbits=0.5)])
    assert [r["below_yaw_blind_floor"] for r in rows] == [None, None, None]
    assert "Yaw-blind floor" not in markdown_table(rows[:1]) and BELOW_FLOOR not in markdown_table(rows)


def test_benchmark_figure_small_multiples(monkeypatch, tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    from matplotlib.colors import to_rgba

    from sat_attitude_bench import figures

    kept = []
    monkeypatch.setattr(plt, "close", kept.append)
    floor = yaw_blind_floor_rad("paper")
    scenarios = ("paper", "robust", "generalization")
    labels = ["stage 2: PaperBaseline", "LQGBaseline"] + [f"agent {i}" for i in range(12)]
    rows = [_row(c, floor * (1 + i) / 4, scenario=s, stage=2 if i == 0 else None)
            for s in scenarios for i, c in enumerate(labels)]
    figures.save_benchmark_figure(rows, str(tmp_path / "b.png"))
    assert (tmp_path / "b.png").stat().st_size > 10_000
    fig = kept[0]
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title().split(":")[0] for ax in panels] == list(scenarios)
    assert all(ax.get_xscale() == "log" for ax in panels)
    # The floor: a dashed vertical line at the floor where it is known.
    def dashed(ax):
        return [line.get_xdata()[0] for line in ax.get_lines() if line.get_linestyle() == "--"]

    assert dashed(panels[0]) == [floor] and dashed(panels[1]) == [yaw_blind_floor_rad("robust")]
    assert dashed(panels[2]) == []
    # One (colour, marker) per controller, the same in every panel; learned open.
    styles = []
    for ax in panels:
        points = [line for line in ax.get_lines() if line.get_marker() in figures._MARKERS]
        styles.append([(to_rgba(p.get_color()), p.get_marker(), to_rgba(p.get_markerfacecolor())) for p in points])
    assert styles[0] == styles[1] == styles[2] and len(styles[0]) == len(labels)
    assert len({(c, m) for c, m, _ in styles[0]}) == len(labels)
    white = to_rgba("white")
    assert [face == white for _, _, face in styles[0]] == [False, False] + [True] * 12
    # Below-floor rows are marked in the figure.
    texts = [t.get_text() for t in panels[0].texts]
    assert texts.count(BELOW_FLOOR_MARK) == 3  # the rows at 1/4, 2/4 and 3/4 of the floor


def test_summary_table_is_relative_to_stage_2_and_marks_rows():
    rows = [_row("stage 2: PaperBaseline", 1.5e-3, 2e-3, stage=2),
            _row("memoriser", 6e-4, 1e-3),
            _row("crasher", 0.35, 0.35, terminated=2),
            _row("stage 2: PaperBaseline", 2e-3, 4e-3, scenario="generalization", stage=2),
            _row("tracker", 1e-3, 1.5e-3, scenario="maneuver")]
    rows[-1]["worst_axis_max_dwell_rad"] = 1.2e-3
    lines = summary_table(rows).splitlines()
    assert lines[0] == "| controller | `paper` | `generalization` | `maneuver` |"
    assert lines[2] == "| stage 2: PaperBaseline | 1.00x | 1.00x | – |"
    assert lines[3] == f"| memoriser | 0.50x {BELOW_FLOOR_MARK} | – | – |"
    assert lines[4] == "| crasher | 175.00x (2/5 †) | – | – |"
    assert lines[5] == "| tracker | – | – | 0.0012 |"
    assert lines[6] == "| stage 2's max yaw (rad) | 0.0015 | 0.002 | – |"
    assert lines[7] == f"| yaw-blind floor, max yaw (rad) | {yaw_blind_floor_rad('paper'):.4g} | – | – |"
