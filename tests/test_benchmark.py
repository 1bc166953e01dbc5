"""The benchmark harness: one row per episode, resume, the backends, the sweeps' definitions."""

import json
import os
import resource
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from bench import sweep as sweep_module
from bench.ablation import choice_fitness, planning_states
from bench.ladder import RUNGS, on_rung
from bench.suites import DEFAULT_PLANNERS, SWEEPS, SweepSpec, Task, sweep_tasks, task_world
from bench.sweep import (
    KEY,
    TIMING,
    Backend,
    code_fingerprint,
    overlaps,
    read_rows,
    run_sweep,
    run_task,
)
from bench.worlds import crowd_spec, suite_world
from planners.tangent_graph import shortest_path
from scripts import benchmark
from sim.episode import run_episode
from tests.helpers import write_scenario
from world.generators import crowd_world, to_toml, world_scenario
from world.scenario import load_scenario, parse_scenario

SPEC = SweepSpec("tiny", ("paper", "static"), ("pso-mfb", "oda-only"), paper_seeds=1, worlds=1)
TASKS = sweep_tasks(SPEC)


def _cells(rows):
    """The rows without their timings (what the same code gives on any run)."""
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "results.jsonl"
    rows = run_sweep(TASKS, out, Backend("process", 2), progress=False)
    return out, rows


def test_a_tiny_sweep_is_three_worlds_by_two_planners():
    assert len(TASKS) == 6
    assert {(t.suite, t.planner) for t in TASKS} == {
        (s, p) for s in ("paper-static", "paper-dynamic", "static") for p in ("pso-mfb", "oda-only")}


def test_one_row_per_episode_with_the_summary_values(swept, static_scenario):
    out, rows = swept
    assert len(rows) == len(TASKS) == len(read_rows(out))
    assert [tuple(r[k] for k in KEY) for r in rows] == [tuple(t) for t in TASKS]
    row = next(r for r in rows if r["scenario"] == "paper-static" and r["planner"] == "pso-mfb")
    s = run_episode(static_scenario, seed=0, planner="pso-mfb").summary()
    assert row["path_length"] == s["path_length"]
    assert row["length_to_goal"] == s["length_to_goal"] > s["path_length"]
    assert row["outcome"] == s["outcome"] and row["min_clearance"] == s["min_clearance"]
    # the optimum keeps the planners' 5 cm clearance beyond r_MR
    sc = static_scenario
    exact = shortest_path(sc.start, sc.goal, sc.motion.center0,
                          sc.motion.radii + sc.robot_radius + 0.05).length
    assert row["optimum"] == pytest.approx(exact, abs=1e-9)
    assert 14.5249 + 0.03 < exact < 14.5249 + 0.04
    assert row["length_ratio"] == pytest.approx(s["length_to_goal"] / row["optimum"])
    assert row["fitness"] == pytest.approx(1 / (s["length_to_goal"] + 0.001))
    # the paper scenes' seed-0 rows keep the executed path, from the start to the end
    assert row["path"][0] == pytest.approx(list(sc.start), abs=1e-4)
    assert row["path"][-1] == pytest.approx(s["trajectory"][-1][1:], abs=1e-4)
    dyn = next(r for r in rows if r["scenario"] == "paper-dynamic")
    assert dyn["optimum"] is None and dyn["length_ratio"] is None
    assert all(r["undetected"] is False and r["crash"] is None for r in rows)
    assert next(r for r in rows if r["suite"] == "static")["path"] is None


def _stop_after(monkeypatch, k):
    """Make the next sweep stop (as on Ctrl-C) once k rows are written."""
    seen = []

    def update(self, n=1):
        if self.total != len(TASKS):  # the worlds' facts come first, on a bar of their own
            return
        seen.append(n)
        if len(seen) == k:
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep_module.tqdm, "update", update)


def test_an_interrupted_sweep_resumes_to_the_same_rows(swept, tmp_path, monkeypatch):
    """Stopped after k rows, then killed mid-write: resumed, the same rows as straight through."""
    out = tmp_path / "stopped.jsonl"
    _stop_after(monkeypatch, 2)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(TASKS, out, Backend("process", 2), progress=False)
    monkeypatch.undo()
    first = read_rows(out)
    assert len(first) == 2 and all(r["outcome"] for r in first)  # whole rows only
    with out.open("a") as f:  # a kill in the middle of the third row's line
        f.write('{"sweep": "tiny", "suite": "paper-st')
    assert len(read_rows(out)) == 2
    again = run_sweep(TASKS, out, Backend("process", 2), progress=False)
    assert _cells(again) == _cells(swept[1])
    assert _cells(read_rows(out)) == _cells(read_rows(swept[0]))  # the file, too, in order
    for r in first:  # the finished rows were kept, not run again
        assert next(a for a in again if a["scenario"] == r["scenario"]
                    and a["planner"] == r["planner"])["wall_time"] == r["wall_time"]


def test_rows_of_other_code_are_run_again(swept, tmp_path):
    # a results file from before a code change must not pass for this code's results
    out = tmp_path / "old.jsonl"
    rows = swept[1]
    out.write_text("".join(json.dumps(dict(r, code="0" * 12) if r["planner"] == "oda-only" else r)
                           + "\n" for r in rows))
    again = run_sweep(TASKS, out, Backend("process", 2), progress=False)
    assert {r["code"] for r in again} == {code_fingerprint()} == {rows[0]["code"]}
    assert _cells(again) == _cells(rows)
    kept = [a for a, r in zip(again, rows, strict=True) if r["planner"] == "pso-mfb"]
    assert [a["wall_time"] for a in kept] == [r["wall_time"] for r in rows
                                              if r["planner"] == "pso-mfb"]


@pytest.mark.slow
def test_ray_backend_gives_the_same_rows(swept, tmp_path):
    pytest.importorskip("ray")
    import ray

    try:
        ray_rows = run_sweep(TASKS, tmp_path / "ray.jsonl", Backend("ray", 2), progress=False)
    finally:
        ray.shutdown()
    assert _cells(ray_rows) == _cells(swept[1])


def test_the_cli_shares_a_pool_and_leaves_it_open(swept, tmp_path):
    """make bench's sweep in a pool of workers it was given: the same rows as alone."""
    out = tmp_path / "cli.jsonl"
    with ProcessPoolExecutor(2) as pool:
        code = benchmark.main(["--suites", "paper,static", "--planners", "pso-mfb,oda-only",
                               "--perceptions", "static", "--paper-seeds", "1", "--worlds", "1",
                               "--out", str(out), "--no-progress"], pool)
        assert pool.submit(int, "7").result() == 7  # still open for the next stage
    assert code == 0
    rows = read_rows(out)
    assert _cells([dict(r, sweep="tiny") for r in rows]) == _cells(swept[1])


def test_a_crash_is_a_row_not_the_end_of_the_sweep(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("the planner fell over")

    monkeypatch.setattr(sweep_module, "run_episode", boom)
    row = run_task(TASKS[0])
    assert row["outcome"] == "crash" and "the planner fell over" in row["reason"]
    assert "RuntimeError" in row["crash"] and row["planner"] == TASKS[0].planner


def test_the_sweeps_of_make_bench_are_the_benchmarks_of_before():
    # episodes per sweep: what the three runners of before ran
    # (the ladder: the paper's dynamic scene x 3 seeds + 6 dynamic worlds, 6 planners,
    # 6 rungs with the pose rung: 9 x 6 x 6 = 324; the crowd: 16 worlds x 9 planners x 2)
    counts = {name: len(sweep_tasks(spec)) for name, spec in SWEEPS.items()}
    # (the stress suite: 1000 worlds x 2 planners x 2 rungs; the ranked suites: 3 x 24
    # worlds x 6 planners x 2 rungs)
    assert counts == {"default": 600, "global": 648, "ladder": 324, "stress": 4000,
                      "crowd": 288, "ablation": 182, "ranked": 864}
    stress = sweep_tasks(SWEEPS["stress"])
    assert all(t.seed == t.index for t in stress)  # each stress world is its own seed
    default = sweep_tasks(SWEEPS["default"])
    assert {t.perception for t in default if t.planner == "oracle"} == {"static"}
    assert len({t for t in default}) == len(default)


def test_the_crowd_sweep_is_every_planner_on_16_crowd_worlds_ideal_and_realistic():
    tasks = sweep_tasks(SWEEPS["crowd"])
    assert len(DEFAULT_PLANNERS) == 9 and "ompl-bitstar" in DEFAULT_PLANNERS
    assert "random-ls" not in DEFAULT_PLANNERS  # an ablation planner
    assert tasks[:3] == [Task("crowd", "crowd", 0, "pso-mfb", "", 0, "static", "ideal"),
                         Task("crowd", "crowd", 0, "pso-mfb", "", 0, "static", "realistic"),
                         Task("crowd", "crowd", 0, "mfb", "", 0, "static", "ideal")]
    assert {(t.index, t.planner, t.rung) for t in tasks} == {
        (k, p, g) for k in range(16) for p in DEFAULT_PLANNERS for g in ("ideal", "realistic")}
    assert {(t.seed, t.perception, t.variant) for t in tasks} == {(0, "static", "")}
    # the realistic rung's scenario of a crowd task: the realistic profile, pose noise too
    scenario, optimum = task_world(tasks[1])
    assert optimum is None  # people move: no shortest path at t = 0
    assert scenario.name == "crowd-0" and scenario.realism.pose_noise == 0.02
    assert scenario.realism.max_accel == 1.0


def _crowd_rows(world):
    """Each pedestrian's start, goal and its goals' list, from a crowd document."""
    starts = np.array([o["center"] for o in world["obstacles"]])
    goals = np.array([o["goals"][0] for o in world["obstacles"]])
    return starts, goals


def test_crowd_worlds_alternate_the_generators_and_the_counts():
    centre = np.array([7.0, 7.0])
    for k in range(10):
        world = suite_world("crowd", k)
        starts, goals = _crowd_rows(world)
        # worlds 0-7: circle 5, square 5, circle 10, square 10, ..., square 20; 8: circle 5
        assert len(starts) == [5, 5, 10, 10, 15, 15, 20, 20, 5, 5][k], k
        assert all(o["goals"][1] == o["center"] for o in world["obstacles"])  # and back
        rel_s, rel_g = starts - centre, goals - centre
        if k % 2 == 0:  # circle crossing: 4 m off the centre, +-0.5 m per axis, goal opposite
            assert np.all(np.abs(np.hypot(*rel_s.T) - 4.0) <= np.sqrt(0.5) + 1e-3)
            assert np.allclose(rel_g, -rel_s, atol=2e-4)
        else:  # square crossing: in the 10 m square, start and goal in opposite halves
            assert np.all(np.abs(np.vstack([rel_s, rel_g])) <= 5.0 + 1e-4)
            assert np.all(rel_s[:, 0] * rel_g[:, 0] <= 0)
            assert not np.allclose(rel_g, -rel_s, atol=0.1)
    assert crowd_spec(3) == crowd_spec(11) and crowd_spec(3).generator == "square"


def test_crowd_worlds_are_seeded_valid_scenarios_with_room_to_start():
    first = [suite_world("crowd", k) for k in range(8)]
    assert first == [suite_world("crowd", k) for k in range(8)]  # same index, same world
    for k, world in enumerate(first):
        assert world["name"] == f"crowd-{k}" and world["sim"] == {"time_limit": 60.0,
                                                                  "world_seed": 3000 + k}
        assert world == crowd_world(crowd_spec(k), 3000 + k, name=f"crowd-{k}")
        scenario = world_scenario(world)
        # the 14 m box around (7, 7); the robot from 4 m below the centre to 4 m above
        assert scenario.bounds.tolist() == [0.0, 0.0, 14.0, 14.0]
        assert scenario.start.tolist() == [7.0, 3.0] and scenario.goal.tolist() == [7.0, 11.0]
        assert scenario.robot_radius == 0.3 and scenario.time_limit == 60.0
        assert scenario.max_speed == 0.5  # the scenario default
        assert all(o.motion == "pedestrian" and o.radius == 0.3 and o.speed == 1.0
                   and o.mass == 70.0 for o in scenario.obstacles)
        assert scenario.motion.pedestrian.all() and scenario.motion.moving.all()
        # no one starts within 1 m of the robot's start or goal or of another one
        starts, goals = _crowd_rows(world)
        points = np.vstack([[[7.0, 3.0], [7.0, 11.0]], starts])
        gaps = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
        assert gaps[np.triu_indices(len(points), 1)].min() >= 1.0
        if k % 2:  # square crossing's goals are drawn apart as well
            points = np.vstack([[[7.0, 3.0], [7.0, 11.0]], goals])
            gaps = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
            assert gaps[np.triu_indices(len(points), 1)].min() >= 1.0
    # another index (so another seed), another world: the same family, other places
    assert crowd_world(crowd_spec(0), 3008)["obstacles"] == suite_world("crowd", 8)["obstacles"]
    assert suite_world("crowd", 8)["obstacles"] != first[0]["obstacles"]
    assert len({str(w["obstacles"]) for w in first}) == 8


def test_a_crowd_world_written_as_a_file_reads_back_the_same(tmp_path):
    world = suite_world("crowd", 5)
    path = tmp_path / "crowd.toml"
    path.write_text(to_toml(world))
    again, scenario = load_scenario(path), world_scenario(world)
    assert again.obstacles == scenario.obstacles and again.world_seed == 3005
    assert again.bounds.tolist() == scenario.bounds.tolist()


def test_the_ladder_has_a_pose_rung_before_the_realistic_one(static_scenario):
    assert list(RUNGS) == ["ideal", "drive", "sensors", "latency", "pose", "realistic"]
    pose = on_rung(static_scenario, "pose").realism
    # the ideal robot, but for the realistic profile's localisation error: 2 cm, 2 s
    assert (pose.pose_noise, pose.pose_noise_time) == (0.02, 2.0)
    assert (pose.max_accel, pose.noise_std, pose.sensing_latency) == (8.0, 0.0, 0.0)
    assert on_rung(static_scenario, "ideal").realism.pose_noise == 0.0


def _crossing(ped_x, ped_y):
    """A robot driving (1, 5) -> (9, 5) at 1 m/s, sampled every second, beside a
    pedestrian whose rows are ``ped_x(t), ped_y(t)`` at the same times."""
    doc = {"name": "crossing", "robot": {"start": [1.0, 5.0], "goal": [9.0, 5.0],
                                         "radius": 0.3},
           "arena": {"bounds": [0.0, 0.0, 10.0, 10.0]},
           "obstacles": [{"center": [5.0, 1.5], "radius": 0.3, "motion": "pedestrian",
                          "speed": 1.0, "goals": [[5.0, 9.0]]}]}
    times = np.arange(9.0)
    traj = np.column_stack([times, 1.0 + times, np.full(9, 5.0)])
    return parse_scenario(doc, "<crossing>"), traj, np.column_stack(
        [times, ped_x(times), ped_y(times)])


def test_overlaps_rechecks_pedestrians_from_their_rows():
    # head on along y = 5, the pedestrian at x = 10 - t: at t = 4 the centres are 1 m
    # apart (0.4 m clear), at t = 5 too; at t = 4.5 both are at x = 5.5: overlap, found
    # only between two samples, on the 4x grid (t = 4.25: 0.5 m apart, 0.1 m deep)
    scenario, traj, rows = _crossing(lambda t: 10.0 - t, lambda t: np.full_like(t, 5.0))
    assert np.all(np.abs(traj[:, 1] - rows[:, 1]) >= 1.0)  # clear at every sample
    assert overlaps(scenario, traj, {0: rows})
    # the same walk half a metre to the side: 0.5 m between the centres at the closest,
    # 0.1 m inside each other
    assert overlaps(scenario, traj, {0: rows + [0.0, 0.0, 0.5]})
    # and a metre to the side: 1 m apart at the closest, 0.4 m clear
    assert not overlaps(scenario, traj, {0: rows + [0.0, 0.0, 1.0]})
    # walking up x = 5 from y = 1.5 at 0.5 m/s: the robot is at x = 5 at t = 4, the
    # pedestrian then at y = 3.5, 1.5 m away; it reaches y = 5 at t = 7, the robot then
    # at x = 8, 3 m away: the centres never come within 0.6 m
    scenario, traj, rows = _crossing(lambda t: np.full_like(t, 5.0), lambda t: 1.5 + 0.5 * t)
    assert not overlaps(scenario, traj, {0: rows})
    # without rows a pedestrian is not checked (its law holds only its start)
    scenario, traj, rows = _crossing(lambda t: 10.0 - t, lambda t: np.full_like(t, 5.0))
    assert not overlaps(scenario, traj, None) and not overlaps(scenario, traj, {})
    with pytest.raises(ValueError, match="trajectory's times"):
        overlaps(scenario, traj, {0: rows[:-1]})


def test_a_crowd_episode_gives_crowdnavs_figures_and_rechecks_its_collisions():
    """Two real episodes of crowd world 0 (5 people, circle crossing): the row's figures
    agree with each other and the collision rule, re-checked from the people's rows."""
    for planner in ("oda-only", "tangent-graph"):
        task = Task("crowd", "crowd", 0, planner, "", 0, "static", "ideal")
        row = run_task(task)
        assert row["crash"] is None and row["undetected"] is False, row["crash"]
        closest, share = row["pedestrian_min_clearance"], row["discomfort_share"]
        # every obstacle is a person: the closest approach to one is the clearance
        assert closest == pytest.approx(row["min_clearance"], abs=1e-12)
        assert 0.0 <= share <= 1.0
        # within 0.2 m of someone for a share of the time iff the closest came that close
        assert (share > 0) == (closest < 0.2)
        assert (row["outcome"] == "collision") == (closest < 0)
        scenario, _ = task_world(task)
        episode = run_episode(scenario, seed=0, planner=planner, perception="static")
        traj, paths = episode.trajectory(), episode.obstacle_trajectories()
        assert sorted(paths) == list(range(5))
        assert overlaps(scenario, traj, paths) == (row["outcome"] == "collision")


def test_old_flags_still_name_the_same_sweeps():
    # bench_stress.py --planner P --profile R --episodes N is now psomfb-bench --sweep stress
    args = benchmark.parser().parse_args(["--sweep", "stress", "--planner", "pso-mfb-global",
                                          "--profile", "realistic", "--episodes", "3"])
    (spec,) = benchmark.specs(args)
    assert sweep_tasks(spec) == [Task("stress", "stress", k, "pso-mfb-global", "", k, "static",
                                      "realistic") for k in range(3)]
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--planners", "no-such-planner"])
    assert e.value.code == 2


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


def test_the_ablation_choice_measure_counts_the_budgets(static_scenario):
    states = planning_states(static_scenario)
    assert len(states) > 10  # the waypoints of a PSO-MFB run of the static scene
    table = choice_fitness(static_scenario, 1)
    # Table 2: 5 PSO iterations x 5 particles x an MFB of 5 bats over 1 + 5 iterations
    # = 750 evaluations; MFB alone 5 x 6 = 30; the equal-budget variants 750 as well
    evaluations = {name: t["evaluations"] for name, t in table.items()}
    assert evaluations == {"pso-mfb": 750, "mfb": 30, "mfb x25": 750, "pso frozen": 750,
                           "random + LS": 750, "pso-mfb clamp": 750, "mfb x25 clamp": 750}
    best = np.max([t["per_state"] for t in table.values()], axis=0)
    for t in table.values():
        assert 0 < t["fitness_vs_best"] <= 1 and 0 <= t["states_within_0.1pct"] <= 1
        assert len(t["per_state"]) == len(states) and np.all(np.array(t["per_state"]) <= best)


# ------------------------------------------------------------- hostile input and SIGINT

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--suites", "static", "--planners", "pso-mfb", "--perceptions", "static",
         "--worlds", "1", "--no-progress"]


def _litter(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("flags", [["--workers", "0"], ["--workers", "-3"], ["--worlds", "-1"],
                                   ["--sweep", "nope"], ["--suites", "nope"], ["--sweep", ""],
                                   ["--workers", "1000000"]],
                         ids=["workers 0", "workers -3", "worlds -1", "sweep", "suite", "none",
                              "a million workers"])
def test_bad_flags_exit_2_and_write_nothing(tmp_path, capsys, flags):
    out = tmp_path / "new" / "results.jsonl"
    with pytest.raises(SystemExit) as e:
        benchmark.main([*SMALL, "--out", str(out), *flags])
    assert e.value.code == 2
    assert "error:" in capsys.readouterr().err and not (tmp_path / "new").exists()


def test_bench_all_refuses_zero_workers_before_anything(capsys):
    from scripts import bench_all

    with pytest.raises(SystemExit) as e:
        bench_all.main(["--workers", "0"])
    assert e.value.code == 2 and "--workers: must be >= 1" in capsys.readouterr().err


def _out_cases(tmp_path):
    (tmp_path / "folder").mkdir()
    (tmp_path / "afile").write_text("x")
    return {"a folder": (tmp_path / "folder", "is a folder"),
            "under a file": (tmp_path / "afile" / "x.jsonl", "is not a folder"),
            "deep under a file": (tmp_path / "afile" / "a" / "b.jsonl", "is not a folder"),
            # os.access says yes to root there: the sweep ran, then a traceback
            "in /proc": (Path("/proc/x.jsonl"), "cannot write in /proc")}


@pytest.mark.parametrize("case", ["a folder", "under a file", "deep under a file", "in /proc"])
def test_an_output_that_cannot_be_written_is_one_error_line(tmp_path, capsys, case):
    out, what = _out_cases(tmp_path)[case]
    before = _litter(tmp_path)
    assert benchmark.main([*SMALL, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {out}: ") and what in err and err.count("\n") == 1
    assert _litter(tmp_path) == before and (tmp_path / "afile").read_text() == "x"


def test_a_results_file_that_cannot_grow_is_one_error_line(tmp_path):
    def limit():  # a file-size limit of 100 bytes stands in for a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (100, 100))

    out = tmp_path / "results.jsonl"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), *SMALL,
                           "--workers", "1", "--out", str(out)], capture_output=True,
                          text=True, preexec_fn=limit, timeout=300,
                          env={**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"})
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: cannot write: "), lines


def _row_line(**change):
    row = dict.fromkeys(sweep_module.FIELDS)
    row.update(TASKS[0]._asdict(), outcome="goal", code=code_fingerprint(), **change)
    return json.dumps(row) + "\n"


BAD_FILES = {
    "garbage": (b"hello, this is not a results file\nnor is this\n", 1),
    "garbage, no newline": (b"some words", 1),
    "binary": (bytes(range(256)) * 4, 2),  # the first byte >= 0x80 is past a newline
    "not UTF-8 on line 2": (_row_line().encode() + b'{"sweep": "\xff"}\n', 2),
    "a list, not a row": (_row_line().encode() + b"[1, 2, 3]\n", 2),
    "a row without fields": (_row_line().encode() * 2 + b'{"sweep": "tiny"}\n', 3),
    "a row with a list for a key": (_row_line(seed=[1]).encode(), 1),
    "a huge number": (_row_line().encode() + b'{"a": 1' + b"0" * 5000 + b"}\n", 2),
    "garbage between rows": (_row_line().encode() + b"xx\n" + _row_line().encode(), 2),
    "nested 100 000 deep": (_row_line().encode() + b"[" * 100_000 + b"]" * 100_000 + b"\n", 2),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_resuming_from_a_file_that_is_not_results_is_one_error_line(tmp_path, capsys, case):
    content, line = BAD_FILES[case]
    out = tmp_path / "results.jsonl"
    out.write_bytes(content)
    assert benchmark.main([*SMALL, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {out}: line {line}: ") and err.count("\n") == 1, err
    assert out.read_bytes() == content and _litter(tmp_path) == ["results.jsonl"]


def test_a_results_file_of_before_the_crowd_fields_is_read_not_refused(tmp_path):
    # make bench over the logs of an earlier run: its rows lack the discomfort fields;
    # they are rows (of other code, to be run again), not a file to refuse
    old = {k: v for k, v in json.loads(_row_line()).items()
           if k not in ("pedestrian_min_clearance", "discomfort_share")}
    old["code"] = "0" * 12
    out = tmp_path / "r.jsonl"
    out.write_text(json.dumps(old) + "\n")
    (row,) = read_rows(out)
    assert row["code"] == "0" * 12 and "discomfort_share" not in row
    out.write_text(json.dumps({k: old[k] for k in (*KEY, "outcome")}) + "\n")  # no code
    with pytest.raises(sweep_module.ResultsError, match="line 1: not a results row"):
        read_rows(out)


def test_a_cut_off_last_row_is_still_dropped_and_a_whole_one_kept(tmp_path):
    out = tmp_path / "r.jsonl"
    whole = _row_line()
    out.write_text(whole + whole[:40])
    assert len(read_rows(out)) == 1
    out.write_text(whole + whole.rstrip("\n"))  # a whole row but its newline
    assert len(read_rows(out)) == 2


def _sigint_run(args, tmp_path, wait_for, cwd=ROOT):
    """Run a command in its own session; SIGINT its whole group (as Ctrl-C does) once
    ``wait_for()`` holds; return (code, stdout, stderr)."""
    env = dict(os.environ, RERUN_ANALYTICS="0", MUJOCO_GL="disable")
    proc = subprocess.Popen([sys.executable, *args], cwd=cwd, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while not wait_for() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return proc.returncode, out, err


def test_sigint_mid_sweep_is_one_line_exit_130_and_resumes(tmp_path):
    out = tmp_path / "results.jsonl"
    args = [str(ROOT / "scripts" / "benchmark.py"), "--suites", "static", "--planners",
            "pso-mfb,oda-only", "--perceptions", "static", "--worlds", "30", "--workers", "2",
            "--no-progress", "--out", str(out)]
    code, _, err = _sigint_run(args, tmp_path, lambda: out.exists() and out.stat().st_size > 0)
    assert code == 130, err
    rows = read_rows(out)
    assert err.startswith(f"error: interrupted: {len(rows)} of 60 episodes done, results "
                          f"kept in {out}; run again to resume") and err.count("\n") == 1, err
    assert 0 < len(rows) < 60 and out.read_text().endswith("\n")  # whole rows only
    assert _litter(tmp_path) == ["results.jsonl", "results.worlds.jsonl"]


def test_bench_all_on_sigint_ends_in_one_line_and_130(tmp_path):
    """A stage interrupted (or one that swallows the KeyboardInterrupt, as a __del__
    does), with a live OMPL object held in the process: one line, exit 130, nothing else."""
    started = tmp_path / "started"
    script = f"""
import sys, time
from pathlib import Path
sys.path.insert(0, {str(ROOT)!r})
from ompl import base as ob
from scripts import bench_all, bench_planner
bench_all.LOGS = Path({str(tmp_path)!r})
bench_all.RESULTS = bench_all.LOGS / "bench" / "results.jsonl"
KEEP = [ob.RealVectorStateSpace(2)]

def stage(argv):
    Path({str(started)!r}).write_text("")
    try:
        time.sleep(120)
    except KeyboardInterrupt:
        if MODE == "swallow":
            return 0
        raise
    return 0

MODE = sys.argv[1]
bench_planner.main = stage
sys.argv[1:] = ["--workers", "2", "--no-progress"]
bench_all.entry()
"""
    for mode in ("raise", "swallow"):
        started.unlink(missing_ok=True)
        code, out, err = _sigint_run(["-c", script, mode], tmp_path, started.exists)
        assert code == 130, (mode, err)
        assert err.startswith("error: interrupted") and err.count("\n") == 1, (mode, err)
        assert "Traceback" not in err and "leak" not in err
        assert "[2/5]" not in out  # stopped there, not at the end


def test_a_sigint_inside_a_compiled_kernel_is_still_an_interrupt():
    from scripts.bench_all import _by_sigint

    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("CPUDispatcher returned a result with an exception set") from inner
    except SystemError as exc:
        assert _by_sigint(exc)
    assert not _by_sigint(SystemError("other")) and not _by_sigint(ValueError())


@pytest.mark.slow
def test_ray_starts_where_the_temporary_folder_path_is_long(tmp_path):
    pytest.importorskip("ray")
    long_tmp = tmp_path / ("d" * max(1, 110 - len(str(tmp_path)) - 1))
    long_tmp.mkdir()
    assert len(str(long_tmp)) >= 110
    out = tmp_path / "ray.jsonl"
    env = dict(os.environ, TMPDIR=str(long_tmp), RERUN_ANALYTICS="0", MUJOCO_GL="disable")
    env.pop("RAY_TMPDIR", None)
    probe = subprocess.run([sys.executable, "-c", "import ray; ray.init(num_cpus=1, "
                            "include_dashboard=False, _temp_dir='/tmp/ray-probe-%d' % "
                            "__import__('os').getuid()); ray.shutdown()"],
                           env=dict(env, TMPDIR="/tmp"), capture_output=True, text=True,
                           timeout=180)
    if probe.returncode:
        pytest.skip(f"Ray cannot start here at all: {probe.stderr.strip().splitlines()[-1:]}")
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--suites",
                          "static", "--planners", "oda-only", "--perceptions", "static",
                          "--worlds", "1", "--workers", "1", "--backend", "ray",
                          "--no-progress", "--out", str(out)],
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert [r["outcome"] for r in read_rows(out)] == ["goal"]
