"""The benchmark harness: one row per episode, resume, the backends, the sweeps' definitions."""

import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from bench import sweep as sweep_module
from bench.ablation import choice_fitness, planning_states
from bench.suites import SWEEPS, SweepSpec, Task, sweep_tasks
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
from planners.tangent_graph import shortest_path
from scripts import benchmark
from sim.episode import run_episode
from tests.helpers import write_scenario
from world.scenario import load_scenario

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
    counts = {name: len(sweep_tasks(spec)) for name, spec in SWEEPS.items()}
    assert counts == {"default": 600, "global": 648, "ladder": 270, "stress": 2000,
                      "ablation": 182}
    stress = sweep_tasks(SWEEPS["stress"])
    assert all(t.seed == t.index for t in stress)  # each stress world is its own seed
    default = sweep_tasks(SWEEPS["default"])
    assert {t.perception for t in default if t.planner == "oracle"} == {"static"}
    assert len({t for t in default}) == len(default)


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
