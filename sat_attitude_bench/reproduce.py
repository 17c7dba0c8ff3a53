"""The paper's four stages side by side with its reported figures
(docs/physics.md), on one shared simulation, plus every other registered
controller.

All controllers run in one batched ``EarthPointingFullState-v0``
simulation, one satellite per (controller, seed), with the same seeds:
every row meets the same initial states, sensor noise and disturbances.
Only stage 1 reads ``yaw_measured``; the others read their inputs by name
and never that column (``tests/test_baselines.py`` checks that their actions
do not depend on it).
"""

from __future__ import annotations

from typing import Optional

from baselines.registry import CONTROLLERS, controllers_for, flies_on
from sat_attitude_env.evaluation import evaluate_many, summarize
from sat_attitude_env.scenarios import ONE_DAY_ORBITS, get_scenario

from .progress import progress_bar

__all__ = ["PAPER_REPORTED", "PAPER_STAGE2_MAX", "reproduce"]

#: What the paper reports per stage.
PAPER_REPORTED = {
    1: "reference behaviour (Fig. 4)",
    2: "max abs yaw, roll, pitch = 7.44e-4, 1.1e-3, 1.048e-3 rad; yaw accuracy ~0.1 deg (Fig. 5)",
    3: "not stable: pitch grows (Fig. 6)",
    4: "stable, more control effort than stage 2 (Fig. 7)",
}
PAPER_STAGE2_MAX = {"yaw": 7.44e-4, "roll": 1.1e-3, "pitch": 1.048e-3}


def reproduce(orbits: float = 100.0, seeds: int = 5, transient_orbits: float = 1.0,
              record_every: int = 20, progress: Optional[bool] = False) -> tuple:
    """Run every registered Earth-pointing controller (stages first) on the ``paper``
    scenario; returns ``(rows, traces)``: summary rows with ``stage``,
    ``sees_yaw`` and ``paper_reported``, and the traces of seed 0 over the
    first day by stage (for the figures).  ``progress``: a bar over the
    satellite-steps on stderr (None: when stderr is a terminal)."""
    names = sorted((n for n, spec in CONTROLLERS.items() if flies_on(spec.env_id, "paper")),
                   key=lambda n: (CONTROLLERS[n].stage is None, CONTROLLERS[n].stage or 0))
    policies = controllers_for("paper", names)
    total = len(policies) * seeds * get_scenario("paper").config(orbits).episode_steps
    with progress_bar(total, "reproduce-paper", "sat-step", progress) as bar:
        results = evaluate_many(policies, "paper", seeds=list(range(seeds)), orbits=orbits,
                                transient_orbits=transient_orbits, full_state=True, record_every=record_every,
                                record_orbits=min(orbits, ONE_DAY_ORBITS), progress=bar.update)
    rows, traces = [], {}
    for name, res in zip(names, results):
        spec = CONTROLLERS[name]
        rows.append(summarize(res, stage=spec.stage, sees_yaw=spec.sees_yaw,
                              paper_reported=PAPER_REPORTED.get(spec.stage, "-")))
        if spec.stage is not None:
            traces[spec.stage] = res[0].trace
    return rows, traces
