"""Modified Frequency Bat (MFB) algorithm, eq. 13-18, over several runs at once.

A bat's position z is a candidate next point (x, y). One call runs ``P`` independent
MFB searches, one per PSO particle, each with its own (alpha, gamma).

Random draws. Every draw of MFB and of Algorithm 1 is a uniform double of the one
generator passed in, drawn for a whole waypoint choice by one ``rng.random`` call and
cut, in this order, into named parts (:func:`mfb_draws`; ``hybrid.algorithm_1``):

- MFB: ``P B 2`` for the bats' starting points (``lo + (hi - lo) u``), then for each
  iteration ``4 P B`` draws (eq. 13's r, the pulse-rate test of eq. 16, the loudness
  test of acceptance, and one not used, kept so that the stream stays the same) and
  ``2 P B`` for eq. 16's epsilon (``2 u - 1``);
- PSO-MFB: ``N 2`` for the particles' first (alpha, gamma), then for each iteration one
  MFB's draws followed by ``N`` r1 and ``N`` r2 (eq. 11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import Circles, clip, row_norms
from psomfb.local_search import LocalSearch, Obstacles, repair_points
from psomfb.objective import Weights, candidate_fitness, goal_bearing
from psomfb.params import PlannerParams


@dataclass(frozen=True)
class PlanningProblem:
    """Where the next waypoint is sought.

    Attributes:
        current: (2,) current point wp(t).
        goal: (2,) goal point GP.
        obstacles: obstacles inflated by the robot radius and margin (those that
            can matter in ``bounds``).
        bounds: (4,) ``[xmin, ymin, xmax, ymax]`` the bats fly in; Local Search keeps
            repaired points inside it too.
    """

    @staticmethod
    def around(current: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
               arena: np.ndarray, search_radius: float) -> PlanningProblem:
        """The problem of choosing a next point within ``search_radius`` of ``current``.

        Args:
            current: (2,) current point.
            goal: (2,) goal point.
            obstacles: inflated obstacles.
            arena: (4,) arena bounds.
            search_radius: half-width of the search window.

        Returns:
            The problem, its bounds the window clipped to the arena.
        """
        # A robot outside the arena (pushed out, or started there) keeps a window
        # around itself: the arena is widened to hold it, never inverted.
        lo = np.maximum(current - search_radius, np.minimum(arena[:2], current))
        hi = np.minimum(current + search_radius, np.maximum(arena[2:], current))
        # Candidates and their segments from ``current`` stay in the window, which
        # holds ``current``: circles that miss the window cannot matter.
        near = np.minimum(np.maximum(obstacles.centers, lo), hi)  # np.clip, without its wrapper
        gap = row_norms(obstacles.centers - near)
        keep = gap < obstacles.radii
        relevant = Obstacles(obstacles.centers[keep], obstacles.radii[keep])
        return PlanningProblem(current, goal, relevant, np.concatenate([lo, hi]))

    current: np.ndarray
    goal: np.ndarray
    obstacles: Obstacles
    bounds: np.ndarray


class Problem(NamedTuple):
    """A :class:`PlanningProblem` as the compiled functions take it (contiguous float64).

    Attributes:
        current: (2,) current point wp(t).
        goal: (2,) goal point.
        obstacles: the inflated obstacles.
        bounds: (4,) ``[xmin, ymin, xmax, ymax]``.
    """

    current: np.ndarray
    goal: np.ndarray
    obstacles: Circles
    bounds: np.ndarray


def kernel_problem(problem: PlanningProblem) -> Problem:
    """The :class:`Problem` record of a planning problem.

    Args:
        problem: where the next waypoint is sought.

    Returns:
        The record.
    """
    return Problem(np.ascontiguousarray(problem.current, dtype=float).reshape(2),
                   np.ascontiguousarray(problem.goal, dtype=float).reshape(2),
                   problem.obstacles.circles(),
                   np.ascontiguousarray(problem.bounds, dtype=float).reshape(4))


class MfbSettings(NamedTuple):
    """The parameters of one MFB search (eq. 13-18), its objective and its Local Search.

    Attributes:
        bats: bats per run, B.
        iterations: iterations per run, T.
        f_min: eq. 13's lowest frequency.
        f_max: eq. 13's highest frequency.
        rho: rho of ``beta = t exp(-rho r)`` (eq. 13).
        sigma: eq. 16's walk scale.
        clamp: largest length of eq. 14's velocity (m; 0: none, the paper's rule).
        loudness0: A_i(0).
        pulse_rate0: r_i(0).
        weights: eq. 4-6's weights.
        ls: eq. 19-26's settings.
    """

    bats: int
    iterations: int
    f_min: float
    f_max: float
    rho: float
    sigma: float
    clamp: float
    loudness0: float
    pulse_rate0: float
    weights: Weights
    ls: LocalSearch


def mfb_settings(params: PlannerParams) -> MfbSettings:
    """The :class:`MfbSettings` of the planner parameters.

    Args:
        params: planner parameters.

    Returns:
        The settings.
    """
    return MfbSettings(
        int(params.bats), int(params.mfb_iterations), float(params.f_min),
        float(params.f_max), float(params.rho), float(params.sigma),
        float(params.velocity_clamp * params.search_radius), float(params.loudness0),
        float(params.pulse_rate0),
        Weights(float(params.w1), float(params.w2), float(params.eps)),
        LocalSearch(float(params.safety_distance), float(params.delta),
                    int(params.max_repairs)))


class MfbDraws(NamedTuple):
    """The uniform draws of one MFB call, by role (see the module's docstring).

    Attributes:
        start: (P, B, 2) of the bats' starting points.
        freq: (T, P, B) eq. 13's r.
        walk: (T, P, B) compared with the pulse rate (eq. 16).
        accept: (T, P, B) compared with the loudness (acceptance).
        eps: (T, P, B, 2) eq. 16's epsilon, in [-1, 1).
    """

    start: np.ndarray
    freq: np.ndarray
    walk: np.ndarray
    accept: np.ndarray
    eps: np.ndarray


@numba.njit(cache=True)
def mfb_draw_count(n_runs: int, settings: MfbSettings) -> int:
    """How many uniform doubles one MFB call of ``n_runs`` runs uses.

    Args:
        n_runs: parallel runs P.
        settings: bats B and iterations T.

    Returns:
        ``2 P B`` for the start, then ``6 P B`` per iteration.
    """
    pb = n_runs * settings.bats
    return 2 * pb + settings.iterations * 6 * pb


@numba.njit(cache=True)
def mfb_draws(u: np.ndarray, n_runs: int, settings: MfbSettings) -> MfbDraws:
    """Cut :func:`mfb_draw_count` uniforms into an MFB call's draws.

    Args:
        u: uniforms in [0, 1), at least :func:`mfb_draw_count` of them.
        n_runs: parallel runs P.
        settings: bats B and iterations T.

    Returns:
        The draws, by role.
    """
    n_bats, n_t = settings.bats, settings.iterations
    pb = n_runs * n_bats
    start = np.ascontiguousarray(u[:2 * pb]).reshape(n_runs, n_bats, 2)
    per_t = np.ascontiguousarray(u[2 * pb:2 * pb + n_t * 6 * pb]).reshape(n_t, 6 * pb)
    freq = np.ascontiguousarray(per_t[:, :pb]).reshape(n_t, n_runs, n_bats)
    walk = np.ascontiguousarray(per_t[:, pb:2 * pb]).reshape(n_t, n_runs, n_bats)
    accept = np.ascontiguousarray(per_t[:, 2 * pb:3 * pb]).reshape(n_t, n_runs, n_bats)
    # per_t[:, 3 pb:4 pb] is drawn and not used
    eps = -1.0 + 2.0 * np.ascontiguousarray(per_t[:, 4 * pb:]).reshape(n_t, n_runs, n_bats, 2)
    return MfbDraws(start, freq, walk, accept, eps)


class MfbTrace(NamedTuple):
    """What the equations of one MFB call produced, filled when its arrays are not empty.

    Attributes:
        z0: (P, B, 2) the bats' starting points (before repair).
        freq: (T, P, B) eq. 13's frequencies.
        v_before: (T, P, B, 2) velocities before eq. 14.
        v: (T, P, B, 2) velocities after eq. 14 (and the clamp).
        z_before: (T, P, B, 2) the bats' points z_i(t).
        best_before: (T, P, 2) each run's best point z* at the iteration's start.
        walk: (T, P, B) where eq. 16 replaced eq. 15.
        moved: (T, P, B, 2) the new points, clipped, before repair.
        accept: (T, P, B) where the new point was accepted.
        loud_before: (T, P, B) A_i before the iteration.
        loud: (T, P, B) A_i after it (eq. 17).
        pulse_before: (T, P, B) r_i before the iteration.
        pulse: (T, P, B) r_i after it (eq. 18).
    """

    z0: np.ndarray
    freq: np.ndarray
    v_before: np.ndarray
    v: np.ndarray
    z_before: np.ndarray
    best_before: np.ndarray
    walk: np.ndarray
    moved: np.ndarray
    accept: np.ndarray
    loud_before: np.ndarray
    loud: np.ndarray
    pulse_before: np.ndarray
    pulse: np.ndarray


@numba.njit(cache=True)
def mfb_trace(n_runs: int, settings: MfbSettings, on: bool) -> MfbTrace:
    """An :class:`MfbTrace` to fill (``on``) or an empty one (nothing recorded).

    Args:
        n_runs: parallel runs P.
        settings: bats B and iterations T.
        on: whether to record.

    Returns:
        The trace arrays (zero-length when off).
    """
    t, p, b = (settings.iterations, n_runs, settings.bats) if on else (0, 0, 0)
    return MfbTrace(np.zeros((p, b, 2)), np.zeros((t, p, b)), np.zeros((t, p, b, 2)),
                    np.zeros((t, p, b, 2)), np.zeros((t, p, b, 2)), np.zeros((t, p, 2)),
                    np.zeros((t, p, b), dtype=np.bool_), np.zeros((t, p, b, 2)),
                    np.zeros((t, p, b), dtype=np.bool_), np.zeros((t, p, b)),
                    np.zeros((t, p, b)), np.zeros((t, p, b)), np.zeros((t, p, b)))


@dataclass
class MfbResult:
    """Outcome of ``P`` parallel MFB runs.

    Attributes:
        best_points: (P, 2) each run's best feasible point (NaN where none was found).
        best_fitness: (P,) its fitness (0 where none was found).
        candidates: (K, 2) every feasible candidate evaluated, for recording.
        evaluations: fitness evaluations spent (candidates scored, feasible or not).
    """

    best_points: np.ndarray
    best_fitness: np.ndarray
    candidates: np.ndarray
    evaluations: int = 0


@numba.njit(cache=True)
def evaluate(problem: Problem, settings: MfbSettings, points: np.ndarray, ok: np.ndarray,
             fit: np.ndarray, seen: np.ndarray, n_seen: int) -> int:
    """Repair candidates by LS (eq. 19-26) and score them (eq. 6); 0 where infeasible.

    Args:
        problem: where to search.
        settings: the objective's weights and the Local Search's settings.
        points: (N, 2) candidates, repaired in place.
        ok: (N,) out: feasible.
        fit: (N,) out: fitness, 0 where infeasible.
        seen: (K, 2) buffer the feasible candidates are appended to.
        n_seen: rows of ``seen`` already used.

    Returns:
        The rows of ``seen`` used after appending.
    """
    repair_points(problem.current, problem.obstacles, settings.ls, problem.bounds, points, ok)
    theta_goal = goal_bearing(problem.current, problem.goal)
    for i in range(len(points)):
        fit[i] = 0.0
        if ok[i]:
            fit[i] = candidate_fitness(problem.current, points[i, 0], points[i, 1],
                                       problem.goal, theta_goal, settings.weights)
            seen[n_seen, 0] = points[i, 0]
            seen[n_seen, 1] = points[i, 1]
            n_seen += 1
    return n_seen


@numba.njit(cache=True)
def toward_goal(problem: Problem) -> tuple[float, float]:
    """The farthest point on the segment current -> goal inside the bounds.

    Args:
        problem: where to search.

    Returns:
        ``(x, y)``: where the first bat of every run starts.
    """
    c, g, bounds = problem.current, problem.goal, problem.bounds
    s = 1.0
    for k in range(2):
        u = g[k] - c[k]
        if u > 0.0:
            s = min(s, (bounds[k + 2] - c[k]) / u)
        elif u < 0.0:
            s = min(s, (bounds[k] - c[k]) / u)
    s = max(s, 0.0)
    return c[0] + s * (g[0] - c[0]), c[1] + s * (g[1] - c[1])


@numba.njit(cache=True)
def frequency(t: int, r: float, settings: MfbSettings) -> float:
    """Eq. 13: ``f_i = f_min + (f_max - f_min) beta_i``, ``beta_i = t exp(-rho r)``.

    Args:
        t: the iteration (1-based).
        r: a uniform draw in [0, 1).
        settings: the frequency range and rho.

    Returns:
        The frequency.
    """
    beta = t * math.exp(-settings.rho * r)
    return settings.f_min + (settings.f_max - settings.f_min) * beta


@numba.njit(cache=True)
def mfb(problem: Problem, settings: MfbSettings, alpha: np.ndarray, gamma: np.ndarray,
        draws: MfbDraws, seen: np.ndarray, n_seen: int, trace: MfbTrace
        ) -> tuple[np.ndarray, np.ndarray, int]:
    """``P`` MFB runs at once, eq. 13-18, one per (alpha, gamma).

    Bats start uniformly in the bounds; bat 0 of every run starts on the way to the goal,
    as far as the bounds allow (:func:`toward_goal`). Every candidate is repaired by LS
    and scored by eq. 6 (:func:`evaluate`). Each iteration t = 1..T, every bat:

    - eq. 13: ``f_i = f_min + (f_max - f_min) beta_i``;
    - eq. 14: ``v_i += (z_i(t) - z*) f_i`` (``z_i(t)``, not ``z_i(t+1)``, as in Yang);
    - eq. 15: ``z_new = z_i + v_i``, or, where a draw exceeds the pulse rate r_i, eq. 16's
      walk ``z_new = z* + sigma eps <A>``, <A> the run's mean loudness; clipped to the
      bounds;
    - a better ``z_new`` is accepted where a draw is below the loudness A_i, and then
      eq. 17 ``A_i <- alpha A_i`` and eq. 18 ``r_i <- r_i(0) (1 - exp(-gamma t))``;
    - z* is the best point the run has evaluated.

    Args:
        problem: where to search.
        settings: the MFB's parameters.
        alpha: (P,) loudness decay per run, in (0, 1).
        gamma: (P,) pulse-rate growth per run, > 0.
        draws: the call's uniforms (:func:`mfb_draws`).
        seen: (K, 2) buffer the feasible candidates are appended to.
        n_seen: rows of ``seen`` already used.
        trace: filled if not empty (:func:`mfb_trace`).

    Returns:
        ``(best points (P, 2), NaN where none; their fitness (P,), 0 where none; rows of
        seen used)``.
    """
    n_runs, n_bats = len(alpha), settings.bats
    n = n_runs * n_bats
    x0, y0, x1, y1 = problem.bounds[0], problem.bounds[1], problem.bounds[2], problem.bounds[3]
    on = len(trace.freq) > 0
    z = np.empty((n_runs, n_bats, 2))
    gx, gy = toward_goal(problem)
    for p in range(n_runs):
        for b in range(n_bats):
            z[p, b, 0] = x0 + (x1 - x0) * draws.start[p, b, 0]
            z[p, b, 1] = y0 + (y1 - y0) * draws.start[p, b, 1]
        z[p, 0, 0], z[p, 0, 1] = gx, gy
    if on:
        trace.z0[:] = z
    ok = np.empty(n, dtype=np.bool_)
    fit = np.empty((n_runs, n_bats))
    n_seen = evaluate(problem, settings, z.reshape(n, 2), ok, fit.reshape(n), seen, n_seen)
    best = np.empty((n_runs, 2))  # z* of each run
    best_fit = np.empty(n_runs)
    for p in range(n_runs):
        k = 0
        for b in range(1, n_bats):
            if fit[p, b] > fit[p, k]:
                k = b
        best[p, 0], best[p, 1], best_fit[p] = z[p, k, 0], z[p, k, 1], fit[p, k]
    v = np.zeros((n_runs, n_bats, 2))
    loud = np.full((n_runs, n_bats), settings.loudness0)
    pulse = np.zeros((n_runs, n_bats))
    z_new = np.empty((n_runs, n_bats, 2))
    fit_new = np.empty((n_runs, n_bats))
    for t in range(1, settings.iterations + 1):
        i = t - 1
        if on:
            trace.v_before[i] = v
            trace.z_before[i] = z
            trace.best_before[i] = best
            trace.loud_before[i] = loud
            trace.pulse_before[i] = pulse
        for p in range(n_runs):
            mean_loudness = 0.0
            for b in range(n_bats):
                mean_loudness += loud[p, b]
            mean_loudness /= n_bats  # <A>
            for b in range(n_bats):
                f = frequency(t, draws.freq[i, p, b], settings)  # eq. 13
                v[p, b, 0] += (z[p, b, 0] - best[p, 0]) * f  # eq. 14
                v[p, b, 1] += (z[p, b, 1] - best[p, 1]) * f
                if settings.clamp > 0.0:
                    length = math.sqrt(v[p, b, 0] * v[p, b, 0] + v[p, b, 1] * v[p, b, 1])
                    shrink = min(1.0, settings.clamp / max(length, 1e-300))
                    v[p, b, 0] *= shrink
                    v[p, b, 1] *= shrink
                walk = draws.walk[i, p, b] > pulse[p, b]
                if walk:  # eq. 16
                    scale = settings.sigma * mean_loudness
                    z_new[p, b, 0] = best[p, 0] + scale * draws.eps[i, p, b, 0]
                    z_new[p, b, 1] = best[p, 1] + scale * draws.eps[i, p, b, 1]
                else:  # eq. 15
                    z_new[p, b, 0] = z[p, b, 0] + v[p, b, 0]
                    z_new[p, b, 1] = z[p, b, 1] + v[p, b, 1]
                z_new[p, b, 0] = clip(z_new[p, b, 0], x0, x1)
                z_new[p, b, 1] = clip(z_new[p, b, 1], y0, y1)
                if on:
                    trace.freq[i, p, b] = f
                    trace.walk[i, p, b] = walk
        if on:
            trace.v[i] = v
            trace.moved[i] = z_new
        n_seen = evaluate(problem, settings, z_new.reshape(n, 2), ok, fit_new.reshape(n),
                          seen, n_seen)
        for p in range(n_runs):
            k = 0
            for b in range(n_bats):
                accept = draws.accept[i, p, b] < loud[p, b] and fit_new[p, b] > fit[p, b]
                if accept:
                    z[p, b, 0], z[p, b, 1] = z_new[p, b, 0], z_new[p, b, 1]
                    fit[p, b] = fit_new[p, b]
                    loud[p, b] = alpha[p] * loud[p, b]  # eq. 17
                    pulse[p, b] = settings.pulse_rate0 * (1.0 - math.exp(-gamma[p] * t))  # eq. 18
                if on:
                    trace.accept[i, p, b] = accept
                if fit_new[p, b] > fit_new[p, k]:
                    k = b
            if fit_new[p, k] > best_fit[p]:
                best[p, 0], best[p, 1], best_fit[p] = z_new[p, k, 0], z_new[p, k, 1], fit_new[p, k]
        if on:
            trace.loud[i] = loud
            trace.pulse[i] = pulse
    for p in range(n_runs):
        if best_fit[p] <= 0.0:
            best[p, 0], best[p, 1] = math.nan, math.nan
    return best, best_fit, n_seen


def _trace_dicts(trace: MfbTrace, draws: MfbDraws) -> list[dict[str, np.ndarray]]:
    """The trace as one dict per iteration (after the start's ``{"t": 0, "z0": ...}``)."""
    out: list[dict[str, np.ndarray]] = [{"t": 0, "z0": trace.z0}]
    for i in range(len(trace.freq)):
        row = {name: getattr(trace, name)[i] for name in MfbTrace._fields if name != "z0"}
        row.update(t=i + 1, r=draws.freq[i], walk_draw=draws.walk[i],
                   accept_draw=draws.accept[i], eps=draws.eps[i])
        out.append(row)
    return out


def run_mfb(
    problem: PlanningProblem,
    alpha: np.ndarray,
    gamma: np.ndarray,
    params: PlannerParams,
    rng: np.random.Generator,
    trace: list[dict[str, np.ndarray]] | None = None,
) -> MfbResult:
    """Run one MFB search per (alpha, gamma) pair, all at once (:func:`mfb`).

    Args:
        problem: where to search.
        alpha: (P,) loudness decay per run, in (0, 1).
        gamma: (P,) pulse-rate growth per run, > 0.
        params: planner parameters (bats, iterations, f range, sigma, rho, ...).
        rng: the only source of randomness (one ``random`` call).
        trace: if given, ``{"t": 0, "z0": ...}`` and then one dict per iteration are
            appended: the :class:`MfbTrace` fields of that iteration, with its draws
            (``r``, ``walk_draw``, ``accept_draw``, ``eps``); tests check each
            equation against it.

    Returns:
        The best point and fitness of each run, and all feasible candidates.
    """
    settings = mfb_settings(params)
    n_runs = len(alpha)
    draws = mfb_draws(rng.random(mfb_draw_count(n_runs, settings)), n_runs, settings)
    seen = np.empty((n_runs * settings.bats * (1 + settings.iterations), 2))
    record = mfb_trace(n_runs, settings, trace is not None)
    best, best_fit, used = mfb(kernel_problem(problem), settings,
                               np.ascontiguousarray(alpha, dtype=float),
                               np.ascontiguousarray(gamma, dtype=float), draws, seen, 0, record)
    if trace is not None:
        trace.extend(_trace_dicts(record, draws))
    return MfbResult(best, best_fit, seen[:used].copy(), len(seen))
