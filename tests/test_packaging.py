"""The wheel (issue 41; CONTRACT.md section 9, packaging): it runs without the checkout.

A wheel is built from a copy of the checkout's sources, installed with ``pip install
--target`` into a temporary folder, and ``psomfb-run --scenario paper_dynamic`` (a shipped
scenario by name) runs from another folder with only that folder and the venv's
dependencies importable: the interpreter runs isolated, without ``site`` (so the
checkout's editable install is not on the path), and the test checks that ``sim`` came
from the wheel. The episode runs with ``NUMBA_DISABLE_JIT=1``: a wheel's kernels are not
compiled yet, and compiling them all would take a minute (the trajectory is the same,
``tests/test_kernel_cache.py``). Skipped, with pip's reason, where no wheel can be built.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from world.assets import models_dir, scenario_path, scenarios_dir, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
#: What the wheel is built from: the packages, the models, the metadata's files.
SOURCES = ("psomfb", "perception", "planners", "world", "sim", "bench", "scripts", "models",
           "pyproject.toml", "README.md")
#: The top-level import names the wheel installs (docs/install.md).
TOP_LEVEL = {"psomfb", "perception", "planners", "world", "sim", "bench", "scripts"}
ENV = dict(os.environ, RERUN_ANALYTICS="0", MUJOCO_GL="disable", NUMBA_DISABLE_JIT="1")
for _name in ("PYTHONPATH", "PYTHONHOME", "NUMBA_CACHE_DIR"):
    ENV.pop(_name, None)


def pip(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m pip ARGS`` in ``cwd``, quiet, its output captured."""
    return subprocess.run([sys.executable, "-m", "pip", *args, "--quiet",
                           "--disable-pip-version-check"], cwd=cwd, capture_output=True,
                          text=True, timeout=300, check=False, env=ENV)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the checkout's sources (never in the checkout)."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=ignore)
        else:
            shutil.copy2(ROOT / name, src / name)
    built = pip("wheel", str(src), "--no-deps", "-w", str(base / "dist"), cwd=base)
    wheels = sorted((base / "dist").glob("*.whl"))
    if built.returncode != 0 or not wheels:
        reason = (built.stderr.strip() or built.stdout.strip() or "no wheel").splitlines()[-1]
        pytest.skip(f"no wheel could be built here: {reason}")
    return wheels[0]


@pytest.fixture(scope="module")
def site(wheel: Path) -> Path:
    """The wheel installed, without its dependencies, into a folder of its own."""
    target = wheel.parent.parent / "site"
    done = pip("install", "--no-deps", "--target", str(target), str(wheel), cwd=wheel.parent)
    assert done.returncode == 0, done.stderr
    return target


def isolated(site: Path, code: str, cwd: Path) -> subprocess.CompletedProcess:
    """Python code run with ``site`` first on the path, then the venv's packages, nothing else.

    ``-I -S``: no ``PYTHON*`` variables, no user site, no ``.pth`` files (the checkout's
    editable install is one), not the working folder.
    """
    path = [str(site), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    prologue = f"import sys; sys.path[:0] = {path!r}\n"
    return subprocess.run([sys.executable, "-I", "-S", "-c", prologue + code], cwd=cwd,
                          env=ENV, capture_output=True, text=True, timeout=300, check=False)


def test_the_wheel_holds_the_models_and_no_tests(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "world/models/disc_robot.xml" in names
    assert {"world/models/scenarios/paper_dynamic.toml",
            "world/models/scenarios/paper_static.toml"} <= set(names)
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == TOP_LEVEL  # no tests/, docs/, logs/, models/ as a name of its own


@pytest.mark.slow
def test_psomfb_run_by_scenario_name_from_another_folder(site, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = ("import sim, world.assets\n"
            "print('sim', sim.__file__)\n"
            "print('models', world.assets.models_dir())\n"
            "from scripts.run_dynamic import entry\n"
            "sys.argv = ['psomfb-run', '--scenario', 'paper_dynamic', '--summary', 's.json']\n"
            "entry()\n")
    done = isolated(site, code, elsewhere)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == f"sim {site / 'sim' / '__init__.py'}"  # the wheel's, not the checkout's
    assert lines[1] == f"models {site / 'world' / 'models'}"
    assert any(line.split() == ["outcome", "goal"] for line in lines), done.stdout
    summary = json.loads((elsewhere / "s.json").read_text())
    assert summary["scenario"] == "paper-dynamic" and summary["outcome"] == "goal"
    rrd = elsewhere / "logs" / "paper-dynamic.rrd"  # ./logs, never the install's folder
    assert rrd.is_file() and not (site / "logs").exists()
    inspect = isolated(site, "from scripts.inspect_rrd import entry\n"
                             "sys.argv = ['psomfb-inspect', 'logs/paper-dynamic.rrd', '--json']\n"
                             "entry()\n", elsewhere)
    assert inspect.returncode == 0, inspect.stderr
    assert json.loads(inspect.stdout)["outcome"] == "goal"


def test_a_shipped_scenario_by_name_or_a_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert models_dir() == ROOT / "models"  # the checkout's, when running from it
    assert {"paper_dynamic", "paper_static"} <= set(shipped_scenarios())
    assert scenario_path("paper_static") == scenarios_dir() / "paper_static.toml"
    assert scenario_path("nosuch") == Path("nosuch")  # loading it says: no such file
    assert scenario_path("paper_static.toml") == Path("paper_static.toml")  # a path as given
    assert scenario_path("sub/paper_static") == Path("sub/paper_static")
    (tmp_path / "paper_static").write_text("")  # a file of that name here wins
    assert scenario_path("paper_static") == Path("paper_static")
