"""The pieces of tracking obstacles from rangefinder readings alone.

A circle fitted to the hits of a cluster of rays (algebraic least squares,
:func:`fit_circle`, or with its radius known, :func:`fit_centre`; both compiled with
numba, being on the belief map's per-tick path), and the table of tracks whose
velocities are the least-squares slopes of their centres over their last fixes, with
the compiled per-scan work on it (:class:`TrackTable`).
:mod:`perception.scan` clusters a scan's hits and fits them; :mod:`perception.belief`
puts the pieces together. Nothing here reads the simulator's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


@numba.njit(cache=True)
def fit_circle_span(points: np.ndarray, lo: int, n: int) -> tuple[float, float, float]:
    """Least-squares circle (Kasa) through ``points[lo:lo + n]``; see :func:`fit_circle`.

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


def fit_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through points (Kasa): ``x^2 + y^2 + D x + E y + F = 0``.

    Args:
        points: (K, 2), K >= 3.

    Returns:
        ``(centre, radius)``; centre and radius inf if the points lie on a line.
    """
    pts = np.ascontiguousarray(points, dtype=float)
    cx, cy, radius = fit_circle_span(pts, 0, len(pts))
    return np.array([cx, cy]), radius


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
# Every track's last ``memory`` fixes, in rows of ring buffers (fix j of a track is in
# column j % memory), and its fix count. Tracks are kept in ``order`` (slots of the
# table, oldest track first); a dropped track's slot is free for the next new one.
# The kernels below are the per-tick work of :class:`perception.belief.BeliefMap` on
# these arrays. Sums run oldest fix first, from 0.0, each term as written: the
# arithmetic of the plain-float code they replaced.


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
def _associate(t: float, px: float, py: float, centres: np.ndarray, radii: np.ndarray,
               rms: np.ndarray, first: np.ndarray, count: np.ndarray, points: np.ndarray,
               noisy: bool, window: int, reach: float, order: np.ndarray, size: np.ndarray,
               alive: np.ndarray, ts: np.ndarray, xs: np.ndarray, ys: np.ndarray,
               rs: np.ndarray, es: np.ndarray, fixes: np.ndarray, moved: np.ndarray) -> None:
    """Each fit joins the nearest untaken track predicted within reach, else a new track."""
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
        allowance[i] = reach + math.hypot(vx, vy) * age
    taken = np.zeros(m, np.bool_)
    for f in range(len(radii)):
        cx, cy = centres[f, 0], centres[f, 1]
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
        residual = rms[f]
        if noisy and fixes[s] >= 3:
            known = _ring_median(rs, fixes, s, min(fixes[s], window))
            cx, cy = fit_centre(points[first[f]:first[f] + count[f]], known, px, py, 6)
            residual = circle_rms(points, first[f], count[f], cx, cy, known)
        j = fixes[s] % memory
        ts[s, j] = t
        xs[s, j] = cx
        ys[s, j] = cy
        rs[s, j] = radii[f]
        es[s, j] = residual
        fixes[s] += 1


@numba.njit(cache=True)
def _still(t: float, settle_fixes: int, still_speed: float, order: np.ndarray,
           size: np.ndarray, ts: np.ndarray, xs: np.ndarray, ys: np.ndarray,
           fixes: np.ndarray) -> np.ndarray:
    """Which tracks (by position in ``order``) are seen now and still over ``settle_fixes``."""
    memory = ts.shape[1]
    out = np.zeros(size[0], np.bool_)
    for i in range(size[0]):
        s = order[i]
        if fixes[s] >= settle_fixes and ts[s, (fixes[s] - 1) % memory] == t:
            vx, vy = ring_velocity(ts, xs, ys, fixes, s, settle_fixes)
            out[i] = math.hypot(vx, vy) <= still_speed
    return out


@numba.njit(cache=True)
def _keep(now: float, forget: float, drop: np.ndarray, order: np.ndarray, size: np.ndarray,
          alive: np.ndarray, ts: np.ndarray, fixes: np.ndarray) -> None:
    """Drop the tracks marked in ``drop`` and those unseen for more than ``forget`` s."""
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
def _believed(now: float, window: int, moving_speed: float, noisy: bool, order: np.ndarray,
              size: np.ndarray, ts: np.ndarray, xs: np.ndarray, ys: np.ndarray,
              rs: np.ndarray, es: np.ndarray, fixes: np.ndarray, moved: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                         np.ndarray]:
    """The live tracks extrapolated to ``now``, with the margins of their estimates.

    A track's centre is its last fix moved along its velocity (least squares over
    ``window`` fixes) for the time since; its radius the median of its last
    ``window`` radii; its margin twice its mean residual plus 1 cm, plus its
    velocity's uncertainty (that noise over the spread of its fix times; 0.5 m/s
    with fewer than three fixes) times the time since its last fix and 50 ms,
    at most 0.5 m. A track is a mover once a full window has shown it faster than
    ``moving_speed`` (and from then on), or while it has fewer than three fixes;
    through noise (``noisy``) only a track shown to move has a velocity.

    Returns ``(centres (M, 2), radii, moving, velocities (M, 2), margins, fixes)`` in
    track order.
    """
    memory = ts.shape[1]
    m = size[0]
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
        if n >= window and math.hypot(vx, vy) > moving_speed:
            moved[s] = True
        if noisy and not moved[s]:
            vx, vy = 0.0, 0.0
        centres[i, 0] = xs[s, last] + vx * age
        centres[i, 1] = ys[s, last] + vy * age
        radii[i] = _ring_median(rs, fixes, s, k)
        moving[i] = n < 3 or moved[s] != 0
        velocities[i, 0] = vx
        velocities[i, 1] = vy
        margins[i] = min(noise + sv * (age + 0.05), 0.5)
        counts[i] = n
    return centres, radii, moving, velocities, margins, counts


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
    """The tracks of a belief map, as arrays the compiled per-tick kernels work on."""

    def __init__(self, memory: int, slots: int = 16) -> None:
        """Create an empty table.

        Args:
            memory: fixes kept per track (the longest window anything looks back over).
            slots: tracks it holds before it grows.
        """
        self.memory = memory
        self._allocate(slots)

    def _allocate(self, slots: int) -> None:
        # Two blocks, so that the per-scan kernel takes two arrays, not nine: fix times,
        # centres x, y, radii and residuals; fix counts, moved and alive flags, order.
        self.f = np.zeros((5, slots, self.memory))
        self.n = np.zeros((4, slots), np.int64)
        self.ts, self.xs, self.ys, self.rs, self.es = self.f
        self.fixes, self.moved, self.alive, self.order = self.n
        self.size = np.zeros(1, np.int64)

    def clear(self) -> None:
        """Forget every track."""
        self.alive[:] = 0
        self.size[0] = 0

    def __len__(self) -> int:
        return int(self.size[0])

    def _room(self, extra: int) -> None:
        """Grow so that ``extra`` new tracks fit (copying the live rows)."""
        slots = len(self.alive)
        if self.size[0] + extra <= slots:
            return
        grown = max(2 * slots, int(self.size[0]) + extra)
        f, n, size = self.f, self.n, int(self.size[0])
        self._allocate(grown)
        self.f[:, :slots] = f
        self.n[:, :slots] = n
        self.size[0] = size

    def associate(self, t: float, viewpoint: np.ndarray, centres: np.ndarray,
                  radii: np.ndarray, rms: np.ndarray, first: np.ndarray, count: np.ndarray,
                  points: np.ndarray, window: int, reach: float, noisy: bool) -> None:
        """Add one scan's fits as fixes (see :class:`perception.belief.BeliefMap`).

        Each fit, in order, joins the track whose centre, predicted along its velocity
        (over ``window`` fixes) to ``t``, is nearest within ``reach`` plus the track's
        motion since its last fix, and was not taken by an earlier fit of this scan;
        otherwise it starts a track. Through noise (``noisy``) a track with three fixes
        or more is refitted with the median of its last ``window`` radii.

        Args:
            t: the scan's time (s).
            viewpoint: (2,) where the rays were cast from.
            centres: (F, 2) fitted centres.
            radii: (F,) fitted radii.
            rms: (F,) fit residuals.
            first: (F,) each fit's first hit point in ``points``.
            count: (F,) its number of hit points.
            points: (P, 2) hit points.
            window: fixes of a velocity.
            reach: the association distance (m).
            noisy: the ranging is noisy.
        """
        self._room(len(radii))
        _associate(t, float(viewpoint[0]), float(viewpoint[1]), centres, radii, rms, first,
                   count, points, noisy, window, reach, self.order, self.size, self.alive,
                   self.ts, self.xs, self.ys, self.rs, self.es, self.fixes, self.moved)

    def tick(self, t: float, now: float, viewpoint: np.ndarray, fits: tuple,
             window: int, reach: float, noisy: bool, settle_fixes: int, still_speed: float,
             forget: float, moving_speed: float, known: tuple) -> tuple:
        """One scan in one call: :meth:`associate`, :meth:`still`, :meth:`keep` and the map.

        Args:
            t: the scan's time (s).
            now: the time of the map (s).
            viewpoint: (2,) where the rays were cast from.
            fits: ``(centres, radii, rms, first, count, points)`` as for :meth:`associate`.
            window: fixes of a velocity.
            reach: the association distance (m).
            noisy: the ranging is noisy.
            settle_fixes: fixes of the stillness test.
            still_speed: m/s.
            forget: seconds unseen before a track is dropped.
            moving_speed: m/s.
            known: ``(centres, radii, moving, margins)`` of the obstacles put first.

        Returns:
            ``(still, settling, centres, radii, moving, velocities, margins, fixes)``:
            ``still`` in track order, ``settling`` whether any is; if one is, the rest
            is empty and nothing was dropped (the caller makes the landmarks,
            :meth:`keep`s and calls :meth:`after`); else the known obstacles then the
            tracks as ``_believed`` gives them, and the tracks' fix counts.
        """
        self._room(len(fits[1]))
        return table_tick(t, now, float(viewpoint[0]), float(viewpoint[1]), *fits, noisy,
                          window, reach, settle_fixes, still_speed, forget, moving_speed,
                          *known, self.f, self.n, self.size)

    def after(self, now: float, window: int, moving_speed: float, noisy: bool,
              known: tuple) -> tuple:
        """The known obstacles, then the tracks extrapolated to ``now`` (``_believed``).

        Args:
            now: the time (s).
            window: fixes of a velocity.
            moving_speed: m/s.
            noisy: the ranging is noisy.
            known: ``(centres, radii, moving, margins)`` of the obstacles put first.

        Returns:
            ``(centres, radii, moving, velocities, margins, fixes)``.
        """
        f, n = self.f, self.n
        return _after(now, window, moving_speed, noisy, *known, n[3], self.size, f[0], f[1],
                      f[2], f[3], f[4], n[0], n[1])

    def centres(self, index: int, k: int) -> np.ndarray:
        """A track's last ``k`` centres, oldest first.

        Args:
            index: the track's position in track order.
            k: how many (at most ``memory`` and its fix count).

        Returns:
            (k, 2).
        """
        s = self.order[index]
        cols = np.arange(self.fixes[s] - k, self.fixes[s]) % self.memory
        return np.stack([self.xs[s, cols], self.ys[s, cols]], axis=1)

    def radii(self, index: int, k: int) -> list[float]:
        """A track's last ``k`` fitted radii, oldest first.

        Args:
            index: the track's position in track order.
            k: how many.

        Returns:
            The radii.
        """
        s = self.order[index]
        return self.rs[s, np.arange(self.fixes[s] - k, self.fixes[s]) % self.memory].tolist()

    def keep(self, now: float, forget: float, drop: np.ndarray | None = None) -> None:
        """Drop the tracks in ``drop`` (in track order) and those unseen over ``forget`` s.

        Args:
            now: the time (s).
            forget: seconds.
            drop: (tracks,) bool, or None.
        """
        if drop is None:
            drop = np.zeros(len(self), np.bool_)
        _keep(now, forget, drop, self.order, self.size, self.alive, self.ts, self.fixes)

    def velocity(self, index: int, window: int) -> tuple[float, float]:
        """A track's least-squares velocity over its last ``window`` fixes.

        Args:
            index: the track's position in track order.
            window: how many fixes (at most ``memory``).

        Returns:
            ``(vx, vy)`` (m/s); 0 with fewer than two fixes.
        """
        return ring_velocity(self.ts, self.xs, self.ys, self.fixes, int(self.order[index]),
                             window)

    def views(self) -> list[TrackView]:
        """Copies of the live tracks' remembered fixes, in track order.

        Returns:
            One :class:`TrackView` per track.
        """
        out = []
        for index in range(len(self)):
            s = self.order[index]
            k = int(min(self.fixes[s], self.memory))
            cols = np.arange(self.fixes[s] - k, self.fixes[s]) % self.memory
            out.append(TrackView(self.ts[s, cols].copy(), self.centres(index, k),
                                 self.rs[s, cols].copy(), self.es[s, cols].copy(),
                                 int(self.fixes[s]), bool(self.moved[s])))
        return out


@numba.njit(cache=True)
def empty_map() -> tuple:
    """A believed map of no obstacle, as ``table_tick`` returns one (its six arrays)."""
    return (np.empty((0, 2)), np.empty(0), np.empty(0, np.bool_), np.empty((0, 2)),
            np.empty(0), np.empty(0, np.int64))


@numba.njit(cache=True)
def table_tick(t: float, now: float, px: float, py: float, centres: np.ndarray,
               radii: np.ndarray, rms: np.ndarray, first: np.ndarray, count: np.ndarray,
               points: np.ndarray, noisy: bool, window: int, reach: float, settle_fixes: int,
               still_speed: float, forget: float, moving_speed: float, known_c: np.ndarray,
               known_r: np.ndarray, known_moving: np.ndarray, known_margins: np.ndarray,
               f: np.ndarray, n: np.ndarray, size: np.ndarray) -> tuple:
    """One scan: associate, then (unless a track settles) forget and believe, after the known.

    :meth:`TrackTable.tick` compiled, callable from other kernels; the table must have
    room for the fits (:meth:`TrackTable.tick` makes it).

    Args:
        t: the scan's time (s).
        now: the time of the map (s).
        px: the viewpoint's x (where the rays were cast from).
        py: its y.
        centres: (F, 2) fitted centres.
        radii: (F,) fitted radii.
        rms: (F,) fit residuals.
        first: (F,) each fit's first hit point in ``points``.
        count: (F,) its number of hit points.
        points: (P, 2) hit points.
        noisy: the ranging is noisy.
        window: fixes of a velocity.
        reach: the association distance (m).
        settle_fixes: fixes of the stillness test.
        still_speed: m/s.
        forget: seconds unseen before a track is dropped.
        moving_speed: m/s.
        known_c: (K, 2) the known obstacles' centres, put first in the map.
        known_r: (K,) their radii.
        known_moving: (K,) their moving flags.
        known_margins: (K,) their margins.
        f: the table's float block (see :class:`TrackTable`).
        n: its integer block.
        size: its track count, (1,).

    Returns:
        ``(still, settling, centres, radii, moving, velocities, margins, fixes)``; with
        a settling track the map arrays are empty and the caller finishes the tick (it
        makes the landmarks).
    """
    ts, xs, ys, rs, es = f[0], f[1], f[2], f[3], f[4]
    fixes, moved, alive, order = n[0], n[1], n[2], n[3]
    _associate(t, px, py, centres, radii, rms, first, count, points, noisy, window, reach,
               order, size, alive, ts, xs, ys, rs, es, fixes, moved)
    still = _still(t, settle_fixes, still_speed, order, size, ts, xs, ys, fixes)
    if still.any():
        return (still, True) + empty_map()
    _keep(now, forget, still, order, size, alive, ts, fixes)
    return (still, False) + _after(now, window, moving_speed, noisy, known_c, known_r,
                             known_moving, known_margins, order, size, ts, xs, ys, rs, es,
                             fixes, moved)


@numba.njit(cache=True)
def _after(now: float, window: int, moving_speed: float, noisy: bool, known_c: np.ndarray,
           known_r: np.ndarray, known_moving: np.ndarray, known_margins: np.ndarray,
           order: np.ndarray, size: np.ndarray, ts: np.ndarray, xs: np.ndarray,
           ys: np.ndarray, rs: np.ndarray, es: np.ndarray, fixes: np.ndarray,
           moved: np.ndarray) -> tuple:
    """The known obstacles (no velocity), then the believed tracks, as one map's arrays."""
    c, r, mv, v, mg, counts = _believed(now, window, moving_speed, noisy, order, size, ts, xs,
                                        ys, rs, es, fixes, moved)
    k = len(known_r)
    m = len(r)
    centres = np.empty((k + m, 2))
    centres[:k] = known_c
    centres[k:] = c
    radii = np.empty(k + m)
    radii[:k] = known_r
    radii[k:] = r
    moving = np.empty(k + m, np.bool_)
    moving[:k] = known_moving
    moving[k:] = mv
    velocities = np.zeros((k + m, 2))
    velocities[k:] = v
    margins = np.empty(k + m)
    margins[:k] = known_margins
    margins[k:] = mg
    return centres, radii, moving, velocities, margins, counts
