"""Agent files that load without running code.

An agent directory (a shipped agent, a run's ``final/`` or ``best/``)
holds, besides its ``SHA256SUMS``:

    policy.safetensors  the SB3 policy's ``state_dict`` (float32 tensors;
                        safetensors is a header and raw buffers, parsed,
                        never executed)
    policy.json         format, algorithm, policy class (one of
                        :data:`POLICY_CLASSES`), its constructor keyword
                        arguments as JSON (classes by name, from
                        :data:`KWARG_CLASSES`), observation and action spaces
    normalize.json      VecNormalize's observation statistics (mean, var,
                        clip, epsilon, count), when training normalised

Loading (:func:`read_safe_agent`) builds the policy object from
``policy.json`` and loads the state dict into it: no pickle is opened.
Training also writes Stable-Baselines3's own ``model.zip`` and
``vecnormalize.pkl`` (pickles; what checkpoint resume and
``PPO.load`` read).  A directory holding only those is read by
:func:`read_pickled_agent`, which its callers reach only with
``trust_pickles=True`` (see ``docs/agent-files.md``).
"""

from __future__ import annotations

import importlib
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from .errors import AgentLoadError

__all__ = ["FORMAT", "SAFE_FILES", "NORMALIZE_FILE", "PICKLE_FILES", "LoadedModel", "PickleTrustWarning",
           "POLICY_CLASSES", "KWARG_CLASSES", "has_safe_agent", "write_safe_agent", "normalization_of",
           "normalization_stats", "read_safe_agent", "read_pickled_agent", "warn_trusting_pickles", "convert_pickled_agent"]

FORMAT = "sat-attitude-agent/1"
WEIGHTS_FILE, POLICY_FILE, NORMALIZE_FILE = "policy.safetensors", "policy.json", "normalize.json"
#: Present in every safe agent directory (``normalize.json`` when training normalised).
SAFE_FILES = (WEIGHTS_FILE, POLICY_FILE)
#: Stable-Baselines3's pickled files.
PICKLE_FILES = ("model.zip", "vecnormalize.pkl")

#: The policy classes a ``policy.json`` may name, and where they live.
POLICY_CLASSES = {
    "stable_baselines3.common.policies.ActorCriticPolicy": "stable_baselines3.common.policies",
    "stable_baselines3.sac.policies.SACPolicy": "stable_baselines3.sac.policies",
    "sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy": "sb3_contrib.common.recurrent.policies",
    "agents.asymmetric.AsymmetricActorCriticPolicy": "agents.asymmetric",
}
#: Classes a constructor argument may name (activations, feature extractors).
KWARG_CLASSES = {
    "torch.nn.modules.activation.Tanh": "torch.nn.modules.activation",
    "torch.nn.modules.activation.ReLU": "torch.nn.modules.activation",
    "stable_baselines3.common.torch_layers.FlattenExtractor": "stable_baselines3.common.torch_layers",
    "agents.asymmetric.ActorSlice": "agents.asymmetric",
}
# The optimiser is not part of an agent that only acts.
_DROPPED_KWARGS = ("optimizer_class", "optimizer_kwargs")


class PickleTrustWarning(UserWarning):
    """A pickled agent file is being unpickled because the caller opted in."""


@dataclass(frozen=True)
class LoadedModel:
    """What acting needs of a trained model: the SB3 ``policy`` (a torch
    module), its spaces and algorithm name; :meth:`predict` is the
    policy's (as an SB3 algorithm's ``predict`` is)."""

    policy: object
    algo: str
    observation_space: object
    action_space: object

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        return self.policy.predict(observation, state, episode_start, deterministic)


def _qualname(obj) -> str:
    return f"{obj.__module__}.{obj.__qualname__}"


def _import(name: str, allowed: dict, what: str, path: Path):
    if name not in allowed:
        raise AgentLoadError(f"{path}: {what} {name!r} is not one this loader builds ({sorted(allowed)})")
    return getattr(importlib.import_module(allowed[name]), name.rsplit(".", 1)[1])


def _encode(value, key: str):
    """A constructor argument as JSON: classes as ``{"class": name}``."""
    if isinstance(value, type):
        name = _qualname(value)
        if name not in KWARG_CLASSES:
            raise ValueError(f"policy argument {key}={name}: not a class this format stores ({sorted(KWARG_CLASSES)})")
        return {"class": name}
    if isinstance(value, dict):
        return {str(k): _encode(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v, key) for v in value]
    if isinstance(value, (bool, str)) or value is None:
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    raise ValueError(f"policy argument {key}={value!r}: not storable as JSON")


def _decode(value, path: Path):
    if isinstance(value, dict):
        if set(value) == {"class"}:
            return _import(value["class"], KWARG_CLASSES, "class", path)
        return {k: _decode(v, path) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v, path) for v in value]
    return value


def _floats(a) -> list:
    """Float64 values as JSON (repr round-trips exactly); +-inf as strings."""
    return [float(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf") for x in np.asarray(a, np.float64).ravel()]


def _unfloats(values, path: Path, key: str) -> np.ndarray:
    try:
        return np.array([float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise AgentLoadError(f"{path}: {key} must be a list of numbers") from None


def _space_json(space) -> dict:
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        raise ValueError(f"space {space}: only Box spaces are stored")
    return {"type": "Box", "shape": list(space.shape), "dtype": str(space.dtype), "low": _floats(space.low),
            "high": _floats(space.high)}


def _space_from_json(d, path: Path, key: str):
    from gymnasium import spaces

    try:
        if d["type"] != "Box" or d["dtype"] not in ("float32", "float64"):
            raise ValueError(f"type {d['type']!r}, dtype {d['dtype']!r}")
        shape = tuple(int(s) for s in d["shape"])
        low = _unfloats(d["low"], path, f"{key}.low").reshape(shape)
        high = _unfloats(d["high"], path, f"{key}.high").reshape(shape)
        return spaces.Box(low.astype(d["dtype"]), high.astype(d["dtype"]), shape, dtype=d["dtype"])
    except (KeyError, TypeError, ValueError) as e:
        raise AgentLoadError(f"{path}: {key} is not a Box space ({type(e).__name__}: {e})") from None


def has_safe_agent(directory: Path) -> bool:
    """Whether ``directory`` holds the pickle-free files."""
    return all((Path(directory) / f).is_file() for f in SAFE_FILES)


def normalization_of(vec_normalize) -> Optional[dict]:
    """``normalize.json``'s content from a ``VecNormalize`` (``None`` when it
    does not normalise observations)."""
    if vec_normalize is None or not vec_normalize.norm_obs:
        return None
    rms = vec_normalize.obs_rms
    return {"norm_obs": True, "obs_mean": _floats(rms.mean), "obs_var": _floats(rms.var), "count": float(rms.count),
            "clip_obs": float(vec_normalize.clip_obs), "epsilon": float(vec_normalize.epsilon)}


def write_safe_agent(policy, algo: str, normalization: Optional[dict], directory: Path) -> list:
    """Write :data:`SAFE_FILES` (and ``normalize.json`` when ``normalization``)
    for the SB3 ``policy`` in ``directory``; returns the names written."""
    from safetensors.torch import save_file

    directory = Path(directory)
    name = _qualname(type(policy))
    if name not in POLICY_CLASSES:
        raise ValueError(f"policy class {name}: not one this format stores ({sorted(POLICY_CLASSES)})")
    kwargs = {k: v for k, v in policy._get_constructor_parameters().items()
              if k not in ("observation_space", "action_space", "lr_schedule") + _DROPPED_KWARGS}
    if hasattr(policy, "lstm_actor"):
        # sb3-contrib's recurrent policy does not report its LSTM's arguments.
        kwargs.update(lstm_hidden_size=policy.lstm_actor.hidden_size, n_lstm_layers=policy.lstm_actor.num_layers,
                      shared_lstm=policy.shared_lstm, enable_critic_lstm=policy.enable_critic_lstm,
                      lstm_kwargs=dict(policy.lstm_kwargs))
    spec = {"format": FORMAT, "algo": algo, "policy_class": name,
            "policy_kwargs": {k: _encode(v, k) for k, v in kwargs.items()},
            "observation_space": _space_json(policy.observation_space),
            "action_space": _space_json(policy.action_space)}
    state = {k: v.detach().cpu().contiguous() for k, v in policy.state_dict().items()}
    save_file(state, str(directory / WEIGHTS_FILE), metadata={"format": FORMAT})
    (directory / POLICY_FILE).write_text(json.dumps(spec, indent=1) + "\n")
    names = list(SAFE_FILES)
    if normalization is not None:
        (directory / NORMALIZE_FILE).write_text(json.dumps(normalization) + "\n")
        names.append(NORMALIZE_FILE)
    return names


def _read_json(path: Path) -> dict:
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise AgentLoadError(f"{path} is not valid JSON: {type(e).__name__}: {e}") from None
    if not isinstance(d, dict):
        raise AgentLoadError(f"{path} must hold a JSON object")
    return d


def normalization_stats(normalization: Optional[dict], path: Path) -> Optional[dict]:
    """``{obs_mean, obs_var, clip_obs, epsilon}`` (float64 arrays, floats)
    from ``normalize.json``'s content, for :class:`agents.policy.AgentPolicy`;
    ``None`` when there is none.  ``path`` names the file in errors."""
    if normalization is None:
        return None
    d = normalization
    try:
        if not d["norm_obs"]:
            return None
        stats = {"obs_mean": _unfloats(d["obs_mean"], path, "obs_mean"),
                 "obs_var": _unfloats(d["obs_var"], path, "obs_var"),
                 "clip_obs": float(d["clip_obs"]), "epsilon": float(d["epsilon"])}
    except (KeyError, TypeError, ValueError) as e:
        raise AgentLoadError(f"{path} is not an observation-normalisation file: {type(e).__name__}: {e}") from None
    if stats["obs_mean"].shape != stats["obs_var"].shape or (stats["obs_var"] < 0).any() \
            or not (np.isfinite(stats["obs_mean"]).all() and np.isfinite(stats["obs_var"]).all()):
        raise AgentLoadError(f"{path}: obs_mean and obs_var must be finite, of one length, var >= 0")
    return stats


def read_safe_agent(directory: Path, algo: str) -> tuple:
    """``(LoadedModel, normalization)`` from :data:`SAFE_FILES`
    (``normalization``: ``normalize.json``'s content, or ``None``); opens no pickle.
    :class:`AgentLoadError` naming the file for anything malformed."""
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    directory = Path(directory)
    path = directory / POLICY_FILE
    spec = _read_json(path)
    if spec.get("format") != FORMAT:
        raise AgentLoadError(f"{path}: format {spec.get('format')!r}, expected {FORMAT!r}")
    if spec.get("algo") != algo:
        raise AgentLoadError(f"{path}: algorithm {spec.get('algo')!r}, but run.json says {algo!r}")
    policy_cls = _import(spec.get("policy_class"), POLICY_CLASSES, "policy class", path)
    kwargs = _decode(spec.get("policy_kwargs", {}), path)
    obs_space = _space_from_json(spec.get("observation_space"), path, "observation_space")
    act_space = _space_from_json(spec.get("action_space"), path, "action_space")
    try:
        policy = policy_cls(obs_space, act_space, lambda _: 0.0, **kwargs)
    except Exception as e:  # noqa: BLE001  a bad argument is this file's
        raise AgentLoadError(f"{path}: cannot build {spec['policy_class']}: {type(e).__name__}: {e}") from None
    weights = directory / WEIGHTS_FILE
    try:
        state = load_file(str(weights))
        policy.load_state_dict(state, strict=True)
    except (SafetensorError, OSError, RuntimeError, ValueError) as e:
        raise AgentLoadError(f"{weights} does not hold this policy's weights: {type(e).__name__}: {e}") from None
    policy.set_training_mode(False)
    norm = directory / NORMALIZE_FILE
    return LoadedModel(policy, algo, obs_space, act_space), (_read_json(norm) if norm.is_file() else None)


def warn_trusting_pickles(directory: Path, files) -> None:
    """The warning every opted-in unpickling gives (once per directory)."""
    warnings.warn(f"trust_pickles: unpickling {', '.join(files)} in {directory}. Unpickling runs whatever code "
                  "the file's author put in it, with your permissions; the SHA256SUMS beside the files show only "
                  "that they were not corrupted after hashing, not who wrote them. Do this only for files you or "
                  "someone you trust produced.", PickleTrustWarning, stacklevel=3)


def read_pickled_agent(directory: Path, algo: str) -> tuple:
    """``(LoadedModel, normalization)`` from ``model.zip`` and ``vecnormalize.pkl``:
    UNPICKLES them.  Callers reach this only after the user opted in
    (``trust_pickles=True``) and :func:`warn_trusting_pickles`."""
    import pickle

    from .algorithms import get_algorithm

    directory = Path(directory)
    try:
        model = get_algorithm(algo).load_class().load(directory / "model.zip", device="cpu")
    except Exception as e:  # noqa: BLE001  whatever a damaged archive raises, it is this file
        raise AgentLoadError(f"{directory / 'model.zip'} could not be loaded as a {algo} model: "
                             f"{type(e).__name__}: {e}") from None
    norm = None
    if (directory / "vecnormalize.pkl").is_file():
        try:
            with open(directory / "vecnormalize.pkl", "rb") as f:
                vn = pickle.load(f)
            if not hasattr(vn, "obs_rms"):
                raise TypeError(f"it unpickles to a {type(vn).__name__}")
            norm = normalization_of(vn)
        except Exception as e:  # noqa: BLE001  whatever a damaged pickle raises, it is this file
            raise AgentLoadError(f"{directory / 'vecnormalize.pkl'} is not a VecNormalize file: "
                                 f"{type(e).__name__}: {e}") from None
    model.policy.set_training_mode(False)
    return LoadedModel(model.policy, algo, model.observation_space, model.action_space), norm


def convert_pickled_agent(directory: Path, algo: str, target: Optional[Path] = None) -> list:
    """Write the safe files for the pickled agent in ``directory`` into
    ``target`` (default ``directory``); returns their names.  UNPICKLES:
    call only for files you trust."""
    model, norm = read_pickled_agent(directory, algo)
    return write_safe_agent(model.policy, algo, norm, Path(target or directory))
