"""One scan's rays to circle fits, compiled: the belief map's per-tick geometry.

Each tick the belief map needs, from one scan of the fan: which hits the known circles
(the prior map and the landmarks) explain, which landmarks the rays pass through, the
clusters of neighbouring unexplained hits, a circle fitted to each (split where two
surfaces meet), and which of those circles the same scan's rays contradict. This module
does all of it in one numba call (:func:`scan_fits`), a few microseconds instead of a
few hundred small NumPy calls; :mod:`perception.tracking` holds the fits themselves
(:func:`perception.tracking.fit_circle_span`, :func:`perception.tracking.fit_centre`),
shared with it.

Nothing here reads the simulator's state.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from perception.records import BeliefSettings, Fits, Known, Scan
from perception.tracking import circle_rms, fit_circle_span
from psomfb.geometry import ray_entry

_MIN_RADIUS, _MAX_RADIUS = 0.01, 3.0  # a fit outside these is not an obstacle


@numba.njit(cache=True)
def _passes_through(px: float, py: float, dirs: np.ndarray, ranges: np.ndarray,
                    hit: np.ndarray, cx: float, cy: float, radius: float, max_range: float,
                    tolerance: float) -> bool:
    """Whether at least two rays run on through a circle they reach (it is not there)."""
    count = 0
    for i in range(len(ranges)):
        entry = ray_entry(px, py, dirs[i, 0], dirs[i, 1], cx, cy, radius)
        if entry < max_range - tolerance:
            seen = ranges[i] if hit[i] else np.inf
            if seen > entry + tolerance:
                count += 1
                if count >= 2:
                    return True
    return False


@numba.njit(cache=True)
def _explain(pts: np.ndarray, keep: np.ndarray, centres: np.ndarray, radii: np.ndarray,
             tolerance: float) -> None:
    """Clear ``keep`` where a hit lies within ``tolerance`` of one of the circles' surfaces."""
    for i in range(len(keep)):
        if not keep[i]:
            continue
        for j in range(len(radii)):
            dx, dy = pts[i, 0] - centres[j, 0], pts[i, 1] - centres[j, 1]
            if abs(math.sqrt(dx * dx + dy * dy) - radii[j]) <= tolerance:
                keep[i] = False
                break


@numba.njit(cache=True)
def scan_fits(scan: Scan, known: Known, settings: BeliefSettings) -> tuple[np.ndarray, Fits]:
    """The circles one scan shows, beside what the known circles explain.

    Hits (readings in ``[0, max_range)``) within ``settings.tolerance`` of a known
    circle's surface are set aside. The rest are grouped into runs of neighbouring rays
    whose hits lie within ``settings.gap`` of each other (a run across the last and
    first ray is one). Each run of three or more hits is fitted with a circle; a run of
    six or more whose fit leaves an RMS residual over ``tolerance / 2`` is two surfaces
    side by side and is split at its farthest interior hit, both halves keeping that
    hit. A fit is kept if its radius is in (0.01, 3] m, it leaves the robot outside, and
    fewer than two of the scan's rays run on through it.

    Args:
        scan: the rays.
        known: the known circles (the prior's, then the landmarks).
        settings: the belief's settings (``tolerance``, ``gap``).

    Returns:
        ``(contradicted, fits)``: ``contradicted`` (landmarks,) bool, the landmarks at
        least two rays run on through; the fits in the order they were found.
    """
    position, dirs, ranges, max_range = scan.position, scan.dirs, scan.ranges, scan.max_range
    gap, tolerance = settings.gap, settings.tolerance
    known_centres, known_radii, landmarks = known.centres, known.radii, known.landmarks
    n_rays = len(ranges)
    px, py = position[0], position[1]
    hit = np.empty(n_rays, dtype=np.bool_)
    pts = np.empty((n_rays, 2))
    for i in range(n_rays):
        hit[i] = ranges[i] >= 0.0 and ranges[i] < max_range
        r = ranges[i] if hit[i] else 0.0
        pts[i, 0] = px + r * dirs[i, 0]
        pts[i, 1] = py + r * dirs[i, 1]
    keep = hit.copy()
    _explain(pts, keep, known_centres, known_radii, tolerance)
    n_known = len(known_radii)
    contradicted = np.zeros(landmarks, dtype=np.bool_)
    for j in range(landmarks):
        k = n_known - landmarks + j
        contradicted[j] = _passes_through(px, py, dirs, ranges, hit, known_centres[k, 0],
                                          known_centres[k, 1], known_radii[k], max_range,
                                          tolerance)
    # runs of neighbouring kept rays
    idx = np.flatnonzero(keep)
    m = len(idx)
    run_start = np.empty(m + 1, dtype=np.int64)
    runs = 0
    for a in range(m):
        if a == 0:
            run_start[runs] = 0
            runs += 1
            continue
        i, j = idx[a - 1], idx[a]
        dx, dy = pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1]
        if j - i > 1 or math.sqrt(dx * dx + dy * dy) > gap:
            run_start[runs] = a
            runs += 1
    run_start[runs] = m
    first_run = 0
    if runs > 1 and idx[0] == 0 and idx[m - 1] == n_rays - 1:
        dx, dy = pts[0, 0] - pts[n_rays - 1, 0], pts[0, 1] - pts[n_rays - 1, 1]
        if math.sqrt(dx * dx + dy * dy) <= gap:
            first_run = 1  # the first run continues the last one
    # the runs' hits, each run contiguous (a wrapped run: the last run, then the first)
    buf = np.empty((max(m, 1), 2))
    stack_lo = np.empty(2 * m + 2, dtype=np.int64)
    stack_n = np.empty(2 * m + 2, dtype=np.int64)
    top = 0
    w = 0
    if first_run == 1:
        stack_lo[top] = 0
        for a in range(run_start[runs - 1], m):
            buf[w] = pts[idx[a]]
            w += 1
        for a in range(0, run_start[1]):
            buf[w] = pts[idx[a]]
            w += 1
        stack_n[top] = w
        top += 1
    last = runs - 1 if first_run == 1 else runs
    for g in range(first_run, last):
        stack_lo[top] = w
        for a in range(run_start[g], run_start[g + 1]):
            buf[w] = pts[idx[a]]
            w += 1
        stack_n[top] = w - stack_lo[top]
        top += 1
    # fit the runs, last first, splitting two surfaces side by side
    f_c = np.empty((2 * m + 2, 2))
    f_r = np.empty(2 * m + 2)
    f_rms = np.empty(2 * m + 2)
    f_lo = np.empty(2 * m + 2, dtype=np.int64)
    f_n = np.empty(2 * m + 2, dtype=np.int64)
    fits = 0
    while top > 0:
        top -= 1
        lo, n = stack_lo[top], stack_n[top]
        if n < 3:
            continue
        cx, cy, radius = fit_circle_span(buf, lo, n)
        rms = circle_rms(buf, lo, n, cx, cy, radius)
        if rms > tolerance / 2 and n >= 6:
            best, k = -1.0, 2
            for i in range(2, n - 2):
                dx, dy = buf[lo + i, 0] - px, buf[lo + i, 1] - py
                d = math.sqrt(dx * dx + dy * dy)
                if d > best:
                    best, k = d, i
            stack_lo[top], stack_n[top] = lo, k + 1
            stack_lo[top + 1], stack_n[top + 1] = lo + k, n - k
            top += 2
            continue
        if not (math.isfinite(cx) and math.isfinite(cy) and _MIN_RADIUS < radius <= _MAX_RADIUS):
            continue
        dx, dy = cx - px, cy - py
        if math.sqrt(dx * dx + dy * dy) <= radius:
            continue  # the robot inside it
        if _passes_through(px, py, dirs, ranges, hit, cx, cy, radius, max_range, tolerance):
            continue
        f_c[fits, 0], f_c[fits, 1] = cx, cy
        f_r[fits], f_rms[fits], f_lo[fits], f_n[fits] = radius, rms, lo, n
        fits += 1
    return contradicted, Fits(f_c[:fits].copy(), f_r[:fits].copy(), f_rms[:fits].copy(),
                              f_lo[:fits].copy(), f_n[:fits].copy(), buf[:w].copy())
