"""Train an agent on the satellite (Stable-Baselines3): the arguments and the loop.

Read top to bottom: :class:`TrainArgs` (every option, documented),
:class:`Run` (one run directory: manifest, checkpoints, saved models) and
:func:`train`.  The pieces it puts together live beside it: the
algorithms (:mod:`agents.algorithms`), the hyperparameter files
(:mod:`agents.hyperparameters`), the run directory and its checkpoints
(:mod:`agents.rundir`), checksums (:mod:`agents.checksums`), evaluation
and checkpoints at rollout boundaries (:mod:`agents.callbacks`) and the
environment stack (:func:`agents.vec_env.make_training_env`).

``resume`` continues from the newest usable checkpoint: the model,
optimiser, replay buffer, normalisation statistics, simulator state
(satellites and their noise streams) and every random generator are
restored, so the continued run repeats an uninterrupted one up to
floating-point noise.  Timesteps count agent decisions summed over the
parallel environments (SB3's convention); one decision lasts
``decision_period`` simulated seconds.

Ctrl-C (SIGINT) or SIGTERM during :func:`train` asks for a stop: at the
next rollout boundary (seconds later) a checkpoint is taken, ``run.json``
says ``"interrupted"``, and :class:`TrainingInterrupted` (a
``KeyboardInterrupt``) is raised with the command that resumes.  A second
signal stops at once; the run then resumes from its previous checkpoint.
During a warm start (no checkpoint inside it) the first signal stops at
once, ``run.json`` saying ``"interrupted"``.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import shlex
import signal
import sys
import threading
import time
import types
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from sat_attitude_env import ENV_ID, MANEUVER_ENV_ID, SatelliteConfig
from sat_attitude_env.scenarios import SCENARIOS
from sat_attitude_env.validation import check_choice, check_finite_non_negative, check_finite_positive

from .algorithms import get_algorithm
from .callbacks import make_callback
from .errors import ChecksumError, HyperparamsError, RunDirError, TrainingInterrupted
from .hyperparameters import load_hyperparams, manifest_path
from .rundir import PRODUCER, check_run_dir, load_checkpoint, prepare_run_dir, save_agent_files, save_checkpoint, write_json
from .spec import AgentSpec

__all__ = ["TrainArgs", "Run", "train", "TrainingInterrupted", "RunDirError", "ChecksumError",
           "HyperparamsError", "load_hyperparams"]

#: ``run.json``'s ``format``: 2 adds ``producer`` (format 1 had none).
MANIFEST_FORMAT = 2


@dataclass
class TrainArgs:
    """Arguments of one training run (the ``sat-attitude train`` flags)."""

    algo: str = "ppo"
    """Algorithm, a name of :data:`agents.algorithms.ALGORITHMS` (``ppo``, ``sac``, ``recurrent_ppo``)."""
    env: str = ENV_ID
    """Registered environment id; the hyperparameter file is keyed by it."""
    timesteps: Optional[int] = None
    """Total agent decisions over all environments; default the file's ``n_timesteps``
    (0: only the warm start, no reinforcement learning)."""
    seed: int = 0
    """Seed of the algorithm, the training satellites (``seed + i``) and torch."""
    n_envs: Optional[int] = None
    """Satellites simulated in parallel; default the file's ``n_envs``."""
    out: str = "runs/ppo"
    """Run directory (created); its layout is :mod:`agents.rundir`'s docstring."""
    resume: bool = False
    """Continue the run in ``out`` from its newest usable checkpoint."""
    trust_pickles: bool = False
    """Let ``resume`` unpickle the checkpoints (Stable-Baselines3's files and
    ``state.pkl`` run any code their author put in them): only for a run
    directory no one else could write to (:func:`agents.rundir.load_checkpoint`)."""
    overwrite: bool = False
    """Delete ``out`` first when it holds another run (never a directory that holds no run)."""
    hyperparams: Optional[str] = None
    """RL Zoo YAML file, or a packaged one by name (``ppo_residual``); default
    ``agents/hyperparams/<algo>.yml``.  See :func:`agents.hyperparameters.resolve_hyperparams_file`."""
    checkpoint_freq: int = 200_000
    """Timesteps between checkpoints (taken at rollout boundaries)."""
    keep_checkpoints: int = 2
    """Checkpoints kept on disk (oldest deleted first)."""
    eval_freq: int = 200_000
    """Timesteps between evaluations; 0 disables evaluation."""
    eval_episodes: int = 4
    """Episodes (parallel satellites) per evaluation, seeds ``eval_seed + i``."""
    eval_orbits: float = 1.0
    """Length of an evaluation episode, orbits, on the environment's
    default (benchmark) configuration."""
    eval_transient_orbits: Optional[float] = None
    """Start of the scored window of an evaluation episode, orbits; default
    the environment's ``settle_time`` (2000 s).  Must be shorter than ``eval_orbits``."""
    eval_scenarios: tuple = ("paper",)
    """Scenarios of :mod:`sat_attitude_env.scenarios` each evaluation runs
    (``paper``, ``generalization``, ...); the score is their mean."""
    eval_seed: int = 10_000
    """First seed of the evaluation satellites (the same at every evaluation)."""
    progress_bar: bool = True
    """Show a tqdm/rich progress bar."""
    torch_threads: int = 1
    """``torch.set_num_threads``: one thread per run on a shared machine."""
    device: str = "cpu"
    """Torch device."""
    verbose: int = 0
    """SB3 verbosity (0 quiet, 1 logs every update)."""
    warm_start: Optional[str] = None
    """Behaviour-clone this expert (``lqg``) before learning (:mod:`agents.imitation`);
    default the hyperparameter file's ``warm_start`` (if any)."""
    stop_after: Optional[int] = None
    """Stop after this many timesteps without finishing, as if killed (tests)."""
    command: Optional[str] = field(default=None, repr=False)
    """The command line, recorded in the manifest."""

    def __post_init__(self):
        # Checked here, before a directory is made or a model built.
        def count(name, low, optional=False):
            value = getattr(self, name)
            if optional and value is None:
                return
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise ValueError(f"TrainArgs.{name}={value!r}: must be an integer >= {low}"
                                 + (" or None" if optional else ""))

        get_algorithm(self.algo)
        if not isinstance(self.env, str):
            raise ValueError(f"TrainArgs.env={self.env!r}: must be an environment id such as {ENV_ID!r}")
        from .vec_env import env_kwargs_for

        try:
            env_kwargs_for(self.env)
        except ValueError as e:
            raise ValueError(f"TrainArgs.env: {e}") from None
        for name, low, optional in (("timesteps", 0, True), ("seed", 0, False), ("n_envs", 1, True),
                                    ("checkpoint_freq", 1, False), ("keep_checkpoints", 1, False),
                                    ("eval_freq", 0, False), ("eval_episodes", 1, False), ("eval_seed", 0, False),
                                    ("torch_threads", 1, False), ("stop_after", 0, True)):
            count(name, low, optional)
        if self.verbose not in (0, 1, 2) or isinstance(self.verbose, bool):
            raise ValueError(f"TrainArgs.verbose={self.verbose!r}: must be 0, 1 or 2")
        check_finite_positive("TrainArgs.eval_orbits", self.eval_orbits)
        if self.eval_transient_orbits is not None:
            check_finite_non_negative("TrainArgs.eval_transient_orbits", self.eval_transient_orbits)
        if not isinstance(self.out, (str, Path)) or not str(self.out).strip():
            raise ValueError(f"TrainArgs.out={self.out!r}: must name a run directory")
        if isinstance(self.eval_scenarios, str) or not isinstance(self.eval_scenarios, (tuple, list)):
            raise ValueError(f"TrainArgs.eval_scenarios={self.eval_scenarios!r}: must be a sequence of names")
        self.eval_scenarios = tuple(self.eval_scenarios)
        for name in self.eval_scenarios:
            check_choice("TrainArgs.eval_scenarios entry", name, SCENARIOS)
        if len(set(self.eval_scenarios)) != len(self.eval_scenarios):
            raise ValueError(f"TrainArgs.eval_scenarios={list(self.eval_scenarios)}: a scenario is named twice")


class Run:
    """One run directory: manifest, checkpoints, saved models."""

    def __init__(self, args: TrainArgs):
        self.args = args
        self.algorithm = get_algorithm(args.algo)
        self.dir = Path(args.out)
        self.hp = load_hyperparams(args.algo, args.env, args.hyperparams)
        self.spec = AgentSpec.from_dict(self.hp["agent"])
        self.n_envs = int(self.hp["n_envs"] if args.n_envs is None else args.n_envs)
        # 0 is a run of its warm start alone (no reinforcement learning).
        self.timesteps = int(self.hp["n_timesteps"] if args.timesteps is None else args.timesteps)
        self.gamma = float(self.hp["algo_kwargs"].get("gamma", 0.99))
        self.warm_start = None
        if args.warm_start or self.hp["warm_start"]:
            from .imitation import WarmStart

            ws = self.hp["warm_start"] or {}
            ws = {"expert": ws} if isinstance(ws, str) else dict(ws)
            if args.warm_start:
                ws["expert"] = args.warm_start
            self.warm_start = WarmStart.from_dict(ws)
        default = SatelliteConfig()
        transient = args.eval_transient_orbits
        self.eval_transient_orbits = (default.settle_time / default.orbit_period if transient is None
                                      else float(transient))
        if args.eval_freq and not 0 <= self.eval_transient_orbits < args.eval_orbits:
            raise ValueError(f"eval_transient_orbits={self.eval_transient_orbits:g} must be >= 0 and shorter "
                             f"than eval_orbits={args.eval_orbits:g} (nothing would be scored)")
        if args.eval_freq:
            from baselines.registry import flies_on

            wrong = [s for s in args.eval_scenarios if not flies_on(args.env, s)]
            if wrong:
                raise ValueError(f"eval_scenarios={list(args.eval_scenarios)}: {wrong} do not simulate {args.env} "
                                 f"(e.g. --eval-scenarios maneuver for {MANEUVER_ENV_ID})")
        self.progress = {"last_eval": 0, "last_checkpoint": 0, "best_score": None, "wall_clock_s": 0.0}
        self.stop_requested = False
        self.model = None
        self._t0 = time.perf_counter()

    # Manifest

    def identity(self) -> dict:
        """What makes two invocations the same run (compared on resume)."""
        return {
            "algo": self.args.algo,
            "env": self.args.env,
            "seed": self.args.seed,
            "n_envs": self.n_envs,
            "hyperparams": json.loads(json.dumps(self.hp["raw"], default=str)),
        }

    def manifest(self, status: str, model=None) -> dict:
        import gymnasium
        import stable_baselines3
        import torch

        from .vec_env import env_kwargs_for

        spec = self.spec
        return {
            "format": MANIFEST_FORMAT,
            "producer": PRODUCER,
            "status": status,
            **self.identity(),
            "hyperparams_file": manifest_path(self.hp["path"]),
            "timesteps": self.timesteps,
            "num_timesteps": int(model.num_timesteps) if model is not None else 0,
            # Every agent's decision is held for decision_period control periods.
            "simulated_seconds_per_timestep": float(spec.decision_period * float(
                env_kwargs_for(self.args.env, self.hp["env_kwargs"]).get(
                    "control_period", SatelliteConfig().control_period))),
            "agent": spec.to_dict(),
            "env_kwargs": self.hp["env_kwargs"],
            "normalize": self.hp["normalize"],
            "policy": self.hp["policy"],
            "recurrent": self.algorithm.recurrent,
            "command": self.args.command,
            "args": {k: v for k, v in dataclasses.asdict(self.args).items() if k != "command"},
            "progress": self.progress,
            "versions": {"python": platform.python_version(), "torch": torch.__version__,
                         "stable_baselines3": stable_baselines3.__version__,
                         "gymnasium": gymnasium.__version__, "numpy": np.__version__},
        }

    def write_manifest(self, status: str, model=None) -> None:
        write_json(self.dir / "run.json", self.manifest(status, model))

    def check(self) -> bool:
        """Check the run directory without touching it; ``True`` when resuming."""
        old = check_run_dir(self.dir, self.args.resume, self.args.overwrite)
        return old is not None and self._check_resume(old)

    def prepare(self) -> bool:
        """Create or check the run directory; ``True`` when resuming."""
        old = prepare_run_dir(self.dir, self.args.resume, self.args.overwrite)
        return old is not None and self._check_resume(old)

    def _check_resume(self, old: dict) -> bool:
        mine = self.identity()
        diff = sorted(k for k in mine if json.dumps(old.get(k), sort_keys=True, default=str)
                      != json.dumps(mine[k], sort_keys=True, default=str))
        if diff:
            raise RunDirError(f"--resume: {self.dir} holds another run (differs in {diff})")
        self.timesteps = int(self.args.timesteps or old.get("timesteps") or self.timesteps)
        return True

    # Models and checkpoints

    def elapsed(self) -> float:
        """Wall-clock seconds of training, over every resumed session."""
        return self.progress.get("wall_clock_s", 0.0) + (time.perf_counter() - self._t0)

    def save_model(self, model, which: str) -> Path:
        """``model`` and its normalisation statistics as ``<run>/<which>/``."""
        directory = self.dir / which
        save_agent_files(model, model.get_env(), directory)
        return directory

    def checkpoint(self, model) -> Path:
        t = int(model.num_timesteps)
        self.progress["last_checkpoint"] = t
        self.progress["checkpoint_timesteps"] = t
        self.progress["wall_clock_s"] = self.elapsed()
        self._t0 = time.perf_counter()
        path = save_checkpoint(self.dir, model, self.progress, self.args.keep_checkpoints)
        self.write_manifest("running", model)
        return path

    def resume_command(self) -> str:
        """The command that continues this run."""
        if self.args.command:
            words = shlex.split(self.args.command)
            words = [w for w in words if w not in ("--overwrite", "--resume", "--trust-pickles")]
            return shlex.join(words) + " --resume --trust-pickles"
        return f"train(TrainArgs(..., out={str(self.dir)!r}, resume=True, trust_pickles=True))"


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


#: The stop signals and the handler each has when training does not hold it:
#: Ctrl-C (SIGINT) and the polite kill of schedulers and shutdowns (SIGTERM).
_STOP_SIGNALS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


@contextmanager
def _stop_on_signals(run: Optional[Run]):
    """While training, the first SIGINT or SIGTERM sets ``run.stop_requested``
    (the callback checkpoints and stops at the next rollout boundary); the
    second raises ``KeyboardInterrupt`` at once.  With ``run=None`` (no
    rollout boundary to wait for: the warm start) the first raises at once.
    Only in the main thread and only over the default handlers (never over
    someone else's)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    ours = [s for s, default in _STOP_SIGNALS.items() if signal.getsignal(s) is default]

    def at_once():
        for s in ours:
            signal.signal(s, _raise_keyboard_interrupt)

    def handler(signum, frame):
        run.stop_requested = True
        at_once()
        print(f"sat-attitude train: {signal.Signals(signum).name}: stopping at the next rollout boundary to "
              f"checkpoint {run.dir} (Ctrl-C again to stop at once)", file=sys.stderr, flush=True)

    if run is None:
        at_once()
    else:
        for s in ours:
            signal.signal(s, handler)
    try:
        yield
    finally:
        for s in ours:
            signal.signal(s, _STOP_SIGNALS[s])


def train(args: TrainArgs):
    """Run (or resume) one training run; returns the trained model.

    Raises :class:`RunDirError` for an output directory that holds another
    run (without ``overwrite``), that holds no run of ours (``overwrite``
    never deletes one), or that has nothing to resume;
    :class:`HyperparamsError` (a ``ValueError``) for a bad hyperparameter
    file, or one the algorithm or environment refuses; :class:`TrainingInterrupted`
    after Ctrl-C or SIGTERM (see the module docstring).  All of these come
    before the run directory is touched.  Any other failure once training
    has begun marks ``run.json`` ``"failed"`` (with the error in
    ``progress.error``) and propagates.
    """
    import torch

    if not isinstance(args, TrainArgs):
        raise TypeError(f"train(args): args must be a TrainArgs, got {type(args).__name__} {args!r} "
                        "(e.g. train(TrainArgs(algo='ppo', out='runs/ppo')))")
    torch.set_num_threads(max(1, int(args.torch_threads)))
    run = Run(args)
    # Everything that can refuse the run is checked before the directory is touched.
    resuming = run.check()
    model_cls = run.algorithm.load_class()
    from .vec_env import make_training_env

    try:
        venv = make_training_env(args.env, run.n_envs, run.hp["env_kwargs"], run.hp["agent"],
                                 run.hp["normalize"], run.gamma)
    except TypeError as e:
        raise HyperparamsError(f"{run.hp['path']}: env_kwargs={run.hp['env_kwargs']!r} do not fit {args.env}: "
                               f"{e}") from None
    model = None
    try:
        if not resuming:
            policy, algo_kwargs = _policy_and_kwargs(run, venv)
            try:
                model = model_cls(policy, venv, seed=args.seed, verbose=args.verbose,
                                  tensorboard_log=str(run.dir / "tb"), device=args.device, **algo_kwargs)
            except (TypeError, ValueError, AssertionError) as e:
                raise HyperparamsError(f"{run.hp['path']}: {args.algo} refuses the hyperparameters "
                                       f"({type(e).__name__}: {e})") from None
        made = not run.dir.exists()
        run.prepare()
    except BaseException:
        venv.close()
        raise
    run._t0 = time.perf_counter()
    try:
        return _learn(run, model, model_cls, venv, resuming)
    except (KeyboardInterrupt, RunDirError):
        raise
    except BaseException as e:
        if (run.dir / "run.json").is_file():
            run.progress["error"] = f"{type(e).__name__}: {e}"
            run.write_manifest("failed", run.model)
        elif made and run.dir.is_dir() and not any(run.dir.iterdir()):
            run.dir.rmdir()  # nothing of the run was written: leave no empty directory
        raise
    finally:
        venv.close()


def _learn(run: Run, model, model_cls, venv, resuming: bool):
    """The training loop of :func:`train`, once the run directory is ready
    (``model`` is ``None`` when resuming: it is the checkpoint's)."""
    args = run.args
    if resuming:
        model, state, _ = load_checkpoint(run.dir, model_cls, venv, args.device,
                                          trust_pickles=args.trust_pickles)
        run.progress = dict(state["progress"])
    run.model = model
    run.write_manifest("running", model)
    if not resuming and run.warm_start is not None:
        from .callbacks import record_evaluation
        from .imitation import warm_start

        def evaluate_round(decisions: int, k: int) -> None:
            # The imitation's learning curve: one evaluation per round.
            if args.eval_freq:
                record_evaluation(run, model, phase="imitation", imitation_round=k,
                                  imitation_decisions=decisions)

        try:
            # No checkpoint inside the warm start: a stop signal stops at once.
            with _stop_on_signals(None):
                run.progress["warm_start"] = warm_start(
                    model, venv, run.spec, args.env, run.hp["env_kwargs"], run.warm_start, args.seed,
                    on_round=evaluate_round)
        except KeyboardInterrupt:
            run.progress["wall_clock_s"] = run.elapsed()
            run.write_manifest("interrupted", model)
            raise TrainingInterrupted(f"interrupted during the {run.warm_start.expert} warm start: "
                                      "nothing to resume (start again with --overwrite)") from None
    run.write_manifest("running", model)
    remaining = run.timesteps - model.num_timesteps
    if remaining > 0:
        try:
            with _stop_on_signals(run):
                model.learn(remaining, callback=make_callback(run), reset_num_timesteps=not resuming,
                            tb_log_name=args.algo, progress_bar=args.progress_bar)
        except KeyboardInterrupt:
            run.progress["wall_clock_s"] = run.elapsed()
            run.write_manifest("interrupted", model)
            last = run.progress.get("checkpoint_timesteps")
            if last is None:
                raise TrainingInterrupted(f"interrupted at {model.num_timesteps} timesteps, before the first "
                                          "checkpoint: nothing to resume (start again with --overwrite)") from None
            raise TrainingInterrupted(f"interrupted at {model.num_timesteps} timesteps; resumes from the "
                                      f"checkpoint at {last} timesteps: {run.resume_command()}") from None
    run.progress["wall_clock_s"] = run.elapsed()
    run._t0 = time.perf_counter()
    # A stop asked for after the last rollout has nothing left to stop.
    if model.num_timesteps < run.timesteps and (run.stop_requested or args.stop_after is not None):
        run.write_manifest("interrupted", model)
        if run.stop_requested:
            raise TrainingInterrupted(f"interrupted; checkpoint at {run.progress['checkpoint_timesteps']} "
                                      f"timesteps in {run.dir / 'checkpoints'}; resume: {run.resume_command()}")
        return model
    run.save_model(model, "final")
    run.write_manifest("finished", model)
    return model


#: Policy names of the hyperparameter files that are this package's classes.
CUSTOM_POLICIES = ("AsymmetricMlpPolicy",)


def _policy_and_kwargs(run: Run, venv):
    """The policy (a name SB3 knows, or a class of :data:`CUSTOM_POLICIES`)
    and the algorithm's keyword arguments for ``run``."""
    name, kwargs = run.hp["policy"], dict(run.hp["algo_kwargs"])
    if name == "AsymmetricMlpPolicy":
        from .asymmetric import AsymmetricActorCriticPolicy
        from .imitation import _env_obs_dim

        if not run.spec.privileged:
            raise HyperparamsError(f"{run.hp['path']}: AsymmetricMlpPolicy needs the agent spec's "
                                   "'privileged' truth for its critic")
        kwargs["policy_kwargs"] = dict(kwargs.get("policy_kwargs") or {}) | {
            "actor_dim": run.spec.actor_dim(_env_obs_dim(venv))}
        return AsymmetricActorCriticPolicy, kwargs
    return name, kwargs


class _CallableModule(types.ModuleType):
    """This module, callable as :func:`train`: ``from agents import train``
    finds the module whenever it was imported first (the import system
    binds a loaded submodule to its package), so calling it must train."""

    def __call__(self, args: TrainArgs):
        return train(args)


sys.modules[__name__].__class__ = _CallableModule
