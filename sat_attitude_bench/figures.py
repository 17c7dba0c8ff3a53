"""PNG figures of the benchmark and the paper reproduction (the ``plot``
extra: matplotlib, imported only here and only when a figure is asked for)."""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from .report import BELOW_FLOOR, is_learned, mark_below_floor

__all__ = ["controller_styles", "require_matplotlib", "save_benchmark_figure", "save_maneuver_figure",
           "save_stage_figures"]

_AXES = ("yaw", "roll", "pitch")
#: Below this |angle| (rad) the log-scale history figure clips (noise floor).
_FLOOR = 1e-7
#: The history figure draws the running max of |angle| over this window (s):
#: the envelope, without the zero crossings that a log scale turns into spikes.
_ENVELOPE_S = 600.0


def _envelope(t, x):
    """Running max of ``|x|`` over the trailing :data:`_ENVELOPE_S` of ``t``."""
    width = 1 if len(t) < 2 else max(1, int(round(_ENVELOPE_S / (t[1] - t[0]))))
    padded = np.concatenate([np.full(width - 1, 0.0), np.abs(x)])
    return np.lib.stride_tricks.sliding_window_view(padded, width).max(axis=1)


def require_matplotlib():
    """``matplotlib.pyplot`` with the file-only Agg backend; ``ImportError``
    naming the extra when matplotlib is missing.  Commands call it before a
    run, so a missing extra does not fail after the run."""
    try:
        import matplotlib
    except ImportError:
        raise ImportError('figures need matplotlib: pip install "sat-attitude-env[plot]"') from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: Marker shapes cycled against the ten colours: 7 and 10 are coprime, so
#: the first 70 controllers each get their own (colour, marker) pair.
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def controller_styles(labels: Sequence[str]) -> dict:
    """``label -> (colour, marker)``, distinct for the first 70 labels and
    the same in every panel."""
    from matplotlib import colormaps

    colours = colormaps["tab10"].colors
    return {c: (colours[i % len(colours)], _MARKERS[i % len(_MARKERS)]) for i, c in enumerate(labels)}


def save_benchmark_figure(rows: Sequence[dict], path: str) -> None:
    """The benchmark at a glance: one panel per scenario, one line per
    row, its worst-axis max (mean over seeds, bar: ± std) on a log scale.
    Each controller keeps its colour and marker in every panel; classical
    controllers are filled and listed first, learned agents open and
    below; the scenario's yaw-blind floor is a dashed line where it is
    known; a row whose max yaw is below it is marked ‡, a row with
    terminated episodes †."""
    plt = require_matplotlib()
    rows = mark_below_floor(rows)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    labels = sorted(dict.fromkeys(r["controller"] for r in rows), key=lambda c: not _classical(rows, c))
    styles = controller_styles(labels)
    columns = min(3, len(scenarios))
    panels = len(scenarios) + 1  # one slot for the key
    lines = max(sum(r["scenario"] == s for r in rows) for s in scenarios)
    grid_rows = -(-panels // columns)
    fig, axes = plt.subplots(grid_rows, columns, figsize=(5.6 * columns, (0.26 * lines + 1.4) * grid_rows),
                             squeeze=False)
    axes = axes.ravel()
    for ax, scenario in zip(axes, scenarios):
        group = sorted((r for r in rows if r["scenario"] == scenario),
                       key=lambda r: labels.index(r["controller"]))
        y = np.arange(len(group))[::-1]
        for yi, r in zip(y, group):
            colour, marker = styles[r["controller"]]
            learned = is_learned(r)
            ax.errorbar(r["worst_axis_max_rad"], yi, xerr=_std_bar(r), fmt=marker, ms=7, color=colour,
                        mfc="white" if learned else colour, mec=colour, mew=1.6, elinewidth=1.0, capsize=2)
            flags = ("‡" if r["below_yaw_blind_floor"] else "") + (f" {r['terminated']}/{r['seeds']}†"
                                                                      if r["terminated"] else "")
            if flags:  # right of the error bar
                right = r["worst_axis_max_rad"] + (r.get("worst_axis_max_rad_std") or 0.0)
                ax.annotate(flags.strip(), (right, yi), xytext=(6, -3), textcoords="offset points", fontsize=9)
        split = sum(not is_learned(r) for r in group)
        if 0 < split < len(group):
            ax.axhline(y[split - 1] - 0.5, color="grey", lw=0.6)
        floor = group[0]["yaw_blind_floor_rad"]
        if floor is not None:
            ax.axvline(floor, color="black", ls="--", lw=1.0, zorder=0)
        ax.set_yticks(y, [r["controller"] for r in group], fontsize=8)
        ax.set_ylim(-0.7, len(group) - 0.3)
        ax.set_xscale("log")
        ax.margins(x=0.12)  # room for the flags right of the last bar
        ax.grid(alpha=0.3, which="both", axis="x")
        what = "tracking error" if _is_tracking(group) else "angle"
        ax.set_xlabel(f"worst-axis max |{what}| (rad)", fontsize=9)
        ax.set_title(f"{scenario}: {group[0]['seeds']} seeds × {group[0]['orbits']:.3g} orbits", fontsize=10)
    key = axes[len(scenarios)]
    key.axis("off")
    handles = [plt.Line2D([], [], ls="", marker=styles[c][1], ms=7, color=styles[c][0], mew=1.6,
                          mfc="white" if not _classical(rows, c) else styles[c][0]) for c in labels]
    handles.append(plt.Line2D([], [], color="black", ls="--", lw=1.0))
    key.legend(handles, labels + ["yaw-blind floor"], loc="upper left", fontsize=8, frameon=False,
               ncol=1 + (len(labels) > 14), title="filled: classical controllers, open: learned agents",
               title_fontsize=8)
    key.text(0.0, 0.0, f"Mean over seeds of each episode's largest per-axis max after the transient;\n"
                       f"bar: ± std over seeds.  Dashed: the yaw-blind floor (max yaw; it bounds\n"
                       f"the worst axis too).  ‡: max yaw below it: {BELOW_FLOOR}.\n"
                       f"†: terminated episodes (they score the attitude limit to the end).",
             transform=key.transAxes, fontsize=8, va="bottom")
    for ax in axes[len(scenarios) + 1:]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


def _classical(rows, label) -> bool:
    return not is_learned(next(r for r in rows if r["controller"] == label))


def _std_bar(row):
    """The ± std error bar, cut at the log axis' edge (a bar past zero has no end)."""
    mean = row["worst_axis_max_rad"]
    std = row.get("worst_axis_max_rad_std")
    if not std:
        return None
    return [[min(std, 0.9 * mean)], [std]]


def _is_tracking(group) -> bool:
    return "worst_axis_max_dwell_rad" in group[0]


def save_stage_figures(traces: dict, directory: str, nominal_bias: float) -> list:
    """PNGs analogous to the paper's Figs. 4-7, one per stage (``traces``:
    stage -> the evaluator's trace of seed 0); ``nominal_bias`` (N m s) is
    subtracted from h3.  Returns the paths written."""
    plt = require_matplotlib()
    os.makedirs(directory, exist_ok=True)
    paths = []
    for stage, tr in sorted(traces.items()):
        if tr is None or len(tr["time"]) == 0:
            continue
        t = tr["time"] / 3600.0
        att = tr["attitude"]
        fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
        for i, label in enumerate(("yaw ψ1", "roll ψ2", "pitch ψ3")):
            axes[0].plot(t, att[:, i], lw=0.8, label=label)
        axes[0].set_ylabel("true angle (rad)")
        axes[1].plot(t, att[:, 0], lw=0.8, label="true yaw")
        if np.isfinite(tr["yaw_estimate"]).any():
            axes[1].plot(t, tr["yaw_estimate"], lw=0.8, label="estimated yaw")
        axes[1].set_ylabel("yaw (rad)")
        h = tr["wheel_momentum"]
        for i in range(2):
            axes[2].plot(t, h[:, i], lw=0.8, label=f"h{i + 1}")
        axes[2].plot(t, h[:, 2] - nominal_bias, lw=0.8, label=f"h3 - {nominal_bias:g}")
        axes[2].set_ylabel("wheel momentum (N m s)")
        for ax in axes[:3]:
            ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
        axes[3].plot(t, tr["dipole"][:, 1], lw=0.8)
        axes[3].set_ylabel("coil dipole m2 (A m²)")
        axes[3].set_xlabel("time (h)")
        fig.suptitle(f"Stage {stage} (paper Fig. {stage + 3} analogue), seed 0")
        fig.tight_layout()
        path = os.path.join(directory, f"stage{stage}.png")
        fig.savefig(path, dpi=90, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths


def save_maneuver_figure(rows: Sequence[dict], path: str, scenario: str = "maneuver") -> bool:
    """Desired against true yaw, roll and pitch (deg) of seed 0's plan on
    ``scenario`` for every row that flew it, and each row's tracking error
    (rad, log scale, running max over 600 s).  Returns False (and writes
    nothing) when no row has a maneuver trace."""
    group = [r for r in rows if r["scenario"] == scenario and r.get("trace") is not None
             and "desired_attitude" in r["trace"] and len(r["trace"]["time"])]
    if not group:
        return False
    plt = require_matplotlib()
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    colours = {r["controller"]: plt.cm.tab10(i % 10) for i, r in enumerate(group)}
    first = group[0]["trace"]
    t0 = first["time"] / 3600.0
    for i, axis in enumerate(_AXES):
        axes[i].plot(t0, np.degrees(first["desired_attitude"][:, i]), color="black", lw=2.0, alpha=0.4,
                     label="desired")
        for r in group:
            tr = r["trace"]
            axes[i].plot(tr["time"] / 3600.0, np.degrees(tr["attitude"][:, i]), lw=0.7,
                         color=colours[r["controller"]], label=r["controller"])
        axes[i].set_ylabel(f"{axis} (deg)")
        axes[i].grid(alpha=0.3)
    for r in group:
        tr = r["trace"]
        worst = np.abs(tr["tracking_error"]).max(axis=1)
        axes[3].semilogy(tr["time"] / 3600.0, np.maximum(_envelope(tr["time"], worst), _FLOOR), lw=0.7,
                         color=colours[r["controller"]])
    axes[3].set_ylabel(f"worst-axis |tracking error| (rad), {_ENVELOPE_S:.0f} s max")
    axes[3].grid(alpha=0.3, which="both")
    axes[3].set_xlabel("time (h)")
    axes[0].legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
    axes[0].set_title(f"scenario {scenario}, seed 0: desired and true attitude relative to the orbit frame")
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return True
