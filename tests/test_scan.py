"""One scan's geometry (``perception.scan.scan_fits``) against circles cast exactly."""

import math

import numpy as np
import pytest

from perception.records import BeliefSettings, Known, Scan
from perception.scan import scan_fits
from psomfb.geometry import ray_entry
from psomfb.sectors import ray_bearings
from sim.kinematic import cast_rays

BEARINGS = ray_bearings(9).ravel()
DIRS = np.stack([np.cos(BEARINGS), np.sin(BEARINGS)], axis=1)
MAX_RANGE = 3.0
NONE = np.zeros((0, 2)), np.zeros(0)


def _cast(position, centres, radii):
    """Exact readings of the fan from ``position`` (-1: no hit within range)."""
    ranges = np.full(len(BEARINGS), np.inf)
    for c, r in zip(centres, radii, strict=True):
        rel = np.asarray(c, float) - position
        b = DIRS @ rel
        disc = b ** 2 - (rel @ rel - r ** 2)
        entry = b - np.sqrt(np.maximum(disc, 0.0))
        ranges = np.where((disc > 0) & (entry > 0), np.minimum(ranges, entry), ranges)
    return np.where(ranges < MAX_RANGE, ranges, -1.0)


def _fits(position, ranges, known=NONE, landmarks=0):
    """``(contradicted, centres, radii, rms, first, count, points)`` of one scan."""
    c = np.ascontiguousarray(known[0], dtype=float).reshape(-1, 2)
    r = np.ascontiguousarray(known[1], dtype=float)
    scan = Scan(np.asarray(position, dtype=float), DIRS, np.asarray(ranges, dtype=float),
                MAX_RANGE, 0.0)
    contradicted, fits = scan_fits(scan, Known(c, r, np.zeros(len(r), bool), np.zeros(len(r)),
                                               landmarks),
                                   BeliefSettings(tolerance=0.03, gap=0.25))
    return (contradicted, *fits)


def test_an_obstacle_across_the_first_and_last_ray_is_one_circle():
    p = np.zeros(2)
    ranges = _cast(p, [(1.2, 0.0)], [0.3])  # straddles bearing 0
    assert ranges[0] > 0 and ranges[-1] > 0
    _, centres, radii, _, first, count, points = _fits(p, ranges)
    assert len(radii) == 1 and count[0] == (ranges > 0).sum()
    assert centres[0] == pytest.approx([1.2, 0.0], abs=1e-9)
    assert radii[0] == pytest.approx(0.3, abs=1e-9)


def test_two_surfaces_side_by_side_are_split_into_two_circles():
    p = np.zeros(2)
    truth = [(1.5, 0.3), (1.5, -0.3)]  # overlapping: one run of neighbouring hits
    ranges = _cast(p, truth, [0.4, 0.4])
    _, centres, radii, _, _, count, _ = _fits(p, ranges)
    assert len(radii) == 2 and count.sum() == (ranges > 0).sum() + 1  # the corner shared
    for c in truth:
        d = np.linalg.norm(centres - c, axis=1)
        assert d.min() < 0.08 and radii[np.argmin(d)] == pytest.approx(0.4, abs=0.06)


def test_hits_on_a_known_circle_are_explained_and_the_others_fitted():
    p = np.zeros(2)
    ranges = _cast(p, [(0.0, 1.5), (-1.4, -0.5)], [0.4, 0.3])
    known = np.array([[0.0, 1.5]]), np.array([0.4])
    _, centres, radii, _, _, _, _ = _fits(p, ranges, known)
    assert len(radii) == 1 and centres[0] == pytest.approx([-1.4, -0.5], abs=1e-9)


def test_a_landmark_the_rays_run_through_is_contradicted():
    p = np.zeros(2)
    there = np.array([[1.0, 1.0]]), np.array([0.3])
    ranges = _cast(p, *there)
    assert not _fits(p, ranges, there, landmarks=1)[0][0]  # seen where believed
    empty = np.full(len(BEARINGS), -1.0)
    assert _fits(p, empty, there, landmarks=1)[0][0]  # the rays pass through it
    beyond = np.array([[2.5, 2.5]]), np.array([0.3])  # out of the rays' reach
    assert not _fits(p, empty, beyond, landmarks=1)[0][0]


def _at(bearing_deg, distance):
    b = np.radians(bearing_deg)
    return (distance * np.cos(b), distance * np.sin(b))


def test_a_free_ray_between_two_circles_separates_them():
    # Two small circles 0.8 m off with one ray running free between them: their hits
    # either side of it are 10 cm apart (within the gap), yet they are two circles.
    p = np.zeros(2)
    truth = [_at(20.0, 0.8), _at(42.0, 0.8)]
    ranges = _cast(p, truth, [0.12, 0.12])
    hit = np.flatnonzero(ranges > 0)
    assert (np.diff(hit) == 2).sum() == 1  # exactly one free ray between the runs
    _, centres, radii, _, _, _, _ = _fits(p, ranges)
    assert len(radii) == 2
    for c in truth:
        assert np.linalg.norm(centres - c, axis=1).min() < 1e-9


def test_neighbouring_hits_a_range_jump_apart_are_two_obstacles():
    # A near circle and, on the very next rays, a far one behind it: one run of rays,
    # broken where the range jumps by more than the gap. Each is fitted exactly.
    p = np.zeros(2)
    truth = [(1.0, 0.3), (2.2, -0.2)]
    ranges = _cast(p, truth, [0.25, 0.3])
    _, centres, radii, _, _, _, _ = _fits(p, ranges)
    assert len(radii) == 2
    for c, r in zip(truth, (0.25, 0.3), strict=True):
        d = np.linalg.norm(centres - c, axis=1)
        assert d.min() < 1e-9 and radii[np.argmin(d)] == pytest.approx(r, abs=1e-9)
    # Too few hits to be split as two surfaces (three near, two far): the range jump
    # alone keeps the near circle's fit clean (the far one has too few hits for a fit).
    near, far = _at(18.0, 1.0), _at(26.0, 2.5)
    ranges = _cast(p, [near, far], [0.08, 0.12])
    assert ((ranges > 0) & (ranges < 1.5)).sum() == 3 and (ranges > 2.0).sum() == 2
    _, centres, radii, _, _, _, _ = _fits(p, ranges)
    assert len(radii) == 1 and centres[0] == pytest.approx(near, abs=1e-9)


def test_a_ring_of_hits_round_the_robot_is_not_an_obstacle():
    # Every ray reads 1 m (a wall all round, seen from inside): the circle they fit
    # holds the robot, so it is no obstacle to steer round.
    p = np.zeros(2)
    _, _, radii, _, _, _, _ = _fits(p, np.full(len(BEARINGS), 1.0))
    assert len(radii) == 0


def test_a_fit_the_scans_own_rays_run_through_is_dropped_one_dropout_is_not():
    # A circle whose rays all hit it is fitted; with one of its rays dropped out (read
    # free) it still is (as two runs, both on it); with two dropped out, its fits are
    # contradicted by the scan itself.
    p = np.zeros(2)
    truth = np.array([1.5, 0.6])
    ranges = _cast(p, [truth], [0.4])
    on = np.flatnonzero(ranges > 0)
    middle = on[len(on) // 2]
    for dropped, expect in (([], True), ([middle], True), ([middle, middle + 3], False)):
        r = ranges.copy()
        r[dropped] = -1.0
        _, centres, _, _, _, _, _ = _fits(p, r)
        found = len(centres) and np.linalg.norm(centres - truth, axis=1).min() < 1e-6
        assert bool(found) == expect, dropped


def test_a_wall_flatter_than_three_metres_radius_is_not_fitted_as_a_circle():
    # A long, nearly flat wall (a circle of 5 m radius, every ray that reaches it hits
    # it): no obstacle circle is made of it.
    p = np.zeros(2)
    ranges = _cast(p, [(6.0, 0.0)], [5.0])
    assert (ranges > 0).sum() > 20
    _, _, radii, _, _, _, _ = _fits(p, ranges)
    assert len(radii) == 0


def test_a_reading_at_the_cutoff_is_no_hit():
    # A circle reaching past the cutoff, its far rays reading exactly the cutoff (what a
    # rangefinder clipping there would report): only the readings short of it are hits,
    # and they fit the circle exactly.
    p = np.zeros(2)
    truth, radius = np.array(_at(55.0, 3.4)), 0.6
    reach = cast_rays(p, DIRS, truth[None], np.array([radius]), 2.0 * MAX_RANGE)
    clipped = np.where(reach > 0, np.minimum(reach, MAX_RANGE), -1.0)
    assert (clipped == MAX_RANGE).sum() == 2 and (clipped > 0).sum() == 7
    _, centres, radii, _, _, _, _ = _fits(p, clipped)
    assert len(radii) == 1 and centres[0] == pytest.approx(truth, abs=1e-9)


def test_ray_entry_reads_the_near_surface_and_misses_a_tangent_circle():
    # the ray (0, 0) + s (1, 0) against (5, 0.5) r 1: s = b - sqrt(b^2 - c), b = 5,
    # c = 25.25 - 1, so s = 5 - sqrt(0.75)
    assert ray_entry(0.0, 0.0, 1.0, 0.0, 5.0, 0.5, 1.0) == pytest.approx(5.0 - math.sqrt(0.75))
    # (5, 1) r 1 only touches the ray at (5, 0): b^2 - c = 25 - 25 = 0, a miss
    assert ray_entry(0.0, 0.0, 1.0, 0.0, 5.0, 1.0, 1.0) == math.inf
    # a circle behind the ray, or one the origin is inside, reads nothing
    assert ray_entry(0.0, 0.0, 1.0, 0.0, -5.0, 0.0, 1.0) == math.inf
    assert ray_entry(0.0, 0.0, 1.0, 0.0, 0.5, 0.0, 1.0) == math.inf
