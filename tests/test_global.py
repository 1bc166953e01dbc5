"""pso-mfb-global: whole paths near the exact optimum, never infeasible."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.global_path import make_global_planner, plan_global
from planners.path_follower import PathNavigator
from planners.tangent_graph import shortest_path
from psomfb.geometry import path_min_clearance
from psomfb.local_search import Obstacles
from psomfb.navigator import NavigatorConfig, Observation
from psomfb.objective import path_length
from psomfb.params import PlannerParams
from sim.episode import run_episode

EXACT = 14.5249


@pytest.mark.parametrize("seed", range(5))
def test_paper_static_path_within_half_a_percent_of_the_optimum(static_scenario, seed):
    s = static_scenario
    obstacles = Obstacles(s.motion.center0, s.motion.radii + s.robot_radius)
    plan = make_global_planner(s.planner, np.random.default_rng(seed))
    path = plan(s.start, s.goal, obstacles, s.bounds)
    length = path_length(path)
    assert EXACT - 1e-6 <= length <= EXACT * 1.005
    assert path_min_clearance(path, obstacles.centers, obstacles.radii) > 0.0
    assert path[0].tolist() == s.start.tolist() and path[-1].tolist() == s.goal.tolist()


circles = st.lists(st.tuples(st.floats(1.5, 8.5), st.floats(1.5, 8.5), st.floats(0.2, 1.2)),
                   min_size=1, max_size=7)


@settings(max_examples=60, deadline=None)
@given(circles)
def test_never_returns_an_infeasible_path(circles):
    c = np.array([(x, y) for x, y, _ in circles])
    r = np.array([rad for _, _, rad in circles])
    start, goal = np.array([0.3, 0.3]), np.array([9.7, 9.7])
    plan = plan_global(start, goal, Obstacles(c, r))
    if plan is None:
        return
    assert path_min_clearance(plan.points, c, r) > 0.0
    # it is a path in the same world as the oracle's, and no shorter than it
    exact = shortest_path(start, goal, c, r)
    assert exact is not None
    assert plan.length >= exact.length - 1e-6


def test_executes_in_mujoco_without_contact(static_scenario):
    s = run_episode(static_scenario, seed=0, planner="pso-mfb-global").summary()
    assert s["outcome"] == "goal" and s["collisions"] == 0 and s["min_clearance"] > 0
    # the robot stops within goal_tolerance of the goal, so it may end short of the optimum
    assert s["path_length"] <= EXACT * 1.01


def test_follower_replans_when_a_partial_path_is_used_up():

    calls = []

    def partial(start, goal, obstacles, bounds):
        calls.append(start.copy())
        half = start + 0.5 * (goal - start)
        return np.vstack([start, half]) if len(calls) == 1 else np.vstack([start, goal])

    config = NavigatorConfig(0.3, 0.8, 0.5, 0.05, 0.05, np.array([0.0, 0.0, 10.0, 10.0]))
    nav = PathNavigator(PlannerParams(), config, np.random.default_rng(0), partial)
    p, goal = np.array([1.0, 1.0]), np.array([4.0, 1.0])
    nav.reset(p)
    for k in range(400):
        obs = Observation(k * 0.05, p.copy(), goal, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, bool), np.zeros(12, bool), np.full(12, np.inf))
        cmd = nav.act(obs)
        if nav.last.mode == "goal":
            break
        p = p + cmd.as_array() * 0.05
    assert nav.last.mode == "goal" and len(calls) == 2
