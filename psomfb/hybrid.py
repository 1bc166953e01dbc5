"""Hybrid PSO-MFB, Algorithm 1: PSO tunes the MFB's (alpha, gamma), eq. 11-12."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from psomfb.bat import PlanningProblem, repairer_for, run_mfb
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
    """

    point: np.ndarray | None
    fitness: float
    candidates: np.ndarray
    alpha: float
    gamma: float


def _choice(best_points: np.ndarray, best_fit: np.ndarray, cands: np.ndarray,
            ag: np.ndarray) -> WaypointChoice:
    k = int(np.argmax(best_fit))
    if best_fit[k] <= 0.0:
        return WaypointChoice(None, 0.0, cands, float(ag[k, 0]), float(ag[k, 1]))
    return WaypointChoice(best_points[k].copy(), float(best_fit[k]), cands,
                          float(ag[k, 0]), float(ag[k, 1]))


def pso_mfb(problem: PlanningProblem, params: PlannerParams,
            rng: np.random.Generator) -> WaypointChoice:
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

    Returns:
        The chosen waypoint (or None) with its fitness and the swarm's candidates.
    """
    lo = np.array([ALPHA_RANGE[0], GAMMA_RANGE[0]])
    hi = np.array([ALPHA_RANGE[1], GAMMA_RANGE[1]])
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
    repairer = repairer_for(problem, params)
    for _ in range(params.iterations):
        result = run_mfb(problem, x[:, 0], x[:, 1], params, rng, repairer)  # lines 3-5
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
        v = v + params.c1 * r1 * (pbest - x) + params.c2 * r2 * (gbest - x)  # eq. 11
        x = np.clip(x + v, lo, hi)  # eq. 12
    cands = np.concatenate(all_cands, axis=0)
    if best_point is None:
        return WaypointChoice(None, 0.0, cands, float(best_ag[0]), float(best_ag[1]))
    return WaypointChoice(best_point, gbest_fit, cands, float(best_ag[0]), float(best_ag[1]))


def mfb_only(problem: PlanningProblem, params: PlannerParams,
             rng: np.random.Generator) -> WaypointChoice:
    """Choose the next waypoint with MFB alone, fixed (alpha, gamma): Table 4's baseline.

    Args:
        problem: the current point, goal, inflated obstacles and bounds.
        params: parameters; ``alpha`` and ``gamma`` fix the MFB's design parameters.
        rng: the only source of randomness.

    Returns:
        The chosen waypoint (or None) with its fitness and candidates.
    """
    ag = np.array([[params.alpha, params.gamma]])
    result = run_mfb(problem, ag[:, 0], ag[:, 1], params, rng)
    return _choice(result.best_points, result.best_fitness, result.candidates, ag)
