"""Algorithms 1 and 2 compiled: PSO-MFB, MFB, Local Search and ODA's choice as numba kernels.

``hybrid.py``, ``bat.py``, ``local_search.py`` and ``objective.py`` are the readable
form of the method, equation by equation, and the one that records traces. This module
performs the same arithmetic, operation for operation and in the same order, in one
compiled call per waypoint choice, so that a choice costs a fraction of a millisecond
instead of thirty rounds of small NumPy calls. Its random numbers are the same stream:
every draw of Algorithm 1 is a uniform double, so one ``rng.random`` call of the right
length, cut in the order the reference draws, gives the very same values.

The only functions whose last bit may differ are ``atan2`` (eq. 3) and ``exp`` (eq. 18),
which NumPy evaluates with its own vectorised routines: both only ever enter comparisons
(which candidate is fitter, whether a draw exceeds a pulse rate), and the fitness a choice
reports is recomputed by ``objective.fitness``. Eq. 13's ``exp`` is evaluated by NumPy
before the kernel runs. ``tests/test_compiled.py`` checks the kernels against the
reference choice for choice.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from psomfb.geometry import segments_clear_kernel

TWO_PI = 2.0 * math.pi


@numba.njit(cache=True)
def _pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """NumPy's pairwise summation of ``a[lo:lo + n]`` (the order ``ndarray.mean`` adds in)."""
    if n < 8:
        res = a[lo]
        for i in range(1, n):
            res += a[lo + i]
        return res
    if n <= 128:
        r = np.empty(8)
        for j in range(8):
            r[j] = a[lo + j]
        i = 8
        while i + 8 <= n:
            for j in range(8):
                r[j] += a[lo + i + j]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return _pairwise_sum(a, lo, half) + _pairwise_sum(a, lo + half, n - half)


@numba.njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:
    """``np.minimum(np.maximum(v, lo), hi)`` for one value."""
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@numba.njit(cache=True)
def _entry(ux: float, uy: float, wx: float, wy: float, c4: float) -> float:
    """First-contact parameter of a segment with a circle, else inf (``Repairer._contact``)."""
    a = ux * ux + uy * uy + 1e-300
    b = 2.0 * (ux * wx + uy * wy)
    disc = b * b - a * c4
    s1 = (-b - math.sqrt(abs(disc))) / (2.0 * a)
    if disc >= 0.0 and b < 0.0 and s1 <= 1.0:
        return s1
    return math.inf


@numba.njit(cache=True)
def repair(px: float, py: float, cx: np.ndarray, cy: np.ndarray, radii: np.ndarray,
           safety: float, delta: float, max_repairs: int, bounds: np.ndarray,
           x: np.ndarray, y: np.ndarray, ok: np.ndarray) -> None:
    """Local Search (eq. 19-26) of candidates ``(x, y)`` in place, as ``Repairer.__call__``.

    Args:
        px: current point x.
        py: current point y.
        cx: (M,) inflated obstacles' centres x.
        cy: (M,) centres y.
        radii: (M,) inflated radii.
        safety: ds of eq. 20-21.
        delta: delta of eq. 25-26.
        max_repairs: passes before giving up.
        bounds: (4,) box the repaired points are clipped into.
        x: (N,) candidates' x, repaired in place.
        y: (N,) candidates' y, repaired in place.
        ok: (N,) set True where the repaired candidate is feasible.
    """
    n = x.size
    m = cx.size
    if m == 0:
        ok[:] = True
        return
    x0, y0, x1, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    r2 = radii * radii
    r_out = radii + safety
    wx = px - cx
    wy = py - cy
    c4 = 4.0 * (wx * wx + wy * wy - r2)
    ox = cy - py
    oy = px - cx
    gain = np.empty(n)
    gx = np.empty(n)
    gy = np.empty(n)
    first = np.empty(n, dtype=np.int64)
    blocked = np.empty(n, dtype=np.bool_)
    for _ in range(max_repairs):
        any_inside = False
        for i in range(n):  # eq. 19: the deepest obstacle each point is in
            best = -math.inf
            jb = 0
            dxj = 0.0
            dyj = 0.0
            d2j = 0.0
            for k in range(m):
                dx = x[i] - cx[k]
                dy = y[i] - cy[k]
                d2 = dx * dx + dy * dy
                if r2[k] - d2 > best:
                    best = r2[k] - d2
                    jb = k
                    dxj = dx
                    dyj = dy
                    d2j = d2
            gx[i] = dxj
            gy[i] = dyj
            if d2j < r2[jb]:
                any_inside = True
                d = math.sqrt(d2j)
                gain[i] = (r_out[jb] - d) / max(d, 1e-12)
            else:
                gain[i] = 0.0
        if any_inside:
            for i in range(n):
                x[i] += gain[i] * gx[i]  # eq. 20
                y[i] += gain[i] * gy[i]  # eq. 21
                x[i] = _clip(x[i], x0, x1)
                y[i] = _clip(y[i], y0, y1)
        any_blocked = False
        for i in range(n):  # eq. 22-24: the first obstacle each segment meets
            ux = x[i] - px
            uy = y[i] - py
            emin = math.inf
            jm = 0
            for k in range(m):
                e = _entry(ux, uy, wx[k], wy[k], c4[k])
                if e < emin:
                    emin = e
                    jm = k
            first[i] = jm
            blocked[i] = emin < math.inf
            any_blocked = any_blocked or blocked[i]
        if not any_blocked:
            ok[:] = True
            return
        for i in range(n):  # eq. 25-26: a step delta * D at right angles, away from it
            sx = x[i] - px
            sy = y[i] - py
            j = first[i]
            side = -delta if sx * ox[j] + sy * oy[j] > 0.0 else delta
            step = side if blocked[i] else 0.0
            x[i] -= step * sy
            y[i] += step * sx
            x[i] = _clip(x[i], x0, x1)
            y[i] = _clip(y[i], y0, y1)
    for i in range(n):
        bad = False
        ux = x[i] - px
        uy = y[i] - py
        for k in range(m):
            dx = x[i] - cx[k]
            dy = y[i] - cy[k]
            if dx * dx + dy * dy < r2[k] or _entry(ux, uy, wx[k], wy[k], c4[k]) < math.inf:
                bad = True
        ok[i] = not bad


@numba.njit(cache=True)
def _score(px: float, py: float, gx: float, gy: float, theta_goal: float, w1: float,
           w2: float, eps: float, x: np.ndarray, y: np.ndarray, ok: np.ndarray,
           fit: np.ndarray) -> None:
    """Eq. 1-6 for every candidate; 0 where it is infeasible (``bat._evaluate``)."""
    for i in range(x.size):
        dx = x[i] - gx
        dy = y[i] - gy
        f1 = math.sqrt(dx * dx + dy * dy)  # eq. 1
        turn = math.atan2(y[i] - py, x[i] - px) - theta_goal
        f2 = abs((turn + math.pi) % TWO_PI - math.pi)  # eq. 3
        fit[i] = 1.0 / (w1 * f1 + w2 * f2 + eps) if ok[i] else 0.0  # eq. 4-6


@numba.njit(cache=True)
def _evaluate(problem: tuple, settings: np.ndarray, max_repairs: int, cx: np.ndarray,
              cy: np.ndarray, x: np.ndarray, y: np.ndarray, ok: np.ndarray, fit: np.ndarray,
              seen: np.ndarray, n_seen: int) -> int:
    """Repair (eq. 19-26) and score (eq. 6) candidates in place; append the feasible ones.

    As ``bat._evaluate``; returns the rows of ``seen`` used after appending.
    """
    current, goal, theta_goal, _, radii, bounds = problem
    repair(current[0], current[1], cx, cy, radii, settings[3], settings[4], max_repairs,
           bounds, x, y, ok)
    _score(current[0], current[1], goal[0], goal[1], theta_goal, settings[0], settings[1],
           settings[2], x, y, ok, fit)
    for i in range(x.size):
        if fit[i] > 0.0:
            seen[n_seen, 0] = x[i]
            seen[n_seen, 1] = y[i]
            n_seen += 1
    return n_seen


@numba.njit(cache=True)
def mfb(problem: tuple, alpha: np.ndarray, gamma: np.ndarray, settings: np.ndarray,
        max_repairs: int, z0: np.ndarray, draws: np.ndarray, freq: np.ndarray,
        eps: np.ndarray, best_z: np.ndarray, best_fit: np.ndarray, seen: np.ndarray,
        n_seen: int) -> int:
    """``P`` MFB runs at once (eq. 13-18), as ``bat.run_mfb``.

    Args:
        problem: ``(current, goal, theta_goal, centres, radii, bounds)``.
        alpha: (P,) loudness decay per run.
        gamma: (P,) pulse-rate growth per run.
        settings: ``[w1, w2, eps, safety, delta, sigma, clamp, loudness0, pulse_rate0]``.
        max_repairs: LS passes.
        z0: (P, B, 2) starting points (bat 0 already on the way to the goal).
        draws: (T, 4, P, B) uniform draws of each iteration.
        freq: (T, P, B) eq. 13's frequencies of those draws.
        eps: (T, P, B, 2) eq. 16's walk draws in [-1, 1].
        best_z: (P, 2) out: each run's best point (NaN where none).
        best_fit: (P,) out: its fitness (0 where none).
        seen: (K, 2) buffer the feasible candidates are appended to.
        n_seen: rows of ``seen`` already used.

    Returns:
        The rows of ``seen`` used after the runs.
    """
    centres, bounds = problem[3], problem[5]
    sigma, clamp, loud0, pulse0 = settings[5], settings[6], settings[7], settings[8]
    cx = np.ascontiguousarray(centres[:, 0])
    cy = np.ascontiguousarray(centres[:, 1])
    n_runs, n_bats = z0.shape[0], z0.shape[1]
    n = n_runs * n_bats
    x = np.empty(n)
    y = np.empty(n)
    for p in range(n_runs):
        for b in range(n_bats):
            x[p * n_bats + b] = z0[p, b, 0]
            y[p * n_bats + b] = z0[p, b, 1]
    ok = np.empty(n, dtype=np.bool_)
    fit = np.empty(n)
    n_seen = _evaluate(problem, settings, max_repairs, cx, cy, x, y, ok, fit, seen, n_seen)
    for p in range(n_runs):
        k = p * n_bats
        for b in range(1, n_bats):
            if fit[p * n_bats + b] > fit[k]:
                k = p * n_bats + b
        best_z[p, 0] = x[k]
        best_z[p, 1] = y[k]
        best_fit[p] = fit[k]
    vx = np.zeros(n)
    vy = np.zeros(n)
    loud = np.full(n, loud0)
    pulse = np.zeros(n)
    xn = np.empty(n)
    yn = np.empty(n)
    fit_new = np.empty(n)
    for t in range(1, freq.shape[0] + 1):
        for p in range(n_runs):
            scale = sigma * (_pairwise_sum(loud, p * n_bats, n_bats) / n_bats)
            for b in range(n_bats):
                i = p * n_bats + b
                f = freq[t - 1, p, b]
                vx[i] = vx[i] + (x[i] - best_z[p, 0]) * f  # eq. 14
                vy[i] = vy[i] + (y[i] - best_z[p, 1]) * f
                if clamp > 0.0:
                    length = math.sqrt(vx[i] * vx[i] + vy[i] * vy[i])
                    s = min(1.0, clamp / max(length, 1e-300))
                    vx[i] = vx[i] * s
                    vy[i] = vy[i] * s
                if draws[t - 1, 1, p, b] > pulse[i]:  # eq. 16
                    xn[i] = best_z[p, 0] + scale * eps[t - 1, p, b, 0]
                    yn[i] = best_z[p, 1] + scale * eps[t - 1, p, b, 1]
                else:  # eq. 15
                    xn[i] = x[i] + vx[i]
                    yn[i] = y[i] + vy[i]
                xn[i] = _clip(xn[i], bounds[0], bounds[2])
                yn[i] = _clip(yn[i], bounds[1], bounds[3])
        n_seen = _evaluate(problem, settings, max_repairs, cx, cy, xn, yn, ok, fit_new, seen,
                           n_seen)
        for p in range(n_runs):
            k = p * n_bats
            for b in range(n_bats):
                i = p * n_bats + b
                if draws[t - 1, 2, p, b] < loud[i] and fit_new[i] > fit[i]:
                    x[i] = xn[i]
                    y[i] = yn[i]
                    fit[i] = fit_new[i]
                    loud[i] = alpha[p] * loud[i]  # eq. 17
                    pulse[i] = pulse0 * (1.0 - math.exp(-gamma[p] * t))  # eq. 18
                if fit_new[i] > fit_new[k]:
                    k = i
            if fit_new[k] > best_fit[p]:
                best_z[p, 0] = xn[k]
                best_z[p, 1] = yn[k]
                best_fit[p] = fit_new[k]
    for p in range(n_runs):
        if best_fit[p] <= 0.0:
            best_z[p, 0] = math.nan
            best_z[p, 1] = math.nan
    return n_seen


@numba.njit(cache=True)
def pso_mfb(problem: tuple, settings: np.ndarray, max_repairs: int, pso: np.ndarray,
            frozen: bool, x0: np.ndarray, z0: np.ndarray, draws: np.ndarray,
            freq: np.ndarray, eps: np.ndarray, r1: np.ndarray, r2: np.ndarray,
            seen: np.ndarray) -> tuple:
    """Algorithm 1: PSO (eq. 11-12) over the particles' MFB runs, as ``hybrid.pso_mfb``.

    Args:
        problem: ``(current, goal, theta_goal, centres, radii, bounds)``.
        settings: see :func:`mfb`.
        max_repairs: LS passes.
        pso: ``[c1, c2, alpha_lo, gamma_lo, alpha_hi, gamma_hi]``.
        frozen: skip eq. 11-12 (the ``freeze_pso`` ablation).
        x0: (N, 2) the particles' first (alpha, gamma).
        z0: (I, N, B, 2) each iteration's starting bats.
        draws: (I, T, 4, N, B) uniform draws.
        freq: (I, T, N, B) eq. 13's frequencies.
        eps: (I, T, N, B, 2) eq. 16's walk draws.
        r1: (I, N) eq. 11's cognitive draws.
        r2: (I, N) eq. 11's social draws.
        seen: (K, 2) buffer for the feasible candidates.

    Returns:
        ``(found, best_point, best_ag, rows of seen used)``.
    """
    c1, c2 = pso[0], pso[1]
    n = x0.shape[0]
    x = x0.copy()
    v = np.zeros_like(x)
    pbest = x.copy()
    pbest_fit = np.full(n, -math.inf)
    gbest = x[0].copy()
    gbest_fit = -math.inf
    found = False
    best_point = np.full(2, math.nan)
    best_ag = x[0].copy()
    best_z = np.empty((n, 2))
    best_fit = np.empty(n)
    n_seen = 0
    for it in range(z0.shape[0]):
        alpha = np.ascontiguousarray(x[:, 0])
        gamma = np.ascontiguousarray(x[:, 1])
        n_seen = mfb(problem, alpha, gamma, settings, max_repairs, z0[it], draws[it],
                     freq[it], eps[it], best_z, best_fit, seen, n_seen)  # lines 3-5
        for p in range(n):
            if best_fit[p] > pbest_fit[p]:
                pbest[p] = x[p]
                pbest_fit[p] = best_fit[p]
        k = 0
        for p in range(1, n):  # lines 6-7
            if best_fit[p] > best_fit[k]:
                k = p
        if best_fit[k] > gbest_fit:
            gbest = x[k].copy()  # line 8
            gbest_fit = best_fit[k]
            if gbest_fit > 0.0:
                found = True
                best_point[:] = best_z[k]
                best_ag = x[k].copy()
        if not frozen:
            for p in range(n):
                for d in range(2):
                    v[p, d] = (v[p, d] + c1 * r1[it, p] * (pbest[p, d] - x[p, d])
                               + c2 * r2[it, p] * (gbest[d] - x[p, d]))  # eq. 11
                    x[p, d] = _clip(x[p, d] + v[p, d], pso[2 + d], pso[4 + d])  # eq. 12
    return found, best_point, best_ag, n_seen


@numba.njit(cache=True)
def avoid(px: float, py: float, gx: float, gy: float, vg: np.ndarray, d_sh: float, q: float,
          units: np.ndarray, centers: np.ndarray, inflated: np.ndarray
          ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """Algorithm 2's choice among the free gaps, as ``oda.avoid`` computes it.

    Args:
        px: robot centre x.
        py: robot centre y.
        gx: goal x.
        gy: goal y.
        vg: (12,) bool gap vector.
        d_sh: distance to the nearest sensed obstacle (lines 1-5).
        q: Q = r_MR + r_Obs + SR.
        units: (12, 2) the gaps' unit directions.
        centers: (K, 2) the sensed obstacles (K = 0: the paper's point robot).
        inflated: (K,) their radii inflated by r_MR + margin.

    Returns:
        ``(step, free gaps (0-based), their positions, their distances to the goal,
        the chosen entry of the free gaps or -1, fallback)``; fallback is True when
        obstacles were given and no free gap's move clears them, none being free
        included (the caller then takes Algorithm 2's fallback).
    """
    step = 1.5 * d_sh if d_sh < q / 2.0 - 1e-9 else d_sh  # lines 10-14
    n = 0
    for g in range(len(vg)):
        if not vg[g]:
            n += 1
    free = np.empty(n, np.int64)
    positions = np.empty((n, 2))
    distances = np.empty(n)
    n = 0
    for g in range(len(vg)):
        if not vg[g]:
            free[n] = g
            positions[n, 0] = px + step * units[g, 0]  # lines 11/13
            positions[n, 1] = py + step * units[g, 1]
            dx, dy = positions[n, 0] - gx, positions[n, 1] - gy
            distances[n] = math.sqrt(dx * dx + dy * dy)  # line 16
            n += 1
    if len(centers) and n:
        start = np.empty((1, 2))
        start[0, 0], start[0, 1] = px, py
        usable = segments_clear_kernel(start, positions, centers, inflated)
    else:
        usable = np.ones(n, np.bool_)
    best, chosen = math.inf, -1
    for k in range(n):  # line 18: the nearest to the goal among the usable
        if usable[k] and (chosen < 0 or distances[k] < best):
            best, chosen = distances[k], k
    return step, free, positions, distances, chosen, len(centers) > 0 and chosen < 0


@numba.njit(cache=True)
def avoid_fallback(px: float, py: float, step: float, units: np.ndarray,
                   centers: np.ndarray, inflated: np.ndarray) -> int:
    """Algorithm 2's fallback as ``oda.avoid`` computes it: the clearest of the bearings.

    No free gap keeps the body clear: of the twelve moves ``step`` along the gap
    bearings, the one whose segment keeps the most clearance from the inflated circles
    (rounded to 1 nm) wins, ties to the one that ends farthest from them, then to the
    first. NumPy's arithmetic throughout: the move's end is ``p + step u``, its
    segment ``end - p``, ``np.round`` is ``rint(x * 1e9) / 1e9``.

    Args:
        px: robot centre x.
        py: robot centre y.
        step: the step length.
        units: (12, 2) the gaps' unit directions.
        centers: (K, 2) the sensed circles (K >= 1).
        inflated: (K,) their inflated radii.

    Returns:
        The chosen bearing's index (0-based).
    """
    best_k, best_gap, best_end = -1, 0.0, 0.0
    for g in range(len(units)):
        ex = px + step * units[g, 0]
        ey = py + step * units[g, 1]
        ux, uy = ex - px, ey - py
        uu = ux * ux + uy * uy
        gap = math.inf
        end = math.inf
        for j in range(len(inflated)):
            s = ((centers[j, 0] - px) * ux + (centers[j, 1] - py) * uy) / uu if uu > 0 else 0.0
            s = min(max(s, 0.0), 1.0)
            dx = centers[j, 0] - (px + s * ux)
            dy = centers[j, 1] - (py + s * uy)
            gap = min(gap, math.sqrt(dx * dx + dy * dy) - inflated[j])
            fx, fy = ex - centers[j, 0], ey - centers[j, 1]
            end = min(end, math.sqrt(fx * fx + fy * fy) - inflated[j])
        gap = np.rint(gap * 1e9) / 1e9
        if best_k < 0 or gap > best_gap or (gap == best_gap and end > best_end):
            best_k, best_gap, best_end = g, gap, end
    return best_k


# ----------------------------------------------------------------- Algorithm 3's tick
#
# The navigator's per-tick arithmetic on the believed map, as ``navigator.py`` wrote it
# in NumPy: a centre distance is ``row_norms``' sum ``dx * dx + dy * dy``, Q is summed
# ``r_MR + r_Obs + SR`` left to right, an inflated radius ``(r + margin) + by``.


@numba.njit(cache=True)
def reach(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
          robot_radius: float, sensing_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Each obstacle's centre distance from the robot and its Q (Algorithm 2, line 6).

    Args:
        px: robot centre x.
        py: robot centre y.
        centers: (M, 2) the map's centres.
        radii: (M,) their physical radii.
        robot_radius: r_MR.
        sensing_range: SR.

    Returns:
        ``(dist, q)``, both (M,): ``|c - p|`` and ``Q = r_MR + r_Obs + SR``.
    """
    m = len(radii)
    dist = np.empty(m)
    q = np.empty(m)
    for i in range(m):
        dx = centers[i, 0] - px
        dy = centers[i, 1] - py
        dist[i] = math.sqrt(dx * dx + dy * dy)
        q[i] = robot_radius + radii[i] + sensing_range
    return dist, q


@numba.njit(cache=True)
def mover_within(dist: np.ndarray, q: np.ndarray, moving: np.ndarray) -> bool:
    """Whether an obstacle believed to move lies within its Q.

    Args:
        dist: (M,) centre distances.
        q: (M,) each one's Q.
        moving: (M,) bool, believed to move.

    Returns:
        True if one does.
    """
    for i in range(len(dist)):
        if moving[i] and dist[i] <= q[i]:
            return True
    return False


@numba.njit(cache=True)
def oda_choice(px: float, py: float, gx: float, gy: float, occupied: np.ndarray,
               dist: np.ndarray, q: np.ndarray, centers: np.ndarray, radii: np.ndarray,
               robot_radius: float, sensing_range: float, margin: float, units: np.ndarray
               ) -> tuple[float, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray, int,
                          bool]:
    """Algorithm 2 on the map's obstacles within Q, as the navigator hands them to ``avoid``.

    The sensed obstacles are those within their Q (the nearest alone if none is); the
    nearest of them gives ``d_sh`` and ``r_Obs`` (lines 1-6); Vg is Vs with each
    sector's next (the gap vector); the sensed ones, inflated by ``r_MR + margin``, are
    the body check of :func:`avoid`.

    Args:
        px: robot centre x.
        py: robot centre y.
        gx: goal x.
        gy: goal y.
        occupied: (12,) bool Vs.
        dist: (M,) centre distances (M >= 1).
        q: (M,) each one's Q.
        centers: (M, 2) the map's centres.
        radii: (M,) their physical radii.
        robot_radius: r_MR.
        sensing_range: SR.
        margin: ODA's clearance margin (m).
        units: (12, 2) the gaps' unit directions.

    Returns:
        ``(Q of the nearest, vg, step, free gaps (0-based), their positions, their
        distances to the goal, chosen, fallback)`` as :func:`avoid` gives them, except
        that with ``fallback`` ``chosen`` is :func:`avoid_fallback`'s bearing (0-based).
    """
    m = len(dist)
    sensed = np.empty(m, np.bool_)
    k = 0
    for i in range(m):
        sensed[i] = dist[i] <= q[i]
        if sensed[i]:
            k += 1
    if k == 0:  # none within Q: the nearest stands for them
        low = dist[0]
        for i in range(1, m):
            low = min(low, dist[i])
        for i in range(m):
            sensed[i] = dist[i] == low
            if sensed[i]:
                k += 1
    nearest, best = 0, math.inf
    for i in range(m):
        if sensed[i] and dist[i] < best:
            nearest, best = i, dist[i]
    q_near = robot_radius + radii[nearest] + sensing_range
    n_sec = len(occupied)
    vg = np.empty(n_sec, np.bool_)
    for s in range(n_sec):
        vg[s] = occupied[s] or occupied[(s + 1) % n_sec]
    sensed_c = np.empty((k, 2))
    inflated = np.empty(k)
    j = 0
    for i in range(m):
        if sensed[i]:
            sensed_c[j, 0], sensed_c[j, 1] = centers[i, 0], centers[i, 1]
            inflated[j] = radii[i] + robot_radius + margin
            j += 1
    step, free, positions, distances, chosen, fallback = avoid(
        px, py, gx, gy, vg, dist[nearest], q_near, units, sensed_c, inflated)
    if fallback:
        chosen = avoid_fallback(px, py, step, units, sensed_c, inflated)
    return q_near, vg, step, free, positions, distances, chosen, fallback


@numba.njit(cache=True)
def planning_circles(px: float, py: float, centers: np.ndarray, radii: np.ndarray,
                     margins: np.ndarray, by: float, virtual: np.ndarray,
                     virtual_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The circles the planner avoids: the map inflated, the stall points, none around p.

    Each obstacle's radius plus its margin is inflated by ``by`` (r_MR + the planner's
    margin); the virtual circles follow; a circle the robot is in shrinks to just below
    its distance (1 um), so that moving away stays possible.

    Args:
        px: robot centre x.
        py: robot centre y.
        centers: (M, 2) the map's centres.
        radii: (M,) their physical radii.
        margins: (M,) their uncertainty margins.
        by: r_MR plus the planner's margin.
        virtual: (V, 2) the stall points.
        virtual_radius: their radius.

    Returns:
        ``(centres (M + V, 2), radii (M + V,))``.
    """
    m, v = len(radii), len(virtual)
    c = np.empty((m + v, 2))
    r = np.empty(m + v)
    for i in range(m):
        c[i, 0], c[i, 1] = centers[i, 0], centers[i, 1]
        r[i] = radii[i] + margins[i] + by
    for i in range(v):
        c[m + i, 0], c[m + i, 1] = virtual[i, 0], virtual[i, 1]
        r[m + i] = virtual_radius
    for i in range(m + v):
        dx = c[i, 0] - px
        dy = c[i, 1] - py
        d = math.sqrt(dx * dx + dy * dy)
        if d <= r[i]:
            r[i] = max(d - 1e-6, 0.0)
    return c, r


@numba.njit(cache=True)
def velocity_to(px: float, py: float, tx: float, ty: float, max_speed: float,
                control_period: float) -> tuple[float, float]:
    """The command toward a target: capped at ``max_speed``, not overshooting in a period.

    Args:
        px: robot centre x.
        py: robot centre y.
        tx: target x.
        ty: target y.
        max_speed: the cap (m/s).
        control_period: seconds until the next command.

    Returns:
        ``(vx, vy)`` (m/s); zero at the target.
    """
    dx, dy = tx - px, ty - py
    dist = math.hypot(dx, dy)  # NumPy's hypot: both are the C library's
    if dist <= 1e-12:
        return 0.0, 0.0
    speed = min(max_speed, dist / control_period)
    return dx / dist * speed, dy / dist * speed
