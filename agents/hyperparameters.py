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

A file may inherit from another, as RL Zoo users do with YAML anchors: a
top-level ``base: <file>.yml`` names a file in the same directory, whose
entries it starts from (:func:`read_hyperparams_table`); the file's own
values win, mappings merge key by key, and lists and every other value are
replaced whole.  Chains are followed; a cycle is refused.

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
import math
from pathlib import Path
from typing import Optional

from .algorithms import get_algorithm
from .errors import HyperparamsError

__all__ = ["HYPERPARAMS_DIR", "HyperparamsError", "resolve_hyperparams_file", "packaged_hyperparams",
           "manifest_path", "parse_policy_kwargs", "read_hyperparams_table", "load_hyperparams"]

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


#: Arguments agents.train gives the algorithm itself (a file must not).
_RESERVED = ("tensorboard_log", "seed", "verbose", "device", "env", "_init_setup_model")
#: Numeric ranges of common algorithm arguments: (low, high, low inclusive).
_RANGES = {"gamma": (0.0, 1.0, True), "gae_lambda": (0.0, 1.0, True), "tau": (0.0, 1.0, False),
           "ent_coef": (0.0, None, True), "vf_coef": (0.0, None, True), "max_grad_norm": (0.0, None, False),
           "target_kl": (0.0, None, False)}
_COUNTS = ("n_steps", "batch_size", "n_epochs", "buffer_size", "gradient_steps", "learning_starts")


def _check_algo_kwargs(kwargs: dict, where: str) -> None:
    """``HyperparamsError`` naming the key and value for an argument that
    is set by the trainer or out of its range; counts given as whole floats
    become ints in place."""
    for key in _RESERVED:
        if key in kwargs:
            raise HyperparamsError(f"{where}: {key}={kwargs[key]!r}: agents.train sets {key} itself "
                                   "(the run's tb/, --seed, --verbose, --device); remove it from the file")
    for key, (low, high, inclusive) in _RANGES.items():
        if key not in kwargs or (key == "target_kl" and kwargs[key] is None) or (
                key == "ent_coef" and isinstance(kwargs[key], str) and kwargs[key].startswith("auto")):
            continue
        value = kwargs[key]
        ok = (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
              and (value >= low if inclusive else value > low) and (high is None or value <= high))
        if not ok:
            bounds = f"{'[' if inclusive else '('}{low:g}, {'inf)' if high is None else f'{high:g}]'}"
            raise HyperparamsError(f"{where}: {key}={value!r}: must be a number in {bounds}")
    for key in _COUNTS:
        if key not in kwargs:
            continue
        value, low = kwargs[key], 0 if key == "learning_starts" else 1
        whole = (not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
                 and value == int(value))
        if not whole or value < low:
            raise HyperparamsError(f"{where}: {key}={value!r}: must be an integer >= {low}")
        kwargs[key] = int(value)  # RL Zoo files write large counts as !!float 1e6
    rate = kwargs.get("learning_rate")
    if "learning_rate" in kwargs and not (
            (isinstance(rate, str) and rate.startswith("lin_") and _positive_number(rate[4:]))
            or (not isinstance(rate, bool) and isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0)):
        raise HyperparamsError(f"{where}: learning_rate={rate!r}: must be a number > 0 or 'lin_<number>'")


def _positive_number(text: str) -> bool:
    try:
        value = float(text)
    except ValueError:
        return False
    return math.isfinite(value) and value > 0


def _policy_kwargs_mapping(value: dict, where: str) -> dict:
    """A ``policy_kwargs`` written as a YAML mapping: the same data as the
    string form, its class names (``activation_fn: nn.Tanh``) looked up in
    the same allow-list (:func:`parse_policy_kwargs`)."""
    out = {}
    for key, item in value.items():
        if not isinstance(key, str):
            raise HyperparamsError(f"{where}: key {key!r} must be a name")
        if key in ("activation_fn", "optimizer_class"):
            if not isinstance(item, str) or _torch_name(item) is None:
                raise HyperparamsError(f"{where}: {key}={item!r} is not one of {_allowed_names()}")
            item = _torch_name(item)
        out[key] = item
    return out


def _schedule(value):
    """RL Zoo's ``lin_<x>``: linear decay from ``x`` to 0."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    return value


#: The top-level key naming the file a hyperparameter file inherits from.
BASE_KEY = "base"


def _merge(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``: mappings merged key by key, anything else replaced."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def read_hyperparams_table(file) -> dict:
    """The table (environment id -> entry) of the hyperparameter file
    ``file``, its ``base:`` chain resolved (see the module docstring).
    ``HyperparamsError`` naming the file for unreadable YAML, a base that is
    not a file of the same directory, or a cycle."""
    import yaml

    files, tables = [], []
    file = Path(file)
    while True:
        if file.resolve() in (f.resolve() for f in files):
            raise HyperparamsError(f"{files[0]}: base: files inherit in a cycle "
                                   f"({' -> '.join(f.name for f in files + [file])})")
        try:
            with open(file) as f:
                table = yaml.safe_load(f)
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
            raise HyperparamsError(f"{file} cannot be read as YAML: {e}") from None
        if not isinstance(table, dict):
            raise HyperparamsError(f"{file} must map environment ids to entries, got {type(table).__name__}")
        files.append(file)
        tables.append(table)
        base = table.get(BASE_KEY)
        if base is None:
            break
        if not isinstance(base, str) or Path(base).name != base or base in (".", ".."):
            raise HyperparamsError(f"{file}: base={base!r} must name a file in the same directory "
                                   "(e.g. base: ppo_lqg.yml)")
        if not (file.parent / base).is_file():
            raise HyperparamsError(f"{file}: base={base!r}: no such file in {file.parent}")
        file = file.parent / base
    merged: dict = {}
    for table in reversed(tables):
        for env_id, entry in table.items():
            if env_id == BASE_KEY:
                continue
            if isinstance(entry, dict) and isinstance(merged.get(env_id), dict):
                merged[env_id] = _merge(merged[env_id], entry)
            else:
                merged[env_id] = entry
    return merged


def load_hyperparams(algo: str, env_id: str, path=None) -> dict:
    """The entry for ``env_id`` in the hyperparameter file ``path`` names
    (default the algorithm's, see :func:`resolve_hyperparams_file`), parsed
    into ``{"algo_kwargs", "policy", "n_envs", "n_timesteps", "normalize",
    "agent", "env_kwargs", "raw", "path"}``.  ``HyperparamsError`` (a
    ``ValueError``) when the file is missing, unreadable, or the entry is
    missing or malformed."""
    algorithm = get_algorithm(algo)
    file = resolve_hyperparams_file(path, algo)
    table = read_hyperparams_table(file)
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
    _check_algo_kwargs(algo_kwargs, where)
    for key in ("learning_rate", "clip_range"):
        if key in algo_kwargs:
            algo_kwargs[key] = _schedule(algo_kwargs[key])
    policy_kwargs = raw.get("policy_kwargs")
    if policy_kwargs is None or isinstance(policy_kwargs, dict):
        algo_kwargs["policy_kwargs"] = _policy_kwargs_mapping(policy_kwargs or {}, f"{where} policy_kwargs")
    else:
        algo_kwargs["policy_kwargs"] = parse_policy_kwargs(policy_kwargs, f"{where} policy_kwargs")
    env_kwargs = raw.get("env_kwargs")
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise HyperparamsError(f"{where} env_kwargs={env_kwargs!r}: must be a mapping of environment arguments")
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
