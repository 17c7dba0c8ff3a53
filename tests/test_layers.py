"""The packages import one way: sat_attitude_env <- baselines <- agents <-
sat_attitude_bench.  Each layer is imported alone in a fresh interpreter
(every submodule), and the sources are read for imports that point up a
layer (also inside functions, where an import hides a cycle until it runs)
and for import cycles between modules."""

import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("sat_attitude_env", "baselines", "agents", "sat_attitude_bench")
#: Optional heavy dependencies a function may import late (so that the
#: package imports without them); nothing else is imported inside functions
#: in the modules listed in LATE_IMPORTS_CHECKED.
HEAVY = ("torch", "stable_baselines3", "sb3_contrib", "matplotlib", "ray")
LATE_IMPORTS_CHECKED = ("sat_attitude_bench", "sat_attitude_env/evaluation.py", "sat_attitude_env/scenarios.py",
                        "agents/parallel.py", "sat_attitude_env/validation.py",
                        "sat_attitude_env/policy.py", "baselines/registry.py", "baselines/__init__.py")

_IMPORT_ALL = """
import importlib, json, pkgutil, sys
top = sys.argv[1]
package = importlib.import_module(top)
skipped = []
for info in pkgutil.walk_packages(package.__path__, top + "."):
    try:
        importlib.import_module(info.name)
    except ImportError as e:
        # An optional extra that is not installed (e.g. ray for the RLlib entry).
        if e.name is None or e.name.split(".")[0] in ("sat_attitude_env", "baselines", "agents",
                                                      "sat_attitude_bench"):
            raise
        skipped.append(info.name)
print(json.dumps({"modules": sorted(m for m in sys.modules if m.split(".")[0] in %r), "skipped": skipped}))
""" % (LAYERS,)


def _modules(package: str) -> list:
    return sorted(p for p in (ROOT / package).rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, top_level_only: bool):
    """``(lineno, absolute module name, inside a function)`` for every import."""
    tree = ast.parse(path.read_text(), str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    late = {id(sub) for f in functions for sub in ast.walk(f)}
    for node in ast.walk(tree):
        if top_level_only and id(node) in late:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, id(node) in late
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            yield node.lineno, name, id(node) in late
            for alias in node.names:  # ``from . import x`` may import the submodule x
                yield node.lineno, f"{name}.{alias.name}", id(node) in late


@pytest.mark.parametrize("layer", LAYERS)
def test_each_layer_imports_alone_without_the_layers_above(layer):
    out = subprocess.run([sys.executable, "-c", _IMPORT_ALL, layer], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout.strip().splitlines()[-1])["modules"]
    above = LAYERS[LAYERS.index(layer) + 1:]
    upward = [m for m in loaded if m.split(".")[0] in above]
    assert not upward, f"importing {layer} loads {upward}"


def test_no_source_imports_a_layer_above_its_own():
    upward = []
    for rank, layer in enumerate(LAYERS):
        for path in _modules(layer):
            for lineno, name, _ in _imports(path, top_level_only=False):
                if name.split(".")[0] in LAYERS[rank + 1:]:
                    upward.append(f"{path.relative_to(ROOT)}:{lineno} imports {name}")
    assert not upward, "\n".join(upward)


def test_no_import_cycle_between_modules():
    known = {_module_name(p): p for layer in LAYERS for p in _modules(layer)}
    graph = {}
    for name, path in known.items():
        targets = set()
        for _, target, _ in _imports(path, top_level_only=True):
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                targets.add(target)
        graph[name] = targets
    # A package imports its submodules from __init__; a submodule importing
    # its own package is then no cycle in practice only if __init__ is light,
    # so every edge counts.
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, "\n".join(cycles)


def test_late_imports_only_defer_optional_heavy_dependencies():
    late = []
    for entry in LATE_IMPORTS_CHECKED:
        paths = _modules(entry) if (ROOT / entry).is_dir() else [ROOT / entry]
        for path in paths:
            for lineno, name, inside in _imports(path, top_level_only=False):
                if inside and name.split(".")[0] not in HEAVY:
                    late.append(f"{path.relative_to(ROOT)}:{lineno} imports {name} inside a function")
    assert not late, "\n".join(late)


def test_the_python_api_names():
    out = subprocess.run([sys.executable, "-c",
                          "from baselines import PaperBaseline, FullStateBaseline, SteadyStateYawBaseline, "
                          "design_gains; print(PaperBaseline().name)"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "PaperBaseline", out.stderr
    assert importlib.util.find_spec("sat_attitude_bench.cli") is not None


def test_the_command_line_works_without_the_optional_extras():
    script = """
import importlib.abc, sys
EXTRAS = ("torch", "stable_baselines3", "sb3_contrib", "tensorboard", "yaml", "matplotlib", "ray")

class NotInstalled(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in EXTRAS:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)

sys.meta_path.insert(0, NotInstalled())
from sat_attitude_bench.cli import main
assert main(["simulate", "--orbits", "0.01", "--policy", "paper", "--json"]) == 0
assert main(["benchmark", "--scenario", "paper", "--seeds", "1", "--orbits", "0.002", "--transient-orbits", "0",
             "--workers", "1"]) == 0
assert main(["benchmark", "--scenario", "paper", "--orbits", "0.002", "--transient-orbits", "0",
             "--agents", "ppo", "--workers", "1"]) == 2
"""
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "note: no agent rows" in out.stderr and "agents extra" not in out.stdout
    assert 'pip install "sat-attitude-env[agents]"' in out.stderr
