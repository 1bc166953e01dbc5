"""Long episodes in bounded memory: what a run holds does not grow with its length.

The tracking figures are judged tick by tick, the physics-step samples spill to a file
past a fixed window, the summary's trajectory is streamed to its file, the recorder
sends each planned-path point once and thins the bulky entities on request. Each test
here is about state or output, not time: none runs a long episode.
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

from psomfb.navigator import ObstacleMap
from psomfb.objective import path_length
from sim import task as task_module
from sim.episode import run_episode, run_loop, start_episode
from sim.outputs import write_json_atomic
from sim.recorder import PATH_ENTITY, RerunRecorder
from sim.task import Track, pairwise_sum
from sim.tracking_report import BATCH_TICKS, TrackingLog
from tests.conftest import ROOT
from tests.helpers import scenario_text
from world.motion import Obstacle, ObstacleMotion

SCRIPT = ROOT / "scripts" / "run_dynamic.py"
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"}
#: Summary fields that are measured, not computed (they differ run to run).
TIMED = ("wall_time", "planning_time", "real_time_factor")


def held(value, seen=None):
    """Bytes of arrays and items of containers reachable from an object's attributes."""
    seen = set() if seen is None else seen
    if id(value) in seen:
        return 0
    seen.add(id(value))
    if isinstance(value, np.ndarray):
        return value.nbytes
    if isinstance(value, dict):
        return 8 * len(value) + sum(held(v, seen) for v in value.values())
    if isinstance(value, list | tuple):
        return 8 * len(value) + sum(held(v, seen) for v in value)
    if hasattr(value, "__dict__") and not isinstance(value, type):
        return sum(held(v, seen) for v in vars(value).values())
    return 0


def sensed_map(centres, velocities):
    n = len(centres)
    return ObstacleMap(np.array(centres, float).reshape(n, 2), np.full(n, 0.3),
                       np.ones(n, bool), np.array(velocities, float).reshape(n, 2),
                       np.zeros(n))


# ------------------------------------------------------------------ tracking, tick by tick

def test_the_tracking_log_holds_as_much_after_10n_ticks_as_after_n():
    # A mover seen every tick: the log used to keep every tick's arrays (5 KB a tick on
    # the paper scene) to judge them at the end; it now keeps running figures and at most
    # one batch of ticks not judged yet.
    motion = ObstacleMotion((Obstacle((2.0, 0.0), 0.3, "linear", 0.1, 90.0),
                             Obstacle((0.0, 3.0), 0.4)))
    log = TrackingLog(np.array([True, True]), motion, max_range=2.0)

    def run(ticks, start):
        for k in range(start, start + ticks):
            t = 0.05 * k
            truth = motion.positions(t)
            log.note(t, np.array([0.01 * k, 0.0]),
                     sensed_map([truth[0] + 0.02, [7.0, 7.0]], [[0.0, 0.1], [0.0, 0.0]]),
                     truth, np.array([k, 9]))
            assert len(log._pending) < BATCH_TICKS

    run(50, 0)
    report_n = log.report()  # (judges the ticks held)
    after_n = held(log)
    run(4 * BATCH_TICKS + 13, 50)
    log.report()
    assert held(log) == after_n
    assert log.report()["position_error_max"] == pytest.approx(0.02 * math.sqrt(2))
    assert report_n["detected"] == log.report()["detected"] == 1


def test_the_incremental_judge_gives_a_hand_worked_case():
    # One unmapped still obstacle at (3, 0), r 0.5, and one given one (ignored); range
    # 1.0 m. The robot comes within range at t = 0.05 (surface 0.9 m away); a track of 2
    # fixes sees it 0.1 m off at t = 0.1 (no velocity judged: window 6), one of 6 fixes
    # 0.2 m off at t = 0.15 with a velocity 0.5 m/s off the truth (0); a phantom at
    # (9, 9) matches nothing.
    motion = ObstacleMotion((Obstacle((3.0, 0.0), 0.5), Obstacle((0.0, 5.0), 0.3)))
    log = TrackingLog(np.array([True, False]), motion, max_range=1.0)
    truth = motion.positions(0.0)
    ticks = [(0.0, 0.0, [], [], []), (0.05, 1.6, [], [], []),
             (0.1, 2.0, [[3.1, 0.0]], [[0.2, 0.0]], [2]),
             (0.15, 2.0, [[3.0, 0.2], [9.0, 9.0]], [[0.3, 0.4], [0.0, 0.0]], [6, 6])]
    for t, x, centres, velocities, fixes in ticks:
        log.note(t, np.array([x, 0.0]), sensed_map(centres, velocities), truth,
                 np.array(fixes, dtype=np.int64))
        if t == 0.05:  # in range now, nothing sensed yet
            now = log.report()
            assert now["obstacles_in_range"] == 1 and now["detected"] == 0
            assert log.judged.in_range_at[0] == 0.05 and np.isnan(log.judged.detected_at[0])
    report = log.report()
    assert report["obstacles_in_range"] == 1 and report["detected"] == 1
    assert report["detection_delay_mean"] == report["detection_delay_max"] == 0.1 - 0.05
    assert report["position_error_max"] == pytest.approx(0.2, abs=1e-15)
    assert report["position_error_mean"] == pytest.approx(0.15, abs=1e-15)
    assert report["velocity_error_mean"] == report["velocity_error_max"]
    assert report["velocity_error_max"] == pytest.approx(0.5, abs=1e-15)


# ------------------------------------------------------------------ samples, spilled

def test_the_samples_past_the_window_spill_and_read_back_exactly():
    rng = np.random.default_rng(3)
    track, written = Track(capacity=8, keep=1000), []
    while len(track) < 50_000:
        k = int(rng.integers(1, 12))
        buffer, at = track.storage(k), track.write_at
        rows = np.cumsum(rng.normal(size=(k, 4)), axis=0)
        buffer[at:at + k] = rows
        track.commit(k)
        written.append(rows)
    every = np.concatenate(written)
    assert len(track._data) <= 1000 + 11 and track.spilled >= 49_000
    assert np.array_equal(track.rows(), every)
    assert np.array_equal(track.read(990, 2500), every[990:2500])
    # the same float as psomfb.objective.path_length of the whole array, bit for bit
    # (50 000 segments: more than one block of NumPy's pairwise sum)
    assert track.path_length() == path_length(every[:, 1:3])
    values = rng.random(200_003)
    assert pairwise_sum(lambda lo, n: values[lo:lo + n], 0, len(values)) == np.sum(values)


def test_samples_that_cannot_spill_stay_in_memory(monkeypatch):
    # no temporary folder to spill to (or a full disk): the run goes on, in memory
    def refuse(*args, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(task_module.tempfile, "TemporaryFile", refuse)
    track = Track(capacity=4, keep=100)
    for k in range(1000):
        track.storage(1)[track.write_at] = [k, k, -k, 0.0]
        track.commit(1)
    assert track.spilled == 0 and len(track) == 1000
    assert np.array_equal(track.rows()[:, 0], np.arange(1000.0))


def summary_text(summary):
    return json.dumps({k: v for k, v in summary.items() if k not in TIMED}, indent=1)


def test_a_spilled_episode_gives_the_summary_of_one_held_in_memory(
        tmp_path, monkeypatch, dynamic_scenario):
    scenario = dynamic_scenario.with_planner(seed=1)
    held_run = run_episode(scenario)
    monkeypatch.setattr(task_module.Track, "KEEP", 300)
    spilled = run_episode(scenario)
    assert spilled.task.log.track.spilled > 3000
    assert held_run.task.log.track.spilled == 0
    assert summary_text(spilled.summary()) == summary_text(held_run.summary())
    assert np.array_equal(spilled.trajectory(), held_run.trajectory())
    # the streamed file is the text json.dumps gives the whole summary
    path = tmp_path / "s.json"
    summary = spilled.summary(trajectory="stream")
    write_json_atomic(path, summary)
    whole = spilled.summary()
    whole.update({k: summary[k] for k in TIMED})
    assert path.read_text() == json.dumps(whole, indent=1) + "\n"
    assert os.listdir(tmp_path) == ["s.json"]


# ------------------------------------------------------------------ the summary's trajectory

def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=300, env=ENV)


def test_the_summary_trajectory_can_be_thinned_or_left_out(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0))
    out = {}
    for choice in ("full", "every:7", "none"):
        path = tmp_path / f"{choice.replace(':', '')}.json"
        proc = run("--scenario", scenario, "--no-rrd", "--summary", path, "--quiet",
                   "--summary-trajectory", choice)
        assert proc.returncode == 0, proc.stderr
        out[choice] = json.loads(path.read_text())
    full, thin, none = out["full"], out["every:7"], out["none"]
    steps = full["trajectory"]
    assert "trajectory_sampling" not in full and len(steps) == full["physics_steps"]
    assert thin["trajectory"] == steps[::7] + ([steps[-1]] if (len(steps) - 1) % 7 else [])
    assert thin["trajectory_sampling"] == "every:7"
    assert "trajectory" not in none and none["trajectory_sampling"] == "none"
    for summary in (thin, none):
        rest = {k: v for k, v in summary.items()
                if k not in (*TIMED, "trajectory", "trajectory_sampling",
                             "obstacle_trajectories")}
        assert rest == {k: v for k, v in full.items() if k in rest}
        # the obstacles' logged paths are sampled as the robot's is
        assert set(full) - set(summary) <= {*TIMED, "trajectory", "obstacle_trajectories"}


@pytest.mark.parametrize("value", ["every:0", "every:x", "sometimes"])
def test_a_bad_summary_trajectory_is_one_error_line_and_nothing_written(tmp_path, value):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0))
    proc = run("--scenario", scenario, "--rrd", tmp_path / "r.rrd",
               "--summary", tmp_path / "s.json", "--summary-trajectory", value)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: --summary-trajectory") and value in lines[0]
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


# ------------------------------------------------------------------ the recording

def test_the_recorder_sends_each_planned_path_point_once(tmp_path, dynamic_scenario):
    path = tmp_path / "r.rrd"
    episode = start_episode(dynamic_scenario, 0)
    recorder = RerunRecorder(path, episode, flush_ticks=100)
    run_loop(episode, recorder)
    summary = episode.summary(trajectory=False)
    recorder.close(summary)
    rows = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path == PATH_ENTITY and not chunk.is_static:
            batch = chunk.to_record_batch()
            for cell in batch.column("LineStrips2D:strips").to_pylist():
                rows.extend(cell)
    assert len(rows) > 5
    # each row starts where the one before ended (the strips join up) and holds only
    # the points new since: the path's W points in R rows are W + R - 1 points
    for before, row in zip(rows, rows[1:], strict=False):
        assert row[0] == before[-1] and len(row) >= 2
    points = rows[0] + [p for row in rows[1:] for p in row[1:]]
    planned = np.array(summary["planned_path"], dtype=np.float32)
    assert np.array_equal(np.array(points, dtype=np.float32), planned[:len(points)])
    assert sum(len(r) for r in rows) == len(points) + len(rows) - 1
