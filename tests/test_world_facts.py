"""A world's facts (the clairvoyant bound, crossings, difficulty) and how the sweep carries them."""

import json

import pytest

from bench import bound_report
from bench.suites import SweepSpec, Task, sweep_tasks, task_world
from bench.sweep import Backend, facts_path, run_sweep
from bench.world_facts import FACT_FIELDS, crossings, time_ratio, world_facts
from world.generators import world_scenario


def _world_doc(obstacles, start=(0.0, 0.0), goal=(10.0, 0.0)):
    return {"name": "t", "robot": {"start": list(start), "goal": list(goal), "radius": 0.3,
                                   "max_speed": 0.5}, "obstacles": obstacles}


def _world(obstacles, **kw):
    return world_scenario(_world_doc(obstacles, **kw))


# a mover across the path once: radius 0.2 (inflated 0.2 + 0.3 + 0.05 = 0.55), from y = 3
# down at 0.25 m/s: onto the path (y = 0.55) at 9.8 s, within the 20 s a robot needs
ACROSS = {"center": [5.0, 3.0], "radius": 0.2, "motion": "linear", "speed": 0.25,
          "heading_deg": -90.0}
# a mover round (3, 0) on the path, radius 1 at 0.5 m/s (2 s a radian): on the path at
# t = 0, then onto it again at angles pi - asin(0.55), 2 pi - asin(0.55), 3 pi - asin(0.55)
# (5.1, 11.4, 17.7 s): 4 crossings in 20 s
ROUND = {"center": [4.0, 0.0], "radius": 0.2, "motion": "circular", "speed": 0.5,
         "orbit_center": [3.0, 0.0]}


def test_crossings_are_counted_as_worked_by_hand():
    assert crossings(_world([ACROSS])) == (1, pytest.approx(10.0))
    assert crossings(_world([ROUND])) == (4, pytest.approx(10.0))
    assert crossings(_world([ACROSS, ROUND])) == (5, pytest.approx(10.0))
    # a static obstacle is not a crossing; nor a mover that never comes near the path
    far = dict(ACROSS, center=[5.0, 30.0])
    assert crossings(_world([{"center": [5.0, 0.0], "radius": 0.2}, far]))[0] == 0
    facts = world_facts(_world([ACROSS, ROUND]))
    assert facts["crossing_density"] == pytest.approx(0.5)


def test_a_world_with_movers_has_a_bound_at_least_the_static_time():
    facts = world_facts(_world([ACROSS]))
    # 10 m less the 5 cm tolerance at 0.5 m/s with nothing static in the way
    assert facts["static_time"] == pytest.approx((10.0 - 0.05) / 0.5)
    assert facts["solvable"] is True
    assert facts["clairvoyant_time"] >= facts["static_time"] - 1e-9
    assert facts["clairvoyant_slack"] == pytest.approx(
        facts["clairvoyant_time"] - facts["static_time"])
    assert facts["pedestrians"] == 0 and facts["tortuosity"] == pytest.approx(1.0)


def test_the_paper_static_scene_is_solvable_from_its_corner_start():
    # the robot starts on the arena's corner (0, 0): its centre stays in the arena, as the
    # planners' does, so the clairvoyant planner must find the static optimum
    scenario = task_world(Task("x", "paper-static", 0, "pso-mfb", "", 0, "static", "ideal"))[0]
    facts = world_facts(scenario)
    assert facts["solvable"] is True and facts["clairvoyant_certified"] is True
    # the exact optimum at r_MR + 5 cm is 14.5598 m (docs/results.md)
    assert facts["static_time"] == pytest.approx((14.5598 - 0.05) / 0.5, abs=1e-3)
    assert facts["static_time"] <= facts["clairvoyant_time"] <= 1.01 * facts["static_time"]
    assert facts["clairvoyant_slack"] is None and facts["crossing_density"] is None


def test_pedestrians_have_no_bound():
    scenario = task_world(Task("x", "crowd", 1, "pso-mfb", "", 0, "static", "ideal"))[0]
    facts = world_facts(scenario)
    assert facts["pedestrians"] == int(scenario.motion.pedestrian.sum()) > 0
    assert facts["solvable"] is None and facts["clairvoyant_time"] is None
    assert facts["crossing_density"] is None


def test_no_way_through_a_wall_across_the_arena_is_unsolvable():
    wall = [{"center": [5.0, y], "radius": 0.5} for y in range(-6, 7)]
    arena = {"arena": {"bounds": [-1.0, -5.0, 11.0, 5.0]}}
    facts = world_facts(world_scenario({**_world_doc(wall), **arena}))
    assert facts["solvable"] is False and facts["clairvoyant_time"] is None
    # the static bound does not know the arena: round the wall's end, a bound still
    assert facts["static_time"] > (10.0 - 0.05) / 0.5
    assert world_facts(_world(wall))["solvable"] is True  # without the arena: round it


SPEC = SweepSpec("facts", ("paper-static", "dynamic"), ("pso-mfb", "tangent-graph"),
                 paper_seeds=1, worlds=1)


def test_every_row_carries_its_worlds_facts_computed_once(tmp_path, monkeypatch):
    out = tmp_path / "r.jsonl"
    tasks = sweep_tasks(SPEC)
    rows = run_sweep(tasks, out, Backend("process", 2), progress=False)
    worlds = [json.loads(line) for line in facts_path(out).read_text().splitlines()]
    assert sorted((w["suite"], w["index"]) for w in worlds) == [("dynamic", 0),
                                                                 ("paper-static", 0)]
    for r in rows:
        w = next(w for w in worlds if (w["suite"], w["index"]) == (r["suite"], r["index"]))
        assert {k: r[k] for k in FACT_FIELDS} == {k: w[k] for k in FACT_FIELDS}
        assert r["time_ratio"] == time_ratio(r)
        if r["outcome"] == "goal":  # nobody beats the clairvoyant arrival by 1 %
            assert r["time_ratio"] == pytest.approx(r["sim_time"] / r["clairvoyant_time"])
            assert r["time_ratio"] >= 0.99
    # run again with a new episode: the worlds are not computed again
    before = facts_path(out).read_text()
    more = [*tasks, Task("facts", "dynamic", 0, "mfb", "", 0, "static", "ideal")]
    again = run_sweep(more, out, Backend("process", 2), progress=False)
    assert facts_path(out).read_text() == before
    assert again[-1]["clairvoyant_time"] == rows[-1]["clairvoyant_time"]


def _row(**kw):
    base = {"sweep": "s", "suite": "dynamic", "index": 0, "scenario": "dynamic-0",
            "planner": "pso-mfb", "variant": "", "rung": "ideal", "perception": "static",
            "outcome": "goal", "sim_time": 20.0, "min_clearance": 0.1, "solvable": True,
            "clairvoyant_time": 19.0, "clairvoyant_slack": 1.0}
    base.update(kw)
    base["time_ratio"] = time_ratio(base)
    return base


def test_the_held_out_check_counts_what_beats_the_bound():
    rows = [_row(), _row(index=1, sim_time=18.0),  # beaten, keeping the clearance
            _row(index=2, sim_time=18.0, min_clearance=0.01),  # closer than the clearance
            _row(index=3, solvable=False, clairvoyant_time=None),  # a goal where "no way"
            _row(index=4, outcome="collision")]
    h = bound_report.held_out(rows)
    assert (h["worlds"], h["goals"], h["no_way"], h["beaten"], h["closer"]) == (4, 4, 1, 1, 1)
    assert h["worst"] == pytest.approx(18.0 / 19.0)
    assert bound_report.held_out(rows[:1])["beaten"] == 0


def test_success_is_counted_over_the_solvable_worlds():
    rows = [_row(), _row(index=1, outcome="timeout"), _row(index=2, solvable=False,
                                                          clairvoyant_time=None,
                                                          outcome="timeout")]
    assert bound_report.bound_cell(rows) == f"1/2, {20.0 / 19.0:.3f}"
    assert bound_report.bound_cell([_row(solvable=None)]) == "no bound"
