"""The benchmark: every registered controller and every shipped agent in
one table per scenario, on the same seeds, scored by the one evaluator.

Rows: the controllers of :data:`baselines.registry.CONTROLLERS` (the paper's
stages 1-4 and any other registered one), each designed from the scenario's
nominal satellite, and every agent shipped under ``agents/pretrained/`` (or
retrained with ``train_timesteps``).  All rows of a scenario share one
batched simulation (:func:`sat_attitude_env.evaluation.evaluate_many`): the
same initial states, noise draws and disturbances per seed.  Only
controllers registered with ``sees_yaw`` read the measured yaw; every
other row gets exactly the ``EarthPointing-v0`` observation.

Scenarios run in parallel worker processes (one torch thread each), or as
Ray tasks with ``ray_address``.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import os
import time
from dataclasses import dataclass
from typing import Optional, Sequence

from agents.errors import RunDirError
from agents.parallel import progress_sink, run_grid
from agents.policy import PRETRAINED_DIR, pretrained_names
from agents.rundir import check_run_dir
from agents.train import TrainArgs, train
from baselines.registry import CONTROLLERS, controllers_for, flies_on
from sat_attitude_env.evaluation import evaluate_many, summarize
from sat_attitude_env.scenarios import SCENARIOS, get_scenario
from sat_attitude_env.validation import check_choice, check_window

from .policies import agents_extra_missing, check_agent_names, load_agents, row_metadata
from .progress import grid_progress, progress_bar

__all__ = ["BENCHMARK_SCENARIOS", "BenchmarkJob", "benchmark", "run_scenario"]

#: The default scenarios: the paper's, the robustness scenario, randomised
#: disturbances on unseen seeds, the yaw-observable start, the IGRF field
#: (when the igrf extra is installed), the maneuver task's day-long
#: plans, smooth and constant-rate, and the paper's day with a failed
#: wheel, sensor outages and biased sensors.
BENCHMARK_SCENARIOS = tuple(s for s in ("paper", "robust", "generalization", "yaw_observable", "igrf", "maneuver",
                                        "maneuver_nonsmooth", "wheel_failure", "sensor_outage", "biased_sensors")
                            if s in SCENARIOS and (s != "igrf" or importlib.util.find_spec("ppigrf")))


@dataclass(frozen=True)
class BenchmarkJob:
    """One scenario of the benchmark (a picklable grid job).

    Attributes:
        scenario: scenario name.
        seeds: evaluation seeds.
        orbits: episode length (None: the scenario's).
        agents: agent names or directories (None: every shipped agent).
        controllers: registered controller names (None: all).
        agent_labels: the row names of ``agents`` (None, or None entries: their own).
        record_every: trace seed 0 every this many steps (0: no trace).
        transient_orbits: the window the angle metrics skip.
        run: the benchmark call the job belongs to: a process reuses the
            agents it loaded for another job of the same run only.
        trust_pickles: let an agent directory with only pickled files load
            (:func:`agents.load_policy`; it runs their code).
    """

    scenario: str
    seeds: tuple = (0, 1, 2, 3, 4)
    orbits: Optional[float] = None
    agents: Optional[tuple] = None
    controllers: Optional[tuple] = None
    agent_labels: Optional[tuple] = None
    record_every: int = 30
    transient_orbits: float = 1.0
    run: str = ""
    trust_pickles: bool = False


#: This process's loaded agents for the jobs of one run:
#: ``{"run": ..., (agents, agent_labels): policies}``.  Loading costs
#: ~0.5-2 s per agent, paid once per process instead of once per
#: scenario; the evaluator resets every policy before it flies.
_LOADED: dict = {}


def _job_agents(job: BenchmarkJob) -> list:
    if _LOADED.get("run") != job.run or not job.run:
        _LOADED.clear()
        _LOADED["run"] = job.run
    key = (job.agents, job.agent_labels)
    if key not in _LOADED:
        if job.agent_labels is None:
            agents = load_agents(job.agents, trust_pickles=job.trust_pickles)
        else:
            # A labelled agent is a run this benchmark trained a moment ago: its pickles are its own.
            agents = [load_agents([a], trust_pickles=label is not None)[0]
                      for a, label in zip(job.agents, job.agent_labels)]
            for agent, label in zip(agents, job.agent_labels):
                agent.name = label or agent.name
        _LOADED[key] = agents
    return _LOADED[key]


def run_scenario(job: BenchmarkJob) -> list:
    """The summary rows (with seed 0's trace) of one scenario (of its
    controllers and agents the job names that fly it,
    :func:`baselines.registry.flies_on`; none: no rows)."""
    sc = get_scenario(job.scenario)
    names = list(CONTROLLERS) if job.controllers is None else list(job.controllers)
    names = [n for n in names if flies_on(CONTROLLERS[n].env_id, sc)]
    agents = [a for a in _job_agents(job) if flies_on(a.env_id, sc)]
    policies = controllers_for(sc, names) + agents
    report = progress_sink()
    if report is not None:  # the satellite-steps this job simulates
        report(total=len(policies) * len(job.seeds) * sc.config(job.orbits).episode_steps)
    if not policies:
        return []
    registered = names + [None] * len(agents)
    results = evaluate_many(policies, sc, seeds=job.seeds, orbits=job.orbits, full_state=sc.env_id is None,
                            record_every=job.record_every, transient_orbits=job.transient_orbits,
                            progress=report)
    rows = []
    for policy, name, res in zip(policies, registered, results):
        row = summarize(res, **row_metadata(policy, name))
        row["trace"] = res[0].trace
        rows.append(row)
    return rows


def benchmark(scenarios: Sequence[str] = BENCHMARK_SCENARIOS, seeds: Sequence[int] = range(5),
              orbits: Optional[float] = None, agent_names: Optional[Sequence[str]] = None,
              train_timesteps: int = 0, train_dir: Optional[str] = None, workers: Optional[int] = None,
              record_every: int = 30, transient_orbits: float = 1.0, ray_address: Optional[str] = None,
              controllers: Optional[Sequence[str]] = None, progress: Optional[bool] = False,
              overwrite: bool = False, trust_pickles: bool = False) -> list:
    """Every row on every scenario; returns the summary rows
    (:func:`sat_attitude_env.evaluation.summarize` plus ``stage``,
    ``sees_yaw`` and seed 0's ``trace``), scenario by scenario.

    Scenarios are independent jobs: local processes (``workers``, default
    one per scenario up to the CPU count) or Ray tasks (``ray_address``).
    Names are checked and every episode must outlast the transient window
    before anything runs.  ``progress``: one bar over the satellite-steps
    of all jobs on stderr (None: when stderr is a terminal).

    Every requested row must have somewhere to fly: a controller or agent
    named explicitly that flies none of ``scenarios`` is refused (a
    controller before anything runs, an agent once loaded), as are names
    given twice.  ``train_timesteps`` > 0 first retrains the shipped agents
    (:func:`retrain_agent`) into ``train_dir/<name>``; a run already there
    is replaced only with ``overwrite``, and only if it is a run of ours.
    ``trust_pickles``: agent directories with only pickled files load
    (``--trust-pickles``; see :func:`agents.load_policy`)."""
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios is empty: name at least one")
    for what, given in (("scenario", scenarios), ("controller", controllers or ()), ("agent", agent_names or ())):
        twice = sorted({n for n in given if list(given).count(n) > 1})
        if twice:
            raise ValueError(f"{what} {twice[0]!r} is named twice (in {list(given)})")
    for s in scenarios:
        check_choice("scenario", s, SCENARIOS)
        cfg = get_scenario(s).config(orbits)
        check_window(cfg.episode_steps * cfg.control_period, transient_orbits * cfg.orbit_period)
    if controllers is not None and not controllers and agent_names is not None and not agent_names:
        raise ValueError("no controllers and no agents: nothing to benchmark")
    for c in controllers or ():
        check_choice("controller", c, CONTROLLERS)
        if not any(flies_on(CONTROLLERS[c].env_id, s) for s in scenarios):
            raise ValueError(f"controller {c!r} is made for {CONTROLLERS[c].env_id} and flies none of the "
                             f"scenarios {scenarios}")
    if agent_names:
        check_agent_names(agent_names)
    in_process = ray_address is None and (workers == 1 or len(scenarios) == 1)
    agents = None if agent_names is None else tuple(agent_names)
    if agents is None and agents_extra_missing():
        load_agents()  # says once that there are no agent rows, and why
        agents = ()
    labels = None
    if train_timesteps > 0:
        agents, labels = _retrain_shipped(agents, train_timesteps, train_dir, overwrite)
    names = tuple(CONTROLLERS) if controllers is None else tuple(controllers)
    # Each scenario's controllers and agents are separate jobs, so that the
    # workers share the load evenly; every satellite of a batch is simulated
    # independently, so splitting a scenario changes no number.
    parts = [part for part in ((names, ()), ((), agents)) if part != ((), ())] if not in_process else [
        (names, agents)]
    run = f"{os.getpid()}-{time.time_ns()}"
    jobs = [BenchmarkJob(s, tuple(int(x) for x in seeds), orbits, part_agents, part_controllers,
                         labels if part_agents else None, record_every, transient_orbits, run, trust_pickles)
            for s in scenarios for part_controllers, part_agents in parts]
    # Longest first (a free worker takes the next job), so that no worker
    # is left with a long job while the other idles; the rows keep the
    # scenario order.
    order = sorted(range(len(jobs)), key=lambda i: -_estimated_cost(jobs[i]))
    estimates = [_estimated_steps(jobs[i]) for i in order]
    try:
        with progress_bar(sum(estimates), "benchmark", "sat-step", progress) as bar:
            done = run_grid(run_scenario, [jobs[i] for i in order], workers, ray_address,
                            progress=grid_progress(bar), estimates=estimates)
    finally:
        _LOADED.clear()
    grid = [None] * len(jobs)
    for i, rows in zip(order, done):
        grid[i] = rows
    rows = [row for rows in grid for row in rows]
    if agent_names:
        flown = {row["controller"] for row in rows}
        idle = [a for a, label in zip(agents, labels or [None] * len(agents))
                if (label or os.path.normpath(a)) not in flown]
        if idle:
            raise ValueError(f"agent(s) {idle} fly none of the scenarios {scenarios}: name a scenario of "
                             "their environment")
    return rows


def _retrain_shipped(agents: Optional[tuple], timesteps: int, train_dir: Optional[str], overwrite: bool) -> tuple:
    """Retrain the shipped agents among ``agents`` (None: all) into
    ``train_dir/<name>``: ``(agents with the run directories in their place,
    their row labels)``.  Every run directory is checked before the first
    training starts."""
    shipped = pretrained_names()
    agents = tuple(shipped) if agents is None else agents
    outs = {a: os.path.join(train_dir or "runs", a) for a in agents if a in shipped}
    for out in outs.values():
        try:
            check_run_dir(out, resume=False, overwrite=overwrite)
        except RunDirError as e:
            raise RunDirError(f"--train: {e}".replace("pass --overwrite", "pass --overwrite (with --train)")) from None
    labels = []
    for a in agents:
        labels.append(f"{a} (retrained, {retrain_agent(a, timesteps, outs[a], overwrite)} timesteps)"
                      if a in outs else None)
    return tuple(outs.get(a, a) for a in agents), tuple(labels)


def retrain_agent(name: str, timesteps: int, out: str, overwrite: bool = False) -> int:
    """Train shipped agent ``name`` again from scratch with the arguments its
    manifest records (algorithm, environment, seed, hyperparameter file),
    for ``timesteps`` (rounded up by the algorithm to whole rollouts), into
    ``out``; returns the timesteps trained."""
    recorded = json.loads((PRETRAINED_DIR / name / "run.json").read_text())["args"]
    known = {f.name for f in dataclasses.fields(TrainArgs)}
    args = TrainArgs(**{k: v for k, v in recorded.items() if k in known})
    hyperparams = args.hyperparams
    if hyperparams and not os.path.isabs(hyperparams) and not os.path.exists(hyperparams):
        # Recorded relative to the repository root; the package sits in it.
        hyperparams = str(PRETRAINED_DIR.parent.parent / hyperparams)
    model = train(dataclasses.replace(args, timesteps=int(timesteps), out=out, resume=False, overwrite=overwrite,
                                      hyperparams=hyperparams, progress_bar=False, verbose=0, stop_after=None,
                                      command=f"sat-attitude benchmark --train (retraining {name})"))
    return int(model.num_timesteps)


def _estimated_rows(job: BenchmarkJob) -> tuple:
    """``(controller rows, agent rows)`` of ``job``, counting every agent
    as flying its scenario (the job announces the exact count once its
    agents are loaded)."""
    sc = get_scenario(job.scenario)
    names = list(CONTROLLERS) if job.controllers is None else job.controllers
    return (sum(flies_on(CONTROLLERS[n].env_id, sc) for n in names),
            len(pretrained_names() if job.agents is None else job.agents))


def _estimated_steps(job: BenchmarkJob) -> int:
    """The satellite-steps of ``job`` (:func:`_estimated_rows`)."""
    return sum(_estimated_rows(job)) * len(job.seeds) * get_scenario(job.scenario).config(job.orbits).episode_steps


#: An agent row's cost per satellite-step relative to a controller row's,
#: roughly (benchmarks/benchmark_row_cost.py): only the order
#: of the jobs depends on it.
_AGENT_ROW_COST = 5.0


def _estimated_cost(job: BenchmarkJob) -> float:
    controllers, agents = _estimated_rows(job)
    steps = get_scenario(job.scenario).config(job.orbits).episode_steps
    return (controllers + _AGENT_ROW_COST * agents) * len(job.seeds) * steps
