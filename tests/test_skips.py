"""A test may skip only for an optional extra's package: the core
dependencies and the project's own packages are always installed, so a
test that skips when one fails to import hides a broken install."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")

ROOT = Path(__file__).resolve().parents[1]
OWN_PACKAGES = ("sat_attitude_env", "baselines", "agents", "sat_attitude_bench")
SKIP = re.compile(r"importorskip\(\s*[\"']([A-Za-z_][\w.]*)[\"']")


def core_modules() -> set:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    # "numpy>=1.24" -> numpy; distribution and import names agree for every core dependency.
    names = {re.match(r"[A-Za-z0-9_.-]+", d).group(0).replace("-", "_").lower() for d in project["dependencies"]}
    return names | set(OWN_PACKAGES)


def test_core_modules_are_imported_not_skipped():
    core = core_modules()
    assert {"numpy", "scipy", "gymnasium", "numba", "baselines"} <= core
    skipped = [f"{path.name}:{text[:m.start()].count(chr(10)) + 1}: {m.group(1)}"
               for path in sorted((ROOT / "tests").glob("*.py")) if path.name != Path(__file__).name
               for text in [path.read_text()] for m in SKIP.finditer(text)
               if m.group(1).split(".")[0].lower() in core]
    assert not skipped, f"importorskip of a core module (import it): {skipped}"
