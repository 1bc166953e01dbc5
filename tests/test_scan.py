"""One scan's geometry (``perception.scan.scan_fits``) against circles cast exactly."""

import numpy as np
import pytest

from perception.scan import scan_fits
from psomfb.sectors import ray_bearings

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
    return scan_fits(position, DIRS, ranges, MAX_RANGE, 0.25, 0.03,
                     np.ascontiguousarray(known[0], dtype=float),
                     np.ascontiguousarray(known[1], dtype=float), landmarks)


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
