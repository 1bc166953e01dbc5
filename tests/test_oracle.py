"""The exact shortest path among circles (tangent graph + Dijkstra)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners.tangent_graph import TangentGraph, shortest_path
from psomfb.geometry import path_min_clearance
from psomfb.objective import path_length
from tests.tangent_reference import ReferenceGraph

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


def _worlds(n, seed=7):
    """Random circles (overlapping, some on a 0.1 m grid for exact ties), start and goal."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        m = int(rng.integers(0, 13))
        c, r = rng.uniform(0.0, 10.0, (m, 2)), rng.uniform(0.2, 1.5, m)
        if k % 3 == 0:
            c, r = np.round(c, 1), np.round(r, 1)
        yield rng.uniform(0.0, 10.0, 2), rng.uniform(0.0, 10.0, 2), c, r


def test_compiled_graph_is_the_numpy_construction():
    # The same nodes, the same edges in the same order, the same shortest paths.
    checked = 0
    for start, goal, c, r in _worlds(300):
        ref, graph = ReferenceGraph(start, goal, c, r), TangentGraph(start, goal, c, r)
        assert np.array_equal(graph.coords, ref.coords)
        assert np.array_equal(graph.circle_of, ref.circle_of)
        assert np.array_equal(graph.valid, ref.valid)
        assert np.array_equal(graph.blocked_ends, ref.blocked_ends)
        for u, row in enumerate(ref.adj):
            k = slice(graph._indptr[u], graph._indptr[u + 1])
            assert list(zip(graph._to[k].tolist(), graph._weight[k].tolist(),
                            strict=True)) == row
        best = graph.shortest()
        expected = ref.shortest()
        assert (best is None) == (expected is None)
        if best is None:
            continue
        checked += 1
        for avoid in [frozenset(), *(frozenset({i}) for i in best.circles)]:
            got, want = graph.shortest(avoid), ref.shortest(avoid)
            assert (got is None) == (want is None)
            if got is None:
                continue
            assert got.length == want[0]
            assert got.waypoints.tolist() == ref.coords[want[1]].tolist()
            # the arcs drawn are the ones whose lengths were summed
            assert got.length * CHORD - 1e-9 <= path_length(got.points) <= got.length + 1e-9
    assert checked > 150
