"""The one table builder for every command's results, and JSON output.

Rows are :func:`sat_attitude_env.evaluation.summarize` dictionaries
(optionally with ``sees_yaw``, ``stage`` and extra columns).  One Markdown
table per scenario, mean ± standard deviation over seeds.

On a scenario whose yaw-blind floor is known (:func:`yaw_blind_floor_rad`),
a row whose max yaw is below it is marked (:func:`mark_below_floor`): no
linear controller that treats the coils as actuators only can guarantee
that without a yaw sensor, so the row relies on the one disturbance of the
scenario (memorised against the orbit phase) or on the exact field model
(the coils used as a yaw sensor, docs/physics.md §8).  Such a row is not
reported as the best learned row.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
from typing import Optional, Sequence

from baselines.limits import bias_floor, yaw_blind_floor
from baselines.registry import CONTROLLERS
from sat_attitude_env.scenarios import SCENARIOS

__all__ = ["BELOW_FLOOR", "BELOW_FLOOR_MARK", "best_learned_row", "fault_text", "is_learned", "json_rows",
           "mark_below_floor", "markdown_table", "summary_table", "to_json", "yaw_blind_floor_rad"]

#: What a row below the yaw-blind floor relies on (the table's footnote and
#: the JSON's ``below_yaw_blind_floor`` explanation).
BELOW_FLOOR = "relies on one disturbance (memorised) or on the exact field model"
BELOW_FLOOR_MARK = "‡"

_AXES = ("yaw", "roll", "pitch")
#: The row the ratio column divides by: the paper's method.
_REFERENCE_STAGE = 2


def _pm(mean, std, fmt="{:.3g}") -> str:
    if mean is None:
        return "-"
    return f"{fmt.format(mean)} ± {fmt.format(std)}"


def _settle(row) -> str:
    settled = row.get("yaw_estimate_settled")
    if settled is None:
        return "-"
    if settled == 0:
        return "never"
    text = _pm(row["yaw_estimate_settle_time_s"], row["yaw_estimate_settle_time_s_std"], "{:.0f}")
    return text if settled == row["seeds"] else f"{text} ({row['seeds'] - settled}/{row['seeds']} never)"


@functools.lru_cache(maxsize=None)
def yaw_blind_floor_rad(scenario: str) -> Optional[float]:
    """The max-yaw floor (rad) of ``scenario``
    (:func:`baselines.limits.yaw_blind_floor`), or None where no single
    floor is known.

    Known: Earth pointing in the configured non-tilted dipole (the field
    the limits model and the controllers use), with the disturbance on and
    the same in every episode up to a fixed scale.  Where the scenario
    draws the inertia or the bias, the least floor over the corners of the
    drawn box that are valid satellites (so that a marked row is below
    the floor of every satellite it flew).  Outages, a failed wheel and a
    command delay leave it a floor (they take information or authority
    away).  None: another task, another field, a disturbance drawn per
    episode (``generalization``), sensor biases or a residual dipole (the
    floor then depends on each episode's draw: docs/limits.md), or no
    disturbance."""
    sc = SCENARIOS.get(scenario)
    if sc is None or sc.env_id is not None:
        return None
    cfg = sc.config()
    dr = cfg.randomization
    if not cfg.disturbance or cfg.magnetic_field != "dipole":
        return None
    if (any(cfg.earth_sensor_bias + cfg.tachometer_bias + cfg.tachometer_scale_error + cfg.residual_dipole)
            or (dr is not None and dr.draws_faults)):
        return None
    if dr is not None and (dr.disturbance_coefficients > 0 or dr.field_tilt_deg is not None
                           or dr.disturbance_scale[0] != dr.disturbance_scale[1]):
        return None
    scale = cfg.disturbance_scale * (1.0 if dr is None else dr.disturbance_scale[0])
    inertia_spread = 0.0 if dr is None else dr.inertia
    bias_spread = 0.0 if dr is None else dr.bias_momentum
    floors = []
    for corner in itertools.product(*[(-1.0, 1.0) if inertia_spread else (0.0,)] * 3,
                                    (-1.0, 1.0) if bias_spread else (0.0,)):
        inertia = tuple(x * (1.0 + inertia_spread * c) for x, c in zip(cfg.inertia, corner[:3]))
        try:
            one = dataclasses.replace(cfg, randomization=None, disturbance_scale=scale, inertia=inertia,
                                      bias_momentum=cfg.bias_momentum * (1.0 + bias_spread * corner[3]))
        except ValueError:  # no satellite (e.g. moments that break the triangle inequality)
            continue
        floors.append(yaw_blind_floor(one)["yaw"])
    floor = min(floors)
    return floor if floor > 0 else None


def mark_below_floor(rows: Sequence[dict]) -> list:
    """``rows`` (copies) with ``yaw_blind_floor_rad`` (the scenario's
    :func:`yaw_blind_floor_rad`, or None) and ``below_yaw_blind_floor``:
    :data:`BELOW_FLOOR` when the row's max yaw (mean over seeds) is below
    the floor, else False; None where there is no floor, for a row that
    measures yaw (``sees_yaw``: the floor is for yaw-blind controllers), or
    when the episodes were shorter than the scenario's (a max over part of
    the periodic motion says nothing about the floor)."""
    out = []
    for r in rows:
        floor = yaw_blind_floor_rad(r["scenario"])
        sc = SCENARIOS.get(r["scenario"])
        below = None
        if floor is not None and not r.get("sees_yaw") and r["orbits"] >= sc.config().episode_orbits - 1e-6:
            below = BELOW_FLOOR if r["max_abs_rad"]["yaw"] < floor else False
        out.append(dict(r, yaw_blind_floor_rad=floor, below_yaw_blind_floor=below))
    return out


_WHEELS = ("yaw", "roll", "pitch")


def fault_text(faults: dict) -> str:
    """One seed's drawn faults (a ``faults`` entry of a summary row) in
    words, degrees for angles: what failed and when."""
    parts = []
    failure = faults.get("wheel_failure")
    if failure is not None:
        wheel = failure["wheel"]
        text = f"wheel {wheel} ({_WHEELS[wheel]}) fails at {failure['time']:.0f} s"
        if "stuck_until" in failure:
            text += f", stuck until {failure['stuck_until']:.0f} s"
        parts.append(text)
    outages = faults.get("earth_sensor_outages")
    if outages is not None:
        parts.append(f"{len(outages)} earth-sensor outage{'s' if len(outages) != 1 else ''} ("
                     + ", ".join(f"{a:.0f}-{b:.0f} s" for a, b in outages) + ")")
    bias = faults.get("earth_sensor_bias")
    if bias is not None:
        parts.append("earth-sensor bias roll {:+.3f}, pitch {:+.3f} deg".format(*(math.degrees(b) for b in bias)))
    for key, label, fmt in (("tachometer_bias", "tachometer bias (N m s)", "{:+.3f}"),
                            ("tachometer_scale_error", "tachometer scale error (%)", "{:+.2f}"),
                            ("residual_dipole", "residual dipole (A m²)", "{:+.2f}")):
        values = faults.get(key)
        if values is not None:
            scale = 100.0 if key == "tachometer_scale_error" else 1.0
            parts.append(f"{label} " + ", ".join(fmt.format(v * scale) for v in values))
    return f"seed {faults['seed']}: " + ("; ".join(parts) if parts else "none")


def _bias_floor_text(sc, faults: dict) -> str:
    """``"; its floor ..."``: the yaw-blind floor with one seed's drawn
    sensor biases (:func:`baselines.limits.bias_floor`), or nothing for a
    seed without biases or a scenario the floor does not model."""
    keys = ("earth_sensor_bias", "tachometer_bias", "tachometer_scale_error")
    if sc is None or sc.env_id is not None or not any(k in faults for k in keys) or "residual_dipole" in faults:
        return ""
    floor = bias_floor(sc.nominal, earth_sensor_bias=faults.get("earth_sensor_bias", (0.0, 0.0)),
                       tachometer_bias=faults.get("tachometer_bias", (0.0, 0.0, 0.0)),
                       tachometer_scale_error=faults.get("tachometer_scale_error", (0.0, 0.0, 0.0)))
    return f"; yaw-blind floor with these biases: worst axis {max(floor.values()):.4g} rad"


def is_learned(row: dict) -> bool:
    """Whether ``row`` is a learned agent's: its label is no registered
    controller's row label."""
    return row["controller"] not in {spec.row_label for spec in CONTROLLERS.values()}


def best_learned_row(rows: Sequence[dict], scenario: str) -> Optional[dict]:
    """The learned row (:func:`is_learned`) of ``scenario`` with the least
    worst-axis max among those with no terminated episode and not below
    the yaw-blind floor (:func:`mark_below_floor`); None if there is none."""
    candidates = [r for r in mark_below_floor(rows) if r["scenario"] == scenario and is_learned(r)
                  and not r["terminated"] and not r["below_yaw_blind_floor"]]
    return min(candidates, key=lambda r: r["worst_axis_max_rad"], default=None)


def markdown_table(rows: Sequence[dict], extra_columns: Sequence[tuple] = (),
                   note: Optional[str] = None) -> str:
    """One Markdown table per scenario of ``rows``.

    Args:
        rows: summaries (:func:`~sat_attitude_env.evaluation.summarize`).
        extra_columns: ``(header, key)`` pairs appended to every row.
        note: a sentence added under every table.

    A ``worst axis / stage 2`` column appears when the scenario has a stage-2
    row; a yaw-estimate settling column on scenarios that report it.
    Terminated episodes are marked: they score ``attitude_limit`` from the
    termination to the end of the window.  Where the scenario's yaw-blind
    floor is known, a max yaw below it is marked (:func:`mark_below_floor`)
    and the best learned row that is neither terminated nor marked is named.
    """
    out = []
    rows = mark_below_floor(rows)
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        group = [r for r in rows if r["scenario"] == scenario]
        sc = SCENARIOS.get(scenario)
        reference = next((r for r in group if r.get("stage") == _REFERENCE_STAGE), None)
        settling = sc is not None and sc.yaw_settling
        phases = "worst_axis_max_dwell_rad" in group[0]
        head = ["controller", "sees yaw", "max yaw", "max roll", "max pitch", "rms yaw", "rms roll",
                "rms pitch"]
        if phases:
            head += ["worst axis, dwells", "worst axis, slews"]
        head += ["yaw est. rms (deg)", "yaw est. skill"]
        if settling:
            head.append("yaw est. < 0.1 deg after (s)")
        head += ["wheel effort (N m s)", "coil effort (A m² s)", "return", "terminated", "worst axis"]
        if reference is not None:
            head.append("worst axis / stage 2")
        head += [h for h, _ in extra_columns]
        title = f"### Scenario `{scenario}`: {sc.description if sc else scenario}"
        if sc is not None and abs(group[0]["orbits"] - sc.config().episode_orbits) > 1e-6:
            title += f" (this run: {group[0]['orbits']:.2f} orbits)"
        out.append(title + "\n")
        out.append("| " + " | ".join(head) + " |")
        out.append("|" + "---|" * len(head))
        any_terminated = False
        for r in group:
            m, ms, q, qs = r["max_abs_rad"], r["max_abs_rad_std"], r["rms_rad"], r["rms_rad_std"]
            sees = r.get("sees_yaw")
            cells = [r["controller"], "-" if sees is None else ("yes" if sees else "no")]
            cells += [_pm(m[a], ms[a]) for a in _AXES] + [_pm(q[a], qs[a]) for a in _AXES]
            if r["below_yaw_blind_floor"]:
                cells[2] += " " + BELOW_FLOOR_MARK
            if phases:
                cells += [f"{r['worst_axis_max_dwell_rad']:.3g}", f"{r['worst_axis_max_slew_rad']:.3g}"]
            cells += [_pm(r["yaw_estimate_rms_deg"], r["yaw_estimate_rms_deg_std"]),
                      _pm(r["yaw_estimate_skill"], r["yaw_estimate_skill_std"], "{:.2f}")]
            if settling:
                cells.append(_settle(r))
            terminated = f"{r['terminated']}/{r['seeds']}"
            if r["terminated"]:
                terminated += " †"
                any_terminated = True
            cells += [_pm(r["wheel_effort"], r["wheel_effort_std"]),
                      _pm(r["coil_effort"], r["coil_effort_std"]),
                      _pm(r["return"], r["return_std"], "{:.0f}"), terminated,
                      _pm(r["worst_axis_max_rad"], r["worst_axis_max_rad_std"])]
            if reference is not None:
                ref = reference["worst_axis_max_rad"]
                cells.append(f"{r['worst_axis_max_rad'] / ref:.2f}x" if ref > 0 else "-")
            cells += [str(r.get(key, "-")) for _, key in extra_columns]
            out.append("| " + " | ".join(cells) + " |")
        first = group[0]
        text = (f"\nAngles in rad, mean ± std over {first['seeds']} seeds of each episode's max and RMS after "
                f"the transient window; {first['orbits']:.2f} orbits per episode; efforts over the steps flown.  "
                "Yaw-estimate skill: 1 - RMS(error) / RMS(true yaw); an estimate of constant zero scores 0.")
        if phases:
            text += ("  The angles are the tracking error (body against the desired frame); 'worst axis, "
                     "dwells / slews': the mean over seeds of the largest per-axis max during the plan's "
                     "dwells / slews.")
        text += "  'worst axis': the mean ± std over seeds of the largest per-axis max."
        if reference is not None:
            text += "  'worst axis / stage 2': that mean relative to the paper's method."
        if any_terminated:
            text += ("  † terminated episodes: from the termination to the end of the window every angle "
                     "counts as the attitude limit.")
        floor = first["yaw_blind_floor_rad"]
        if floor is not None:
            text += (f"  Yaw-blind floor of this scenario: max yaw {floor:.4g} rad (`sat-attitude limits`); no "
                     "linear controller without a yaw sensor that uses its coils only as actuators can "
                     "guarantee less.")
            if any(r["below_yaw_blind_floor"] for r in group):
                text += f"  {BELOW_FLOOR_MARK} below the floor: {BELOW_FLOOR}."
            best = best_learned_row(group, scenario)
            if any(is_learned(r) for r in group):
                text += ("  Best learned row (no termination, not below the floor): "
                         + (f"{best['controller']}, worst-axis max {best['worst_axis_max_rad']:.3g} rad."
                            if best is not None else "none."))
        if note:
            text += "  " + note
        if first.get("faults"):
            text += ("\n\nFaults as drawn (the same for every row: they come from the seed):\n\n"
                     + "\n".join(f"* {fault_text(f)}{_bias_floor_text(sc, f)}" for f in first["faults"]))
        out.append(text + "\n")
    return "\n".join(out)


def summary_table(rows: Sequence[dict]) -> str:
    """The compact table: one line per controller, one column per scenario.

    A cell is the worst-axis max (mean over seeds) relative to the paper's
    method (stage 2) where the scenario has that row, else in rad (the
    maneuver task: the tracking error during the holds); ``(k/n †)`` marks
    terminated episodes and ``‡`` a max yaw below the yaw-blind floor.  Two
    last lines give stage 2's max yaw and the floor, rad."""
    rows = mark_below_floor(rows)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    cell = {(r["controller"], r["scenario"]): r for r in rows}
    reference = {s: next((r for r in rows if r["scenario"] == s and r.get("stage") == _REFERENCE_STAGE), None)
                 for s in scenarios}
    out = ["| controller | " + " | ".join(f"`{s}`" for s in scenarios) + " |",
           "|---|" + "---:|" * len(scenarios)]
    for c in controllers:
        cells = []
        for s in scenarios:
            r = cell.get((c, s))
            if r is None:
                cells.append("–")
                continue
            ref = reference[s]
            if ref is not None and ref["worst_axis_max_rad"] > 0:
                text = f"{r['worst_axis_max_rad'] / ref['worst_axis_max_rad']:.2f}x"
            else:
                text = f"{r.get('worst_axis_max_dwell_rad', r['worst_axis_max_rad']):.3g}"
            if r["below_yaw_blind_floor"]:
                text += " " + BELOW_FLOOR_MARK
            if r["terminated"]:
                text += f" ({r['terminated']}/{r['seeds']} †)"
            cells.append(text)
        out.append(f"| {c} | " + " | ".join(cells) + " |")
    out.append("| stage 2's max yaw (rad) | " + " | ".join(
        "–" if reference[s] is None else f"{reference[s]['max_abs_rad']['yaw']:.3g}" for s in scenarios) + " |")
    floors = {s: next((r["yaw_blind_floor_rad"] for r in rows if r["scenario"] == s), None) for s in scenarios}
    out.append("| yaw-blind floor, max yaw (rad) | " + " | ".join(
        "–" if floors[s] is None else f"{floors[s]:.4g}" for s in scenarios) + " |")
    return "\n".join(out) + "\n"


def json_rows(rows: Sequence[dict]) -> list:
    """``rows`` without their traces (arrays), with the below-floor mark
    (:func:`mark_below_floor`)."""
    return [{k: v for k, v in r.items() if k != "trace"} for r in mark_below_floor(rows)]


def to_json(obj, path=None) -> str:
    """``obj`` as indented JSON text, also written to ``path`` if given."""
    text = json.dumps(obj, indent=2)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    return text
