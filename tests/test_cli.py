"""run_dynamic.py: bad input is rejected at the edge (CONTRACT.md sections 2 and 4)."""

import os
import subprocess
import sys
import time
from pathlib import Path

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


def test_viewer_screenshot_stops_the_server_and_what_it_started(tmp_path):
    # `rerun` is a launcher whose child serves the viewer: stopping the launcher alone
    # left a server running after every screenshot
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import viewer_screenshot
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    pid_file = tmp_path / "child.pid"
    launcher = subprocess.Popen(
        ["sh", "-c", f"sleep 300 & echo $! > {pid_file}; wait"], start_new_session=True)
    child = 0
    for _ in range(200):
        try:
            child = int(pid_file.read_text())
            break
        except (FileNotFoundError, ValueError):   # not written yet, or half written
            time.sleep(0.05)
    viewer_screenshot._stop(launcher)
    assert launcher.poll() is not None
    time.sleep(0.2)
    try:   # gone, or a zombie nobody has reaped yet
        alive = "Z" not in Path(f"/proc/{child}/stat").read_text().split()[2]
    except FileNotFoundError:
        alive = False
    assert child and not alive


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


# ------------------------------------------------------------- what a run prints (issue 41)

BIN = os.path.dirname(sys.executable)


@pytest.mark.parametrize("command, script", [("psomfb-run", "run_dynamic.py"),
                                             ("psomfb-inspect", "inspect_rrd.py"),
                                             ("psomfb-bench", "benchmark.py")])
def test_help_names_the_command_as_it_was_typed(command, script):
    env = {**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"}
    as_script = subprocess.run([sys.executable, str(ROOT / "scripts" / script), "--help"],
                               capture_output=True, text=True, timeout=120, env=env)
    assert as_script.stdout.startswith(f"usage: {script} "), as_script.stdout[:80]
    installed = os.path.join(BIN, command)
    if not os.path.exists(installed):
        pytest.skip(f"{command} is not installed beside {sys.executable}")
    as_command = subprocess.run([installed, "--help"], capture_output=True, text=True,
                                timeout=120, env=env)
    assert as_command.returncode == 0, as_command.stderr
    assert as_command.stdout.startswith(f"usage: {command} "), as_command.stdout[:80]


def test_program_name_follows_argv0(monkeypatch):
    from sim.outputs import program_name

    for argv0, want in [("/x/.venv/bin/psomfb-run", "psomfb-run"), ("psomfb-run.exe", "psomfb-run"),
                        ("scripts/run_dynamic.py", "run_dynamic.py"), ("", "run_dynamic.py"),
                        ("/usr/bin/pytest", "run_dynamic.py")]:
        monkeypatch.setattr(sys, "argv", [argv0])
        assert program_name("psomfb-run", "run_dynamic.py") == want, argv0


def _summary(**kw):
    s = {"scenario": "paper-dynamic", "planner": "pso-mfb", "seed": 0, "sensing": "rangefinder",
         "perception": "static", "profile": "ideal", "outcome": "goal", "reason": "",
         "path_length": 13.125, "length_to_goal": 13.173, "sim_time": 26.6, "wall_time": 66.5,
         "planning_time": 0.3, "min_clearance": 0.046, "collisions": 0, "compile_time": 0.0}
    s.update(kw)
    s["real_time_factor"] = s["sim_time"] / s["wall_time"]
    return s


def test_the_real_time_factor_is_never_printed_as_0x():
    from scripts.run_dynamic import human_summary, speed_text

    assert [speed_text(x) for x in (31.5, 9.96, 2.09, 0.4, 0.0412, 0.00031)] == [
        "32x", "10x", "2.1x", "0.4x", "0.041x", "0.00031x"]
    text = human_summary(_summary(), None)  # 26.6 s simulated in 66.5 s: a first run
    assert "0x real time" not in text.replace("0.4x", "")
    assert "wall time    66.500 s for 26.60 s simulated (0.4x real time)" in text
    assert "compiling" not in text


def test_the_time_spent_compiling_is_said_and_left_out_of_a_second_factor():
    from scripts.run_dynamic import human_summary

    text = human_summary(_summary(wall_time=12.73, compile_time=11.9), None)
    lines = text.splitlines()
    wall = next(i for i, ln in enumerate(lines) if ln.startswith("wall time"))
    assert "(2.1x real time)" in lines[wall]
    assert lines[wall + 1].startswith("compiling    11.9 s of the wall time")
    assert lines[wall + 1].endswith(": 32x real time without it")  # 26.6 / 0.83


def test_path_length_and_length_to_goal_are_both_printed_and_labelled():
    from scripts.run_dynamic import human_summary

    line = next(ln for ln in human_summary(_summary(), None).splitlines()
                if ln.startswith("path length"))
    assert "13.125 m driven" in line and "length to goal 13.173 m" in line
    assert "+ 0.048 m left to the goal" in line


def test_replaced_outputs_are_named_on_their_lines(tmp_path):
    from scripts.run_dynamic import human_summary

    rrd, summary, video = tmp_path / "r.rrd", tmp_path / "s.json", tmp_path / "v.mp4"
    text = human_summary(_summary(), rrd, video, summary, frozenset({rrd, video}))
    lines = {ln.split()[0]: ln for ln in text.splitlines()}
    assert lines["recording"] == f"recording    {rrd} (replaced the recording an earlier run wrote there)"
    assert lines["summary"] == f"summary      {summary}"
    assert lines["video"].endswith("(replaced the video an earlier run wrote there)")
    assert "earlier run" not in human_summary(_summary(), rrd, None, summary)


def test_compile_time_is_measured_inside_the_episode(tmp_path):
    # a kernel compiled during the episode (a fresh install's first run) is in wall_time,
    # and measured apart in compile_time; none compiled: 0
    import numba

    from sim.episode import run_episode, run_loop, start_episode
    from world.scenario import load_scenario

    scenario = load_scenario(good(tmp_path))
    run_episode(scenario)  # whatever the episode compiles on first use, compiled now
    quiet = start_episode(scenario)
    run_loop(quiet)
    assert quiet.summary(trajectory=False)["compile_time"] < 0.05

    class CompileOnFirstTick:
        def __init__(self):
            self.done = False

        def tick(self, *args):
            if not self.done:
                self.done = True
                numba.njit(lambda x: x * 2.0 + 1.0)(1.0)  # new: compiled now, never cached

    episode = start_episode(scenario)
    run_loop(episode, CompileOnFirstTick())
    s = episode.summary(trajectory=False)
    assert 0.0 < s["compile_time"] <= s["wall_time"]
