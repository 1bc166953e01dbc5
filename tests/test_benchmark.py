"""The benchmark harness: one row per episode, resume, and the Ray backend."""

import csv
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from planners.tangent_graph import shortest_path
from scripts import bench_stress
from scripts.bench_stress import overlaps
from scripts.benchmark import TIMING, code_fingerprint, read_rows, run_sweep, suite_tasks
from sim.episode import run_episode
from tests.helpers import write_scenario
from world.scenario import load_scenario

TASKS = [(suite, name, world, planner, 0, "static", "ideal")
         for suite, name, world in suite_tasks("paper", 0) + suite_tasks("static", 1)
         for planner in ("pso-mfb", "oda-only")]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "results.csv"
    rows = run_sweep(TASKS, out, "process", 2, progress=False)
    return out, rows


def test_one_row_per_episode_with_the_summary_values(swept, static_scenario):
    out, rows = swept
    assert len(rows) == len(TASKS)
    assert len({(r["scenario"], r["planner"], r["seed"]) for r in rows}) == len(TASKS)
    row = next(r for r in rows if r["scenario"] == "paper-static" and r["planner"] == "pso-mfb")
    s = run_episode(static_scenario, seed=0, planner="pso-mfb").summary()
    assert float(row["path_length"]) == s["path_length"]
    assert float(row["length_to_goal"]) == s["length_to_goal"] > s["path_length"]
    assert row["outcome"] == s["outcome"] and float(row["min_clearance"]) == s["min_clearance"]
    # the optimum keeps the planners' 5 cm clearance beyond r_MR
    sc = static_scenario
    exact = shortest_path(sc.start, sc.goal, sc.motion.center0,
                          sc.motion.radii + sc.robot_radius + 0.05).length
    assert float(row["optimum"]) == pytest.approx(exact, abs=1e-9)
    assert 14.5249 + 0.03 < exact < 14.5249 + 0.04
    assert float(row["length_ratio"]) == pytest.approx(s["length_to_goal"] / float(row["optimum"]))
    assert float(row["fitness"]) == pytest.approx(1 / (s["length_to_goal"] + 0.001))
    dyn = next(r for r in rows if r["scenario"] == "paper-dynamic")
    assert dyn["optimum"] == "" and dyn["length_ratio"] == ""


def _write(out, rows):
    with out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_resume_skips_finished_rows(swept):
    out, rows = swept
    kept = [r for r in rows if not (r["scenario"] == "paper-dynamic" and r["planner"] == "oda-only")]
    _write(out, kept)
    again = run_sweep(TASKS, out, "process", 2, progress=False)
    assert len(again) == len(TASKS)
    before = {(r["scenario"], r["planner"]): r["wall_time"] for r in kept}
    for r in again:
        if (r["scenario"], r["planner"]) in before:  # not re-run: timing unchanged
            assert r["wall_time"] == before[(r["scenario"], r["planner"])]


def test_rows_of_other_code_are_run_again(swept):
    # a results file from before a code change must not pass for this code's results
    out, rows = swept
    _write(out, [dict(r, code="0" * 12) if r["planner"] == "oda-only" else r for r in rows])
    again = run_sweep(TASKS, out, "process", 2, progress=False)
    assert len(again) == len(TASKS)
    assert {r["code"] for r in again} == {code_fingerprint()}
    assert code_fingerprint() == rows[0]["code"] != "0" * 12


def test_ray_backend_gives_the_same_rows(swept, tmp_path):
    pytest.importorskip("ray")
    import ray

    _, rows = swept
    out = tmp_path / "ray.csv"
    try:
        ray_rows = run_sweep(TASKS, out, "ray", 2, progress=False)
    finally:
        ray.shutdown()
    strip = [{k: v for k, v in r.items() if k not in TIMING} for r in read_rows(out)]
    base = [{k: v for k, v in r.items() if k not in TIMING} for r in rows]
    assert strip == base and len(ray_rows) == len(TASKS)


def test_stress_overlap_check_refines_only_where_it_can_matter(tmp_path):
    # Random robot walks among a linear, a circular and a static obstacle: the pruned
    # check answers as the full 4x-grid check, overlaps between samples included.
    rng = np.random.default_rng(3)
    answers = []
    for k in range(40):
        obstacles = [{"center": (5.0, 5.0), "radius": 0.5},
                     {"center": (3.0, 7.0), "radius": 0.4, "motion": "linear", "speed": 0.3,
                      "heading_deg": float(rng.uniform(0, 360))},
                     {"center": (7.0, 4.0), "radius": 0.3, "motion": "circular",
                      "speed": 0.3, "orbit_center": (6.0, 4.0)}]
        scenario = load_scenario(write_scenario(tmp_path, obstacles=obstacles))
        times = np.arange(0.0, 20.0, 0.05)
        steps = rng.normal(0.0, 0.12, (len(times), 2)) + 0.02 * (5.0 - k % 7)
        traj = np.column_stack([times, np.clip(np.cumsum(steps, axis=0) + [2.0, 2.0], 0, 10)])
        t = np.linspace(times[0], times[-1], 4 * (len(times) - 1) + 1)
        robot = np.column_stack([np.interp(t, times, traj[:, 1]), np.interp(t, times, traj[:, 2])])
        full = bool((scenario.motion.clearances(t, robot, scenario.robot_radius).min(axis=1)
                     < -1e-6).any())
        assert overlaps(scenario, traj) == full
        answers.append(full)
    assert any(answers) and not all(answers)


def test_sweeps_share_one_pool_and_leave_it_open(swept, tmp_path):
    """make bench's sweeps in one pool of workers: the same rows and reports as alone."""
    def cells(found):  # in the order of the tasks, not of their completion
        return sorted(({k: v for k, v in r.items() if k not in TIMING} for r in found),
                      key=lambda r: (r["scenario"], r["planner"]))

    alone = tmp_path / "alone.json"
    assert bench_stress.main(["--episodes", "4", "--out", str(alone)]) == 0
    with ProcessPoolExecutor(2) as pool:
        shared = run_sweep(TASKS, tmp_path / "shared.csv", "process", 2, progress=False,
                           pool=pool)
        out = tmp_path / "stress.json"
        assert bench_stress.main(["--episodes", "4", "--out", str(out)], pool) == 0
        assert pool.submit(int, "7").result() == 7  # still open for the next sweep
    assert cells(shared) == cells(swept[1])
    a, b = json.loads(alone.read_text()), json.loads(out.read_text())
    assert a.pop("wall_time") > 0 and b.pop("wall_time") > 0 and a == b


def test_a_stopped_sweep_keeps_the_rows_it_finished(tmp_path, monkeypatch):
    """Stopped after its second episode, a sweep's file holds those rows, whole."""
    import tqdm

    seen = []

    def stop_after_two(self, n=1):
        seen.append(n)
        if len(seen) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(tqdm.tqdm, "update", stop_after_two)
    out = tmp_path / "stopped.csv"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(TASKS, out, "process", 2, progress=False)
    rows = read_rows(out)
    assert len(rows) == 2 and all(r["outcome"] for r in rows)
