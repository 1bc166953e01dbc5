"""Hybrid PSO-MFB, Algorithm 1: PSO tunes the MFB's (alpha, gamma), eq. 11-12."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psomfb import compiled
from psomfb.bat import (
    PlanningProblem,
    compiled_problem,
    compiled_settings,
    mfb_draw_count,
    repairer_for,
    run_mfb,
    split_mfb_draws,
)
from psomfb.objective import fitness
from psomfb.params import PlannerParams

#: alpha is kept in (0, 1) and gamma > 0 (eq. 17-18) by clipping to these ranges.
ALPHA_RANGE = (0.01, 0.99)
GAMMA_RANGE = (0.01, 10.0)


@dataclass
class WaypointChoice:
    """The next waypoint chosen by a planner.

    Attributes:
        point: (2,) the best feasible point, or None where every candidate was infeasible.
        fitness: its fitness (eq. 6); 0 when ``point`` is None.
        candidates: (K, 2) feasible candidates the swarm evaluated.
        alpha: the (alpha, gamma) of the run that found it (gbest for PSO-MFB).
        gamma: see ``alpha``.
        evaluations: fitness evaluations spent on the choice.
    """

    point: np.ndarray | None
    fitness: float
    candidates: np.ndarray
    alpha: float
    gamma: float
    evaluations: int = 0


def _choice(best_points: np.ndarray, best_fit: np.ndarray, cands: np.ndarray,
            ag: np.ndarray, evaluations: int) -> WaypointChoice:
    k = int(np.argmax(best_fit))
    if best_fit[k] <= 0.0:
        return WaypointChoice(None, 0.0, cands, float(ag[k, 0]), float(ag[k, 1]), evaluations)
    return WaypointChoice(best_points[k].copy(), float(best_fit[k]), cands,
                          float(ag[k, 0]), float(ag[k, 1]), evaluations)


def pso_velocity(v: np.ndarray, x: np.ndarray, pbest: np.ndarray, gbest: np.ndarray,
                 r1: np.ndarray, r2: np.ndarray, c1: float, c2: float) -> np.ndarray:
    """Eq. 11: ``v <- v + c1 r1 (pbest - x) + c2 r2 (gbest - x)`` (no inertia weight).

    Args:
        v: (N, 2) particle velocities.
        x: (N, 2) particle positions (alpha, gamma).
        pbest: (N, 2) each particle's best position.
        gbest: (2,) the swarm's best position.
        r1: (N, 1) uniform draws.
        r2: (N, 1) uniform draws.
        c1: cognitive constant.
        c2: social constant.

    Returns:
        The new velocities.
    """
    return v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x)


def pso_position(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Eq. 12: ``x <- x + v``, clipped so that alpha stays in (0, 1) and gamma > 0.

    Args:
        x: (N, 2) positions.
        v: (N, 2) new velocities (eq. 11).

    Returns:
        The new positions.
    """
    return np.clip(x + v, [ALPHA_RANGE[0], GAMMA_RANGE[0]], [ALPHA_RANGE[1], GAMMA_RANGE[1]])


def pso_mfb(problem: PlanningProblem, params: PlannerParams,
            rng: np.random.Generator, trace: list[dict[str, np.ndarray]] | None = None,
            reference: bool = False) -> WaypointChoice:
    """Choose the next waypoint with the hybrid PSO-MFB of Algorithm 1.

    A particle is ``x = [alpha, gamma]``. Every iteration each particle runs a whole
    MFB (lines 3-5, all particles at once); the particle whose best bat has the best
    fitness is gbest (lines 6-8); velocities and positions follow eq. 11-12 (no inertia
    weight, as in the paper), clipped so that alpha stays in (0, 1) and gamma > 0.
    The best bat found over all iterations is returned.

    Args:
        problem: the current point, goal, inflated obstacles and bounds.
        params: Table 2 parameters (iterations, particles, bats, c1, c2, ...).
        rng: the only source of randomness.
        trace: if given, one dict per PSO iteration is appended (positions, draws,
            bests, velocities) so that tests can check eq. 11-12.
        reference: run this NumPy code rather than its compiled form
            (``psomfb.compiled``: the same arithmetic on the same draws, one call per
            choice). A trace implies it.

    Returns:
        The chosen waypoint (or None) with its fitness and the swarm's candidates.
        ``params.freeze_pso`` (an ablation, not the paper) skips eq. 11-12: the
        particles keep their first (alpha, gamma).
    """
    if trace is None and not reference:
        return _compiled_pso_mfb(problem, params, rng)
    lo = np.array([ALPHA_RANGE[0], GAMMA_RANGE[0]])
    n = params.particles
    x = rng.uniform(lo, [ALPHA_RANGE[1], 2.0], size=(n, 2))  # line 2
    v = np.zeros_like(x)
    pbest = x.copy()
    pbest_fit = np.full(n, -np.inf)
    gbest = x[0].copy()
    gbest_fit = -np.inf
    best_point: np.ndarray | None = None
    best_ag = x[0].copy()
    all_cands = []
    evaluations = 0
    repairer = repairer_for(problem, params)
    for _ in range(params.iterations):
        result = run_mfb(problem, x[:, 0], x[:, 1], params, rng, repairer,
                         reference=True)  # lines 3-5
        evaluations += result.evaluations
        all_cands.append(result.candidates)
        better = result.best_fitness > pbest_fit
        pbest[better] = x[better]
        pbest_fit[better] = result.best_fitness[better]
        k = int(np.argmax(result.best_fitness))  # lines 6-7
        if result.best_fitness[k] > gbest_fit:
            gbest = x[k].copy()  # line 8
            gbest_fit = float(result.best_fitness[k])
            if gbest_fit > 0.0:
                best_point = result.best_points[k].copy()
                best_ag = x[k].copy()
        r1 = rng.uniform(size=(n, 1))
        r2 = rng.uniform(size=(n, 1))
        x_before, v_before = x, v
        if not params.freeze_pso:
            v = pso_velocity(v, x, pbest, gbest, r1, r2, params.c1, params.c2)  # eq. 11
            x = pso_position(x, v)  # eq. 12
        if trace is not None:
            trace.append({"x_before": x_before, "v_before": v_before, "pbest": pbest.copy(),
                          "gbest": gbest.copy(), "r1": r1, "r2": r2, "v": v, "x": x,
                          "fitness": result.best_fitness.copy()})
    cands = np.concatenate(all_cands, axis=0)
    if best_point is None:
        return WaypointChoice(None, 0.0, cands, float(best_ag[0]), float(best_ag[1]),
                              evaluations)
    return WaypointChoice(best_point, gbest_fit, cands, float(best_ag[0]), float(best_ag[1]),
                          evaluations)


def _compiled_pso_mfb(problem: PlanningProblem, params: PlannerParams,
                      rng: np.random.Generator) -> WaypointChoice:
    """:func:`pso_mfb` by one call of the compiled kernel, on the same draws."""
    n, n_it = params.particles, params.iterations
    per_mfb = mfb_draw_count(n, params)
    u = rng.random(2 * n + n_it * (per_mfb + 2 * n))
    lo = np.array([ALPHA_RANGE[0], GAMMA_RANGE[0]])
    x0 = lo + (np.array([ALPHA_RANGE[1], 2.0]) - lo) * u[:2 * n].reshape(n, 2)  # line 2
    block = u[2 * n:].reshape(n_it, per_mfb + 2 * n)
    z0, draws, freq, eps = split_mfb_draws(problem, block, n, params)
    r1 = np.ascontiguousarray(block[:, per_mfb:per_mfb + n])
    r2 = np.ascontiguousarray(block[:, per_mfb + n:])
    pso = np.array([params.c1, params.c2, ALPHA_RANGE[0], GAMMA_RANGE[0], ALPHA_RANGE[1],
                    GAMMA_RANGE[1]])
    evaluations = n_it * n * params.bats * (1 + params.mfb_iterations)
    seen = np.empty((evaluations, 2))
    found, point, ag, used = compiled.pso_mfb(
        compiled_problem(problem), compiled_settings(params), params.max_repairs, pso,
        params.freeze_pso, x0, z0, draws, freq, eps, r1, r2, seen)
    cands = seen[:used].copy()
    if not found:
        return WaypointChoice(None, 0.0, cands, float(ag[0]), float(ag[1]), evaluations)
    # eq. 6 by NumPy: the kernel's atan2 may differ from NumPy's in the last bit
    fit = float(fitness(problem.current, point[None], problem.goal, params.w1, params.w2,
                        params.eps)[0])
    return WaypointChoice(point, fit, cands, float(ag[0]), float(ag[1]), evaluations)


def mfb_only(problem: PlanningProblem, params: PlannerParams,
             rng: np.random.Generator) -> WaypointChoice:
    """Choose the next waypoint with MFB alone, fixed (alpha, gamma): Table 4's baseline.

    ``params.restarts`` (an ablation, 1 in the paper) runs that many independent MFB
    searches at once and keeps the best: MFB alone at a larger evaluation budget.

    Args:
        problem: the current point, goal, inflated obstacles and bounds.
        params: parameters; ``alpha`` and ``gamma`` fix the MFB's design parameters.
        rng: the only source of randomness.

    Returns:
        The chosen waypoint (or None) with its fitness and candidates.
    """
    ag = np.repeat([[params.alpha, params.gamma]], params.restarts, axis=0)
    result = run_mfb(problem, ag[:, 0], ag[:, 1], params, rng)
    return _choice(result.best_points, result.best_fitness, result.candidates, ag,
                   result.evaluations)
