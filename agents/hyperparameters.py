"""Hyperparameter files (RL Zoo YAML format): where they are, how they parse.

A file maps environment ids to entries; an entry holds the algorithm's
keyword arguments plus RL Zoo's run keys (``n_envs``, ``n_timesteps``,
``policy``, ``normalize``, ``env_wrapper``, ``env_kwargs``).

Finding a file (:func:`resolve_hyperparams_file`), from any working directory:

* no file given: the algorithm's own, ``agents/hyperparams/<algo>.yml``
  (:mod:`agents.algorithms`);
* a path to an existing file: that file;
* otherwise a packaged file: a bare name (``ppo_residual`` or
  ``ppo_residual.yml``) or a relative path ending in the package's
  ``agents/hyperparams/<file>`` (as the manifests record it) names the
  file in this package's ``hyperparams/`` directory.

The files are data, never code: YAML is read with ``yaml.safe_load``, and
the two string-valued Python expressions RL Zoo files carry
(``normalize: "{'norm_obs': True}"`` and ``policy_kwargs: "dict(...)"``)
are parsed by a restricted grammar (:func:`parse_policy_kwargs`): literals,
lists, tuples, dicts, ``dict(key=value, ...)`` and a fixed allow-list of
torch classes (activations, optimisers).  Anything else, a function call,
an attribute of anything but those classes, ``__import__``, is refused
with :class:`HyperparamsError` before anything is evaluated.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path
from typing import Optional

from .algorithms import get_algorithm
from .errors import HyperparamsError

__all__ = ["HYPERPARAMS_DIR", "HyperparamsError", "resolve_hyperparams_file", "packaged_hyperparams",
           "manifest_path", "parse_policy_kwargs", "load_hyperparams"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: The directory the ``agents`` package sits in: manifests record packaged
#: files relative to it (``agents/hyperparams/ppo_residual.yml``).
_PACKAGE_PARENT = HYPERPARAMS_DIR.parent.parent
#: RL Zoo keys that describe the environment or the run, not the algorithm.
_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "normalize_kwargs", "env_wrapper",
             "env_kwargs", "frame_stack", "callback", "vec_env_wrapper", "monitor_kwargs",
             # agents.train's own (not RL Zoo keys): agents.imitation's warm start.
             "warm_start", "actor_freeze_timesteps")
#: torch classes a policy_kwargs expression may name, by their module.
_TORCH_NAMES = {
    "torch.nn": ("ReLU", "Tanh", "ELU", "SELU", "LeakyReLU", "SiLU", "GELU", "Mish", "Sigmoid",
                 "Softplus", "Identity"),
    "torch.optim": ("Adam", "AdamW", "RMSprop", "SGD"),
}
#: Spellings of those modules in RL Zoo files (``nn.Tanh``, ``th.nn.Tanh``).
_MODULE_ALIASES = {"nn": "torch.nn", "th.nn": "torch.nn", "torch.nn": "torch.nn",
                   "th.optim": "torch.optim", "torch.optim": "torch.optim"}
_MAX_EXPRESSION = 10_000


def packaged_hyperparams() -> list:
    """Names of the files in the package's ``hyperparams/`` directory."""
    return sorted(p.name for p in HYPERPARAMS_DIR.glob("*.yml"))


def resolve_hyperparams_file(path=None, algo: str = "ppo") -> Path:
    """The hyperparameter file ``path`` names (see the module docstring);
    ``HyperparamsError`` naming the packaged files when there is none."""
    if path is None:
        return HYPERPARAMS_DIR / get_algorithm(algo).hyperparams
    given = Path(path).expanduser()
    if given.is_file():
        return given
    if given.exists():
        raise HyperparamsError(f"hyperparams={str(path)!r} is not a file")
    if not given.is_absolute():
        if len(given.parts) == 1:
            candidates = [HYPERPARAMS_DIR / given.name] + [HYPERPARAMS_DIR / (given.name + s) for s in (".yml", ".yaml")]
        else:
            candidates = [_PACKAGE_PARENT / given]
        for candidate in candidates:
            # Only files inside the package's hyperparams/ directory.
            if candidate.is_file() and candidate.resolve().parent == HYPERPARAMS_DIR:
                return candidate.resolve()
    raise HyperparamsError(f"hyperparams={str(path)!r}: no such file, and not a packaged file "
                           f"(packaged: {', '.join(packaged_hyperparams())}, in {HYPERPARAMS_DIR})")


def manifest_path(file) -> str:
    """How a manifest records the hyperparameter file ``file``: a file inside
    the repository relative to it (``agents/hyperparams/ppo_lqg.yml``, which
    :func:`resolve_hyperparams_file` finds from any working directory), so a
    manifest names no directory of the machine it was made on; any other
    file as given."""
    path = Path(file)
    try:
        return path.resolve().relative_to(_PACKAGE_PARENT).as_posix()
    except ValueError:
        return str(file)


def _torch_name(dotted: str):
    """The allow-listed torch class spelled ``dotted``, else ``None``."""
    module, _, name = dotted.rpartition(".")
    module = _MODULE_ALIASES.get(module)
    if module is None or name not in _TORCH_NAMES[module]:
        return None
    return getattr(importlib.import_module(module), name)


def _dotted(node) -> Optional[str]:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def _allowed_names() -> str:
    return ", ".join(f"nn.{n}" for n in _TORCH_NAMES["torch.nn"]) + ", " + \
        ", ".join(f"th.optim.{n}" for n in _TORCH_NAMES["torch.optim"])


def parse_policy_kwargs(text: str, where: str = "policy_kwargs"):
    """Evaluate an RL Zoo ``policy_kwargs`` string such as
    ``"dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh)"``
    without executing code: the expression is parsed, every node checked
    against the grammar (constants, ``-x``, lists, tuples, dicts,
    ``dict(k=v, ...)``, the torch names in :data:`_TORCH_NAMES` spelled
    ``nn.X``, ``th.nn.X``, ``torch.nn.X``, ``th.optim.X``), and only then
    built.  ``HyperparamsError`` naming ``where`` and the refused part."""
    if not isinstance(text, str):
        raise HyperparamsError(f"{where} must be a mapping or a string, got {type(text).__name__}")
    if len(text) > _MAX_EXPRESSION:
        raise HyperparamsError(f"{where} is {len(text)} characters long (at most {_MAX_EXPRESSION})")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as e:
        raise HyperparamsError(f"{where}: {text!r} is not an expression: {e}") from None

    def refuse(node, why: str):
        segment = ast.get_source_segment(text.strip(), node) or ast.dump(node)
        raise HyperparamsError(f"{where}: {segment!r} is not allowed ({why}); a data file may hold only "
                               f"literals, lists, tuples, dicts, dict(key=value, ...) and the names "
                               f"{_allowed_names()}")

    def build(node):
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            value = build(node.operand)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                refuse(node, "a sign applies to numbers only")
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.List):
            return [build(e) for e in node.elts]
        if isinstance(node, ast.Tuple):
            return tuple(build(e) for e in node.elts)
        if isinstance(node, ast.Dict):
            if any(k is None for k in node.keys):
                refuse(node, "no ** unpacking")
            for k in node.keys:
                if not isinstance(k, ast.Constant):
                    refuse(k, "a key must be a constant")
            return {k.value: build(v) for k, v in zip(node.keys, node.values)}
        if isinstance(node, ast.Call):
            if not (isinstance(node.func, ast.Name) and node.func.id == "dict"):
                refuse(node, "the only call allowed is dict(...)")
            if node.args or any(k.arg is None for k in node.keywords):
                refuse(node, "dict(...) takes key=value arguments only")
            return {k.arg: build(k.value) for k in node.keywords}
        if isinstance(node, (ast.Name, ast.Attribute)):
            dotted = _dotted(node)
            value = None if dotted is None else _torch_name(dotted)
            if value is None:
                refuse(node, "not an allowed name")
            return value
        refuse(node, f"{type(node).__name__} expressions are not data")

    try:
        value = build(tree.body)
    except RecursionError:
        raise HyperparamsError(f"{where}: nested too deeply") from None
    if not isinstance(value, dict):
        raise HyperparamsError(f"{where}: must give a dict, got {type(value).__name__}")
    return value


def _normalize(value, where: str):
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value)
        except (ValueError, SyntaxError, RecursionError, MemoryError) as e:
            raise HyperparamsError(f"{where}: {value!r} is not a literal: {e}") from None
    if value is True:
        return {}
    if value is False or value is None:
        return None
    if not isinstance(value, dict):
        raise HyperparamsError(f"{where} must be true, false or a dict of VecNormalize arguments, got {value!r}")
    return dict(value)


def _schedule(value):
    """RL Zoo's ``lin_<x>``: linear decay from ``x`` to 0."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


def load_hyperparams(algo: str, env_id: str, path=None) -> dict:
    """The entry for ``env_id`` in the hyperparameter file ``path`` names
    (default the algorithm's, see :func:`resolve_hyperparams_file`), parsed
    into ``{"algo_kwargs", "policy", "n_envs", "n_timesteps", "normalize",
    "agent", "env_kwargs", "raw", "path"}``.  ``HyperparamsError`` (a
    ``ValueError``) when the file is missing, unreadable, or the entry is
    missing or malformed."""
    import yaml

    algorithm = get_algorithm(algo)
    file = resolve_hyperparams_file(path, algo)
    try:
        with open(file) as f:
            table = yaml.safe_load(f)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
        raise HyperparamsError(f"{file} cannot be read as YAML: {e}") from None
    if not isinstance(table, dict):
        raise HyperparamsError(f"{file} must map environment ids to entries, got {type(table).__name__}")
    if env_id not in table:
        raise HyperparamsError(f"{file} has no entry for {env_id!r} (entries: {sorted(map(str, table))})")
    if not isinstance(table[env_id], dict):
        raise HyperparamsError(f"{file}: the entry for {env_id!r} must be a mapping")
    raw = dict(table[env_id])
    where = f"{file} [{env_id}]"
    normalize = _normalize(raw.get("normalize", False), f"{where} normalize")
    if normalize is not None and "normalize_kwargs" in raw:
        normalize = normalize | dict(raw["normalize_kwargs"])
    agent = {}
    wrappers = raw.get("env_wrapper") or []
    if not isinstance(wrappers, list):
        wrappers = [wrappers]
    for w in wrappers:
        name, kwargs = (next(iter(w.items())) if isinstance(w, dict) else (w, {}))
        if name != "agents.wrappers.AgentWrapper":
            raise HyperparamsError(f"{where}: env_wrapper {name!r} is not supported by agents.train "
                                   "(only agents.wrappers.AgentWrapper)")
        agent = dict((kwargs or {}).get("spec", {}))
    algo_kwargs = {k: v for k, v in raw.items() if k not in _ZOO_KEYS}
    for key in ("learning_rate", "clip_range"):
        if key in algo_kwargs:
            algo_kwargs[key] = _schedule(algo_kwargs[key])
    policy_kwargs = raw.get("policy_kwargs")
    if policy_kwargs is None or isinstance(policy_kwargs, dict):
        algo_kwargs["policy_kwargs"] = dict(policy_kwargs or {})
    else:
        algo_kwargs["policy_kwargs"] = parse_policy_kwargs(policy_kwargs, f"{where} policy_kwargs")
    if isinstance(algo_kwargs.get("train_freq"), list):
        algo_kwargs["train_freq"] = tuple(algo_kwargs["train_freq"])
    try:
        n_envs, n_timesteps = int(raw.get("n_envs", 1)), int(float(raw.get("n_timesteps", 1e6)))
    except (TypeError, ValueError) as e:
        raise HyperparamsError(f"{where}: n_envs and n_timesteps must be numbers: {e}") from None
    return {
        "algo_kwargs": algo_kwargs,
        "policy": raw.get("policy", algorithm.policy),
        "n_envs": n_envs,
        "n_timesteps": n_timesteps,
        "normalize": normalize,
        "agent": agent,
        "env_kwargs": dict(raw.get("env_kwargs") or {}),
        "warm_start": raw.get("warm_start"),
        "actor_freeze_timesteps": int(float(raw.get("actor_freeze_timesteps") or 0)),
        "raw": raw,
        "path": str(file),
    }
