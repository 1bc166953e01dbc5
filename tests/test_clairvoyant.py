"""The clairvoyant planner on worlds whose answer is worked by hand."""

import math

import numpy as np
import pytest
from helpers import write_scenario

from planners.clairvoyant import (
    CLEARANCE,
    FutureMap,
    FutureWorld,
    clairvoyant_arrival,
    plan,
)
from planners.registry import REGISTRY, is_oracle
from psomfb.navigator import ObstacleMap
from world.scenario import load_scenario

V = 0.5  # max speed (m/s)
RR = 0.2  # robot radius (m)
TOL = 0.05  # goal tolerance (m)
BAND = np.array([0.0, 0.8, 12.0, 1.2])  # a corridor: the robot's centre keeps y in [0.8, 1.2]


def world(track, radii, start=(1.0, 1.0), goal=(9.0, 1.0), bounds=None, horizon=40.0,
          reactive=None):
    radii = np.asarray(radii, float)
    return FutureWorld(np.array(start), np.array(goal), track, radii,
                       np.zeros(len(radii), bool) if reactive is None else reactive,
                       bounds, V, RR, TOL, horizon)


def still(centres):
    c = np.asarray(centres, float).reshape(-1, 2)
    return lambda t: np.broadcast_to(c, (len(t), *c.shape)).copy()


def test_empty_world_is_the_straight_line_at_max_speed():
    path = plan(world(still(np.zeros((0, 2))), []))
    # 8 m less the 5 cm tolerance at 0.5 m/s
    assert path.arrival == pytest.approx((8.0 - TOL) / V, abs=1e-9)
    assert path.certified
    np.testing.assert_allclose(path.points[[0, -1]], [[1.0, 1.0], [9.0, 1.0]])


def test_a_static_circle_is_rounded_within_a_tenth_of_a_percent_of_the_tangent_path():
    # a circle of radius 0.5 on the line: inflated R = 0.5 + 0.2 + 0.05 = 0.75, 4 m each
    # side: two tangents sqrt(16 - R^2) and the arc R (pi - 2 acos(R / 4))
    r = 0.5 + RR + CLEARANCE
    length = 2.0 * math.sqrt(16.0 - r * r) + r * (math.pi - 2.0 * math.acos(r / 4.0))
    path = plan(world(still([[5.0, 1.0]]), [0.5]))
    assert path.arrival == pytest.approx((length - TOL) / V, rel=1e-3)
    assert path.arrival >= (length - TOL) / V - 1e-9  # never shorter than the exact path


def _blocker(t):
    """Stands at (4.5, 1) until t = 3 s, then drives away along the corridor at 1 m/s."""
    x = 4.5 + 1.0 * np.maximum(np.asarray(t, float) - 3.0, 0.0)
    return np.stack([x, np.ones_like(x)], axis=-1)[:, None, :]


def test_a_corridor_blocked_for_3_s_is_waited_out():
    # the mover (radius 0.25: R = 0.5) fills the corridor; the robot may come within
    # R of its centre, to x = 4.0, at 2 s (1 m at 0.5 m/s), waits there until the
    # mover leaves at 3 s (1 s), then follows it (the mover is faster): arrival
    # 3 + (10 - 4 - 0.05) / 0.5 = 14.9 s, the straight 13.9 s plus the 1 s wait
    path = plan(world(_blocker, [0.25], start=(3.0, 1.0), goal=(10.0, 1.0), bounds=BAND))
    hand = (7.0 - TOL) / V + 1.0
    assert path.arrival == pytest.approx(hand, rel=0.01)
    assert path.arrival >= hand - 1e-9  # no earlier than the hand-worked optimum
    # it did wait: somewhere the plan stands still for most of the second
    stands = np.diff(path.times)[np.all(np.diff(path.points, axis=0) == 0.0, axis=1)]
    assert stands.sum() == pytest.approx(1.0, abs=0.15)


def test_a_wall_of_movers_is_no_way():
    # a column of movers (radius 0.3: R = 0.55) 0.5 m apart crosses the corridor at
    # x = 5, upward at 0.5 m/s, for 80 s: every point of the band at x = 5 always has a
    # centre within 0.25 < R of it, so the corridor is shut for the whole 30 s horizon
    ys = 1.0 - 0.5 * np.arange(80)

    def column(t):
        t = np.asarray(t, float)[:, None]
        y = ys[None] + 0.5 * t
        return np.stack([np.full_like(y, 5.0), y], axis=-1)

    w = world(column, np.full(80, 0.3), bounds=BAND, horizon=30.0)
    assert plan(w) is None
    assert clairvoyant_arrival(w) is None
    # without the wall the same corridor is the straight line
    assert clairvoyant_arrival(world(still(np.zeros((0, 2))), [], bounds=BAND)) == (
        pytest.approx((8.0 - TOL) / V))


def _racer(t):
    """From (5, 3) down to (5, 1) at 1 m/s (there at 2 s), then parked for good."""
    y = np.maximum(3.0 - np.asarray(t, float), 1.0)
    return np.stack([np.full_like(y, 5.0), y], axis=-1)[:, None, :]


def test_a_race_lost_in_a_corridor_is_no_way():
    # the robot needs 8 s to x = 5, the mover parks there at 2 s and fills the band
    assert plan(world(_racer, [0.3], bounds=BAND)) is None


def test_a_race_lost_in_the_open_is_a_detour_round_the_parked_mover():
    # in the open plane the robot goes round the parked circle: R = 0.3 + 0.25 = 0.55,
    # 4 m each side (the mover's approach from above is over by 2 s: no effect)
    r = 0.3 + RR + CLEARANCE
    length = 2.0 * math.sqrt(16.0 - r * r) + r * (math.pi - 2.0 * math.acos(r / 4.0))
    path = plan(world(_racer, [0.3]))
    assert path.arrival == pytest.approx((length - TOL) / V, rel=0.01)
    assert path.arrival >= (length - TOL) / V - 1e-9
    assert not path.certified  # the static bound (the straight line) is 0.1 s short


def test_the_plan_keeps_the_clearance_from_every_mover_at_every_moment():
    path = plan(world(_blocker, [0.25], start=(3.0, 1.0), goal=(10.0, 1.0), bounds=BAND))
    t = np.linspace(0.0, path.times[-1], 4001)
    robot = np.stack([path.at(s) for s in t])
    gap = np.linalg.norm(_blocker(t)[:, 0] - robot, axis=1) - (0.25 + RR + CLEARANCE)
    assert gap.min() >= 0.0


def test_pedestrians_are_planned_where_they_are_now():
    fm = FutureMap()
    # obstacle 0 a mover on its law, obstacle 1 a pedestrian (its "law" is its start)
    fm.observe_future(lambda t: np.stack([np.stack([np.asarray(t, float), np.zeros(len(t))],
                                                   -1), np.zeros((len(t), 2))], axis=1),
                      np.array([0.3, 0.3]), np.array([True, True]), np.array([False, True]),
                      30.0, None)
    fm.observe_truth(ObstacleMap.given(np.array([[2.0, 0.0], [7.0, 7.0]]), np.array([0.3, 0.3]),
                                       np.array([True, True])))
    c = fm.future()(np.array([0.0, 5.0]))
    np.testing.assert_allclose(c[:, 0], [[0.0, 0.0], [5.0, 0.0]])  # the law
    np.testing.assert_allclose(c[:, 1], [[7.0, 7.0], [7.0, 7.0]])  # now, standing


def test_registered_as_a_declared_oracle():
    entry = REGISTRY["clairvoyant"]
    assert entry.kind == "oracle" and is_oracle("clairvoyant")


def test_in_mujoco_the_detour_arrives_at_about_the_planned_time(tmp_path):
    from sim.episode import run_episode

    path = write_scenario(tmp_path, start=(1.0, 5.0), goal=(9.0, 5.0), radius=0.3,
                          time_limit=30.0,
                          obstacles=[dict(center=(5.0, 8.0), radius=0.4, motion="waypoints",
                                          speed=1.0, waypoints=[(5.0, 5.0)], mode="once")])
    scenario = load_scenario(path)
    planned = clairvoyant_arrival(FutureWorld(
        scenario.start, scenario.goal, scenario.motion.track, scenario.motion.radii,
        scenario.motion.pedestrian, None, scenario.max_speed, scenario.robot_radius,
        scenario.goal_tolerance, scenario.time_limit))
    # round the parked circle R = 0.4 + 0.3 + 0.05 = 0.75, 4 m each side
    r = 0.4 + 0.3 + CLEARANCE
    length = 2.0 * math.sqrt(16.0 - r * r) + r * (math.pi - 2.0 * math.acos(r / 4.0))
    assert planned == pytest.approx((length - scenario.goal_tolerance) / 0.5, rel=0.01)
    summary = run_episode(scenario, planner="clairvoyant").summary(trajectory=False)
    assert summary["outcome"] == "goal"
    assert summary["collisions"] == 0 and summary["min_clearance"] > 0.0
    # the drive's lag (50 ms) and acceleration (8 m/s^2: 0.5 m/s in 62 ms) put it a
    # little behind its plan, never ahead of it by more than a control tick
    assert planned - 0.05 <= summary["sim_time"] <= planned + 0.3


def test_without_jit_the_plan_is_the_compiled_one():
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = ("import json, sys; sys.path.insert(0, 'tests'); import test_clairvoyant as T; "
            "p = T.plan(T.world(T._blocker, [0.25], start=(3.0, 1.0), goal=(10.0, 1.0), "
            "bounds=T.BAND)); print(json.dumps([p.times.tolist(), p.points.tolist()]))")
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                         env=dict(os.environ, NUMBA_DISABLE_JIT="1"), check=True)
    times, points = json.loads(out.stdout)
    path = plan(world(_blocker, [0.25], start=(3.0, 1.0), goal=(10.0, 1.0), bounds=BAND))
    np.testing.assert_array_equal(times, path.times)
    np.testing.assert_array_equal(points, path.points)
