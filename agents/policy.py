"""A trained Stable-Baselines3 model as a :class:`sat_attitude_env.policy.Policy`.

:func:`load_policy` finds the model, its observation-normalisation
statistics and the run manifest (``run.json``: algorithm, environment id,
agent spec), verifies SHA-256 checksums *before* anything is read, checks
the spaces, and returns an :class:`AgentPolicy` that the evaluator drives
at the environment's 1-s control period: it replays the agent's decision
period (holding each action), history and action scaling exactly as
:mod:`agents.wrappers` applied them in training.

What ``source`` names (one rule, so a directory can never stand in for a
shipped agent):

* a ``str`` without a path separator (``"ppo"``, ``"ppo_residual"``) is
  the *name* of a shipped agent, ``agents/pretrained/<name>/``, whatever
  the working directory holds; a name that is not shipped is an error
  (give a directory of that name as ``"./ppo"``);
* anything else is a *path*: a ``pathlib.Path``, ``"."``/``".."``, or a
  string with a separator (``"runs/ppo"``, ``"./ppo"``): a run directory
  (its ``final/`` model, or ``best/`` with ``which="best"``), or an
  agent directory (:mod:`agents.artifacts`).

Trust (``docs/agent-files.md``): an agent is read from
``policy.safetensors``, ``policy.json`` and ``normalize.json``, which are
parsed, never executed.  A directory with only Stable-Baselines3's pickles
(an older run) is refused unless the caller passes ``trust_pickles=True``:
unpickling runs any code the file's author put in it.  Checksums are
verified first: a shipped agent against the package's own manifest,
``agents/pretrained/SHA256SUMS``; a path against the ``SHA256SUMS`` in its
own directory, which detects corruption (a truncated copy, a changed
byte), *not* tampering, since whoever can change a file can re-hash it.
Missing, corrupt or unlisted files raise :class:`AgentLoadError`; so do
files that do not decode.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import gymnasium as gym
import numpy as np

import sat_attitude_env  # noqa: F401  (registers the environment ids)

from .algorithms import get_algorithm
from .artifacts import (NORMALIZE_FILE, POLICY_FILE, SAFE_FILES, has_safe_agent, normalization_stats,
                        read_pickled_agent, read_safe_agent, warn_trusting_pickles)
from .checksums import SUMS_NAME, verify_checksums
from .errors import AgentLoadError, ChecksumError
from .rundir import find_layer
from .spec import ACTION_DIM, AgentSpec, HistoryBuffer

__all__ = ["AgentPolicy", "AgentLoadError", "load_policy", "policy_for_model", "PRETRAINED_DIR", "ACTOR_FILES",
           "pretrained_names", "is_shipped_name"]

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
#: A linear actor's files (:func:`agents.linear_actor.save_actor`).
ACTOR_FILES = ("actor.json", "actor.npz")


class AgentPolicy:
    """A trained agent behind the :class:`~sat_attitude_env.policy.Policy` interface.

    Arguments:
        model: the SB3 model (``PPO``, ``SAC`` or ``RecurrentPPO``), or a
            :class:`agents.artifacts.LoadedModel`: anything with the SB3
            ``policy`` and ``predict``.
        spec: the :class:`~agents.wrappers.AgentSpec` it was trained with.
        env_id: the environment whose observations it expects.
        env_obs_dim: size of that environment's observation.
        obs_mean, obs_var, clip_obs, epsilon: ``VecNormalize`` observation
            statistics (``None`` when training did not normalise).
        name: shown in tables.
        deterministic: use the policy's mean action (evaluation default).
        observation_names: names of the ``env_obs_dim`` observation entries.
        control_period: the environment's control period, s (the time
            between two ``act`` calls), for ``spec.filters``; default: that
            of ``env_id``'s registered configuration.
        direct_actor: act through :func:`agents.inference.extract_actor`,
            the compiled float64 actor (with the normalisation above): the
            same digits on every x86-64 CPU, equal to ``model.predict``'s
            float32 actions within float32 rounding; ``False``, or an actor
            it does not reproduce, acts through ``model.predict``.  The
            compiled actor copies the weights at every :meth:`reset`.

    ``act(obs)`` takes environment observations ``(n, env_obs_dim)`` every
    control period and returns environment actions ``(n, 6)`` in
    ``[-1, 1]``: a new agent decision every ``spec.decision_period`` calls,
    held in between; for a residual agent (``spec.residual``) added to the
    base controller's action, which runs every call.  Between decisions a
    stand-alone agent only checks the observation (shape, finite; it does not
    use it) and returns its held action.
    """

    def __init__(self, model, spec: AgentSpec, env_id: str, env_obs_dim: int,
                 obs_mean=None, obs_var=None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 name: str = "agent", deterministic: bool = True, observation_names=None,
                 direct_actor: bool = True, control_period: Optional[float] = None):
        self.model = model
        # The harness hands a policy the observation columns it names.
        self.observation_names = None if observation_names is None else tuple(observation_names)
        self.spec = spec
        self.env_id = env_id
        self.env_obs_dim = int(env_obs_dim)
        if control_period is None and spec.filters:
            control_period = _env_layout(env_id)[2]
        self.control_period = control_period
        self.name = name
        self.deterministic = deterministic
        self.recurrent = hasattr(getattr(model, "policy", model), "lstm_actor")
        # An asymmetric critic's privileged columns follow the agent
        # observation in training; the actor reads (and is given) only the latter.
        self._actor_dim = spec.actor_dim(self.env_obs_dim)
        k = self._actor_dim
        self._mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)[:k]
        self._std = None if obs_var is None else np.sqrt(np.asarray(obs_var, dtype=np.float64)[:k] + epsilon)
        self._clip = float(clip_obs)
        self._scale = spec.action_scale.astype(np.float32)
        self._base = None
        if spec.residual:
            from .residual import check_base_controller, make_base_controller

            check_base_controller(spec.residual, env_id)
            self._base = make_base_controller(spec.residual)
        # The compiled deterministic actor: CPU-independent digits, and
        # without predict()'s per-call overhead.
        self._actor = None
        if direct_actor and deterministic:
            from .inference import UnsupportedActor, extract_actor

            try:
                self._actor = extract_actor(model, self._mean, self._std, self._clip)
            except UnsupportedActor:
                self._actor = None
        self.reset()

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        self.num_envs = int(num_envs)
        self._history = HistoryBuffer(self.num_envs, self.env_obs_dim, self.spec, self.control_period)
        self._calls = 0
        self._agent_action = np.zeros((self.num_envs, ACTION_DIM), dtype=np.float32)
        self._out = self._agent_action
        self._lstm = None
        if self._actor is not None:
            self._actor.reset()
        if self._base is not None:
            self._base.reset(seed=seed, num_envs=self.num_envs)

    def act(self, observation: np.ndarray) -> np.ndarray:
        if self._calls % self.spec.decision_period and self._base is None:
            # Between decisions a stand-alone agent holds its action: the
            # observation is only checked (shape, finite), not used.
            # (A bad one goes on to the full path, which names the problem.)
            shape = np.shape(observation)
            if np.isfinite(observation).all():
                if shape == (self.num_envs, self.env_obs_dim):
                    self._calls += 1
                    return self._out.copy()
                if shape == (self.env_obs_dim,) and self.num_envs == 1:
                    self._calls += 1
                    return self._out[0].copy()
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.env_obs_dim:
            raise ValueError(f"{self.name}: observation must have shape (n, {self.env_obs_dim}) "
                             f"(made for {self.env_id}), got {np.asarray(observation).shape}")
        if obs.shape[0] != self.num_envs:
            if self._calls:
                raise ValueError(f"{self.name}: got {obs.shape[0]} observations after reset(num_envs="
                                 f"{self.num_envs}); call reset() first")
            self.reset(num_envs=obs.shape[0])
        decide = self._calls % self.spec.decision_period == 0
        if not np.isfinite(obs).all():
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(obs))[0])
            raise ValueError(f"{self.name}: observation must be finite, got {obs[bad]!r} at index {bad}")
        if decide:
            self._decide(obs)
        self._calls += 1
        out = self._out
        if self._base is not None:
            out = np.clip(np.asarray(self._base.act(obs), dtype=np.float32) + out, -1.0, 1.0)
        else:
            out = out.copy()
        return out[0] if single else out

    def _decide(self, obs: np.ndarray) -> None:
        """A new agent action from ``obs`` (float32, ``(n, env_obs_dim)``)."""
        first = self._calls == 0
        if first:
            self._history.reset(obs)
        else:
            self._history.push(obs, self._agent_action)
        x = self._history.stacked()
        starts = np.full(self.num_envs, first)
        if self._actor is not None:
            # The compiled actor normalises, in float64.
            self._set_action(self._actor.act(x, starts))
            return
        if self._mean is not None:
            x = np.clip((x - self._mean) / self._std, -self._clip, self._clip).astype(np.float32)
        if self.spec.privileged:
            # predict() takes the training layout; the actor ignores the padding.
            x = np.concatenate([x, np.zeros((len(x), self.spec.privileged_dim), dtype=np.float32)], axis=1)
            action, _ = self.model.predict(x, deterministic=self.deterministic)
        elif self.recurrent:
            action, self._lstm = self.model.predict(x, state=self._lstm, episode_start=starts,
                                                    deterministic=self.deterministic)
        else:
            action, _ = self.model.predict(x, deterministic=self.deterministic)
        self._set_action(action)

    def _set_action(self, action) -> None:
        # Rounded to float32 once: the history stacks what training stacked.
        self._agent_action = np.clip(np.asarray(action, dtype=np.float32).reshape(self.num_envs, ACTION_DIM),
                                     -1.0, 1.0)
        self._out = self._agent_action * self._scale

    def diagnostics(self) -> dict:
        """The base controller's estimates for a residual agent; else empty."""
        return self._base.diagnostics() if self._base is not None else {}


def pretrained_names() -> list:
    """Names of the agents shipped under ``agents/pretrained/``."""
    if not PRETRAINED_DIR.is_dir():
        return []
    return sorted(p.name for p in PRETRAINED_DIR.iterdir() if _is_agent_dir(p))


def _is_agent_dir(path: Path) -> bool:
    """Whether ``path`` holds an agent's files (safe, pickled, or a
    :mod:`agents.linear_actor` actor)."""
    return has_safe_agent(path) or (path / "model.zip").is_file() or (path / ACTOR_FILES[0]).is_file()


def is_shipped_name(source) -> bool:
    """Whether :func:`load_policy` reads ``source`` as a shipped agent's name
    (a ``str`` without a path separator, other than ``"."`` and ``".."``)
    rather than as a path; see the module docstring."""
    if not isinstance(source, str) or source in ("", ".", ".."):
        return False
    separators = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    return not any(sep in source for sep in separators)


def _run_dir_of(model_dir: Path) -> Optional[Path]:
    """The run directory a model directory sits in (``final/``, ``best/``,
    ``checkpoints/step_<N>/``), else ``None``."""
    for up in (model_dir.parent, model_dir.parent.parent):
        if (up / "run.json").is_file():
            return up
    return None


def _resolve(source, which: str):
    """``(model_dir, manifest_path, checksum_root, prefix, name)``."""
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(f"source={source!r}: must be a shipped agent's name or a path")
    if not is_shipped_name(source):
        path = Path(source).expanduser()
        if path.is_dir() and path.resolve().parent == PRETRAINED_DIR.resolve():
            # A shipped agent's own directory: checked against the package's manifest.
            source = path.resolve().name
    if is_shipped_name(source):
        shipped = pretrained_names()
        if source not in shipped:
            hint = (f"; for the directory {source!r} here, write './{source}'" if Path(source).is_dir() else "")
            raise AgentLoadError(f"{source!r} is not a shipped agent (shipped: {', '.join(shipped) or 'none'}){hint}")
        model_dir = PRETRAINED_DIR / source
        return model_dir, model_dir / "run.json", PRETRAINED_DIR, f"{source}/", source
    path = Path(source).expanduser()
    if not path.exists():
        raise AgentLoadError(f"no agent at {str(source)!r}: no such file or directory")
    if path.is_file():
        path = path.parent
    if not _is_agent_dir(path) and _is_agent_dir(path / which):
        path = path / which
    if not _is_agent_dir(path):
        raise AgentLoadError(f"{path} holds no agent ({POLICY_FILE}, {ACTOR_FILES[0]} or model.zip; a run "
                             f"directory has them in {which}/ once training has finished)")
    # run.json sits beside model.zip, or in the run directory above final/,
    # best/ or checkpoints/step_<N>/.
    run_dir = path if (path / "run.json").is_file() else _run_dir_of(path)
    manifest = (run_dir or path) / "run.json"
    resolved = path.resolve()
    if run_dir is None or run_dir.resolve() == resolved:
        name = resolved.name
    elif resolved.name == "final":
        name = run_dir.resolve().name
    else:
        name = f"{run_dir.resolve().name}/{resolved.name}"
    return path, manifest, path, "", name


def _verify(root: Path, prefix: str, names) -> None:
    try:
        sums = verify_checksums(root)
    except ChecksumError as e:
        hint = " (pass verify=False to load files you produced and trust)" if "missing" in str(e) else ""
        raise AgentLoadError(f"{e}{hint}") from None
    for name in names:
        if prefix + name not in sums:
            raise AgentLoadError(f"{root / (prefix + name)} is not listed in {root / SUMS_NAME}: refusing to load it")


def _env_layout(env_id: str):
    """The observation space, observation names and control period (s) of ``env_id``."""
    from .vec_env import env_kwargs_for

    env = gym.make(env_id, **env_kwargs_for(env_id, {}))
    try:
        return env.observation_space, env.unwrapped.observation_names, env.unwrapped.config.control_period
    finally:
        env.close()


def policy_for_model(model, spec: AgentSpec, env_id: str, name: str = "agent",
                     deterministic: bool = True) -> AgentPolicy:
    """An :class:`AgentPolicy` acting with a model being trained, with the
    current statistics of its environment's ``VecNormalize`` (if any)."""
    from stable_baselines3.common.vec_env import VecNormalize

    space, names, period = _env_layout(env_id)
    norm = find_layer(model.get_env(), VecNormalize)
    stats = {}
    if norm is not None and norm.norm_obs:
        stats = dict(obs_mean=norm.obs_rms.mean.copy(), obs_var=norm.obs_rms.var.copy(), clip_obs=norm.clip_obs,
                     epsilon=norm.epsilon)
    return AgentPolicy(model, spec, env_id, space.shape[0], name=name, deterministic=deterministic,
                       observation_names=names, control_period=period, **stats)


def load_policy(source, name: Optional[str] = None, which: str = "final", verify: bool = True,
                deterministic: bool = True, trust_pickles: bool = False) -> AgentPolicy:
    """Load a trained agent as an :class:`AgentPolicy` (a linear actor: below).

    Args:
        source: a shipped agent's name (``"ppo_residual"``), or a path: a run
            directory or an agent directory (``policy.safetensors`` and
            ``policy.json``, or an older one with only ``model.zip``).  A
            ``str`` without a path separator is always a name; write
            ``"./ppo"`` for a directory called ``ppo``.
        name: the policy's display name (default: the shipped name, or the
            run directory's name for a path; ``<run>/best`` for its best model).
        which: inside a run directory, ``"final"`` or ``"best"``.
        verify: check SHA-256 sums before reading.  For a path this detects
            corruption, not tampering (the sums sit beside the files).
            Shipped agents are checked against the package's own
            ``agents/pretrained/SHA256SUMS``.
        deterministic: act with the policy's mean action.
        trust_pickles: a directory without the safe files (an older run)
            loads only with this: it unpickles ``model.zip`` and
            ``vecnormalize.pkl``, which runs any code their author put in
            them, and warns (:class:`agents.artifacts.PickleTrustWarning`).
            A directory with the safe files never unpickles anything.

    A directory holding ``actor.json`` is a linear actor
    (:func:`agents.linear_actor.load_actor`, no pickles, no torch): it is
    returned as that :class:`~agents.linear_actor.LinearActor`, which has
    the attributes the harness reads (``name``, ``env_id``,
    ``observation_names``, ``config``).

    Raises :class:`AgentLoadError` (one line, naming the file) for anything
    that cannot be loaded.  See ``docs/agent-files.md``.
    """
    if which not in ("final", "best"):
        raise ValueError(f"which={which!r}: must be 'final' or 'best'")
    model_dir, manifest_path, root, prefix, default_name = _resolve(source, which)
    if (model_dir / ACTOR_FILES[0]).is_file():
        from .linear_actor import load_actor

        if root is PRETRAINED_DIR:
            # Checked against the package's manifest; the directory has none of its own.
            if verify:
                _verify(root, prefix, list(ACTOR_FILES) + ["run.json"])
            return load_actor(model_dir, name=name or default_name, verify=False)
        return load_actor(model_dir, name=name or default_name, verify=verify)
    if not manifest_path.is_file():
        raise AgentLoadError(f"{manifest_path} is missing: the run manifest says how the agent was trained")
    safe = has_safe_agent(model_dir)
    if safe:
        has_norm = (model_dir / NORMALIZE_FILE).is_file()
        files = list(SAFE_FILES) + ([NORMALIZE_FILE] if has_norm else [])
    else:
        has_norm = (model_dir / "vecnormalize.pkl").is_file()
        files = ["model.zip"] + (["vecnormalize.pkl"] if has_norm else [])
        if not trust_pickles:
            raise AgentLoadError(
                f"{model_dir} holds only pickled agent files ({', '.join(files)}), and unpickling runs whatever "
                "code their author put in them (SHA256SUMS beside them cannot tell who that was). Load it with "
                "trust_pickles=True (--trust-pickles) only if you trust everyone who could write to it; "
                "see docs/agent-files.md")
    shipped = root is PRETRAINED_DIR
    if verify and shipped:
        # The package's manifest covers run.json too: checked before it is read.
        _verify(root, prefix, files + ["run.json"])
    try:
        manifest = json.loads(manifest_path.read_text())
        algo, env_id = manifest["algo"], manifest["env"]
        spec = AgentSpec.from_dict(manifest.get("agent", {}))
        get_algorithm(algo)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as e:
        raise AgentLoadError(f"{manifest_path} is not a valid run manifest: {type(e).__name__}: {e}") from None
    if manifest.get("normalize") is not None and not has_norm:
        missing = NORMALIZE_FILE if safe else "vecnormalize.pkl"
        raise AgentLoadError(f"{model_dir / missing} is missing: the agent was trained with "
                             "observation normalisation and cannot act without its statistics")
    if verify and not shipped:
        _verify(root, prefix, files)
    try:
        env_space, observation_names, control_period = _env_layout(env_id)
    except ValueError as e:
        raise AgentLoadError(f"{manifest_path}: {e}") from None
    expected = spec.observation_space(env_space)

    if safe:
        model, normalization = read_safe_agent(model_dir, algo)
        model_file, norm_file = model_dir / POLICY_FILE, model_dir / NORMALIZE_FILE
    else:
        warn_trusting_pickles(model_dir, files)
        model, normalization = read_pickled_agent(model_dir, algo)
        model_file, norm_file = model_dir / "model.zip", model_dir / "vecnormalize.pkl"
    if model.observation_space.shape != expected.shape:
        raise AgentLoadError(f"{model_file} expects observations of shape "
                             f"{model.observation_space.shape}, but {env_id} with agent spec {spec} "
                             f"gives {expected.shape}")
    if getattr(model.action_space, "shape", None) != (ACTION_DIM,):
        raise AgentLoadError(f"{model_file} has action space {model.action_space}, "
                             f"expected Box(-1, 1, ({ACTION_DIM},))")
    stats = normalization_stats(normalization, norm_file) or {}
    if stats and stats["obs_mean"].shape != expected.shape:
        raise AgentLoadError(f"{norm_file} holds statistics of shape {stats['obs_mean'].shape}, "
                             f"but the model expects {expected.shape}")
    return AgentPolicy(model, spec, env_id, env_space.shape[0], name=name or default_name,
                       deterministic=deterministic, observation_names=observation_names,
                       control_period=control_period, **stats)
