"""Run directories: what may be created, resumed or deleted, and the
checkpoints inside them.

A run directory holds::

    run.json            manifest (producer "agents.train"): arguments,
                        hyperparameters, agent spec, environment kwargs,
                        versions, progress, wall-clock, status
    tb/                 TensorBoard logs
    eval.jsonl          one line per evaluation during training
    checkpoints/
      latest.txt        name of the newest complete checkpoint
      step_<N>/         model.zip, vecnormalize.pkl, state.pkl (RNG and
                        environment state), replay_buffer.pkl (SAC), SHA256SUMS
    best/               model.zip, vecnormalize.pkl, SHA256SUMS (best evaluation)
    final/              model.zip, vecnormalize.pkl, SHA256SUMS (end of training)

``--overwrite`` deletes a directory only when it holds a run of ours: its
``run.json`` is a manifest written by :mod:`agents.train` and every entry
below it, at any depth, is one the trainer makes (the tree above; an agent
directory's files are the ones it makes or lists in its ``SHA256SUMS``;
TensorBoard's ``tb/<name>_<i>/events.out.tfevents.*``), with no symbolic
link.  Anything else (a working directory, a home directory, a run with
files added by hand) is refused, naming the first entry that is not ours.

A checkpoint is written as ``step_<N>.tmp`` and renamed, then
``latest.txt`` is replaced, so a kill at any instant leaves the previous
checkpoint whole.  Resuming tries ``latest.txt``'s checkpoint, then the
older kept ones: one that fails its checksums or does not load is renamed
``step_<N>.unusable`` with a warning line, and the run continues from the
newest usable one.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import re
import shutil
import sys
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .artifacts import normalization_of, warn_trusting_pickles, write_safe_agent
from .checksums import verify_checksums, write_checksums
from .errors import ChecksumError, RunDirError

__all__ = ["RunDirError", "PRODUCER", "RUN_ENTRIES", "holds_our_run", "check_run_dir", "prepare_run_dir", "write_json",
           "save_agent_files", "find_layer", "save_checkpoint", "checkpoint_candidates", "load_checkpoint"]

#: The manifest's ``producer``: marks a directory as a run of ours.
PRODUCER = "agents.train"
#: Everything a run directory holds at its top level.
RUN_ENTRIES = frozenset({"run.json", "run.json.tmp", "tb", "eval.jsonl", "checkpoints", "best", "final"})
_STEP = re.compile(r"step_\d{12}")


def _is_our_manifest(manifest) -> bool:
    if not isinstance(manifest, dict):
        return False
    if manifest.get("producer") == PRODUCER:
        return True
    # Format 1 (the shipped agents' manifests) predates the producer key.
    return manifest.get("format") == 1 and {"algo", "env", "hyperparams", "status", "args"} <= manifest.keys()


def holds_our_run(directory: Path) -> tuple:
    """``(True, manifest)`` when ``directory`` holds a run of ours (see the
    module docstring), else ``(False, reason)``."""
    directory = Path(directory)
    path = directory / "run.json"
    if not path.is_file():
        return False, "it has no run.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        return False, f"its run.json is not a run manifest ({type(e).__name__}: {e})"
    if not _is_our_manifest(manifest):
        return False, "its run.json was not written by agents.train"
    foreign = sorted(p.name for p in directory.iterdir() if p.name not in RUN_ENTRIES)
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        return False, f"it holds entries a run does not make ({shown})"
    stray = _first_foreign(directory)
    if stray is not None:
        return False, f"it holds {stray}, which a run does not make"
    return True, manifest


#: Files the trainer writes in an agent directory (``best/``, ``final/``,
#: ``checkpoints/step_<N>[.tmp|.unusable]/``) besides those its ``SHA256SUMS`` lists.
_AGENT_FILES = frozenset({"model.zip", "vecnormalize.pkl", "state.pkl", "replay_buffer.pkl", "SHA256SUMS",
                          # agents.artifacts' pickle-free files
                          "policy.safetensors", "policy.json", "normalize.json"})
_CHECKPOINT_DIR = re.compile(r"step_\d{12}(\.tmp|\.unusable)?")
_TB_RUN = re.compile(r"[A-Za-z0-9_.-]+_\d+")
_TB_EVENTS = re.compile(r"events\.out\.tfevents\..+")


def _listed(directory: Path) -> set:
    try:
        text = (directory / "SHA256SUMS").read_text()
    except (OSError, UnicodeDecodeError):
        return set()
    return {line.partition("  ")[2].strip() for line in text.splitlines() if "  " in line}


def _first_foreign(directory: Path) -> Optional[str]:
    """The first path below run directory ``directory`` that the trainer
    does not make (a symbolic link, a file of the wrong kind, a name of
    no run's), relative to ``directory``; ``None`` when all are ours."""
    def files_only(folder: Path, allowed) -> Optional[Path]:
        for p in sorted(folder.iterdir()):
            if p.is_symlink() or not p.is_file() or not allowed(p.name):
                return p
        return None

    def agent_dir(folder: Path) -> Optional[Path]:
        listed = _listed(folder)
        return files_only(folder, lambda n: n in _AGENT_FILES or n in listed or n == "SHA256SUMS.tmp")

    for entry in sorted(directory.iterdir()):
        name = entry.name
        if entry.is_symlink():
            return name
        if name in ("run.json", "run.json.tmp", "eval.jsonl"):
            stray = None if entry.is_file() else entry
        elif not entry.is_dir():
            stray = entry
        elif name in ("best", "final"):
            stray = agent_dir(entry)
        elif name == "tb":
            stray = next((p for p in sorted(entry.iterdir())
                          if p.is_symlink() or not p.is_dir() or not _TB_RUN.fullmatch(p.name)), None)
            for run in sorted(entry.iterdir()) if stray is None else ():
                stray = files_only(run, _TB_EVENTS.fullmatch)
                if stray is not None:
                    break
        else:  # checkpoints
            stray = None
            for p in sorted(entry.iterdir()):
                if p.is_symlink():
                    stray = p
                elif p.is_dir() and _CHECKPOINT_DIR.fullmatch(p.name):
                    stray = agent_dir(p)
                elif not (p.is_file() and p.name in ("latest.txt", "latest.txt.tmp")):
                    stray = p
                if stray is not None:
                    break
        if stray is not None:
            return Path(stray).relative_to(directory).as_posix()
    return None


def check_run_dir(directory: Path, resume: bool, overwrite: bool) -> Optional[dict]:
    """What :func:`prepare_run_dir` would do, without touching the disk:
    the existing manifest when resuming, else ``None``; the same
    :class:`RunDirError` it would raise."""
    d = Path(directory)
    if d.exists() and not d.is_dir():
        raise RunDirError(f"{d} is not a directory")
    if resume:
        ours, info = holds_our_run(d) if d.is_dir() else (False, "it does not exist")
        if not ours:
            raise RunDirError(f"--resume: {d} holds no run ({info})")
        return info
    if d.is_dir() and any(d.iterdir()):
        ours, info = holds_our_run(d)
        if not overwrite:
            what = "holds another run" if ours else "is not a run directory"
            raise RunDirError(f"{d} is not empty ({what}); pass --overwrite to replace a run, "
                              "--resume to continue it, or choose another --out")
        if not ours:
            raise RunDirError(f"--overwrite refused: {d} does not hold a training run ({info}); "
                              "only a run directory is ever deleted: remove it yourself or choose another --out")
        if d.is_symlink():
            raise RunDirError(f"--overwrite refused: {d} is a symbolic link")
    return None


def prepare_run_dir(directory: Path, resume: bool, overwrite: bool) -> Optional[dict]:
    """Create ``directory`` for a new run, or check it for ``resume``.

    Returns the existing manifest when resuming, else ``None``.
    :class:`RunDirError` when the path is a file, when resuming a directory
    that holds no run of ours, when a new run would land in a non-empty
    directory without ``overwrite``, and when ``overwrite`` is asked of a
    directory that does not hold a run of ours, at any depth (nothing is
    deleted then).
    """
    d = Path(directory)
    old = check_run_dir(d, resume, overwrite)
    if resume:
        return old
    if d.is_dir() and any(d.iterdir()):
        shutil.rmtree(d)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:  # a parent is a file, no permission, ...
        raise RunDirError(f"cannot create the run directory {d}: {e.strerror or e}") from None
    return None


def write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON atomically (a temporary file renamed)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=str) + "\n")
    os.replace(tmp, path)


def find_layer(venv, cls):
    """The first layer of a VecEnv stack that is a ``cls``, else ``None``."""
    while venv is not None:
        if isinstance(venv, cls):
            return venv
        venv = getattr(venv, "venv", None)
    return None


def _algorithm_of(model) -> str:
    """The registered algorithm name of ``model``'s class."""
    from .algorithms import ALGORITHMS

    for name, algorithm in ALGORITHMS.items():
        if type(model) is algorithm.load_class():
            return name
    raise ValueError(f"{type(model).__name__} is not a registered algorithm")


def save_agent_files(model, venv, directory: Path, extra=()) -> list:
    """Save the agent in ``directory``: the pickle-free files
    (:func:`agents.artifacts.write_safe_agent`: what :func:`agents.load_policy`
    reads without ``trust_pickles``), and Stable-Baselines3's ``model.zip``
    and ``vecnormalize.pkl`` (when ``venv`` normalises; what resuming and
    ``PPO.load`` read); checksum them with ``extra`` (names of files
    already there); returns the checksummed names."""
    from stable_baselines3.common.vec_env import VecNormalize

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    model.save(directory / "model.zip")
    names = ["model.zip"]
    norm = find_layer(venv, VecNormalize)
    if norm is not None:
        norm.save(str(directory / "vecnormalize.pkl"))
        names.append("vecnormalize.pkl")
    names += write_safe_agent(model.policy, _algorithm_of(model), normalization_of(norm), directory)
    names += list(extra)
    write_checksums(directory, names)
    return names


# What a checkpoint holds besides the model: every random generator and
# the recurrent state, so a resumed run repeats an uninterrupted one.


def _rng_state(model) -> dict:
    import torch

    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
            "action_space": model.action_space.np_random.bit_generator.state}


def _set_rng_state(model, state: dict) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def _lstm_state(model):
    states = getattr(model, "_last_lstm_states", None)
    if states is None:
        return None
    return {"pi": [t.cpu().clone() for t in states.pi], "vf": [t.cpu().clone() for t in states.vf]}


def _set_lstm_state(model, saved) -> None:
    if saved is None:
        return
    from sb3_contrib.common.recurrent.type_aliases import RNNStates

    device = model.device
    model._last_lstm_states = RNNStates(tuple(t.to(device) for t in saved["pi"]),
                                        tuple(t.to(device) for t in saved["vf"]))


def save_checkpoint(run_dir: Path, model, progress: dict, keep: int) -> Path:
    """Checkpoint ``model`` (with its environment and every random
    generator) as ``checkpoints/step_<N>``; keeps the newest ``keep``."""
    from .vec_env import vec_env_state

    t = int(model.num_timesteps)
    root = Path(run_dir) / "checkpoints"
    final = root / f"step_{t:012d}"
    tmp = root / (final.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    extra = ["state.pkl"]
    if getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(tmp / "replay_buffer.pkl")
        extra.append("replay_buffer.pkl")
    state = {"num_timesteps": t, "rng": _rng_state(model), "env": vec_env_state(model.get_env()),
             "lstm": _lstm_state(model), "progress": dict(progress)}
    with open(tmp / "state.pkl", "wb") as f:
        pickle.dump(state, f)
    save_agent_files(model, model.get_env(), tmp, extra)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    latest_tmp = root / "latest.txt.tmp"
    latest_tmp.write_text(final.name + "\n")
    os.replace(latest_tmp, root / "latest.txt")
    for old in sorted(p for p in root.iterdir() if _STEP.fullmatch(p.name))[:-max(1, keep)]:
        shutil.rmtree(old)
    return final


def checkpoint_candidates(run_dir: Path) -> list:
    """Checkpoints to resume from, best first: ``latest.txt``'s, then the
    other complete ones, newest first."""
    root = Path(run_dir) / "checkpoints"
    steps = sorted((p for p in root.iterdir() if _STEP.fullmatch(p.name) and p.is_dir()), reverse=True) \
        if root.is_dir() else []
    latest = root / "latest.txt"
    if latest.is_file():
        named = root / latest.read_text().strip()
        if named in steps:
            steps.remove(named)
            steps.insert(0, named)
    return steps


def _load_one(checkpoint: Path, model_cls, venv, device: str, tensorboard_log: str):
    from .vec_env import set_vec_env_state

    verify_checksums(checkpoint, ["model.zip", "state.pkl"])
    # Checksums passed: a failure from here on is a checkpoint this code
    # cannot read (another version, a truncated write before hashing).
    try:
        with open(checkpoint / "state.pkl", "rb") as f:
            state = pickle.load(f)
        model = model_cls.load(checkpoint / "model.zip", env=venv, device=device, force_reset=False,
                               tensorboard_log=tensorboard_log)
        if (checkpoint / "replay_buffer.pkl").exists():
            model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        set_vec_env_state(venv, state["env"])
        _set_rng_state(model, state["rng"])
        _set_lstm_state(model, state["lstm"])
    except Exception as e:  # noqa: BLE001  any unreadable file is one unusable checkpoint
        raise ChecksumError(f"{checkpoint} does not load: {type(e).__name__}: {e}") from None
    return model, state


def load_checkpoint(run_dir: Path, model_cls, venv, device: str = "cpu",
                    warn: Callable[[str], None] = None, trust_pickles: bool = False) -> tuple:
    """Restore the newest usable checkpoint of ``run_dir`` into ``venv``:
    ``(model, state, checkpoint_path)``.  A checkpoint that fails is
    renamed ``<name>.unusable`` after a warning line (``warn``, default
    stderr) and the next older one is tried; :class:`RunDirError` when none
    is usable or there is none.

    A checkpoint is Stable-Baselines3's pickles (model, optimiser, replay
    buffer) and ``state.pkl``: unpickling runs any code their author put
    in them, so this refuses (:class:`RunDirError`) unless
    ``trust_pickles`` (``--trust-pickles``), and then warns once."""
    warn = warn or (lambda line: print(line, file=sys.stderr))
    candidates = checkpoint_candidates(run_dir)
    if not candidates:
        raise RunDirError(f"--resume: {run_dir} has no checkpoint yet")
    if not trust_pickles:
        raise RunDirError(f"--resume unpickles {Path(run_dir) / 'checkpoints'} (model.zip, state.pkl, ...), which "
                          "runs any code their author put in them; pass --trust-pickles (trust_pickles=True) if you "
                          "trust everyone who could write to that directory (see docs/agent-files.md)")
    warn_trusting_pickles(Path(run_dir) / "checkpoints", ["its checkpoints"])
    failures = []
    for i, checkpoint in enumerate(candidates):
        try:
            model, state = _load_one(checkpoint, model_cls, venv, device, str(Path(run_dir) / "tb"))
        except ChecksumError as e:
            failures.append(str(e))
            if i + 1 < len(candidates):
                unusable = checkpoint.with_name(checkpoint.name + ".unusable")
                if checkpoint.is_dir() and not unusable.exists():
                    os.replace(checkpoint, unusable)
                    where = f"moved to {unusable.name}"
                else:
                    where = "left in place"
                warn(f"warning: checkpoint {checkpoint.name} is unusable ({e}); {where}; "
                     f"resuming from {candidates[i + 1].name}")
            continue
        return model, state, checkpoint
    raise RunDirError(f"--resume: no usable checkpoint in {Path(run_dir) / 'checkpoints'}: " + "; ".join(failures))
