"""The one table builder for every command's results, and JSON output.

Rows are :func:`sat_attitude_env.evaluation.summarize` dictionaries
(optionally with ``sees_yaw``, ``stage`` and extra columns).  One Markdown
table per scenario, mean ± standard deviation over seeds.
"""

from __future__ import annotations

import json
from typing import Optional, Sequence

from sat_attitude_env.scenarios import SCENARIOS

__all__ = ["markdown_table", "to_json", "json_rows"]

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
    termination to the end of the window.
    """
    out = []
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
        head += ["wheel effort (N m s)", "coil effort (A m² s)", "return", "terminated"]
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
                      _pm(r["return"], r["return_std"], "{:.0f}"), terminated]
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
        if reference is not None:
            text += ("  'worst axis / stage 2': the mean over seeds of the largest per-axis max, relative to "
                     "the paper's method.")
        if any_terminated:
            text += ("  † terminated episodes: from the termination to the end of the window every angle "
                     "counts as the attitude limit.")
        if note:
            text += "  " + note
        out.append(text + "\n")
    return "\n".join(out)


def json_rows(rows: Sequence[dict]) -> list:
    """``rows`` without their traces (arrays)."""
    return [{k: v for k, v in r.items() if k != "trace"} for r in rows]


def to_json(obj, path=None) -> str:
    """``obj`` as indented JSON text, also written to ``path`` if given."""
    text = json.dumps(obj, indent=2)
    if path:
        with open(path, "w") as f:
            f.write(text + "\n")
    return text
