"""``sat-attitude reproduce-paper``: the paper's four stages side by side
with its reported figures (PHYSICS.md §7), on one shared simulation.

All four controllers run in one batched ``EarthPointingFullState-v0``
simulation, one satellite per (stage, seed), with the same seeds: every
stage meets the same initial states, sensor noise and disturbances.  Only
stage 1 reads ``yaw_measured``; stages 2-4 read their inputs by name and
never that column (``tests/test_baselines.py`` checks that their actions do
not depend on it).
"""

from __future__ import annotations

import os

import numpy as np


from sat_attitude_env.evaluation import evaluate_many, summarize
from sat_attitude_env.scenarios import ONE_DAY_ORBITS
from .paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline
from sat_attitude_env.observation import ObservationLayout

__all__ = ["PAPER_REPORTED", "stage_policies", "reproduce", "reproduction_table", "save_figures"]

#: What the paper reports per stage (PHYSICS.md §7).
PAPER_REPORTED = {
    1: "reference behaviour (Fig. 4)",
    2: "max abs yaw, roll, pitch = 7.44e-4, 1.1e-3, 1.048e-3 rad; yaw accuracy ~0.1 deg (Fig. 5)",
    3: "not stable: pitch grows (Fig. 6)",
    4: "stable, more control effort than stage 2 (Fig. 7)",
}
PAPER_STAGE2_MAX = {"yaw": 7.44e-4, "roll": 1.1e-3, "pitch": 1.048e-3}


def stage_policies(config=None) -> list:
    """``[(stage, policy)]`` for stages 1-4, all reading the full-state
    observation layout by name."""
    names = ObservationLayout(full_state=True).names()
    return [
        (1, FullStateBaseline(config, observation_names=names, name="stage 1: FullStateBaseline")),
        (2, PaperBaseline(config, observation_names=names, name="stage 2: PaperBaseline")),
        (3, SteadyStateYawBaseline(config, observation_names=names,
                                   name="stage 3: SteadyStateYawBaseline")),
        (4, SteadyStateYawBaseline(config, raised=True, observation_names=names,
                                   name="stage 4: SteadyStateYawBaseline(raised)")),
    ]


def reproduce(orbits: float = 100.0, seeds: int = 5, progress: bool = False,
              record_every: int = 20) -> tuple:
    """Run the four stages; returns ``(json_rows, traces)`` (traces of seed 0
    over the first day, for the figures)."""
    stages = stage_policies()
    results = evaluate_many([p for _, p in stages], "paper", seeds=list(range(seeds)),
                            orbits=orbits, full_state=True, record_every=record_every,
                            record_orbits=min(orbits, ONE_DAY_ORBITS), progress=progress)
    rows, traces = [], {}
    for (stage, policy), res in zip(stages, results):
        s = summarize(res)
        rows.append({
            "stage": stage, "controller": policy.name, "seeds": s["seeds"], "orbits": s["orbits"],
            "max_abs_rad": s["max_abs_rad"], "rms_rad": s["rms_rad"],
            "yaw_estimate_rms_deg": s["yaw_estimate_rms_deg"], "wheel_effort": s["wheel_effort"],
            "coil_effort": s["coil_effort"], "terminated": s["terminated"],
            "peak_wheel_excursion": s["peak_wheel_excursion"], "return": s["return"],
            "paper_reported": PAPER_REPORTED[stage],
        })
        traces[stage] = res[0].trace
    return rows, traces


def reproduction_table(rows) -> str:
    head = ("| stage | controller | seeds | orbits | max yaw (rad) | max roll (rad) | max pitch (rad) "
            "| yaw est. rms (deg) | wheel effort (N m s) | coil effort (A m² s) | terminated "
            "| paper reports |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        m = r["max_abs_rad"]
        ye = r["yaw_estimate_rms_deg"]
        lines.append(f"| {r['stage']} | {r['controller']} | {r['seeds']} | {r['orbits']:.2f} "
                     f"| {m['yaw']:.3g} | {m['roll']:.3g} | {m['pitch']:.3g} "
                     f"| {'-' if ye is None else f'{ye:.3g}'} | {r['wheel_effort']:.3g} "
                     f"| {r['coil_effort']:.3g} | {r['terminated']}/{r['seeds']} | {r['paper_reported']} |")
    lines.append("")
    lines.append("Max angles: means over seeds of the per-episode maximum after the first orbit "
                 "(transient window); efforts over the whole episode.")
    return "\n".join(lines)


def save_figures(traces: dict, directory: str) -> list:
    """PNGs analogous to the paper's Figs. 4-7 (seed 0, first day)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(directory, exist_ok=True)
    paths = []
    for stage, tr in sorted(traces.items()):
        if tr is None or len(tr["time"]) == 0:
            continue
        t = tr["time"] / 3600.0
        att = tr["attitude"]
        fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
        for i, label in enumerate(("yaw ψ1", "roll ψ2", "pitch ψ3")):
            axes[0].plot(t, att[:, i] * 1e3, lw=0.8, label=label)
        axes[0].set_ylabel("true angle (mrad)")
        axes[0].legend(loc="upper right", fontsize=8)
        axes[1].plot(t, att[:, 0] * 1e3, lw=0.8, label="true yaw")
        if np.isfinite(tr["yaw_estimate"]).any():
            axes[1].plot(t, tr["yaw_estimate"] * 1e3, lw=0.8, label="estimated yaw")
        axes[1].set_ylabel("yaw (mrad)")
        axes[1].legend(loc="upper right", fontsize=8)
        h = tr["wheel_momentum"]
        for i in range(2):
            axes[2].plot(t, h[:, i], lw=0.8, label=f"h{i + 1}")
        axes[2].plot(t, h[:, 2] - 12.0, lw=0.8, label="h3 - 12")
        axes[2].set_ylabel("wheel momentum (N m s)")
        axes[2].legend(loc="upper right", fontsize=8)
        axes[3].plot(t, tr["dipole"][:, 1], lw=0.8)
        axes[3].set_ylabel("coil dipole m2 (A m²)")
        axes[3].set_xlabel("time (h)")
        fig.suptitle(f"Stage {stage} (paper Fig. {stage + 3} analogue), seed 0")
        fig.tight_layout()
        path = os.path.join(directory, f"stage{stage}.png")
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths
