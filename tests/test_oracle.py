"""The exact shortest path among circles (tangent graph + Dijkstra), on worlds solved by hand."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.tangent_graph import TangentGraph, shortest_path
from psomfb.objective import path_length
from tests.helpers import path_min_clearance

#: A 2-degree chord is shorter than its arc by this factor.
CHORD = np.sin(np.radians(1.0)) / np.radians(1.0)


def test_straight_segment_when_clear():
    sp = shortest_path(np.zeros(2), np.array([3.0, 4.0]), np.array([[10.0, 0.0]]), np.array([1.0]))
    assert sp.length == pytest.approx(5.0)
    assert sp.points.tolist() == [[0.0, 0.0], [3.0, 4.0]]


def test_around_one_circle_is_tangent_arc_tangent():
    # start and goal 4 m either side of a unit circle at the origin:
    # 2 sqrt(16 - 1) + 2 (pi/2 - acos(1/4)) ... by symmetry, the exact value
    d, r = 4.0, 1.0
    expected = 2 * np.sqrt(d * d - r * r) + r * (np.pi - 2 * np.arccos(r / d))
    sp = shortest_path(np.array([-d, 0.0]), np.array([d, 0.0]), np.zeros((1, 2)), np.array([r]))
    assert sp.length == pytest.approx(expected, rel=1e-9)
    assert path_length(sp.points) == pytest.approx(expected, rel=1e-4)


def test_paper_static_scene(static_scenario):
    s = static_scenario
    sp = shortest_path(s.start, s.goal, s.motion.center0, s.motion.radii + s.robot_radius)
    assert sp.length == pytest.approx(14.5249, abs=1e-3)
    # clear of every inflated circle (up to the chords drawn for arcs)
    assert path_min_clearance(sp.points, s.motion.center0, s.motion.radii + s.robot_radius) > -1e-3
    assert path_min_clearance(sp.waypoints[:2], s.motion.center0, s.motion.radii + 0.5) > -1e-6


def test_no_path_when_walled_in():
    ring = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)])
    centers = 3.0 * ring
    sp = shortest_path(np.zeros(2), np.array([10.0, 0.0]), centers, np.full(12, 1.2))
    assert sp is None
    # and from outside the ring to inside it
    assert shortest_path(np.array([10.0, 0.0]), np.zeros(2), centers, np.full(12, 1.2)) is None


def test_no_path_from_a_blocked_start_or_to_a_blocked_goal():
    circle, r = np.array([[0.1, 0.0]]), np.array([0.5])
    assert shortest_path(np.zeros(2), np.array([3.0, 0.0]), circle, r) is None
    assert shortest_path(np.array([3.0, 0.0]), np.zeros(2), circle, r) is None
    graph = TangentGraph(np.zeros(2), np.array([3.0, 0.0]), circle, r)
    assert graph.blocked_ends.tolist() == [True, False] and graph.routes(3) == []


def test_no_obstacle_is_the_straight_line():
    start, goal = np.array([1.0, 2.0]), np.array([-2.0, 6.0])
    sp = shortest_path(start, goal, np.zeros((0, 2)), np.zeros(0))
    assert sp.length == 5.0
    assert sp.points.tolist() == [start.tolist(), goal.tolist()]
    assert sp.circles == ()


def _around_one_circle(start, goal, centre, r, side):
    """Tangent, arc, tangent round one circle, by hand: ``(length, tangent points)``.

    From a point at distance d the tangent is sqrt(d^2 - r^2) long and touches the
    circle acos(r / d) round from the point's own bearing; the arc spans the angle
    between the two bearings (on the given side, +1 counter-clockwise from the goal's
    bearing to the start's) less the two acos.
    """
    (sx, sy), (gx, gy), (cx, cy) = start, goal, centre
    ds, dg = math.hypot(sx - cx, sy - cy), math.hypot(gx - cx, gy - cy)
    bs, bg = math.atan2(sy - cy, sx - cx), math.atan2(gy - cy, gx - cx)
    between = (side * (bs - bg)) % (2.0 * math.pi)
    a_s, a_g = math.acos(r / ds), math.acos(r / dg)
    arc = between - a_s - a_g
    length = math.sqrt(ds * ds - r * r) + math.sqrt(dg * dg - r * r) + r * arc
    ts, tg = bs - side * a_s, bg + side * a_g
    return length, [(cx + r * math.cos(ts), cy + r * math.sin(ts)),
                    (cx + r * math.cos(tg), cy + r * math.sin(tg))]


def test_round_one_circle_off_the_line_in_closed_form():
    # Start and goal not symmetric about the circle: the shortest path passes on the
    # side of the smaller angle between their bearings.
    start, goal, centre, r = (-3.0, 0.4), (4.0, -0.3), (0.5, 0.1), 1.0
    # The bearings from the centre: start 3.056 rad, goal -0.114 rad: 3.170 rad apart
    # counter-clockwise from the goal (over the top), 3.113 clockwise (underneath).
    over, over_pts = _around_one_circle(start, goal, centre, r, +1)
    under, under_pts = _around_one_circle(start, goal, centre, r, -1)
    assert under < over
    graph = TangentGraph(np.array(start), np.array(goal), np.array([centre]), np.array([r]))
    route = graph.shortest()
    assert route.length == pytest.approx(under, rel=1e-12)
    assert route.circles == (0,)
    assert route.waypoints.tolist()[0] == list(start)
    assert route.waypoints.tolist()[-1] == list(goal)
    assert np.allclose(route.waypoints[1:3], under_pts, atol=1e-12)
    # the drawn polyline: the tangents and the arc as 2-degree chords
    assert under * CHORD <= path_length(route.points) <= under + 1e-12
    # the way over the top is the shortest once the circle is wider below (a second
    # circle under it, overlapping it, closes that side)
    closed = TangentGraph(np.array(start), np.array(goal), np.array([centre, [0.5, -0.9]]),
                          np.array([r, 1.0])).shortest()
    assert closed is not None and closed.circles[0] == 0
    assert closed.length == pytest.approx(over, rel=1e-12)
    assert len(graph.routes(3)) == 1  # keeping off its one circle leaves no other way
    assert graph.shortest(frozenset({0})) is None  # keeping off the one circle: no way


def test_a_circle_beside_the_line_leaves_it_straight():
    # The circle 1.2 m off the segment's middle, radius 1: the straight line is clear.
    sp = shortest_path(np.array([0.0, 0.0]), np.array([4.0, 0.0]), np.array([[2.0, 1.2]]),
                       np.array([1.0]))
    assert sp.length == 4.0 and sp.circles == ()


_WORLD = """
import json, sys
import numpy as np
from planners.tangent_graph import TangentGraph
centres = np.array([[2.0, 1.0], [4.5, 3.2], [3.0, 4.5], [6.5, 5.0]])
graph = TangentGraph(np.array([0.3, 0.2]), np.array([8.0, 6.5]), centres,
                     np.array([0.8, 1.1, 0.6, 0.9]))
routes = graph.routes(4)
json.dump([[r.length, r.waypoints.tolist(), r.points.tolist(), list(r.circles)]
           for r in routes], sys.stdout)
"""


def _routes_of_the_small_world(disable_jit: bool) -> list:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0"}
    root = Path(__file__).resolve().parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(root), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", _WORLD], env=env, cwd=root, check=True,
                         capture_output=True, text=True, timeout=600)
    return json.loads(out.stdout)


def test_plain_python_gives_the_compiled_graphs_routes():
    # NUMBA_DISABLE_JIT=1 runs the same kernels as plain Python (for a debugger): the
    # same routes, nodes and drawn points on a small world of four circles.
    compiled = _routes_of_the_small_world(False)
    plain = _routes_of_the_small_world(True)
    assert len(compiled) >= 3 and len(plain) == len(compiled)
    for (lc, wc, pc, cc), (lp, wp, pp, cp) in zip(compiled, plain, strict=True):
        assert cc == cp and len(wc) == len(wp) and len(pc) == len(pp)
        assert lp == pytest.approx(lc, rel=1e-12)
        assert np.allclose(wp, wc, atol=1e-12) and np.allclose(pp, pc, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(1.5, 8.5), st.floats(1.5, 8.5), st.floats(0.2, 1.2)),
                min_size=1, max_size=6))
def test_path_is_clear_and_no_shorter_than_straight(circles):
    c = np.array([(x, y) for x, y, _ in circles])
    r = np.array([rad for _, _, rad in circles])
    start, goal = np.array([0.2, 0.2]), np.array([9.8, 9.8])
    sp = shortest_path(start, goal, c, r)
    if sp is None:
        return
    assert sp.length >= np.hypot(*(goal - start)) - 1e-9
    assert path_min_clearance(sp.points, c, r) > -2e-3 * r.max()
    assert sp.points[0].tolist() == start.tolist() and sp.points[-1].tolist() == goal.tolist()
