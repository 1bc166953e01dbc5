"""Plug-in planners (issue 41): ``module:Class`` wherever a planner name is taken.

The worked example of docs/custom_planner.md, ``examples/straight_line.py``, is copied
into a folder of the test's own and run from there by name, through ``psomfb-run``, a
scenario file, ``psomfb-bench`` (process and local Ray backends), the library and the
Gymnasium environment; every bad name is one ``error:`` line, exit 2, nothing written.
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from examples.gym_drive import drive
from planners.registry import (
    PLANNER_CHOICES,
    PLANNERS,
    REGISTRY,
    PlannerError,
    is_ablation,
    is_oracle,
    resolve,
)
from sim.episode import run_episode
from tests.conftest import ROOT
from world.scenario import ScenarioError, load_scenario

EXAMPLE = ROOT / "examples" / "straight_line.py"
RUN = ROOT / "scripts" / "run_dynamic.py"
BENCH = ROOT / "scripts" / "benchmark.py"
PSOMFB_RUN = Path(sys.executable).parent / "psomfb-run"
ENV = {"RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable", "PATH": "/usr/bin:/bin"}

#: A scene the example reaches the goal in: one static cylinder across the straight line.
SCENE = """
name = "plug-in"
[robot]
start = [1.0, 1.0]
goal = [5.0, 5.0]
radius = 0.3
[sim]
time_limit = 40.0
[[obstacles]]
center = [3.0, 3.0]
radius = 0.4
"""

BAD_PLUGINS = '''
from psomfb.navigator import Navigator


def not_a_navigator(params, config, rng, world):
    """A factory that returns no navigator."""
    return 42


def raises(params, config, rng, world):
    """A factory that fails."""
    raise RuntimeError("no luck")


class Plain:
    """A class that is no Navigator."""
'''


@pytest.fixture
def folder(tmp_path):
    """A user's folder: the example as ``my_line.py``, a scenario, broken plug-ins."""
    shutil.copy(EXAMPLE, tmp_path / "my_line.py")
    (tmp_path / "bad_plugins.py").write_text(BAD_PLUGINS)
    (tmp_path / "broken_import.py").write_text("raise ImportError('broken on purpose')\n")
    (tmp_path / "scene.toml").write_text(SCENE)
    return tmp_path


def _run(folder, *args, command=(sys.executable, str(RUN))):
    return subprocess.run([*command, *map(str, args)], cwd=folder, capture_output=True,
                          text=True, env=ENV, timeout=300)


def test_registry_names_are_unchanged():
    # every registry name resolves to its own entry, and the choices list exactly them
    assert PLANNERS == ("pso-mfb", "mfb", "random-ls", "pso-mfb-global", "oda-only",
                        "tangent-graph", "oracle", "clairvoyant", "ompl-rrtstar",
                        "ompl-bitstar", "ompl-prmstar")
    for name in PLANNERS:
        assert resolve(name) is REGISTRY[name]
        assert name in PLANNER_CHOICES
    assert tuple(PLANNER_CHOICES) == PLANNERS
    assert "nosuch" not in PLANNER_CHOICES and "mod:Class" in PLANNER_CHOICES
    assert is_oracle("oracle") and is_oracle("clairvoyant") and is_ablation("random-ls")
    with pytest.raises(PlannerError, match=r"^unknown planner 'nosuch' \(choose from pso-mfb, "):
        resolve("nosuch")


def test_a_plugin_is_never_an_oracle_and_is_not_imported_to_say_so():
    assert not is_oracle("never_imported_xyz:Thing")
    assert not is_ablation("never_imported_xyz:Thing")
    assert "never_imported_xyz" not in sys.modules


def test_resolve_a_class_and_a_factory():
    entry = resolve("examples.straight_line:StraightLine")
    assert entry.name == "examples.straight_line:StraightLine"
    assert entry.kind == "plugin" and not entry.oracle
    assert entry.summary.startswith("Straight for the goal")
    assert resolve("examples.straight_line:half_speed").kind == "plugin"


def test_psomfb_run_runs_a_plugin_from_the_folder_it_runs_in(folder):
    assert PSOMFB_RUN.exists()
    proc = _run(folder, "--scenario", "scene.toml", "--planner", "my_line:StraightLine",
                "--no-rrd", "--summary", "s.json", "--quiet", command=(str(PSOMFB_RUN),))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((folder / "s.json").read_text())
    assert summary["planner"] == "my_line:StraightLine"
    assert summary["outcome"] == "goal" and summary["collisions"] == 0
    # it went round the cylinder on the straight line, not through it
    assert summary["min_clearance"] > 0.0 and summary["path_length"] > np.hypot(4, 4)


def test_a_scenario_file_names_a_plugin_factory(folder):
    (folder / "mine.toml").write_text(SCENE.replace('name = "plug-in"', 'name = "mine"')
                                      + '[planner]\nalgorithm = "my_line:half_speed"\nseed = 3\n')
    proc = _run(folder, "--scenario", "mine.toml", "--no-rrd", "--summary", "s.json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((folder / "s.json").read_text())
    assert summary["planner"] == "my_line:half_speed" and summary["seed"] == 3
    assert summary["outcome"] == "goal"
    traj = np.array(summary["trajectory"])
    speed = np.hypot(*np.diff(traj[:, 1:], axis=0).T) / np.diff(traj[:, 0])
    assert speed.max() < 0.5 / 2 + 0.01  # the factory halved the 0.5 m/s cap


@pytest.mark.parametrize(("name", "says"), [
    ("nosuch_module_xyz:X", "no module named 'nosuch_module_xyz'"),
    ("my_line:Nope", "my_line has no attribute 'Nope'"),
    ("my_line:StraightLine.nope", "my_line:StraightLine has no attribute 'nope'"),
    ("json:JSONDecoder", "JSONDecoder is not a subclass of psomfb.navigator.Navigator"),
    ("bad_plugins:Plain", "Plain is not a subclass of psomfb.navigator.Navigator"),
    ("my_line:TURN_DISTANCE", "a float, not a Navigator subclass or a factory"),
    ("a:b:c", "not a registry name nor module:Class"),
    ("broken_import:X", "importing broken_import failed: ImportError('broken on purpose')"),
    ("bad_plugins:not_a_navigator", "returned int, not a psomfb.navigator.Navigator"),
    ("bad_plugins:raises", "building it raised RuntimeError('no luck')"),
])
def test_a_bad_plugin_name_is_one_error_line_and_exit_2(folder, name, says):
    proc = _run(folder, "--scenario", "scene.toml", "--planner", name,
                "--rrd", "r.rrd", "--summary", "s.json")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: planner {name!r}: "), lines
    assert says in lines[0]
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    # nothing written: no output, no temporary beside one, no logs/ folder
    assert [p.name for p in folder.iterdir() if "rrd" in p.name or "json" in p.name
            or p.name == "logs"] == []


def test_a_bad_plugin_in_a_scenario_file_is_a_scenario_error(folder):
    (folder / "bad.toml").write_text(SCENE + '[planner]\nalgorithm = "my_line:Nope"\n')
    proc = _run(folder, "--scenario", "bad.toml", "--no-rrd", "--summary", "s.json")
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "error: bad.toml: planner.algorithm: planner 'my_line:Nope': my_line has no "
        "attribute 'Nope'"], proc.stderr
    assert not (folder / "s.json").exists()
    # in the library too: the loader refuses it with the key named
    with pytest.raises(ScenarioError, match="planner.algorithm: planner 'examples.straight_line:Nope'"):
        (folder / "lib.toml").write_text(
            SCENE + '[planner]\nalgorithm = "examples.straight_line:Nope"\n')
        load_scenario(folder / "lib.toml")


def test_the_library_runs_a_plugin_by_name(static_scenario):
    episode = run_episode(static_scenario, seed=0, planner="examples.straight_line:StraightLine")
    summary = episode.summary(trajectory=False)
    assert summary["planner"] == "examples.straight_line:StraightLine"
    assert summary["outcome"] == "goal"
    with pytest.raises(ValueError, match="planner 'examples.straight_line:Nope': "):
        static_scenario.with_planner("examples.straight_line:Nope")


def test_gymnasium_driven_by_a_plugin():
    env = gymnasium.make("psomfb/Navigation-v0")
    try:
        info = drive(env, "examples.straight_line:StraightLine", seed=0)
    finally:
        env.close()
    assert info["outcome"] == "goal"


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_psomfb_bench_sweeps_a_plugin(folder, backend):
    if backend == "ray":
        pytest.importorskip("ray")
    out = folder / "out" / "results.jsonl"
    proc = _run(folder, "--sweep", "default", "--suites", "paper-static", "--planners",
                "my_line:StraightLine", "--paper-seeds", "1", "--perceptions", "static",
                "--rungs", "ideal", "--workers", "1", "--no-progress", "--backend", backend,
                "--out", out, command=(sys.executable, str(BENCH)))
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [(r["planner"], r["outcome"]) for r in rows] == [("my_line:StraightLine", "goal")]
    assert "my_line:StraightLine" in proc.stdout  # the table names it


def test_psomfb_bench_refuses_a_bad_plugin_before_the_sweep(folder):
    out = folder / "out" / "results.jsonl"
    proc = _run(folder, "--suites", "paper-static", "--planners", "pso-mfb,my_line:Nope",
                "--out", out, command=(sys.executable, str(BENCH)))
    assert proc.returncode == 2
    assert "error: planner 'my_line:Nope': my_line has no attribute 'Nope'" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.parent.exists()
