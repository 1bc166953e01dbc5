"""Local Search, eq. 19-26: feasibility repair of candidate points."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from psomfb.geometry import segment_meets, segments_clear
from psomfb.local_search import Obstacles, clear_from, feasible, repair
from tests.helpers import point_segment_distance


def brute_force_infeasible(p, q, centers, radii, samples=4001):
    """Independent check: sample the segment densely."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    pts = p + s * (q - p)
    d = np.linalg.norm(pts[:, None, :] - centers[None], axis=2)
    return bool((d < radii[None]).any())


def test_point_inside_is_ousted_radially_to_r_plus_ds():
    obstacles = Obstacles(np.array([[5.0, 5.0]]), np.array([1.0]))
    current = np.array([8.0, 9.0])  # on the same bearing, so the segment rule stays idle
    cand = np.array([[5.3, 5.4]])  # inside, bearing atan2(0.4, 0.3) from the centre
    fixed, ok = repair(current, cand, obstacles, 0.05, 0.6, max_repairs=1)
    assert ok[0]
    offset = fixed[0] - [5.0, 5.0]
    assert np.linalg.norm(offset) == pytest.approx(1.05)  # eq. 20-21: r_Obs + ds
    assert np.arctan2(offset[1], offset[0]) == pytest.approx(np.arctan2(0.4, 0.3))


@pytest.mark.parametrize("start, end", [
    ((5.0, 0.0), (5.0, 10.0)),   # vertical: y = m x + q has no m
    ((0.0, 5.0), (10.0, 5.0)),   # horizontal
    ((10.0, 5.0), (0.0, 5.0)),   # reversed
])
def test_axis_aligned_segments_through_a_circle_are_caught(start, end):
    assert segment_meets(*start, *end, 5.0, 5.0, 1.0) == pytest.approx(0.4)


def test_tangent_segment_counts_as_meeting():
    centers, radii = np.array([[5.0, 5.0]]), np.array([1.0])
    tangent = segments_clear(np.array([0.0, 4.0]), np.array([[10.0, 4.0]]), centers, radii)
    assert not tangent[0]
    clear = segments_clear(np.array([0.0, 3.999]), np.array([[10.0, 3.999]]), centers, radii)
    assert clear[0]


coord = st.floats(-5.0, 5.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(coord, coord, coord, coord), min_size=1, max_size=6),
       st.lists(st.tuples(coord, coord, st.floats(0.1, 2.0)), min_size=1, max_size=5),
       st.booleans())
def test_segments_clear_is_the_geometry(segments, circles, shared):
    # the segment-circle test against the distance from each centre to each segment
    # (one start or many; a zero-length segment is a point)
    seg = np.array(segments, dtype=float)
    start = seg[0, :2] if shared else seg[:, :2]
    end = seg[:, 2:]
    if len(end) > 1:
        end[-1] = seg[0, :2] if shared else seg[-1, :2]
    c = np.array([x[:2] for x in circles])
    r = np.array([x[2] for x in circles])
    clear = segments_clear(start, end, c, r)
    a = np.broadcast_to(start, end.shape)
    gap = (point_segment_distance(c[None], a[:, None], end[:, None]) - r[None]).min(axis=1)
    decided = np.abs(gap) > 1e-9
    assert np.array_equal(clear[decided], gap[decided] > 0.0)


def test_segment_stopping_short_of_a_circle_is_feasible():
    assert np.isinf(segment_meets(0.0, 5.0, 3.9, 5.0, 5.0, 5.0, 1.0))


def test_blocked_segment_moves_perpendicular_away_from_centre():
    obstacles = Obstacles(np.array([[5.0, 5.2]]), np.array([1.0]))
    current = np.array([0.0, 5.0])
    cand = np.array([[10.0, 5.0]])  # centre lies left of the segment (above it)
    fixed, _ = repair(current, cand, obstacles, 0.05, 0.6, max_repairs=1)
    # eq. 25-26: moved by delta * D = 6 at right angles, to the right (down)
    assert fixed[0] == pytest.approx([10.0, -1.0])


circles = st.lists(
    st.tuples(st.floats(0, 10), st.floats(0, 10), st.floats(0.1, 2.0)), min_size=1, max_size=6
)


@settings(max_examples=150, deadline=None)
@given(circles=circles,
       current=st.tuples(st.floats(0, 10), st.floats(0, 10)),
       points=st.lists(st.tuples(st.floats(-2, 12), st.floats(-2, 12)), min_size=1,
                       max_size=20))
def test_repair_never_returns_an_infeasible_point_as_feasible(circles, current, points):
    c = np.array([(x, y) for x, y, _ in circles])
    r = np.array([rad for _, _, rad in circles])
    p = np.array(current)
    # The navigator never plans from inside an obstacle.
    if (np.linalg.norm(c - p, axis=1) <= r + 1e-6).any():
        return
    fixed, ok = repair(p, np.array(points), Obstacles(c, r), 0.05, 0.6, 4)
    assert fixed.shape == (len(points), 2)
    for q, good in zip(fixed, ok, strict=True):
        if good:
            assert not brute_force_infeasible(p, q, c, r)
            assert (np.linalg.norm(c - q, axis=1) >= r).all()
    circles = Obstacles(c, r).circles()
    assert [feasible(p[0], p[1], x, y, circles) for x, y in fixed] == ok.tolist()


@pytest.mark.parametrize("offset", [(3.0, 0.0), (-2.0, 7.0)])
def test_perpendicular_move_is_the_same_wherever_the_robot_stands(offset):
    # eq. 25-26 depend on the segment and the centre, not on where the origin is
    o = np.array(offset)
    obstacles = Obstacles(np.array([[5.0, 5.2]]) + o, np.array([1.0]))
    fixed, ok = repair(np.array([0.0, 5.0]) + o, np.array([[10.0, 5.0]]) + o, obstacles,
                       0.05, 0.6, max_repairs=1)
    assert fixed[0] == pytest.approx(np.array([10.0, -1.0]) + o)
    below = Obstacles(np.array([[5.0, 4.8]]) + o, np.array([1.0]))  # centre below: move up
    fixed, _ = repair(np.array([0.0, 5.0]) + o, np.array([[10.0, 5.0]]) + o, below, 0.05, 0.6,
                      max_repairs=1)
    assert fixed[0] == pytest.approx(np.array([10.0, 11.0]) + o)


def test_eq25_26_on_a_vertical_segment_by_hand():
    # p = (5, 0) to the candidate (5, 10): D = 10, the segment is (0, 10). The centre
    # (5.2, 5) lies to its right, so the step delta * D = 6 goes at right angles to the
    # left: (5, 10) + 6 (-1, 0) = (-1, 10). y = m x + q would have no slope here.
    obstacles = Obstacles(np.array([[5.2, 5.0]]), np.array([1.0]))
    fixed, ok = repair(np.array([5.0, 0.0]), np.array([[5.0, 10.0]]), obstacles, 0.05, 0.6,
                       max_repairs=1)
    assert fixed[0].tolist() == [-1.0, 10.0] and ok[0]
    left = Obstacles(np.array([[4.8, 5.0]]), np.array([1.0]))  # centre on the left: right
    fixed, _ = repair(np.array([5.0, 0.0]), np.array([[5.0, 10.0]]), left, 0.05, 0.6,
                      max_repairs=1)
    assert fixed[0].tolist() == [11.0, 10.0]


def test_eq20_21_push_out_distance_by_hand():
    # a point 0.3 from the centre of a circle of radius 1 moves out along the same ray
    # by r + ds - d = 1 + 0.05 - 0.3 = 0.75 (eq. 20-21), to 1.05 from the centre
    obstacles = Obstacles(np.array([[0.0, 0.0]]), np.array([1.0]))
    fixed, ok = repair(np.array([3.0, 0.0]), np.array([[0.3, 0.0]]), obstacles, 0.05, 0.6,
                       max_repairs=1)
    assert fixed[0] == pytest.approx([1.05, 0.0], abs=1e-15) and ok[0]


def test_repaired_points_stay_in_the_bounds():
    obstacles = Obstacles(np.array([[5.0, 5.2]]), np.array([1.0]))
    fixed, _ = repair(np.array([0.0, 5.0]), np.array([[10.0, 5.0]]), obstacles, 0.05, 0.6,
                      max_repairs=1, bounds=np.array([0.0, 0.0, 10.0, 10.0]))
    assert fixed[0].tolist() == [10.0, 0.0]  # (10, -1) clipped


def test_a_circle_shrunk_onto_the_start_blocks_only_the_strict_test():
    # Local Search and clear_from start outside every circle by construction: a circle
    # shrunk onto the robot (radius 0 at its centre) must not block every move, while the
    # strict test (a segment starting in a disc meets it) says it does
    start, end = np.array([2.0, 2.0]), np.array([[3.0, 2.0]])
    dot = Obstacles(np.array([[2.0, 2.0]]), np.array([0.0]))
    assert clear_from(start, dot, end)[0]
    assert not segments_clear(start, end, dot.centers, dot.radii)[0]
    # a segment from a point outside a circle: both say the same
    ring = Obstacles(np.array([[2.5, 2.0]]), np.array([0.2]))
    assert not clear_from(start, ring, end)[0]
    assert not segments_clear(start, end, ring.centers, ring.radii)[0]


def test_a_segment_tangent_to_a_circle_meets_it_and_one_just_outside_is_clear():
    # y = 4 from (0, 4) to (10, 4) touches the circle (5, 5) r 1 at (5, 4): eq. 24's
    # discriminant b^2 - 4ac = 100^2 - 4 * 100 * 25 = 0, a double root at s = 0.5
    circle = Obstacles(np.array([[5.0, 5.0]]), np.array([1.0]))
    assert not clear_from(np.array([0.0, 4.0]), circle, np.array([[10.0, 4.0]]))[0]
    # 1e-6 further away: b^2 - 4ac = 10^4 - 400 (25 + 2e-6 + 1e-12) < 0, no root
    assert clear_from(np.array([0.0, 4.0 - 1e-6]), circle, np.array([[10.0, 4.0 - 1e-6]]))[0]


@pytest.mark.parametrize("order", [(0, 1), (1, 0)])
def test_eq25_26_step_away_from_the_first_obstacle_entered(order):
    # The segment (0, 0) -> (10, 0) enters A = (3, 0.5) r 1 at s = (3 - sqrt(0.75)) / 10
    # = 0.21 and B = (7, -0.5) r 1 at s = 0.61. A's centre is on the left (above), so one
    # pass steps the end delta * D = 0.05 * 10 = 0.5 m to the right, (10, 0) -> (10, -0.5);
    # stepping away from B (the last entered) would give (10, 0.5).
    centres = np.array([[3.0, 0.5], [7.0, -0.5]])[list(order)]
    obstacles = Obstacles(centres, np.array([1.0, 1.0]))
    fixed, _ = repair(np.array([0.0, 0.0]), np.array([[10.0, 0.0]]), obstacles, 0.05, 0.05,
                      max_repairs=1)
    assert fixed[0].tolist() == [10.0, -0.5]
