"""Copy a trained agent into ``agents/pretrained/<name>/`` and rewrite the
checksum manifest the loader verifies.

    python -m agents.ship RUN_DIR NAME [--which final|best] [--pretrained DIR]

The run's files are verified against their own ``SHA256SUMS`` first; then
``model.zip``, ``vecnormalize.pkl`` (when present) and ``run.json`` are
copied and ``agents/pretrained/SHA256SUMS`` is rewritten over every shipped
agent (``<name>/<file>`` lines, ``sha256sum -c`` format).  The manifest
records the exact command, timesteps and wall-clock of the run.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from .policy import PRETRAINED_DIR, AgentLoadError, is_shipped_name, load_policy
from .checksums import verify_checksums, write_checksums

__all__ = ["ship"]


def ship(run_dir, name: str, which: str = "final", pretrained=PRETRAINED_DIR) -> Path:
    """Ship ``run_dir``'s ``which`` model as ``name``; returns its directory."""
    if not is_shipped_name(name):
        raise ValueError(f"name={name!r}: a shipped agent's name has no path separator")
    run_dir, pretrained = Path(run_dir), Path(pretrained)
    source = run_dir / which
    verify_checksums(source, ["model.zip"])
    load_policy(run_dir, which=which)  # spaces and statistics are consistent
    target = pretrained / name
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for f in ("model.zip", "vecnormalize.pkl"):
        if (source / f).is_file():
            shutil.copy2(source / f, target / f)
    manifest = json.loads((run_dir / "run.json").read_text())
    manifest["shipped_from"] = {"run_dir": str(run_dir), "which": which}
    (target / "run.json").write_text(json.dumps(manifest, indent=2) + "\n")
    names = sorted(f"{p.name}/{f.name}" for p in pretrained.iterdir() if p.is_dir()
                   for f in p.iterdir() if f.is_file())
    write_checksums(pretrained, names)
    if pretrained == PRETRAINED_DIR:
        load_policy(name)
    return target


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
