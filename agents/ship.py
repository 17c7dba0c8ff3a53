"""Copy a trained agent into ``agents/pretrained/<name>/`` and rewrite the
checksum manifest the loader verifies.

    python -m agents.ship RUN_DIR NAME [--which final|best] [--pretrained DIR]

The run's files are verified against their own ``SHA256SUMS`` first; then
``model.zip``, ``vecnormalize.pkl`` (when present) and ``run.json`` are
copied and ``agents/pretrained/SHA256SUMS`` is rewritten over every shipped
agent (``<name>/<file>`` lines, ``sha256sum -c`` format).  The manifest
records the exact command, timesteps and wall-clock of the run.  An
existing ``<name>/`` is replaced only when it is a shipped agent (the files
above, its ``run.json`` written by this module); anything else is refused.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from .policy import PRETRAINED_DIR, AgentLoadError, is_shipped_name, load_policy
from .checksums import verify_checksums, write_checksums
from .hyperparameters import manifest_path

__all__ = ["ship", "shipped_hyperparams_file", "write_pretrained_checksums"]


def ship(run_dir, name: str, which: str = "final", pretrained=PRETRAINED_DIR) -> Path:
    """Ship ``run_dir``'s ``which`` model as ``name``; returns its directory."""
    if not is_shipped_name(name):
        raise ValueError(f"name={name!r}: a shipped agent's name has no path separator")
    run_dir, pretrained = Path(run_dir), Path(pretrained)
    source = run_dir / which
    verify_checksums(source, ["model.zip"])
    load_policy(run_dir, which=which)  # spaces and statistics are consistent
    target = pretrained / name
    if target.exists() or target.is_symlink():
        _check_shipped_agent(target)
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for f in ("model.zip", "vecnormalize.pkl"):
        if (source / f).is_file():
            shutil.copy2(source / f, target / f)
    manifest = json.loads((run_dir / "run.json").read_text())
    manifest["shipped_from"] = {"run_dir": str(run_dir), "which": which}
    if manifest.get("hyperparams_file"):
        manifest["hyperparams_file"] = shipped_hyperparams_file(manifest["hyperparams_file"])
    (target / "run.json").write_text(json.dumps(manifest, indent=2) + "\n")
    write_pretrained_checksums(pretrained)
    if pretrained == PRETRAINED_DIR:
        load_policy(name)
    return target


def shipped_hyperparams_file(recorded: str) -> str:
    """A shipped manifest's ``hyperparams_file``: a packaged file relative
    to the repository (``agents/hyperparams/ppo_lqg.yml``), any other by its
    name alone (the manifest holds its contents under ``hyperparams``)."""
    relative = manifest_path(recorded)
    return relative if not Path(relative).is_absolute() else Path(recorded).name


def write_pretrained_checksums(pretrained=PRETRAINED_DIR) -> Path:
    """Rewrite ``pretrained/SHA256SUMS`` over every shipped agent's files."""
    pretrained = Path(pretrained)
    names = sorted(f"{p.name}/{f.name}" for p in pretrained.iterdir() if p.is_dir()
                   for f in p.iterdir() if f.is_file())
    return write_checksums(pretrained, names)


#: The files a shipped agent's directory holds (``run.json`` always).
SHIPPED_FILES = ("model.zip", "vecnormalize.pkl", "run.json")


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
                         "name or move it away")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir")
    parser.add_argument("name")
    parser.add_argument("--which", choices=("final", "best"), default="final")
    parser.add_argument("--pretrained", default=str(PRETRAINED_DIR))
    args = parser.parse_args(argv)
    try:
        target = ship(args.run_dir, args.name, args.which, Path(args.pretrained))
    except (AgentLoadError, RuntimeError, ValueError, OSError) as e:
        raise SystemExit(f"agents.ship: {e}")
    print(f"shipped {args.run_dir}/{args.which} as {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
