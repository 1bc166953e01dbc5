"""Modified Frequency Bat (MFB) algorithm, eq. 13-18, vectorised over runs and bats.

A bat's position z is a candidate next point (x, y). One call runs ``P`` independent
MFB searches at once, one per PSO particle, each with its own (alpha, gamma).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psomfb import compiled
from psomfb.geometry import row_norms
from psomfb.local_search import Obstacles, Repairer
from psomfb.objective import fitness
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


def repairer_for(problem: PlanningProblem, params: PlannerParams) -> Repairer:
    """The Local Search of a planning problem (built once per waypoint choice).

    Args:
        problem: where the next waypoint is sought.
        params: ds, delta and the number of passes.

    Returns:
        The repairer, clipping into the problem's bounds.
    """
    return Repairer(problem.current, problem.obstacles, params.safety_distance,
                    params.delta, params.max_repairs, problem.bounds)


def _evaluate(
    problem: PlanningProblem, z: np.ndarray, params: PlannerParams, repairer: Repairer
) -> tuple[np.ndarray, np.ndarray]:
    """Repair candidates by LS and score them; infeasible ones get fitness 0."""
    fixed, ok = repairer(z.reshape(-1, 2))
    fit = fitness(problem.current, fixed, problem.goal, params.w1, params.w2, params.eps)
    fit = np.where(ok, fit, 0.0)
    return fixed.reshape(z.shape), fit.reshape(z.shape[:-1])


def _toward_goal(problem: PlanningProblem) -> np.ndarray:
    """The farthest point on the segment current -> goal inside the bounds."""
    s = 1.0
    for k in range(2):
        p, u = float(problem.current[k]), float(problem.goal[k] - problem.current[k])
        if u > 0.0:
            s = min(s, (float(problem.bounds[k + 2]) - p) / u)
        elif u < 0.0:
            s = min(s, (float(problem.bounds[k]) - p) / u)
    return problem.current + max(s, 0.0) * (problem.goal - problem.current)


def frequency(t: int, r: np.ndarray, params: PlannerParams) -> np.ndarray:
    """Eq. 13: ``f_i = f_min + (f_max - f_min) beta_i``, ``beta_i = t exp(-rho r)``.

    Args:
        t: the iteration (1-based).
        r: uniform draws in [0, 1), one per bat.
        params: f range and rho.

    Returns:
        The frequencies.
    """
    return params.f_min + (params.f_max - params.f_min) * (t * np.exp(-params.rho * r))


def bat_velocity(v: np.ndarray, z: np.ndarray, best: np.ndarray, f: np.ndarray,
                 clamp: float = 0.0) -> np.ndarray:
    """Eq. 14: ``v_i <- v_i + (z_i(t) - z*) f_i``, optionally clamped in length.

    Args:
        v: (..., 2) velocities.
        z: (..., 2) positions z_i(t).
        best: (..., 2) the run's best point z*.
        f: (...) frequencies (eq. 13).
        clamp: largest velocity length (0: none, the paper's rule).

    Returns:
        The new velocities.
    """
    v = v + (z - best) * f[..., None]
    if clamp > 0.0:
        length = np.linalg.norm(v, axis=-1, keepdims=True)
        v = v * np.minimum(1.0, clamp / np.maximum(length, 1e-300))
    return v


def local_walk(best: np.ndarray, loudness: np.ndarray, eps: np.ndarray,
               sigma: float) -> np.ndarray:
    """Eq. 16: ``z_new = z* + sigma eps <A>``, <A> the run's mean loudness.

    Args:
        best: (P, 2) each run's best point.
        loudness: (P, B) loudness of every bat.
        eps: (P, B, 2) uniform draws in [-1, 1].
        sigma: the walk's scale.

    Returns:
        (P, B, 2) the walked points.
    """
    return best[:, None, :] + (sigma * loudness.mean(axis=1))[:, None, None] * eps


def run_mfb(
    problem: PlanningProblem,
    alpha: np.ndarray,
    gamma: np.ndarray,
    params: PlannerParams,
    rng: np.random.Generator,
    repairer: Repairer | None = None,
    trace: list[dict[str, np.ndarray]] | None = None,
    reference: bool = False,
) -> MfbResult:
    """Run one MFB search per (alpha, gamma) pair, all at once.

    Bats start uniformly in ``problem.bounds``; bat 0 of every run starts on the way
    to the goal, as far as the bounds allow (the goal itself when it is in reach).
    Each iteration t = 1..T:

    - eq. 13: ``f_i = f_min + (f_max - f_min) beta_i``, ``beta_i = t exp(-rho r)``;
    - eq. 14: ``v_i += (z_i(t) - z*) f_i`` (``z_i(t)``, not ``z_i(t+1)``, as in Yang);
    - eq. 15: ``z_i += v_i``, clipped to the bounds;
    - eq. 16: where a uniform draw exceeds the pulse rate r_i, a local walk
      ``z_new = z* + sigma eps <A>`` replaces the move;
    - candidates are repaired by LS (eq. 19-26) and scored by eq. 6;
    - a better candidate is accepted where a uniform draw is below the loudness A_i,
      and then eq. 17 ``A_i <- alpha A_i`` and eq. 18
      ``r_i <- r_i(0) (1 - exp(-gamma t))``.

    Args:
        problem: where to search.
        alpha: (P,) loudness decay per run, in (0, 1).
        gamma: (P,) pulse-rate growth per run, > 0.
        params: planner parameters (bats, iterations, f range, sigma, rho, ...).
        rng: the only source of randomness.
        repairer: the problem's Local Search, if already built (see :func:`repairer_for`).
        trace: if given, the bats' starting points (``{"t": 0, "z0": ...}``), then one
            dict per iteration with the state the equations produced (draws,
            frequencies, velocities, moves, acceptances, loudness, pulse rates), are
            appended: tests check each equation against it.
        reference: run this NumPy code, equation by equation, rather than its compiled
            form (``psomfb.compiled``: the same arithmetic on the same draws, much
            faster). A trace implies it.

    Returns:
        The best point and fitness of each run, and all feasible candidates.
    """
    if trace is None and not reference:
        return compiled_mfb(problem, alpha, gamma, params, rng)
    n_runs = len(alpha)
    n_bats = params.bats
    shape = (n_runs, n_bats)
    lo, hi = problem.bounds[:2], problem.bounds[2:]
    z = rng.uniform(lo, hi, size=(n_runs, n_bats, 2))
    z[:, 0, :] = _toward_goal(problem)
    if repairer is None:
        repairer = repairer_for(problem, params)
    v = np.zeros_like(z)
    loud = np.full(shape, params.loudness0)
    pulse = np.zeros(shape)
    if trace is not None:
        trace.append({"t": 0, "z0": z.copy()})
    z, fit = _evaluate(problem, z, params, repairer)
    seen = [z[fit > 0]]
    runs = np.arange(n_runs)
    best_idx = np.argmax(fit, axis=1)
    best_z = z[runs, best_idx]
    best_fit = fit[runs, best_idx]
    alpha_b = alpha[:, None]
    gamma_b = gamma[:, None]
    clamp = params.velocity_clamp * params.search_radius
    evaluations = n_runs * n_bats
    for t in range(1, params.mfb_iterations + 1):
        draws = rng.random((4, n_runs, n_bats))
        eps = rng.uniform(-1.0, 1.0, size=z.shape)
        freq = frequency(t, draws[0], params)  # eq. 13
        v_before, z_before, best_before = v, z.copy(), best_z.copy()
        v = bat_velocity(v, z, best_z[:, None, :], freq, clamp)  # eq. 14
        z_new = z + v  # eq. 15
        walk = draws[1] > pulse
        # eq. 16 where a draw exceeds the pulse rate
        z_new[walk] = local_walk(best_z, loud, eps, params.sigma)[walk]
        np.minimum(np.maximum(z_new, lo, out=z_new), hi, out=z_new)
        moved = z_new.copy()
        z_new, fit_new = _evaluate(problem, z_new, params, repairer)
        evaluations += n_runs * n_bats
        seen.append(z_new[fit_new > 0])
        accept = (draws[2] < loud) & (fit_new > fit)
        z[accept] = z_new[accept]
        fit[accept] = fit_new[accept]
        loud_before, pulse_before = loud, pulse
        loud = np.where(accept, alpha_b * loud, loud)  # eq. 17
        pulse = np.where(accept, params.pulse_rate0 * (1.0 - np.exp(-gamma_b * t)),
                         pulse)  # eq. 18
        if trace is not None:
            trace.append({"t": t, "draws": draws, "eps": eps, "freq": freq, "v_before": v_before,
                          "v": v, "z_before": z_before, "best_before": best_before,
                          "walk": walk, "moved": moved, "accept": accept,
                          "loud_before": loud_before, "loud": loud,
                          "pulse_before": pulse_before, "pulse": pulse})
        cand_idx = np.argmax(fit_new, axis=1)
        cand_fit = fit_new[runs, cand_idx]
        better = cand_fit > best_fit
        best_z[better] = z_new[runs[better], cand_idx[better]]
        best_fit[better] = cand_fit[better]
    best_z[best_fit <= 0] = np.nan
    return MfbResult(best_z, best_fit, np.concatenate(seen, axis=0), evaluations)


def compiled_problem(problem: PlanningProblem) -> tuple:
    """A planning problem as the compiled kernels take it.

    Args:
        problem: where the next waypoint is sought.

    Returns:
        ``(current, goal, theta_goal, centres, radii, bounds)``, contiguous float64;
        ``theta_goal`` is eq. 3's bearing of the goal, computed as ``heading_error`` does.
    """
    current = np.ascontiguousarray(problem.current, dtype=float)
    goal = np.ascontiguousarray(problem.goal, dtype=float)
    to_goal = goal - current
    return (current, goal, float(np.arctan2(to_goal[1], to_goal[0])),
            np.ascontiguousarray(problem.obstacles.centers, dtype=float).reshape(-1, 2),
            np.ascontiguousarray(problem.obstacles.radii, dtype=float),
            np.ascontiguousarray(problem.bounds, dtype=float))


def compiled_settings(params: PlannerParams) -> np.ndarray:
    """The scalar parameters of :func:`psomfb.compiled.mfb`, in its order.

    Args:
        params: planner parameters.

    Returns:
        ``[w1, w2, eps, ds, delta, sigma, velocity clamp (m), A(0), r(0)]``.
    """
    return np.array([params.w1, params.w2, params.eps, params.safety_distance, params.delta,
                     params.sigma, params.velocity_clamp * params.search_radius,
                     params.loudness0, params.pulse_rate0])


def mfb_draw_count(n_runs: int, params: PlannerParams) -> int:
    """How many uniform doubles one call of :func:`run_mfb` draws.

    Args:
        n_runs: parallel runs P.
        params: bats B and iterations T.

    Returns:
        ``P B 2`` starting points plus, per iteration, ``4 P B`` draws and ``2 P B`` walks.
    """
    pb = n_runs * params.bats
    return 2 * pb + params.mfb_iterations * 6 * pb


def split_mfb_draws(problem: PlanningProblem, block: np.ndarray, n_runs: int,
                    params: PlannerParams) -> tuple[np.ndarray, ...]:
    """Cut uniform doubles into what :func:`run_mfb` would have drawn, in its order.

    ``rng.uniform(lo, hi)`` is ``lo + (hi - lo) u`` of the stream's next double ``u``, so
    one ``rng.random`` of the right length, cut like this, reproduces the reference.

    Args:
        problem: where to search (bounds, and the first bat's start on the way to the goal).
        block: (I, L) doubles, L >= :func:`mfb_draw_count`; row i feeds the i-th call.
        n_runs: parallel runs P.
        params: bats B, iterations T and eq. 13's frequency range and rho.

    Returns:
        ``(z0 (I, P, B, 2), draws (I, T, 4, P, B), freq (I, T, P, B), eps (I, T, P, B, 2))``.
    """
    n_it, n_bats, n_t = len(block), params.bats, params.mfb_iterations
    pb = n_runs * n_bats
    lo, hi = problem.bounds[:2], problem.bounds[2:]
    z0 = lo + (hi - lo) * block[:, :2 * pb].reshape(n_it, n_runs, n_bats, 2)
    z0[:, :, 0, :] = _toward_goal(problem)
    rest = block[:, 2 * pb:2 * pb + n_t * 6 * pb].reshape(n_it, n_t, 6 * pb)
    draws = np.ascontiguousarray(rest[:, :, :4 * pb]).reshape(n_it, n_t, 4, n_runs, n_bats)
    eps = -1.0 + 2.0 * rest[:, :, 4 * pb:].reshape(n_it, n_t, n_runs, n_bats, 2)
    t = np.arange(1, n_t + 1)[None, :, None, None]
    freq = frequency(t, draws[:, :, 0], params)  # eq. 13, by NumPy as in the reference
    return z0, draws, np.ascontiguousarray(freq), eps


def compiled_mfb(problem: PlanningProblem, alpha: np.ndarray, gamma: np.ndarray,
                 params: PlannerParams, rng: np.random.Generator) -> MfbResult:
    """:func:`run_mfb` by the compiled kernel: the same result from the same stream.

    Args:
        problem: where to search.
        alpha: (P,) loudness decay per run.
        gamma: (P,) pulse-rate growth per run.
        params: planner parameters.
        rng: the only source of randomness.

    Returns:
        As :func:`run_mfb`.
    """
    n_runs = len(alpha)
    block = rng.random((1, mfb_draw_count(n_runs, params)))
    z0, draws, freq, eps = split_mfb_draws(problem, block, n_runs, params)
    best_z = np.empty((n_runs, 2))
    best_fit = np.empty(n_runs)
    seen = np.empty((n_runs * params.bats * (1 + params.mfb_iterations), 2))
    used = compiled.mfb(compiled_problem(problem), np.ascontiguousarray(alpha, dtype=float),
                        np.ascontiguousarray(gamma, dtype=float), compiled_settings(params),
                        params.max_repairs, z0[0], draws[0], freq[0], eps[0], best_z,
                        best_fit, seen, 0)
    found = best_fit > 0.0
    # the kernel's atan2 may differ from NumPy's in the last bit: report NumPy's eq. 6
    best_fit[found] = fitness(problem.current, best_z[found], problem.goal, params.w1,
                              params.w2, params.eps)
    return MfbResult(best_z, best_fit, seen[:used].copy(), len(seen))
