"""The house rules: each package has one layer, and imports only point down.

The layer order is written once, here. A module may import its own package and any
package of a lower layer; never a higher one, never from inside a function (the
declared exceptions below are imports deferred for their cost, of modules that import
cleanly at the top as well), and nothing under ``psomfb/`` touches MuJoCo, dm_control
or Rerun.
"""

import ast

import pytest

from tests.conftest import ROOT

#: Bottom to top.
LAYERS = ["psomfb", "perception", "planners", "world", "sim", "bench", "scripts"]
RANK = {name: i for i, name in enumerate(LAYERS)}
SIMULATORS = {"mujoco", "dm_control", "dm_env", "rerun"}
#: (module, the project module it imports inside a function): deferred for cost only.
DEFERRED = {
    ("scripts/run_dynamic.py", "sim.recorder"),  # Rerun, pyarrow, pandas: ~0.8 s; --no-rrd
    ("planners/registry.py", "planners.ompl_planner"),  # OMPL's bindings: ompl-* only
}


def _modules():
    for package in LAYERS:
        for path in sorted((ROOT / package).rglob("*.py")):
            yield package, path


def _imports(tree):
    """(top-level name, line, inside a function, full name) of every import in a module."""
    out = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                out.extend((a.name.split(".")[0], child.lineno, in_function, a.name)
                           for a in child.names)
            elif isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                out.append((child.module.split(".")[0], child.lineno, in_function, child.module))
            visit(child, nested)

    visit(tree, False)
    return out


def _violations():
    found = []
    for package, path in _modules():
        rel = path.relative_to(ROOT)
        for name, line, in_function, full in _imports(ast.parse(path.read_text())):
            if name in RANK and RANK[name] > RANK[package]:
                found.append(f"{rel}:{line}: {package} imports {name}, a higher layer")
            if name in RANK and in_function and (str(rel), full) not in DEFERRED:
                found.append(f"{rel}:{line}: imports {name} inside a function")
            if package == "psomfb" and name in SIMULATORS:
                found.append(f"{rel}:{line}: the paper's method imports {name}")
    return found


def test_every_package_is_in_a_layer():
    packages = {p.parent.name for p in ROOT.glob("*/__init__.py")}
    assert packages - {"tests"} <= set(LAYERS)


def test_imports_point_down_only():
    assert _violations() == []


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    # The walk itself must catch an upward import and one hidden in a function.
    tree = ast.parse("import numpy\ndef f():\n    from sim import episode\n")
    assert ("sim", 3, True, "sim") in _imports(tree)
    assert ("numpy", 1, False, "numpy") in _imports(tree)


def test_deferred_imports_are_still_in_place():
    # Each declared exception names an import that exists: a stale entry would widen the rule.
    found = {(str(path.relative_to(ROOT)), full) for _, path in _modules()
             for _, _, inside, full in _imports(ast.parse(path.read_text())) if inside}
    assert DEFERRED <= found


@pytest.mark.parametrize("package", LAYERS[:-1])
def test_packages_import_on_their_own(package):
    # Each package imports cleanly in a fresh interpreter (no hidden order dependence).
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", f"import {package}; import pkgutil, importlib;"
                          f"[importlib.import_module(m.name) for m in "
                          f"pkgutil.walk_packages({package}.__path__, '{package}.')]"],
                         cwd=ROOT, capture_output=True, text=True, env={"MUJOCO_GL": "disable",
                                                                         "RERUN_ANALYTICS": "0",
                                                                         "PATH": ""})
    assert out.returncode == 0, out.stderr
