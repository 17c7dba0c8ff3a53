"""Train a PPO, SAC or RecurrentPPO agent on the satellite (Stable-Baselines3).

Read top to bottom: :class:`TrainArgs` (every option, documented), the
hyperparameter file (RL Zoo format, :func:`load_hyperparams`), the
environment factory (:func:`agents.vec_env.make_training_env`), the
callbacks (evaluation, checkpoints), and :func:`train`, the loop.

A run directory holds::

    run.json            manifest: arguments, hyperparameters, agent spec,
                        environment kwargs, versions, progress, wall-clock
    tb/                 TensorBoard logs
    eval.jsonl          one line per evaluation during training
    checkpoints/
      latest.txt        name of the newest complete checkpoint
      step_<N>/         model.zip, vecnormalize.pkl, state.pkl (RNG and
                        environment state), replay_buffer.pkl (SAC), SHA256SUMS
    best/               model.zip, vecnormalize.pkl, SHA256SUMS (best evaluation)
    final/              model.zip, vecnormalize.pkl, SHA256SUMS (end of training)

``--resume`` continues from ``checkpoints/latest.txt``: the model,
optimiser, replay buffer, normalisation statistics, simulator state
(satellites and their noise streams) and every random generator are
restored, so the continued run repeats an uninterrupted one up to
floating-point noise.  Timesteps count agent decisions summed over the
parallel environments (SB3's convention); one decision lasts
``decision_period`` simulated seconds.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
import os
import pickle
import platform
import random
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np

from sat_attitude_env import ENV_ID

__all__ = ["TrainArgs", "train", "load_hyperparams", "ALGOS", "HYPERPARAMS_DIR", "RunDirError",
           "write_checksums", "verify_checksums", "ChecksumError"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
ALGOS = ("ppo", "sac", "recurrent_ppo")
#: RL Zoo keys that describe the environment or the run, not the algorithm.
_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "normalize_kwargs", "env_wrapper",
             "env_kwargs", "frame_stack", "callback", "vec_env_wrapper", "monitor_kwargs")
_CHECKSUMS = "SHA256SUMS"


@dataclass
class TrainArgs:
    """Arguments of one training run (the ``sat-attitude train`` flags)."""

    algo: str = "ppo"
    """Algorithm: ``ppo``, ``sac`` (Stable-Baselines3) or ``recurrent_ppo`` (sb3-contrib)."""
    env: str = ENV_ID
    """Registered environment id; the hyperparameter file is keyed by it."""
    timesteps: Optional[int] = None
    """Total agent decisions over all environments; default the file's ``n_timesteps``."""
    seed: int = 0
    """Seed of the algorithm, the training satellites (``seed + i``) and torch."""
    n_envs: Optional[int] = None
    """Satellites simulated in parallel; default the file's ``n_envs``."""
    out: str = "runs/ppo"
    """Run directory (created); see the module docstring for its layout."""
    resume: bool = False
    """Continue the run in ``out`` from its latest checkpoint."""
    overwrite: bool = False
    """Delete ``out`` first when it holds another run."""
    hyperparams: Optional[str] = None
    """RL Zoo YAML file; default ``agents/hyperparams/<algo>.yml``."""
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
    default (benchmark) configuration at the agent's decision period."""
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
    stop_after: Optional[int] = None
    """Stop after this many timesteps without finishing, as if killed (tests)."""
    command: Optional[str] = field(default=None, repr=False)
    """The command line, recorded in the manifest."""


class RunDirError(RuntimeError):
    """The output directory cannot be used as asked (another run, nothing to resume)."""


class ChecksumError(RuntimeError):
    """A file does not match the SHA-256 checksum recorded for it."""


# Hyperparameters (RL Zoo format)


def _schedule(value):
    """RL Zoo's ``lin_<x>``: linear decay from ``x`` to 0."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def _policy_kwargs(value):
    if isinstance(value, dict) or value is None:
        return dict(value or {})
    import torch.nn as nn

    # RL Zoo writes policy_kwargs as "dict(...)" Python; our own files only.
    return eval(value, {"__builtins__": {}}, {"dict": dict, "nn": nn})  # noqa: S307


def load_hyperparams(algo: str, env_id: str, path: Optional[str] = None) -> dict:
    """The entry for ``env_id`` in an RL Zoo hyperparameter file, parsed into
    ``{"algo_kwargs", "policy", "n_envs", "n_timesteps", "normalize",
    "agent", "env_kwargs", "raw"}``; ``ValueError`` when the entry is
    missing or malformed."""
    import yaml

    if algo not in ALGOS:
        raise ValueError(f"algo={algo!r}: must be one of {ALGOS}")
    path = Path(path) if path else HYPERPARAMS_DIR / f"{algo}.yml"
    with open(path) as f:
        table = yaml.safe_load(f)
    if env_id not in (table or {}):
        raise ValueError(f"{path} has no entry for {env_id!r} (entries: {sorted(table or {})})")
    raw = dict(table[env_id])
    normalize = raw.get("normalize", False)
    if isinstance(normalize, str):
        normalize = ast.literal_eval(normalize)
    if normalize is True:
        normalize = {}
    elif normalize is False:
        normalize = None
    if normalize is not None and "normalize_kwargs" in raw:
        normalize = dict(normalize) | dict(raw["normalize_kwargs"])
    agent = {}
    wrappers = raw.get("env_wrapper") or []
    if not isinstance(wrappers, list):
        wrappers = [wrappers]
    for w in wrappers:
        name, kwargs = (next(iter(w.items())) if isinstance(w, dict) else (w, {}))
        if name != "agents.wrappers.AgentWrapper":
            raise ValueError(f"{path}: env_wrapper {name!r} is not supported by agents.train "
                             "(only agents.wrappers.AgentWrapper)")
        agent = dict((kwargs or {}).get("spec", {}))
    algo_kwargs = {k: v for k, v in raw.items() if k not in _ZOO_KEYS}
    for key in ("learning_rate", "clip_range"):
        if key in algo_kwargs:
            algo_kwargs[key] = _schedule(algo_kwargs[key])
    algo_kwargs["policy_kwargs"] = _policy_kwargs(raw.get("policy_kwargs"))
    for key in ("train_freq",):
        if isinstance(algo_kwargs.get(key), list):
            algo_kwargs[key] = tuple(algo_kwargs[key])
    return {
        "algo_kwargs": algo_kwargs,
        "policy": raw.get("policy", "MlpLstmPolicy" if algo == "recurrent_ppo" else "MlpPolicy"),
        "n_envs": int(raw.get("n_envs", 1)),
        "n_timesteps": int(float(raw.get("n_timesteps", 1e6))),
        "normalize": normalize,
        "agent": agent,
        "env_kwargs": dict(raw.get("env_kwargs") or {}),
        "raw": raw,
    }


def algorithm_class(algo: str):
    if algo == "ppo":
        from stable_baselines3 import PPO
        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC
        return SAC
    if algo == "recurrent_ppo":
        from sb3_contrib import RecurrentPPO
        return RecurrentPPO
    raise ValueError(f"algo={algo!r}: must be one of {ALGOS}")


# Checksums


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_checksums(directory: Path, names=None) -> Path:
    """Write ``directory/SHA256SUMS`` (``sha256sum`` format) for ``names``
    (default: every file below it but the sums file)."""
    directory = Path(directory)
    if names is None:
        names = sorted(str(p.relative_to(directory)) for p in directory.rglob("*")
                       if p.is_file() and p.name != _CHECKSUMS)
    lines = [f"{_sha256(directory / n)}  {n}\n" for n in names]
    target = directory / _CHECKSUMS
    target.write_text("".join(lines))
    return target


def verify_checksums(directory: Path, required=()) -> dict:
    """Check every file listed in ``directory/SHA256SUMS`` and that each of
    ``required`` is listed; raise :class:`ChecksumError` naming the file
    otherwise.  Returns ``{name: sha256}``.  Call before unpickling."""
    directory = Path(directory)
    sums_path = directory / _CHECKSUMS
    if not sums_path.is_file():
        raise ChecksumError(f"{sums_path} is missing: refusing to unpickle files that are not checksummed")
    sums = {}
    for line in sums_path.read_text().splitlines():
        if not line.strip():
            continue
        digest, _, name = line.partition("  ")
        sums[name.strip()] = digest.strip()
    for name in required:
        if name not in sums:
            raise ChecksumError(f"{directory / name} is not listed in {sums_path}")
    for name, digest in sums.items():
        path = directory / name
        if not path.is_file():
            raise ChecksumError(f"{path} is missing (listed in {sums_path})")
        if _sha256(path) != digest:
            raise ChecksumError(f"{path} does not match its SHA-256 in {sums_path}: "
                                "the file is corrupt or was changed")
    return sums


# Checkpoints


def _rng_state(model) -> dict:
    import torch

    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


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


def _save_agent_files(model, venv, directory: Path) -> None:
    from stable_baselines3.common.vec_env import VecNormalize

    directory.mkdir(parents=True, exist_ok=True)
    model.save(directory / "model.zip")
    vn = _find(venv, VecNormalize)
    if vn is not None:
        vn.save(str(directory / "vecnormalize.pkl"))


def _find(venv, cls):
    while venv is not None:
        if isinstance(venv, cls):
            return venv
        venv = getattr(venv, "venv", None)
    return None


def _make_callback(run: "Run"):
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCallback(BaseCallback):
        def _on_rollout_start(self) -> None:
            t = self.model.num_timesteps
            if run.args.eval_freq and t - run.progress["last_eval"] >= run.args.eval_freq:
                run.evaluate(self.model, self.logger)
            if t - run.progress["last_checkpoint"] >= run.args.checkpoint_freq:
                run.checkpoint(self.model)

        def _on_step(self) -> bool:
            stop = run.args.stop_after
            return not (stop is not None and self.model.num_timesteps >= stop)

    return TrainingCallback()


class Run:
    """One run directory: manifest, environments, evaluation, checkpoints."""

    def __init__(self, args: TrainArgs):
        self.args = args
        self.dir = Path(args.out)
        self.hp = load_hyperparams(args.algo, args.env, args.hyperparams)
        self.n_envs = int(args.n_envs or self.hp["n_envs"])
        self.timesteps = int(args.timesteps or self.hp["n_timesteps"])
        self.gamma = float(self.hp["algo_kwargs"].get("gamma", 0.99))
        self.progress = {"last_eval": 0, "last_checkpoint": 0, "best_score": None, "wall_clock_s": 0.0}

    # Manifest

    def identity(self) -> dict:
        """What makes two invocations the same run (compared on --resume)."""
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

        from .wrappers import AgentSpec, training_env_kwargs
        from .vec_env import env_kwargs_for

        spec = AgentSpec.from_dict(self.hp["agent"])
        return {
            "format": 1,
            "status": status,
            **self.identity(),
            "timesteps": self.timesteps,
            "num_timesteps": int(model.num_timesteps) if model is not None else 0,
            # A residual agent trains on the 1-s simulator and holds each
            # decision itself; the others hold it in the simulator's period.
            "simulated_seconds_per_timestep": float(
                spec.decision_period if spec.residual else
                training_env_kwargs(env_kwargs_for(self.args.env, self.hp["env_kwargs"]), spec)
                .get("control_period", 1.0)),
            "agent": spec.to_dict(),
            "env_kwargs": self.hp["env_kwargs"],
            "normalize": self.hp["normalize"],
            "policy": self.hp["policy"],
            "recurrent": self.args.algo == "recurrent_ppo",
            "command": self.args.command,
            "args": {k: v for k, v in dataclasses.asdict(self.args).items() if k != "command"},
            "progress": self.progress,
            "versions": {"python": platform.python_version(), "torch": torch.__version__,
                         "stable_baselines3": stable_baselines3.__version__,
                         "gymnasium": gymnasium.__version__, "numpy": np.__version__},
        }

    def write_manifest(self, status: str, model=None) -> None:
        tmp = self.dir / "run.json.tmp"
        tmp.write_text(json.dumps(self.manifest(status, model), indent=2, default=str) + "\n")
        os.replace(tmp, self.dir / "run.json")

    def prepare_dir(self) -> Optional[Path]:
        """Create or check the run directory; returns the checkpoint to resume
        from (``None`` for a fresh run)."""
        d, args = self.dir, self.args
        manifest_path = d / "run.json"
        if args.resume:
            if not manifest_path.is_file():
                raise RunDirError(f"--resume: {d} holds no run (no run.json)")
            old = json.loads(manifest_path.read_text())
            mine = self.identity()
            diff = sorted(k for k in mine if json.dumps(old.get(k), sort_keys=True, default=str)
                          != json.dumps(mine[k], sort_keys=True, default=str))
            if diff:
                raise RunDirError(f"--resume: {d} holds another run (differs in {diff})")
            self.timesteps = int(args.timesteps or old.get("timesteps") or self.timesteps)
            latest = d / "checkpoints" / "latest.txt"
            if not latest.is_file():
                raise RunDirError(f"--resume: {d} has no checkpoint yet (no checkpoints/latest.txt)")
            self.progress = dict(old.get("progress", self.progress))
            return d / "checkpoints" / latest.read_text().strip()
        if d.exists() and any(d.iterdir()):
            if not args.overwrite:
                raise RunDirError(f"{d} is not empty (holds another run); pass --overwrite to replace "
                                  "it or --resume to continue it")
            shutil.rmtree(d)
        d.mkdir(parents=True, exist_ok=True)
        return None

    # Environments

    def make_env(self):
        from .vec_env import make_training_env

        return make_training_env(self.args.env, self.n_envs, self.hp["env_kwargs"], self.hp["agent"],
                                 self.hp["normalize"], self.gamma)

    def evaluate(self, model, logger) -> dict:
        """Deterministic episodes on the environment's default configuration
        (the benchmark's physics, noise and disturbances) at the agent's
        decision period; logs return, max |angle| per axis after the
        environment's ``settle_time`` (2000 s) and terminations."""
        from stable_baselines3.common.vec_env import VecNormalize

        from .vec_env import agent_sat_vec_env
        from .wrappers import AgentSpec, VecAgentWrapper

        args = self.args
        # Scored on the environment's own reward: no training-only shaping.
        spec = dataclasses.replace(AgentSpec.from_dict(self.hp["agent"]), reward_scales=())
        env = VecAgentWrapper(agent_sat_vec_env(args.eval_episodes, args.env,
                                                {"episode_orbits": args.eval_orbits}, spec,
                                                info_keys=("attitude", "time")), spec)
        from sat_attitude_env import SatelliteConfig

        settle = SatelliteConfig().settle_time
        env.seed(args.eval_seed)
        obs = env.reset()
        norm = _find(model.get_env(), VecNormalize)
        n = args.eval_episodes
        done_mask = np.zeros(n, dtype=bool)
        returns = np.zeros(n)
        worst = np.zeros((n, 3))
        terminated = np.zeros(n, dtype=bool)
        state, starts = None, np.ones(n, dtype=bool)
        while not done_mask.all():
            x = norm.normalize_obs(obs) if norm is not None else obs
            action, state = model.predict(x, state=state, episode_start=starts, deterministic=True)
            obs, reward, dones, infos = env.step(action)
            starts = dones
            live = ~done_mask
            returns[live] += reward[live]
            for i in np.flatnonzero(live):
                if infos[i]["time"] > settle:
                    worst[i] = np.maximum(worst[i], np.abs(infos[i]["attitude"]))
                if dones[i]:
                    terminated[i] = not infos[i]["TimeLimit.truncated"]
            done_mask |= dones
        score = float(worst.max(axis=1).mean() + terminated.sum())
        result = {"timesteps": int(model.num_timesteps), "mean_return": float(returns.mean()),
                  "max_abs_angle_rad": dict(zip(("yaw", "roll", "pitch"), worst.max(axis=0).tolist())),
                  "terminations": int(terminated.sum()), "score": score, "wall_clock_s": self.elapsed()}
        for k, v in result["max_abs_angle_rad"].items():
            logger.record(f"eval/max_abs_{k}", v)
        logger.record("eval/mean_return", result["mean_return"])
        logger.record("eval/terminations", result["terminations"])
        with open(self.dir / "eval.jsonl", "a") as f:
            f.write(json.dumps(result) + "\n")
        self.progress["last_eval"] = int(model.num_timesteps)
        best = self.progress.get("best_score")
        if best is None or score < best:
            self.progress["best_score"] = score
            self.progress["best_timesteps"] = int(model.num_timesteps)
            best_dir = self.dir / "best"
            _save_agent_files(model, model.get_env(), best_dir)
            write_checksums(best_dir, ["model.zip"] + (["vecnormalize.pkl"] if norm is not None else []))
        env.close()
        return result

    # Checkpoints

    def elapsed(self) -> float:
        return self.progress.get("wall_clock_s", 0.0) + (time.perf_counter() - self._t0)

    def checkpoint(self, model) -> Path:
        from .vec_env import vec_env_state

        t = int(model.num_timesteps)
        root = self.dir / "checkpoints"
        final = root / f"step_{t:012d}"
        tmp = root / (final.name + ".tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        _save_agent_files(model, model.get_env(), tmp)
        names = ["model.zip", "state.pkl"]
        if (tmp / "vecnormalize.pkl").exists():
            names.append("vecnormalize.pkl")
        if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
            model.save_replay_buffer(tmp / "replay_buffer.pkl")
            names.append("replay_buffer.pkl")
        self.progress["last_checkpoint"] = t
        self.progress["wall_clock_s"] = self.elapsed()
        self.progress["checkpoint_timesteps"] = t
        self._t0 = time.perf_counter()
        state = {"num_timesteps": t, "rng": _rng_state(model), "env": vec_env_state(model.get_env()),
                 "lstm": _lstm_state(model), "progress": dict(self.progress)}
        with open(tmp / "state.pkl", "wb") as f:
            pickle.dump(state, f)
        write_checksums(tmp, names)
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
        latest_tmp = root / "latest.txt.tmp"
        latest_tmp.write_text(final.name + "\n")
        os.replace(latest_tmp, root / "latest.txt")
        kept = sorted(p for p in root.iterdir() if p.is_dir() and p.name.startswith("step_")
                      and not p.name.endswith(".tmp"))
        for old in kept[:-max(1, self.args.keep_checkpoints)]:
            shutil.rmtree(old)
        self.write_manifest("running", model)
        return final

    def restore(self, model_cls, checkpoint: Path, venv):
        from .vec_env import set_vec_env_state

        required = ["model.zip", "state.pkl"]
        try:
            verify_checksums(checkpoint, required)
        except ChecksumError as e:
            raise ChecksumError(f"cannot resume from {checkpoint}: {e}") from None
        with open(checkpoint / "state.pkl", "rb") as f:
            state = pickle.load(f)
        model = model_cls.load(checkpoint / "model.zip", env=venv, device=self.args.device,
                               force_reset=False, tensorboard_log=str(self.dir / "tb"))
        if (checkpoint / "replay_buffer.pkl").exists():
            model.load_replay_buffer(checkpoint / "replay_buffer.pkl")
        set_vec_env_state(venv, state["env"])
        _set_rng_state(model, state["rng"])
        _set_lstm_state(model, state["lstm"])
        self.progress = dict(state["progress"])
        return model


def train(args: TrainArgs):
    """Run (or resume) one training run; returns the trained model.

    Raises :class:`RunDirError` for an output directory that holds another
    run (without ``overwrite``) or nothing to resume, and
    :class:`ChecksumError` for a corrupt checkpoint.
    """
    import torch

    torch.set_num_threads(max(1, int(args.torch_threads)))
    run = Run(args)
    checkpoint = run.prepare_dir()
    run._t0 = time.perf_counter()
    model_cls = algorithm_class(args.algo)
    venv = run.make_env()
    if checkpoint is None:
        model = model_cls(run.hp["policy"], venv, seed=args.seed, verbose=args.verbose,
                          tensorboard_log=str(run.dir / "tb"), device=args.device,
                          **run.hp["algo_kwargs"])
        run.write_manifest("running", model)
    else:
        model = run.restore(model_cls, checkpoint, venv)
        run.write_manifest("running", model)
    remaining = run.timesteps - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=_make_callback(run), reset_num_timesteps=checkpoint is None,
                    tb_log_name=args.algo, progress_bar=args.progress_bar)
    run.progress["wall_clock_s"] = run.elapsed()
    run._t0 = time.perf_counter()
    if args.stop_after is not None and model.num_timesteps < run.timesteps:
        run.write_manifest("interrupted", model)
        venv.close()
        return model
    final = run.dir / "final"
    _save_agent_files(model, venv, final)
    write_checksums(final, sorted(p.name for p in final.iterdir() if p.name != _CHECKSUMS))
    run.write_manifest("finished", model)
    venv.close()
    return model


def main(argv=None) -> int:
    from .cli import main as cli_main

    return cli_main(["train", *(argv if argv is not None else sys.argv[1:])])
