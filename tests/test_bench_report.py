"""docs/results.md from a small results file written by hand: the header, the cells, the figures."""

import json

from bench import report
from bench.sweep import FIELDS, write_rows

RUN = {"cpu": "Test CPU 9000", "cores": 2, "python": "3.11.7", "mujoco": "9.9.9",
       "numpy": "2.0.0", "date": "2031-01-02 03:04 UTC", "commit": "abc1234", "seconds": 300}


def _row(sweep, suite, planner, seed, outcome, **values):
    row = dict.fromkeys(FIELDS)
    row.update(sweep=sweep, suite=suite, index=0, scenario=suite, planner=planner, variant="",
               perception="static", rung="ideal", seed=seed, outcome=outcome, reason="",
               collisions=int(outcome == "collision"), caught_between_steps=0, undetected=False,
               contact_mismatches=0, mujoco_warnings={}, within_limit=True, sim_time=30.0,
               wall_time=0.5, planning_time=0.01, plans=10, min_clearance=0.05,
               swept_min_clearance=0.05, code="0" * 12)
    row.update(values)
    return row


def _static(planner, seed, length):
    return _row("default", "paper-static", planner, seed, "goal", length_to_goal=length,
                path_length=length - 0.05, optimum=14.56, length_ratio=length / 14.56,
                fitness=1 / (length + 0.001), path=[[0.0, 0.0], [5.0, 4.0], [10.0, 10.0]])


ROWS = [
    _static("pso-mfb", 0, 14.8), _static("pso-mfb", 1, 14.9),
    _static("oracle", 0, 14.56),
    _row("default", "dynamic", "pso-mfb", 0, "collision", reason="robot touched obstacles[2]",
         length_to_goal=9.0),
    _row("default", "dynamic", "oracle", 0, "goal", length_to_goal=13.0),
    *(_row("stress", "stress", "pso-mfb", k, o, index=k, scenario=f"world-{k}",
           caught_between_steps=int(o == "collision"))
      for k, o in enumerate(("goal", "collision", "stuck"))),
    _row("ablation", "paper-static", "mfb", 0, "goal", variant="mfb x25", length_to_goal=14.77),
]
LOOP = {"bare_steps_per_second": 100_000.0, "physics_only_steps_per_second": 125_000.0,
        "rays": 108, "paper_static_planning_s": {"pso-mfb": 0.012},
        "loops": {"pso-mfb": {"us_per_step": 15.0, "loop_over_bare": 1.5,
                              "real_time_factor": 300.0, "plan_ms_median": 0.2,
                              "plan_ms_p99": 0.4, "planner_share": 0.2}}}


def _logs(tmp_path, rows=ROWS, loop=LOOP):
    logs = tmp_path / "logs"
    (logs / "bench").mkdir(parents=True)
    write_rows(logs / "bench" / "results.jsonl", rows)
    (logs / "bench" / "run.json").write_text(json.dumps(RUN))
    if loop:
        (logs / "bench_loop.json").write_text(json.dumps(loop))
    return logs


def test_results_page_from_a_small_results_file(tmp_path):
    logs, docs = _logs(tmp_path), tmp_path / "docs"
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\nbefore\n\n{report.BEGIN}\nold table\n{report.END}\n\nafter\n")
    assert report.main(["--logs", str(logs), "--docs", str(docs), "--readme", str(readme)]) == 0
    text = (docs / "results.md").read_text()
    # headed by the machine, the date and the commit that made them
    assert "**Test CPU 9000** (2 cores), 2031-01-02 03:04 UTC, commit `abc1234`" in text
    assert "took 5.0 min" in text
    # Table 7's view: two goals of pso-mfb, best 14.8, mean 14.85; the oracle named so
    assert "| pso-mfb | 2 | 0.06756 | 0.06711 | 0.06734 | 14.8000 | 14.8500 |" in text
    assert "| oracle (oracle) | 1 |" in text
    # the default sweep's cells: goals / episodes, length over the optimum, collisions
    assert "| pso-mfb | static | 2/2, 1.0199 | 0/1, 1 |" in text
    assert "| oracle (oracle) | truth | 1/1, 1.0000 | 1/1, 0 |" in text
    # stress: 3 episodes, one of each outcome, the collision caught between two steps
    assert "| pso-mfb | ideal | 3 | 1 | 1 | 1 | 0 | 0 | 0 | 1 | 0 | 0 | 0 |" in text
    # the closed loop beside bare mj_step (10 us), from bench_loop.json
    assert "| bare `mj_step` (MuJoCo alone) | 10.0 | 1.0 |" in text
    assert "| `pso-mfb` | 15.0 | 1.50 | 300 | 0.20 | 0.40 | 20% |" in text
    # every episode that missed its goal, with its reason
    assert "| default | dynamic | pso-mfb | static | ideal | 0 | collision | robot touched" in text
    assert "3 of 9 episodes" in text
    # what this run did not hold is said so, not left out silently
    assert "## The realism ladder (the `ladder` sweep)\n\n" in text
    # bench_planner, global, its paper dynamic table, ladder, crowd, ranked
    assert text.count("*Not in this run's results.*") == 6
    for name in ("paths_paper-static.png", "length_ratio.png", "loop_speed.png"):
        assert (docs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in text
    assert not (docs / "realism_ladder.png").exists()
    # the README's block rewritten, the rest kept
    new = readme.read_text()
    assert new.startswith("# x\n\nbefore\n\n") and new.endswith(f"{report.END}\n\nafter\n")
    assert "old table" not in new and "| `pso-mfb` | 14.850 | " in new
    assert "| `oracle` (oracle) | 14.560 |" in new and "Test CPU 9000 (2 cores)" in new


def test_a_run_without_results_still_writes_the_page(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    docs = tmp_path / "docs"
    assert report.main(["--logs", str(logs), "--docs", str(docs),
                        "--readme", str(tmp_path / "none.md")]) == 0
    text = (docs / "results.md").read_text()
    assert text.startswith("# Benchmark results") and "0 of 0 episodes" in text
    assert "Not in this run's results" in text


def _crowd(planner, rung, outcome, sim_time, share, closest, index=0):
    return _row("crowd", "crowd", planner, 0, outcome, rung=rung, index=index,
                scenario=f"crowd-{index}", sim_time=sim_time, discomfort_share=share,
                pedestrian_min_clearance=closest)


CROWD = [
    _crowd("pso-mfb", "ideal", "goal", 20.0, 0.1, 0.12, 0),
    _crowd("pso-mfb", "ideal", "goal", 30.0, 0.0, 0.4, 1),
    _crowd("pso-mfb", "ideal", "collision", 10.0, 0.5, -0.02, 2),
    _crowd("pso-mfb", "ideal", "timeout", 60.0, 0.05, 0.3, 3),
    _crowd("pso-mfb", "realistic", "stuck", 12.0, None, None, 0),
    _crowd("pso-mfb", "realistic", "goal", 24.0, None, None, 1),
    _crowd("oracle", "ideal", "goal", 18.0, 0.0, 0.5, 0),
    *(_row("ladder", "dynamic", "pso-mfb", 0, "goal", rung=g) for g in ("realistic", "pose",
                                                                       "ideal")),
]


def test_the_crowd_tables_give_crowdnavs_figures_per_rung(tmp_path):
    logs, docs = _logs(tmp_path, CROWD, loop=None), tmp_path / "docs"
    assert report.main(["--logs", str(logs), "--docs", str(docs),
                        "--readme", str(tmp_path / "none.md")]) == 0
    text = (docs / "results.md").read_text()
    crowd = text.split("## Crowds (the `crowd` sweep)\n\n", 1)[1].split("\n## ", 1)[0]
    assert "7 episodes: 4 crowd worlds x 1 seed" in crowd  # indices 0-3
    assert crowd.index("Rung `ideal`:") < crowd.index("Rung `realistic`:")
    ideal, realistic = crowd.split("Rung `realistic`:")
    # pso-mfb, ideal: 4 episodes, 2 goals (0.50), 1 collision, 1 timeout (0.25 each);
    # time to goal (20 + 30) / 2 = 25.0 s; discomfort over the time of all four,
    # (0.1 * 20 + 0 * 30 + 0.5 * 10 + 0.05 * 60) / (20 + 30 + 10 + 60) = 10 / 120 =
    # 0.083; closest approach (0.12 + 0.4 - 0.02 + 0.3) / 4 = 0.200 m, at the least -0.020
    assert ("| pso-mfb | 4 | 0.50 | 0.25 | 0.25 | 0.00 | 0.00 | 25.0 | 0.083 | "
            "0.200 / -0.020 |") in ideal
    assert "| oracle (oracle) | 1 | 1.00 | 0.00 | 0.00 | 0.00 | 0.00 | 18.0 | 0.000 | " \
           "0.500 / 0.500 |" in ideal
    # realistic: a stuck episode counted apart, one goal at 24 s; a simulator without
    # the discomfort fields gives n/a, not a number
    assert "| pso-mfb | 2 | 0.50 | 0.00 | 0.00 | 0.50 | 0.00 | 24.0 | n/a | n/a / n/a |" \
        in realistic
    assert "oracle" not in realistic  # no row of a planner without episodes on the rung
    # the ladder's table and figure show the pose rung, before the realistic one
    assert "| planner | ideal | pose | realistic |" in text
    assert (docs / "realism_ladder.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "`pose` (the planner's position an estimate" in text
    # what psomfb-bench prints holds the same table
    assert "| pso-mfb | 4 | 0.50 | 0.25 | 0.25 |" in report.sweep_tables(CROWD)
