"""The pieces of tracking obstacles from rangefinder readings alone.

A circle fitted to the hits of a cluster of rays (algebraic least squares,
:func:`fit_circle_span`, or with its radius known, :func:`fit_centre`; both compiled with
numba, being on the belief map's per-tick path), and the table of tracks whose
velocities are the least-squares slopes of their centres over their last fixes, with
the compiled per-scan work on it (:func:`table_tick`, on a :class:`TrackTable`'s arrays).
:mod:`perception.scan` clusters a scan's hits and fits them; :mod:`perception.belief`
puts the pieces together. Nothing here reads the simulator's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from perception.records import BeliefSettings, Fits, Known, TrackMap, Tracks


@numba.njit(cache=True)
def fit_circle_span(points: np.ndarray, lo: int, n: int) -> tuple[float, float, float]:
    """Least-squares circle (Kasa) through ``points[lo:lo + n]``.

    The circle ``x^2 + y^2 + D x + E y + F = 0`` nearest the points in the least-squares
    sense of its implicit equation.

    Args:
        points: (K, 2) hit points.
        lo: the first point used.
        n: how many points, n >= 3.

    Returns:
        ``(centre x, centre y, radius)``; all inf if the points lie on a line.
    """
    # Centred, the normal equations of the least-squares problem decouple: the column
    # of ones is orthogonal to the centred coordinates, so F comes alone and (D, E)
    # from a 2x2 system, solved in closed form.
    mx, my = 0.0, 0.0
    for i in range(lo, lo + n):
        mx += points[i, 0]
        my += points[i, 1]
    mx, my = mx / n, my / n
    sxx = sxy = syy = sxb = syb = sb = 0.0
    for i in range(lo, lo + n):
        x, y = points[i, 0] - mx, points[i, 1] - my
        b = -(x * x + y * y)
        sxx += x * x
        sxy += x * y
        syy += y * y
        sxb += x * b
        syb += y * b
        sb += b
    det = sxx * syy - sxy * sxy
    if abs(det) <= 1e-18 * max(sxx * syy, 1e-300):
        return np.inf, np.inf, np.inf  # collinear: a line, not a circle
    d = (syy * sxb - sxy * syb) / det
    e = (sxx * syb - sxy * sxb) / det
    f = sb / n
    cx, cy = -d / 2.0, -e / 2.0
    return cx + mx, cy + my, math.sqrt(max(cx * cx + cy * cy - f, 0.0))


@numba.njit(cache=True)
def circle_rms(points: np.ndarray, lo: int, n: int, cx: float, cy: float,
               radius: float) -> float:
    """RMS distance (m) of ``points[lo:lo + n]`` to a circle.

    Args:
        points: (K, 2) points.
        lo: the first point used.
        n: how many points, n >= 1.
        cx: the circle's centre x.
        cy: the circle's centre y.
        radius: its radius.

    Returns:
        The RMS distance.
    """
    total = 0.0
    for i in range(lo, lo + n):
        dx, dy = points[i, 0] - cx, points[i, 1] - cy
        e = math.sqrt(dx * dx + dy * dy) - radius
        total += e * e
    return math.sqrt(total / n)


@numba.njit(cache=True)
def fit_centre(points: np.ndarray, radius: float, vx: float, vy: float,
               iterations: int) -> tuple[float, float]:
    """Least-squares centre of a circle of known radius through points seen from a viewpoint.

    With the radius known, a short noisy arc fixes the centre far better than a free fit
    (whose centre slides along the line of sight with the radius). Gauss-Newton on
    ``sum (|p_i - c| - radius)^2``, started ``radius`` beyond the points' centroid as
    seen from the viewpoint (the side the rays came from).

    Args:
        points: (K, 2), K >= 2, hits on the circle (C-contiguous float64).
        radius: the circle's radius (m).
        vx: the viewpoint's x (the robot, where the rays came from).
        vy: the viewpoint's y.
        iterations: Gauss-Newton steps.

    Returns:
        ``(cx, cy)``, the centre.
    """
    n = len(points)
    mx, my = 0.0, 0.0
    for i in range(n):
        mx += points[i, 0]
        my += points[i, 1]
    mx, my = mx / n, my / n
    lx, ly = mx - vx, my - vy
    look = max(math.hypot(lx, ly), 1e-9)
    cx, cy = mx + radius * lx / look, my + radius * ly / look
    for _ in range(iterations):
        a = b = d = g0 = g1 = 0.0
        for i in range(n):
            dx, dy = points[i, 0] - cx, points[i, 1] - cy
            dist = max(math.hypot(dx, dy), 1e-12)
            ux, uy = dx / dist, dy / dist  # -Jacobian of the residual dist - radius
            e = dist - radius
            a += ux * ux
            b += ux * uy
            d += uy * uy
            g0 += ux * e
            g1 += uy * e
        det = a * d - b * b
        if det <= 1e-12:
            break
        cx += (d * g0 - b * g1) / det
        cy += (a * g1 - b * g0) / det
    return cx, cy



# ----------------------------------------------------------------- the track table
#
# The kernels below are the per-tick work of :class:`perception.belief.BeliefMap` on
# the table's arrays (:class:`perception.records.Tracks`). Sums run oldest fix first,
# from 0.0, each term as written.


@numba.njit(cache=True)
def _ring_slope(ts: np.ndarray, xs: np.ndarray, ys: np.ndarray, s: int, lo: int, hi: int
                ) -> tuple[float, float]:
    """Least-squares slope of x(t) and y(t) over fixes ``lo:hi`` of slot ``s``."""
    memory = ts.shape[1]
    n = hi - lo
    tm = 0.0
    mx = 0.0
    my = 0.0
    for j in range(lo, hi):
        i = j % memory
        tm += ts[s, i]
        mx += xs[s, i]
        my += ys[s, i]
    tm, mx, my = tm / n, mx / n, my / n
    denom = 0.0
    sx = 0.0
    sy = 0.0
    for j in range(lo, hi):
        i = j % memory
        d = ts[s, i] - tm
        denom += d * d
        sx += d * (xs[s, i] - mx)
        sy += d * (ys[s, i] - my)
    if denom > 0.0:
        return sx / denom, sy / denom
    return 0.0, 0.0


@numba.njit(cache=True)
def ring_velocity(ts: np.ndarray, xs: np.ndarray, ys: np.ndarray, fixes: np.ndarray, s: int,
                  window: int) -> tuple[float, float]:
    """A track's least-squares velocity over its last ``window`` fixes (0 with fewer than 2).

    Called per track and per tick from the kernels below, it takes the four arrays it
    reads rather than the :class:`Tracks` record (whose ten arrays' reference counts
    would be taken and released at every call).

    Args:
        ts: (S, memory) fix times of the table.
        xs: (S, memory) fix centres x.
        ys: (S, memory) fix centres y.
        fixes: (S,) fix counts.
        s: the track's slot.
        window: how many of the last fixes (at most ``memory``).

    Returns:
        ``(vx, vy)`` (m/s).
    """
    n = fixes[s]
    if n < 2:
        return 0.0, 0.0
    return _ring_slope(ts, xs, ys, s, max(n - window, 0), n)


@numba.njit(cache=True)
def _ring_median(values: np.ndarray, fixes: np.ndarray, s: int, k: int) -> float:
    """The median of slot ``s``'s last ``k`` values (the mean of the middle two if even)."""
    memory = values.shape[1]
    n = fixes[s]
    v = np.empty(k)
    for j in range(k):
        v[j] = values[s, (n - k + j) % memory]
    v.sort()
    m = k // 2
    if k % 2:
        return v[m]
    return (v[m - 1] + v[m]) / 2.0


@numba.njit(cache=True)
def associate(t: float, viewpoint: np.ndarray, fits: Fits, settings: BeliefSettings,
              tracks: Tracks) -> None:
    """Add one scan's fits to the tracks as fixes (the table must have room for them).

    Each fit, in order, joins the track whose centre, predicted along its velocity
    (over ``settings.window`` fixes) to ``t``, is nearest within ``settings.reach``
    plus the track's motion since its last fix, and was not taken by an earlier fit of
    this scan; otherwise it starts a track in the first free slot. Through noise
    (``settings.noisy``) a track with three fixes or more is refitted with the median
    of its last ``window`` radii, seen from ``viewpoint``.

    Args:
        t: the scan's time (s).
        viewpoint: (2,) where the rays were cast from.
        fits: the scan's fits.
        settings: the belief's settings.
        tracks: the table's arrays (changed in place).
    """
    ts, xs, ys, rs, es = tracks.ts, tracks.xs, tracks.ys, tracks.rs, tracks.es
    fixes, moved, alive, order, size = (tracks.fixes, tracks.moved, tracks.alive,
                                        tracks.order, tracks.size)
    window = settings.window
    px, py = viewpoint[0], viewpoint[1]
    memory = ts.shape[1]
    m = size[0]
    ax = np.empty(m)
    ay = np.empty(m)
    allowance = np.empty(m)
    for i in range(m):  # each track's predicted centre now and how far it may have gone
        s = order[i]
        vx, vy = ring_velocity(ts, xs, ys, fixes, s, window)
        last = (fixes[s] - 1) % memory
        age = t - ts[s, last]
        ax[i] = xs[s, last] + vx * age
        ay[i] = ys[s, last] + vy * age
        allowance[i] = settings.reach + math.hypot(vx, vy) * age
    taken = np.zeros(m, np.bool_)
    for f in range(len(fits.radii)):
        cx, cy = fits.centres[f, 0], fits.centres[f, 1]
        best, best_d = -1, np.inf
        for i in range(m):
            if taken[i]:
                continue
            d = math.hypot(ax[i] - cx, ay[i] - cy)
            if d < allowance[i] and d < best_d:
                best, best_d = i, d
        if best < 0:
            s = 0
            while alive[s]:
                s += 1
            alive[s] = True
            fixes[s] = 0
            moved[s] = False
            order[size[0]] = s
            size[0] += 1
        else:
            taken[best] = True
            s = order[best]
        residual = fits.rms[f]
        lo, count = fits.first[f], fits.count[f]
        if settings.noisy and fixes[s] >= 3:
            known = _ring_median(rs, fixes, s, min(fixes[s], window))
            cx, cy = fit_centre(fits.points[lo:lo + count], known, px, py, 6)
            residual = circle_rms(fits.points, lo, count, cx, cy, known)
        j = fixes[s] % memory
        ts[s, j] = t
        xs[s, j] = cx
        ys[s, j] = cy
        rs[s, j] = fits.radii[f]
        es[s, j] = residual
        fixes[s] += 1


@numba.njit(cache=True)
def _still(t: float, settings: BeliefSettings, tracks: Tracks) -> np.ndarray:
    """Which tracks (by position in order) are seen now and still over ``settle_fixes``."""
    ts, fixes, order = tracks.ts, tracks.fixes, tracks.order
    settle_fixes = settings.settle_fixes
    memory = ts.shape[1]
    out = np.zeros(tracks.size[0], np.bool_)
    for i in range(tracks.size[0]):
        s = order[i]
        if fixes[s] >= settle_fixes and ts[s, (fixes[s] - 1) % memory] == t:
            vx, vy = ring_velocity(tracks.ts, tracks.xs, tracks.ys, fixes, s, settle_fixes)
            out[i] = math.hypot(vx, vy) <= settings.still_speed
    return out


@numba.njit(cache=True)
def keep(now: float, forget: float, drop: np.ndarray, tracks: Tracks) -> None:
    """Drop the tracks marked in ``drop`` and those unseen for more than ``forget`` s.

    Args:
        now: the time (s).
        forget: seconds.
        drop: (tracks,) bool, in track order.
        tracks: the table's arrays (changed in place; the survivors keep their order).
    """
    ts, fixes, order, alive, size = (tracks.ts, tracks.fixes, tracks.order, tracks.alive,
                                     tracks.size)
    memory = ts.shape[1]
    m = 0
    for i in range(size[0]):
        s = order[i]
        if drop[i] or not now - ts[s, (fixes[s] - 1) % memory] <= forget:
            alive[s] = False
        else:
            order[m] = s
            m += 1
    size[0] = m


@numba.njit(cache=True)
def _believed(now: float, settings: BeliefSettings, tracks: Tracks) -> TrackMap:
    """The live tracks extrapolated to ``now``, with the margins of their estimates.

    A track's centre is its last fix moved along its velocity (least squares over
    ``window`` fixes) for the time since; its radius the median of its last
    ``window`` radii; its margin twice its mean residual plus 1 cm, plus its
    velocity's uncertainty (that noise over the spread of its fix times; 0.5 m/s
    with fewer than three fixes) times the time since its last fix and 50 ms,
    at most 0.5 m. A track is a mover once a full window has shown it faster than
    ``moving_speed`` (and from then on), or while it has fewer than three fixes;
    through noise (``noisy``) only a track shown to move has a velocity.

    Returns the tracks' map arrays and fix counts, in track order.
    """
    ts, xs, ys, rs, es = tracks.ts, tracks.xs, tracks.ys, tracks.rs, tracks.es
    fixes, moved, order = tracks.fixes, tracks.moved, tracks.order
    window = settings.window
    memory = ts.shape[1]
    m = tracks.size[0]
    centres = np.empty((m, 2))
    radii = np.empty(m)
    moving = np.empty(m, np.bool_)
    velocities = np.empty((m, 2))
    margins = np.empty(m)
    counts = np.empty(m, np.int64)
    for i in range(m):
        s = order[i]
        n = fixes[s]
        vx, vy = ring_velocity(ts, xs, ys, fixes, s, window)
        last = (n - 1) % memory
        age = now - ts[s, last]
        k = min(n, window)
        total = 0.0
        for j in range(n - k, n):
            total += es[s, j % memory]
        noise = 2.0 * (total / k) + 0.01
        if n >= 3:
            mean = 0.0
            for j in range(n - k, n):
                mean += ts[s, j % memory]
            mean = mean / k
            spread = 0.0
            for j in range(n - k, n):
                d = ts[s, j % memory] - mean
                spread += d * d
            sv = noise / max(math.sqrt(spread), 1e-3)
        else:
            sv = 0.5  # velocity unknown: a generous allowance for its motion
        # A mover once a full window of fixes has shown it faster than moving_speed,
        # and from then on (see BeliefMap).
        if n >= window and math.hypot(vx, vy) > settings.moving_speed:
            moved[s] = True
        if settings.noisy and not moved[s]:
            vx, vy = 0.0, 0.0
        centres[i, 0] = xs[s, last] + vx * age
        centres[i, 1] = ys[s, last] + vy * age
        radii[i] = _ring_median(rs, fixes, s, k)
        moving[i] = n < 3 or moved[s] != 0
        velocities[i, 0] = vx
        velocities[i, 1] = vy
        margins[i] = min(noise + sv * (age + 0.05), 0.5)
        counts[i] = n
    return TrackMap(centres, radii, moving, velocities, margins, counts)


@numba.njit(cache=True)
def believed_map(now: float, settings: BeliefSettings, known: Known, tracks: Tracks
                 ) -> TrackMap:
    """The known circles (no velocity), then the live tracks extrapolated to ``now``.

    Args:
        now: the time of the map (s).
        settings: the belief's settings.
        known: the circles put first.
        tracks: the table's arrays (a track's ``moved`` flag is set here).

    Returns:
        The map; its ``fixes`` are the tracks' alone.
    """
    own = _believed(now, settings, tracks)
    k = len(known.radii)
    m = len(own.radii)
    centres = np.empty((k + m, 2))
    centres[:k] = known.centres
    centres[k:] = own.centres
    radii = np.empty(k + m)
    radii[:k] = known.radii
    radii[k:] = own.radii
    moving = np.empty(k + m, np.bool_)
    moving[:k] = known.moving
    moving[k:] = own.moving
    velocities = np.zeros((k + m, 2))
    velocities[k:] = own.velocities
    margins = np.empty(k + m)
    margins[:k] = known.margins
    margins[k:] = own.margins
    return TrackMap(centres, radii, moving, velocities, margins, own.fixes)


@numba.njit(cache=True)
def empty_map() -> TrackMap:
    """A believed map of no obstacle (what :func:`table_tick` gives while a track settles).

    Returns:
        The empty :class:`~perception.records.TrackMap`.
    """
    return TrackMap(np.empty((0, 2)), np.empty(0), np.empty(0, np.bool_), np.empty((0, 2)),
                    np.empty(0), np.empty(0, np.int64))


@numba.njit(cache=True)
def table_tick(t: float, now: float, viewpoint: np.ndarray, fits: Fits, known: Known,
               settings: BeliefSettings, tracks: Tracks) -> tuple[np.ndarray, bool, TrackMap]:
    """One scan's fits: associate, then (unless a track settles) forget and believe.

    The table must have room for the fits (:meth:`TrackTable.room`).

    Args:
        t: the scan's time (s).
        now: the time of the map (s).
        viewpoint: (2,) where the rays were cast from.
        fits: the scan's fits.
        known: the circles put first in the map.
        settings: the belief's settings.
        tracks: the table's arrays (changed in place).

    Returns:
        ``(still, settling, map)``: ``still`` in track order, ``settling`` whether any
        is; with a settling track the map is empty and nothing was dropped (the caller
        makes the landmarks, :func:`keep`s and calls :func:`believed_map`).
    """
    associate(t, viewpoint, fits, settings, tracks)
    still = _still(t, settings, tracks)
    if still.any():
        return still, True, empty_map()
    keep(now, settings.forget, still, tracks)
    return still, False, believed_map(now, settings, known, tracks)


@numba.njit(cache=True)
def tracks_of(floats: np.ndarray, ints: np.ndarray, size: np.ndarray) -> Tracks:
    """The track table's record over its two blocks (see :class:`TrackTable`).

    Args:
        floats: (5, S, memory) fix times, centres x, y, radii, residuals.
        ints: (4, S) fix counts, moved flags, alive flags, order.
        size: (1,) the number of live tracks.

    Returns:
        The record (views of the blocks).
    """
    return Tracks(floats[0], floats[1], floats[2], floats[3], floats[4], ints[0], ints[1],
                  ints[2], ints[3], size)


@dataclass(frozen=True)
class TrackView:
    """A copy of one track's remembered fixes, oldest first (for inspection and tests).

    Attributes:
        times: fix times (s).
        centres: (k, 2) fitted centres.
        radii: fitted radii (m).
        residuals: RMS distance of each fix's hits to its circle (m).
        fixes: fixes the track has had in all (the table keeps the last ``memory``).
        moved: it is believed to move.
    """

    times: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    residuals: np.ndarray
    fixes: int
    moved: bool


class TrackTable:
    """The tracks of a belief map: the arrays (:class:`Tracks`) the kernels work on."""

    def __init__(self, memory: int, slots: int = 16) -> None:
        """Create an empty table.

        Args:
            memory: fixes kept per track (the longest window anything looks back over).
            slots: tracks it holds before it grows.
        """
        self.memory = memory
        self._allocate(slots)

    def _allocate(self, slots: int) -> None:
        # Two blocks (fix times, centres x, y, radii, residuals; fix counts, moved and
        # alive flags, order), so that growing copies two arrays.
        self._f = np.zeros((5, slots, self.memory))
        self._n = np.zeros((4, slots), np.int64)
        size = np.zeros(1, np.int64)
        self.arrays = Tracks(*self._f, *self._n, size)
        #: The same arrays as the two blocks and the count, for the per-tick kernel
        #: (:func:`tracks_of` makes the record there): a call's plain arrays are typed
        #: by numba's dispatcher in C, a record's fields one by one in Python.
        self.blocks = (self._f, self._n, size)

    def clear(self) -> None:
        """Forget every track."""
        self.arrays.alive[:] = 0
        self.arrays.size[0] = 0

    def __len__(self) -> int:
        return int(self.arrays.size[0])

    def room(self, extra: int) -> None:
        """Grow so that ``extra`` new tracks fit (copying the live rows).

        Args:
            extra: tracks to make room for.
        """
        slots = self._n.shape[1]
        if self.arrays.size[0] + extra <= slots:
            return
        size = len(self)
        f, n = self._f, self._n
        self._allocate(max(2 * slots, size + extra))
        self._f[:, :slots] = f
        self._n[:, :slots] = n
        self.arrays.size[0] = size

    def centres(self, index: int, k: int) -> np.ndarray:
        """A track's last ``k`` centres, oldest first.

        Args:
            index: the track's position in track order.
            k: how many (at most ``memory`` and its fix count).

        Returns:
            (k, 2).
        """
        a = self.arrays
        s = a.order[index]
        cols = np.arange(a.fixes[s] - k, a.fixes[s]) % self.memory
        return np.stack([a.xs[s, cols], a.ys[s, cols]], axis=1)

    def median_radius(self, index: int, k: int) -> float:
        """The median of a track's last ``k`` fitted radii (the mean of the middle two if even).

        Args:
            index: the track's position in track order.
            k: how many (at most ``memory`` and its fix count).

        Returns:
            The median (m).
        """
        a = self.arrays
        return float(_ring_median(a.rs, a.fixes, int(a.order[index]), int(k)))

    def keep(self, now: float, forget: float, drop: np.ndarray | None = None) -> None:
        """Drop the tracks in ``drop`` (in track order) and those unseen over ``forget`` s.

        Args:
            now: the time (s).
            forget: seconds.
            drop: (tracks,) bool, or None.
        """
        if drop is None:
            drop = np.zeros(len(self), np.bool_)
        keep(float(now), float(forget), drop, self.arrays)

    def views(self) -> list[TrackView]:
        """Copies of the live tracks' remembered fixes, in track order.

        Returns:
            One :class:`TrackView` per track.
        """
        a = self.arrays
        out = []
        for index in range(len(self)):
            s = a.order[index]
            k = int(min(a.fixes[s], self.memory))
            cols = np.arange(a.fixes[s] - k, a.fixes[s]) % self.memory
            out.append(TrackView(a.ts[s, cols].copy(), self.centres(index, k),
                                 a.rs[s, cols].copy(), a.es[s, cols].copy(),
                                 int(a.fixes[s]), bool(a.moved[s])))
        return out
