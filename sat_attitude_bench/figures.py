"""PNG figures of the benchmark and the paper reproduction (the ``plot``
extra: matplotlib, imported only here and only when a figure is asked for)."""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

__all__ = ["require_matplotlib", "save_history_figure", "save_maneuver_figure", "save_stage_figures"]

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


def _tracking(rows, scenario) -> bool:
    return any(r["scenario"] == scenario and r.get("trace") is not None and "tracking_error" in r["trace"]
               for r in rows)


def save_history_figure(rows: Sequence[dict], path: str) -> None:
    """Each controller's true |yaw|, |roll|, |pitch| (on the maneuver task:
    its tracking error) (seed 0; running max over 600 s) on a log scale, one column per scenario, legend outside the
    axes: controllers a decade apart stay apart (a linear scale sized for
    the worst row flattens every good controller into one line)."""
    plt = require_matplotlib()
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    fig, axes = plt.subplots(3, len(scenarios), figsize=(6 * len(scenarios) + 3, 9), sharex="col",
                             sharey="row", squeeze=False)
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    colours = {c: plt.cm.tab10(i % 10) for i, c in enumerate(labels)}
    for j, scenario in enumerate(scenarios):
        for r in (r for r in rows if r["scenario"] == scenario):
            tr = r.get("trace")
            if tr is None or len(tr["time"]) == 0:
                continue
            for i in range(3):
                envelope = _envelope(tr["time"], tr.get("tracking_error", tr["attitude"])[:, i])
                axes[i, j].semilogy(tr["time"] / 3600.0, np.maximum(envelope, _FLOOR),
                                    lw=0.6, color=colours[r["controller"]], label=r["controller"])
        for i, axis in enumerate(_AXES):
            what = "tracking error" if _tracking(rows, scenario) else "true"
            axes[i, j].set_ylabel(f"|{what} {axis}| (rad), {_ENVELOPE_S:.0f} s max")
            axes[i, j].grid(alpha=0.3, which="both")
        axes[0, j].set_title(f"scenario {scenario}, seed 0")
        axes[-1, j].set_xlabel("time (h)")
    handles = [plt.Line2D([], [], color=colours[c], lw=1.5) for c in labels]
    fig.legend(handles, labels, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)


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
