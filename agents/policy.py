"""A trained Stable-Baselines3 model as a :class:`baselines.policy.Policy`.

:func:`load_policy` finds the model, its observation-normalisation
statistics and the run manifest (``run.json``: algorithm, environment id,
agent spec), verifies SHA-256 checksums *before* anything is unpickled, checks
the spaces, and returns an :class:`AgentPolicy` that the evaluation harness
drives at the environment's 1-s control period: it replays the agent's
decision period (holding each action), history and action scaling exactly
as :mod:`agents.wrappers` applied them in training.

Where a model comes from:

* a shipped agent, by name: ``load_policy("ppo")`` reads
  ``agents/pretrained/ppo/`` and checks every file against
  ``agents/pretrained/SHA256SUMS``;
* a path the user names: a run directory (its ``final/`` model, or
  ``best/`` with ``which="best"``) or a directory holding ``model.zip``;
  checked against that directory's ``SHA256SUMS`` (written by training).

Model archives can carry pickled objects, so nothing else is loaded:
missing, corrupt or unlisted files raise :class:`AgentLoadError`.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from pathlib import Path
from typing import Optional

import numpy as np

from .wrappers import ACTION_DIM, AgentSpec, HistoryBuffer

__all__ = ["AgentPolicy", "AgentLoadError", "load_policy", "PRETRAINED_DIR", "pretrained_names"]

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"


class AgentLoadError(RuntimeError):
    """A model, normalisation or manifest file is missing, corrupt, unverified
    or made for another observation/action space."""


class AgentPolicy:
    """A trained agent behind the :class:`~baselines.policy.Policy` interface.

    Arguments:
        model: the SB3 model (``PPO``, ``SAC`` or ``RecurrentPPO``).
        spec: the :class:`~agents.wrappers.AgentSpec` it was trained with.
        env_id: the environment whose observations it expects.
        env_obs_dim: size of that environment's observation.
        obs_mean, obs_var, clip_obs, epsilon: ``VecNormalize`` observation
            statistics (``None`` when training did not normalise).
        name: shown in tables.
        deterministic: use the policy's mean action (evaluation default).
        observation_names: names of the ``env_obs_dim`` observation entries.

    ``act(obs)`` takes environment observations ``(n, env_obs_dim)`` every
    control period and returns environment actions ``(n, 6)`` in
    ``[-1, 1]``: a new agent decision every ``spec.decision_period`` calls,
    held in between; for a residual agent (``spec.residual``) added to the
    base controller's action, which runs every call.
    """

    def __init__(self, model, spec: AgentSpec, env_id: str, env_obs_dim: int,
                 obs_mean=None, obs_var=None, clip_obs: float = 10.0, epsilon: float = 1e-8,
                 name: str = "agent", deterministic: bool = True, observation_names=None):
        self.model = model
        # The harness hands a policy the observation columns it names.
        self.observation_names = None if observation_names is None else tuple(observation_names)
        self.spec = spec
        self.env_id = env_id
        self.env_obs_dim = int(env_obs_dim)
        self.name = name
        self.deterministic = deterministic
        self.recurrent = hasattr(model, "_last_lstm_states")
        self._mean = None if obs_mean is None else np.asarray(obs_mean, dtype=np.float64)
        self._std = None if obs_var is None else np.sqrt(np.asarray(obs_var, dtype=np.float64) + epsilon)
        self._clip = float(clip_obs)
        self._scale = spec.action_scale.astype(np.float32)
        self._base = None
        if spec.residual:
            from .residual import make_base_controller

            self._base = make_base_controller(spec.residual)
        self.reset()

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        self.num_envs = int(num_envs)
        self._history = HistoryBuffer(self.num_envs, self.env_obs_dim, self.spec)
        self._calls = 0
        self._agent_action = np.zeros((self.num_envs, ACTION_DIM), dtype=np.float32)
        self._lstm = None
        if self._base is not None:
            self._base.reset(seed=seed, num_envs=self.num_envs)

    def act(self, observation: np.ndarray) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.env_obs_dim:
            raise ValueError(f"{self.name}: observation must have shape (n, {self.env_obs_dim}) "
                             f"(made for {self.env_id}), got {np.asarray(observation).shape}")
        if not np.isfinite(obs).all():
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(obs))[0])
            raise ValueError(f"{self.name}: observation must be finite, got {obs[bad]!r} at index {bad}")
        if obs.shape[0] != self.num_envs:
            if self._calls:
                raise ValueError(f"{self.name}: got {obs.shape[0]} observations after reset(num_envs="
                                 f"{self.num_envs}); call reset() first")
            self.reset(num_envs=obs.shape[0])
        if self._calls % self.spec.decision_period == 0:
            first = self._calls == 0
            if first:
                self._history.reset(obs)
            else:
                self._history.push(obs, self._agent_action)
            x = self._history.stacked()
            if self._mean is not None:
                x = np.clip((x - self._mean) / self._std, -self._clip, self._clip).astype(np.float32)
            if self.recurrent:
                starts = np.full(self.num_envs, first)
                action, self._lstm = self.model.predict(x, state=self._lstm, episode_start=starts,
                                                        deterministic=self.deterministic)
            else:
                action, _ = self.model.predict(x, deterministic=self.deterministic)
            self._agent_action = np.clip(np.asarray(action, dtype=np.float32).reshape(self.num_envs, ACTION_DIM),
                                         -1.0, 1.0)
        self._calls += 1
        out = self._agent_action * self._scale
        if self._base is not None:
            out = np.clip(np.asarray(self._base.act(obs), dtype=np.float32) + out, -1.0, 1.0)
        return out[0] if single else out

    def diagnostics(self) -> dict:
        """The base controller's estimates for a residual agent; else empty."""
        return self._base.diagnostics() if self._base is not None else {}


def pretrained_names() -> list:
    """Names of the agents shipped under ``agents/pretrained/``."""
    if not PRETRAINED_DIR.is_dir():
        return []
    return sorted(p.name for p in PRETRAINED_DIR.iterdir() if (p / "model.zip").is_file())


def _resolve(source, which: str):
    """``(model_dir, manifest_path, checksum_root, prefix)``."""
    path = Path(source)
    if not path.exists() and PRETRAINED_DIR.joinpath(str(source)).is_dir() and "/" not in str(source):
        model_dir = PRETRAINED_DIR / str(source)
        return model_dir, model_dir / "run.json", PRETRAINED_DIR, f"{source}/"
    if not path.exists():
        shipped = pretrained_names()
        raise AgentLoadError(f"no agent at {source!r}: not a directory, and not a shipped agent "
                             f"(shipped: {shipped or 'none'})")
    if path.is_file():
        path = path.parent
    if not (path / "model.zip").is_file() and (path / which / "model.zip").is_file():
        path = path / which
    if not (path / "model.zip").is_file():
        raise AgentLoadError(f"{path} holds no model.zip (a run directory has {which}/model.zip "
                             "once training has finished)")
    # run.json sits beside model.zip (shipped), or in the run directory above
    # final/, best/ or checkpoints/step_<N>/.
    candidates = [path / "run.json", path.parent / "run.json", path.parent.parent / "run.json"]
    manifest = next((c for c in candidates if c.is_file()), candidates[0])
    return path, manifest, path, ""


def _verify(root: Path, prefix: str, names) -> None:
    from .train import ChecksumError, verify_checksums

    sums_path = root / "SHA256SUMS"
    try:
        sums = verify_checksums(root) if sums_path.is_file() else None
    except ChecksumError as e:
        raise AgentLoadError(str(e)) from None
    if sums is None:
        raise AgentLoadError(f"{sums_path} is missing: refusing to unpickle unverified files "
                             "(pass verify=False to load files you trust)")
    for name in names:
        if prefix + name not in sums:
            raise AgentLoadError(f"{root / (prefix + name)} is not listed in {sums_path}: refusing to load it")


def load_policy(source, name: Optional[str] = None, which: str = "final", verify: bool = True,
                deterministic: bool = True) -> AgentPolicy:
    """Load a trained agent as an :class:`AgentPolicy` (see the module docstring).

    Args:
        source: a shipped agent's name, a run directory, or a directory
            holding ``model.zip`` (and ``vecnormalize.pkl``).
        name: the policy's display name (default: the manifest's algorithm).
        which: inside a run directory, ``"final"`` or ``"best"``.
        verify: check SHA-256 sums before unpickling (never skip for
            files you did not produce).
        deterministic: act with the policy's mean action.
    """
    import gymnasium as gym

    from .train import algorithm_class

    model_dir, manifest_path, root, prefix = _resolve(source, which)
    if not manifest_path.is_file():
        raise AgentLoadError(f"{manifest_path} is missing: the run manifest says how the agent was trained")
    try:
        manifest = json.loads(manifest_path.read_text())
        algo, env_id = manifest["algo"], manifest["env"]
        spec = AgentSpec.from_dict(manifest.get("agent", {}))
    except (ValueError, KeyError) as e:
        raise AgentLoadError(f"{manifest_path} is not a valid run manifest: {e}") from None
    has_norm = (model_dir / "vecnormalize.pkl").is_file()
    if manifest.get("normalize") is not None and not has_norm:
        raise AgentLoadError(f"{model_dir / 'vecnormalize.pkl'} is missing: the agent was trained with "
                             "observation normalisation and cannot act without its statistics")
    if verify:
        files = ["model.zip"] + (["vecnormalize.pkl"] if has_norm else [])
        if root is PRETRAINED_DIR:
            files.append("run.json")
        _verify(root, prefix, files)

    import sat_attitude_env  # noqa: F401  (registers the ids)
    from .vec_env import env_kwargs_for

    try:
        kwargs = env_kwargs_for(env_id, {})
    except ValueError as e:
        raise AgentLoadError(f"{manifest_path}: {e}") from None
    env = gym.make(env_id, **kwargs)
    env_space = env.observation_space
    observation_names = env.unwrapped.observation_names
    env.close()
    expected = spec.observation_space(env_space)

    try:
        model = algorithm_class(algo).load(model_dir / "model.zip", device="cpu")
    except (zipfile.BadZipFile, EOFError, KeyError, ValueError, RuntimeError, pickle.UnpicklingError) as e:
        raise AgentLoadError(f"{model_dir / 'model.zip'} could not be loaded as a {algo} model: "
                             f"{type(e).__name__}: {e}") from None
    if model.observation_space.shape != expected.shape:
        raise AgentLoadError(f"{model_dir / 'model.zip'} expects observations of shape "
                             f"{model.observation_space.shape}, but {env_id} with agent spec {spec} "
                             f"gives {expected.shape}")
    if getattr(model.action_space, "shape", None) != (ACTION_DIM,):
        raise AgentLoadError(f"{model_dir / 'model.zip'} has action space {model.action_space}, "
                             f"expected Box(-1, 1, ({ACTION_DIM},))")
    mean = var = None
    clip_obs, epsilon = 10.0, 1e-8
    if has_norm:
        try:
            with open(model_dir / "vecnormalize.pkl", "rb") as f:
                vn = pickle.load(f)
            mean, var = vn.obs_rms.mean, vn.obs_rms.var
            clip_obs, epsilon = vn.clip_obs, vn.epsilon
            norm_obs = vn.norm_obs
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError) as e:
            raise AgentLoadError(f"{model_dir / 'vecnormalize.pkl'} is not a VecNormalize file: "
                                 f"{type(e).__name__}: {e}") from None
        if np.shape(mean) != expected.shape:
            raise AgentLoadError(f"{model_dir / 'vecnormalize.pkl'} holds statistics of shape "
                                 f"{np.shape(mean)}, but the model expects {expected.shape}")
        if not norm_obs:
            mean = var = None
    return AgentPolicy(model, spec, env_id, env_space.shape[0], mean, var, clip_obs, epsilon,
                       name=name or algo, deterministic=deterministic, observation_names=observation_names)
