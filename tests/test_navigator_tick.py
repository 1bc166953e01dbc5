"""The navigator's tick, worked by hand.

Each control tick the navigator measures the believed map from the robot (centre
distances, each obstacle's Q), decides whether ODA engages, hands Algorithm 2 the
obstacles within Q, inflates the map into the planner's circles and turns a target
into a command (``psomfb.navigator``'s compiled tick functions).
"""

import math

import numpy as np
import pytest

from psomfb.navigator import (
    Navigator,
    NavigatorConfig,
    Observation,
    ObstacleMap,
    mover_within,
    reach,
)
from psomfb.params import PlannerParams

RR, SR = 0.3, 0.8


def navigator(**params) -> Navigator:
    config = NavigatorConfig(robot_radius=RR, sensing_range=SR, max_speed=0.5,
                             goal_tolerance=0.1, control_period=0.05)
    return Navigator(PlannerParams(**params), config, np.random.default_rng(0))


def observation(p, goal=(10.0, 10.0), vs=None) -> Observation:
    vs = np.zeros(12, bool) if vs is None else vs
    return Observation(0.0, np.asarray(p, float), np.asarray(goal, float), np.zeros((0, 2)),
                       np.zeros(0), np.zeros(0, bool), vs, np.full(12, np.inf))


def test_distances_q_and_engagement_by_hand():
    # an obstacle of radius 0.5 at (3, 4) from the origin: 5 m, Q = 0.3 + 0.5 + 0.8 = 1.6
    centers = np.array([[3.0, 4.0], [1.0, 0.0]])
    dist, q = reach(0.0, 0.0, centers, np.array([0.5, 0.2]), RR, SR)
    assert dist.tolist() == [5.0, 1.0] and q == pytest.approx([1.6, 1.3])
    # ODA engages for a mover within its Q only
    assert not mover_within(dist, q, np.array([True, False]))
    assert mover_within(dist, q, np.array([False, True]))


def test_table1_through_the_navigator():
    # Table 1's scene as the navigator's map (obs1, obs3, obs4, all moving): the nearest,
    # obs4, is d_sh = |(2.34, 2.76) - (3, 3)| = sqrt(0.66^2 + 0.24^2) from the robot,
    # more than Q/2 = 0.7, so the step is d_sh (line 13); gap 3 (90 deg) is nearest the
    # goal and its move keeps 0.71 m from obs1 (more than 0.3 + 0.3 + 0.05)
    nav = navigator(oda_margin=0.05)
    nav.map = ObstacleMap.given(np.array([[3.71, 3.41], [2.31, 2.75], [2.34, 2.76]]),
                                np.full(3, 0.3), np.ones(3, bool))
    vs = np.array([1, 1, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0], dtype=bool)
    dist, q = reach(3.0, 3.0, nav.map.centers, nav.map.radii, RR, SR)
    a = nav._avoid(observation((3.0, 3.0), vs=vs), dist, q)
    d_sh = math.sqrt(0.66 ** 2 + 0.24 ** 2)
    assert a.q == pytest.approx(1.4) and a.step == pytest.approx(d_sh, abs=1e-12)
    assert a.free_gaps.tolist() == [3, 4, 5, 10, 11] and a.chosen == 3
    assert a.target == pytest.approx([3.0, 3.0 + d_sh], abs=1e-12)


def test_with_none_within_q_the_nearest_stands_for_them():
    # two at the same distance, both beyond Q: the first is the nearest, its r_Obs gives Q
    nav = navigator()
    nav.map = ObstacleMap.given(np.array([[8.0, 5.0], [2.0, 5.0]]), np.array([0.3, 0.5]),
                                np.array([True, True]))
    dist, q = reach(5.0, 5.0, nav.map.centers, nav.map.radii, RR, SR)
    a = nav._avoid(observation((5.0, 5.0)), dist, q)
    assert a.q == RR + 0.3 + SR and a.step == 3.0


def test_planning_circles_by_hand():
    # radius 0.5 + margin 0.1, inflated by r_MR + the planner's margin (0.3 + 0.07); a
    # circle the robot stands in shrinks to 1 um below its distance; a stall point is a
    # circle of escape_radius
    nav = navigator(margin=0.07, escape_radius=0.4)
    nav.map = ObstacleMap(np.array([[3.0, 4.0], [0.5, 0.0]]), np.array([0.5, 0.2]),
                          np.zeros(2, bool), np.zeros((2, 2)), np.array([0.1, 0.0]))
    nav.virtual = [np.array([0.0, 2.0])]
    got = nav._planning_obstacles(observation((0.0, 0.0)))
    assert got.centers.tolist() == [[3.0, 4.0], [0.5, 0.0], [0.0, 2.0]]
    assert got.radii == pytest.approx([0.5 + 0.1 + 0.37, 0.5 - 1e-6, 0.4], abs=1e-15)
    assert len(nav._planning_obstacles(observation((0.0, 0.0)), virtual=False).radii) == 2


def test_the_command_toward_a_target_by_hand():
    nav = navigator()  # 0.5 m/s, a 0.05 s period
    cmd = nav._velocity_to(np.zeros(2), np.array([3.0, 4.0]))
    assert (cmd.vx, cmd.vy) == pytest.approx((0.3, 0.4))
    # 5 mm away: 0.1 m/s, so as to arrive within the period and not overshoot
    cmd = nav._velocity_to(np.zeros(2), np.array([0.003, 0.004]))
    assert (cmd.vx, cmd.vy) == pytest.approx((0.06, 0.08))
    assert nav._velocity_to(np.ones(2), np.ones(2)).as_array().tolist() == [0.0, 0.0]


def test_a_robot_held_on_its_own_stall_point_can_still_plan():
    # The stall memory puts a circle where the robot stands: shrunk to radius 0 there, it
    # must not block every move (the robot would hold for ever)
    nav = navigator()
    nav.reset(np.array([2.0, 2.0]))
    nav.virtual = [np.array([2.0, 2.0])]
    cmd = nav.act(observation((2.0, 2.0)))
    assert nav.last.mode == "pso" and math.hypot(cmd.vx, cmd.vy) > 0.1
