"""The exact shortest path among circles (tangent graph + Dijkstra)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.tangent_graph import shortest_path
from psomfb.geometry import path_min_clearance
from psomfb.objective import path_length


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
    assert shortest_path(np.zeros(2), np.array([1.0, 0.0]), np.array([[0.1, 0.0]]), np.array([0.5])) is None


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
