"""Algorithm 3 on the paper's scenes, geometric (no physics)."""

import dataclasses

import numpy as np
import pytest

from psomfb.bat import PlanningProblem
from psomfb.geometry import segments_clear
from psomfb.hybrid import mfb_only, pso_mfb
from psomfb.local_search import Obstacles
from psomfb.params import PlannerParams
from sim.kinematic import run_kinematic
from tests.helpers import path_min_clearance

PAPER_BEST = 14.7785
EXACT_OPTIMUM = 14.5249


def inflated(scenario):
    return scenario.motion.center0, scenario.motion.radii + scenario.robot_radius


def test_static_scene_reaches_goal_clear_over_ten_seeds(static_scenario):
    lengths = []
    centers, radii = inflated(static_scenario)
    for seed in range(10):
        run = run_kinematic(static_scenario, seed=seed)
        assert run.outcome == "goal", seed
        assert np.linalg.norm(run.trajectory[-1, 1:] - static_scenario.goal) <= 0.05
        # every executed segment stays clear of every inflated obstacle
        assert path_min_clearance(run.trajectory[:, 1:], centers, radii) > 0.0
        lengths.append(run.path_length)
    print("\nstatic scene path lengths (m):", [round(x, 4) for x in lengths],
          f"paper best {PAPER_BEST}, exact optimum {EXACT_OPTIMUM}")
    assert min(lengths) >= EXACT_OPTIMUM - 1e-6  # nothing beats the exact optimum
    assert max(lengths) <= 15.0


def test_each_planned_segment_is_feasible_from_where_it_was_planned(static_scenario):
    run = run_kinematic(static_scenario, seed=3)
    centers, radii = inflated(static_scenario)
    radii = radii + static_scenario.planner.margin  # the map the planner plans on
    assert len(run.plan_segments) > 20
    for origin, waypoint in run.plan_segments:
        assert segments_clear(origin, waypoint[None], centers, radii)[0]


def test_same_seed_same_run_bit_for_bit_and_seeds_differ(static_scenario):
    a = run_kinematic(static_scenario, seed=7)
    b = run_kinematic(static_scenario, seed=7)
    c = run_kinematic(static_scenario, seed=8)
    assert np.array_equal(a.trajectory, b.trajectory)
    assert np.array_equal(a.planned_path, b.planned_path)
    assert not np.array_equal(a.planned_path, c.planned_path)


@pytest.mark.parametrize("planner", [pso_mfb, mfb_only])
def test_planner_never_returns_an_infeasible_point(static_scenario, planner):
    centers, radii = inflated(static_scenario)
    obstacles = Obstacles(centers, radii + 0.02)
    rng = np.random.default_rng(0)
    params = PlannerParams()
    for _ in range(40):
        p = rng.uniform(0, 10, 2)
        if (np.linalg.norm(centers - p, axis=1) <= radii + 0.02).any():
            continue
        problem = PlanningProblem.around(p, static_scenario.goal, obstacles,
                                         static_scenario.bounds, params.search_radius)
        choice = planner(problem, params, rng)
        if choice.point is not None:
            assert segments_clear(p, choice.point[None], obstacles.centers, obstacles.radii)[0]
            assert (problem.bounds[:2] <= choice.point).all()
            assert (choice.point <= problem.bounds[2:]).all()


def test_mfb_alone_also_reaches_the_goal(static_scenario):
    scenario = static_scenario.with_planner("mfb")
    run = run_kinematic(scenario, seed=0)
    assert run.outcome == "goal"
    assert run.path_length < 16.0


def test_dynamic_scene_geometric_reaches_goal(dynamic_scenario):
    lengths = []
    for seed in range(5):
        run = run_kinematic(dynamic_scenario, seed=seed)
        assert run.outcome == "goal", seed
        assert run.min_clearance > 0.0
        lengths.append(run.path_length)
    print("\ndynamic scene (geometric) lengths:", [round(x, 3) for x in lengths])


def test_oda_static_flag_engages_avoidance_on_static_scene(static_scenario):
    params = dataclasses.replace(static_scenario.planner, oda_static=True)
    scenario = dataclasses.replace(static_scenario, planner=params)
    run = run_kinematic(scenario, seed=0)
    assert "oda" in run.modes
    assert "oda" not in run_kinematic(static_scenario, seed=0).modes


def test_a_robot_outside_the_arena_keeps_a_window_around_itself():
    arena = np.array([0.0, 0.0, 10.0, 10.0])
    empty = Obstacles(np.zeros((0, 2)), np.zeros(0))
    p = PlanningProblem.around(np.array([12.0, -1.0]), np.array([5.0, 5.0]), empty, arena, 2.0)
    lo, hi = p.bounds[:2], p.bounds[2:]
    assert np.all(lo <= [12.0, -1.0]) and np.all(hi >= [12.0, -1.0]) and np.all(lo < hi)
    choice = pso_mfb(p, PlannerParams(), np.random.default_rng(0))
    assert choice.point is not None
