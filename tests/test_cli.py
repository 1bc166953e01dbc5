"""run_dynamic.py: bad input is rejected at the edge (CONTRACT.md sections 2 and 4)."""

import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT
from tests.helpers import scenario_text

SCRIPT = ROOT / "scripts" / "run_dynamic.py"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def good(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0))
    return path


CASES = [
    ("bad scenario", lambda d: ["--scenario", (d / "b.toml").write_text("name = = 1") and d / "b.toml"],
     "error: "),
    ("missing scenario", lambda d: ["--scenario", d / "nope.toml"], "no such file"),
    ("scenario is a folder", lambda d: ["--scenario", d], "is a directory"),
    ("negative seed", lambda d: ["--scenario", good(d), "--seed", "-1"], "invalid seed"),
    ("seed not a number", lambda d: ["--scenario", good(d), "--seed", "x"], "invalid seed"),
    ("seed of 2**63", lambda d: ["--scenario", good(d), "--seed", str(2**63), "--rrd", d / "r.rrd"],
     "must be in [0, 2**63 - 1]"),
    ("unknown planner", lambda d: ["--scenario", good(d), "--planner", "astar"], "invalid choice"),
    ("unknown flag", lambda d: ["--scenario", good(d), "--fast"], "unrecognized arguments"),
    ("summary folder missing", lambda d: ["--scenario", good(d), "--summary", d / "no" / "s.json"],
     "does not exist"),
    ("rrd folder missing", lambda d: ["--scenario", good(d), "--rrd", d / "no" / "r.rrd"],
     "does not exist"),
    ("rrd is a folder", lambda d: ["--scenario", good(d), "--rrd", d], "is a directory"),
    ("rrd and no-rrd", lambda d: ["--scenario", good(d), "--rrd", d / "r.rrd", "--no-rrd"],
     "cannot be used together"),
]


@pytest.mark.parametrize("label, make_args, message", CASES, ids=[c[0] for c in CASES])
def test_bad_input_exits_2_with_one_error_line_and_writes_nothing(tmp_path, label, make_args,
                                                                  message):
    out = tmp_path / "out"
    out.mkdir()
    args = make_args(tmp_path)
    before = set(tmp_path.rglob("*"))
    done = run(*args, "--summary", out / "s.json") if "--summary" not in map(str, args) else run(*args)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert message in done.stderr
    errors = [line for line in done.stderr.splitlines() if "error:" in line]
    assert len(errors) == 1
    assert set(tmp_path.rglob("*")) == before  # nothing written
    assert done.stdout == ""


def test_quiet_run_prints_nothing_and_writes_summary(tmp_path):
    summary = tmp_path / "s.json"
    done = run("--scenario", good(tmp_path), "--no-rrd", "--quiet", "--summary", summary)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and done.stderr == ""
    import json

    s = json.loads(summary.read_text())
    assert s["outcome"] == "goal" and s["schema"] == 1
    traj = s["trajectory"]
    assert traj[0] == [0.0, 1.0, 1.0]
    assert all(b[0] - a[0] <= 0.02 + 1e-9 for a, b in zip(traj, traj[1:], strict=False))
    assert traj[-1][0] == s["sim_time"]


SHOT = ROOT / "scripts" / "viewer_screenshot.py"


@pytest.mark.parametrize("label", ["not a recording", "output folder missing"])
def test_viewer_screenshot_rejects_bad_input_before_starting_anything(tmp_path, label):
    recording = tmp_path / "x.rrd"
    if label == "not a recording":
        recording.write_text("not a recording")
        out = tmp_path / "shot.png"
    else:
        done = run("--scenario", good(tmp_path), "--rrd", recording, "--summary",
                   tmp_path / "s.json", "--quiet")
        assert done.returncode == 0, done.stderr
        out = tmp_path / "no" / "shot.png"
    before = set(tmp_path.rglob("*"))
    done = subprocess.run([sys.executable, str(SHOT), str(recording), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len([ln for ln in done.stderr.splitlines() if ln.startswith("error:")]) == 1
    assert set(tmp_path.rglob("*")) == before


@pytest.mark.parametrize("script", ["run_dynamic", "inspect_rrd", "plot_run", "benchmark"])
def test_the_commands_start_with_docstrings_stripped(script):
    # python -OO (PYTHONOPTIMIZE=2) strips __doc__: the help was built from it
    proc = subprocess.run([sys.executable, "-OO", str(ROOT / "scripts" / f"{script}.py"),
                           "--help"], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"})
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert proc.stdout.startswith("usage:")


@pytest.mark.parametrize("name, value, code", [("MUJOCO_GL", "bogus", 0), ("MUJOCO_GL", "glfw", 0),
                                               ("NUMBA_NUM_THREADS", "0", 2)])
def test_the_environment_cannot_end_a_run_in_a_traceback(tmp_path, name, value, code):
    # a MUJOCO_GL MuJoCo does not know (no rendering asked for) and NUMBA_NUM_THREADS=0
    # ended the import in a traceback; glfw warned of a missing display
    env = {**os.environ, "RERUN_ANALYTICS": "0", name: value}
    proc = subprocess.run([sys.executable, str(SCRIPT), "--scenario", good(tmp_path), "--no-rrd",
                           "--quiet"], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == code
    if code == 0:
        assert proc.stderr == ""
    else:
        assert proc.stderr.startswith(f"error: {name}=") and proc.stderr.count("\n") == 1
