"""Copy a trained agent into ``agents/pretrained/<name>/`` and rewrite the
checksum manifest the loader verifies.

    python -m agents.ship RUN_DIR NAME [--which final|best] [--pretrained DIR] [--trust-pickles]

Nothing is written before every check has passed: the run's files are
verified against their own ``SHA256SUMS``; the run loads
(:func:`agents.load_policy`); the shipped directory is the project's own
(every entry a shipped agent or ``SHA256SUMS``, every manifest line a
shipped agent's file) and every shipped agent matches its checksum (a
corrupted one is refused, never re-hashed).  Then the safe agent files
(:mod:`agents.artifacts`) and ``run.json`` are copied and the manifest
is rewritten: the lines already verified, and the new agent's.  A run
with only pickles is converted, with ``--trust-pickles`` (it unpickles
them).  The manifest records the command, timesteps and wall-clock of
the run, with paths relative to the repository (or to the run's parent
directory), never absolute.  An existing ``<name>/`` is replaced only
when it is a shipped agent; anything else is refused.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
from pathlib import Path

from .artifacts import NORMALIZE_FILE, SAFE_FILES, convert_pickled_agent, has_safe_agent, warn_trusting_pickles
from .checksums import SUMS_NAME, sha256, verify_checksums
from .errors import ChecksumError, HyperparamsError
from .hyperparameters import manifest_path, resolve_hyperparams_file
from .policy import ACTOR_FILES, PRETRAINED_DIR, AgentLoadError, is_shipped_name, load_policy

__all__ = ["ship", "shipped_hyperparams_file", "portable_manifest", "check_pretrained_dir", "SHIPPED_FILES"]

#: The files a shipped agent's directory holds (``run.json`` always): an
#: SB3 agent's safe files, or a linear actor's (:mod:`agents.linear_actor`).
SHIPPED_FILES = SAFE_FILES + (NORMALIZE_FILE,) + ACTOR_FILES + ("run.json",)
#: The repository the package sits in (paths in shipped manifests are relative to it).
REPO_ROOT = PRETRAINED_DIR.parent.parent


def ship(run_dir, name: str, which: str = "final", pretrained=PRETRAINED_DIR, trust_pickles: bool = False) -> Path:
    """Ship ``run_dir``'s ``which`` model as ``name``; returns its directory."""
    if not is_shipped_name(name) or name == SUMS_NAME or name.startswith("."):
        raise ValueError(f"name={name!r}: a shipped agent's name has no path separator and is not {SUMS_NAME}")
    run_dir, pretrained = Path(run_dir), Path(pretrained)
    source = run_dir / which
    if not source.is_dir():
        raise ValueError(f"{source} does not exist: RUN_DIR must be a run directory holding {which}/")
    sums = verify_checksums(source)
    safe = has_safe_agent(source) or (source / ACTOR_FILES[0]).is_file()
    if not safe and not trust_pickles:
        raise ValueError(f"{source} holds only pickled agent files: converting them unpickles them; pass "
                         "--trust-pickles if you trust whoever wrote them")
    load_policy(run_dir, which=which, trust_pickles=trust_pickles)  # spaces and statistics are consistent
    kept = check_pretrained_dir(pretrained, replacing=name)
    target = pretrained / name
    manifest = portable_manifest(json.loads((run_dir / "run.json").read_text()), run_dir)
    manifest["shipped_from"] = {"run_dir": _portable(str(run_dir.resolve()), [REPO_ROOT.resolve()]), "which": which}
    if manifest.get("hyperparams_file"):
        manifest["hyperparams_file"] = shipped_hyperparams_file(manifest["hyperparams_file"])
    elif _option(manifest.get("command"), "--hyperparams") is not None:
        # A run that records only its command (agents.crn_search).
        try:
            given = resolve_hyperparams_file(_option(manifest["command"], "--hyperparams"))
            manifest["hyperparams_file"] = shipped_hyperparams_file(str(given))
        except HyperparamsError:
            pass

    if target.exists():
        shutil.rmtree(target)  # a shipped agent: check_pretrained_dir said so
    target.mkdir(parents=True)
    try:
        if safe:
            for f in SHIPPED_FILES[:-1]:
                if f in sums:
                    shutil.copy2(source / f, target / f)
        else:
            warn_trusting_pickles(source, [f for f in ("model.zip", "vecnormalize.pkl") if (source / f).is_file()])
            convert_pickled_agent(source, manifest["algo"], target)
        (target / "run.json").write_text(json.dumps(manifest, indent=2) + "\n")
        lines = dict(kept)
        lines.update({f"{name}/{f.name}": sha256(f) for f in sorted(target.iterdir())})
        (pretrained / SUMS_NAME).write_text("".join(f"{d}  {n}\n" for n, d in sorted(lines.items())))
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)
        raise
    if pretrained.resolve() == PRETRAINED_DIR.resolve():
        load_policy(name)
    return target


def check_pretrained_dir(pretrained: Path, replacing: str = "") -> dict:
    """``{"<agent>/<file>": sha256}`` of the verified manifest of the
    shipped-agents directory ``pretrained`` (without ``replacing``'s
    lines), or ``ValueError`` when it is not the project's own (an entry
    that is not a shipped agent, a manifest line that is not a shipped
    agent's file) or an agent fails its checksum (``ChecksumError``).
    A directory that does not exist or is empty has no agents."""
    pretrained = Path(pretrained)
    if pretrained.is_symlink() or (pretrained.exists() and not pretrained.is_dir()):
        raise ValueError(f"--pretrained {pretrained}: not a directory")
    if not pretrained.is_dir() or not any(pretrained.iterdir()):
        return {}
    if not (pretrained / SUMS_NAME).is_file():
        raise ValueError(f"--pretrained {pretrained} is not a shipped-agents directory (it has no {SUMS_NAME}); "
                         "give an empty or new directory")
    if replacing and ((pretrained / replacing).exists() or (pretrained / replacing).is_symlink()):
        _check_shipped_agent(pretrained / replacing)
    for entry in sorted(pretrained.iterdir()):
        if entry.name != SUMS_NAME:
            _check_shipped_agent(entry)
    lines = {}
    for line in (pretrained / SUMS_NAME).read_text(errors="replace").splitlines():
        digest, _, path = line.partition("  ")
        agent, _, f = path.partition("/")
        if not (len(digest) == 64 and is_shipped_name(agent) and f in SHIPPED_FILES):
            raise ValueError(f"--pretrained {pretrained}: its {SUMS_NAME} line {line!r} is not a shipped agent's "
                             "file; not touching a manifest agents.ship did not write")
        lines[path] = digest
    verify_checksums(pretrained)
    agents = {p.name for p in pretrained.iterdir() if p.is_dir()}
    for agent in agents:
        unlisted = [f.name for f in (pretrained / agent).iterdir() if f"{agent}/{f.name}" not in lines]
        if unlisted:
            raise ChecksumError(f"{pretrained / agent}: {unlisted} not listed in {pretrained / SUMS_NAME}")
    return {k: v for k, v in lines.items() if k.partition("/")[0] != replacing}


def _portable(value: str, anchors) -> str:
    """An absolute path inside one of ``anchors`` relative to it; any other
    absolute path by its last component; anything else as given."""
    path = Path(value)
    if not path.is_absolute():
        return value
    for anchor in anchors:
        try:
            return path.relative_to(anchor).as_posix()
        except ValueError:
            continue
    return path.name


def portable_manifest(manifest: dict, run_dir: Path) -> dict:
    """``manifest`` with no absolute machine path: paths inside the
    repository relative to it, others relative to the directory the
    training command's ``--out`` sits in (``/work/runs/ppo3`` -> ``ppo3``)."""
    command = manifest.get("command") or ""
    words = shlex.split(command) if isinstance(command, str) else []
    out = next((words[i + 1] for i, w in enumerate(words[:-1]) if w == "--out"), None) \
        or (manifest.get("args") or {}).get("out") or str(run_dir)
    anchors = [REPO_ROOT.resolve(), Path(out).parent]

    def walk(v):
        if isinstance(v, dict):
            return {k: walk(x) for k, x in v.items()}
        if isinstance(v, list):
            return [walk(x) for x in v]
        if isinstance(v, str) and v.startswith("/"):
            return _portable(v, anchors)
        return v

    result = walk(manifest)
    if words:
        result["command"] = shlex.join(_portable(w, anchors) if w.startswith("/") else w for w in words)
    return result


def _option(command, flag: str):
    """The value of ``flag`` in the shell command ``command``, else ``None``."""
    words = shlex.split(command) if isinstance(command, str) else []
    return next((words[i + 1] for i, w in enumerate(words[:-1]) if w == flag), None)


def shipped_hyperparams_file(recorded: str) -> str:
    """A shipped manifest's ``hyperparams_file``: a packaged file relative
    to the repository (``agents/hyperparams/ppo_lqg.yml``), any other by its
    name alone (the manifest holds its contents under ``hyperparams``)."""
    relative = manifest_path(recorded)
    return relative if not Path(relative).is_absolute() else Path(recorded).name


def _check_shipped_agent(target: Path) -> None:
    """``ValueError`` unless ``target`` is a shipped agent this module wrote
    (a directory of :data:`SHIPPED_FILES` alone whose ``run.json`` records
    ``shipped_from``): shipping over a name deletes its directory, and
    nothing else may be deleted."""
    why = None
    if target.is_symlink() or not target.is_dir():
        why = "not a directory"
    else:
        others = sorted(p.name for p in target.iterdir() if p.name not in SHIPPED_FILES or not p.is_file())
        try:
            manifest = json.loads((target / "run.json").read_text())
        except (OSError, ValueError):
            manifest = None
        if others:
            why = f"holds files agents.ship does not ship: {others}"
        elif not isinstance(manifest, dict) or "shipped_from" not in manifest:
            why = "no run.json written by agents.ship"
    if why is not None:
        raise ValueError(f"{target} is not a shipped agent ({why}); not replacing it: ship under another "
                         "name, into another --pretrained directory, or move it away")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("name")
    parser.add_argument("--which", choices=("final", "best"), default="final")
    parser.add_argument("--pretrained", default=str(PRETRAINED_DIR))
    parser.add_argument("--trust-pickles", action="store_true",
                        help="convert a run that has only pickled files (unpickles them: runs their code)")
    args = parser.parse_args(argv)
    try:
        target = ship(args.run_dir, args.name, args.which, Path(args.pretrained), trust_pickles=args.trust_pickles)
    except (AgentLoadError, RuntimeError, ValueError, OSError) as e:
        raise SystemExit(f"agents.ship: {e}")
    print(f"shipped {args.run_dir}/{args.which} as {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
