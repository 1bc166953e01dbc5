"""Hybrid PSO-MFB, Algorithm 1: PSO tunes the MFB's (alpha, gamma), eq. 11-12.

The random draws are laid out in ``psomfb.bat``'s docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.bat import (
    MfbSettings,
    PlanningProblem,
    Problem,
    kernel_problem,
    mfb,
    mfb_draw_count,
    mfb_draws,
    mfb_settings,
    mfb_trace,
    run_mfb,
)
from psomfb.geometry import clip
from psomfb.params import PlannerParams

#: alpha is kept in (0, 1) and gamma > 0 (eq. 17-18) by clipping to these ranges.
ALPHA_RANGE = (0.01, 0.99)
GAMMA_RANGE = (0.01, 10.0)
#: The particles' first gamma is drawn in [GAMMA_RANGE[0], GAMMA_START_MAX).
GAMMA_START_MAX = 2.0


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


class PsoSettings(NamedTuple):
    """The PSO of Algorithm 1 (Table 2) and its ranges.

    Attributes:
        particles: N, each an (alpha, gamma) pair.
        iterations: PSO iterations I.
        c1: eq. 11's cognitive constant.
        c2: eq. 11's social constant.
        alpha_min: the lowest alpha (eq. 12's clip).
        alpha_max: the highest alpha.
        gamma_min: the lowest gamma.
        gamma_max: the highest gamma.
        gamma_start_max: the highest first gamma (line 2).
        frozen: skip eq. 11-12 (the ``freeze_pso`` ablation, not the paper).
    """

    particles: int
    iterations: int
    c1: float
    c2: float
    alpha_min: float
    alpha_max: float
    gamma_min: float
    gamma_max: float
    gamma_start_max: float
    frozen: bool


def pso_settings(params: PlannerParams) -> PsoSettings:
    """The :class:`PsoSettings` of the planner parameters.

    Args:
        params: planner parameters.

    Returns:
        The settings.
    """
    return PsoSettings(int(params.particles), int(params.iterations), float(params.c1),
                       float(params.c2), ALPHA_RANGE[0], ALPHA_RANGE[1], GAMMA_RANGE[0],
                       GAMMA_RANGE[1], GAMMA_START_MAX, bool(params.freeze_pso))


class SwarmResult(NamedTuple):
    """What :func:`algorithm_1` found.

    Attributes:
        found: whether any feasible point was found.
        point: (2,) the best point (gbest's best bat), NaN if none.
        fitness: its fitness (eq. 6).
        alpha_gamma: (2,) the particle ``[alpha, gamma]`` that found it.
        n_seen: rows of the ``seen`` buffer used.
    """

    found: bool
    point: np.ndarray
    fitness: float
    alpha_gamma: np.ndarray
    n_seen: int


class PsoTrace(NamedTuple):
    """What each PSO iteration produced, filled when its arrays are not empty.

    Attributes:
        x_before: (I, N, 2) the particles (alpha, gamma) whose MFBs ran.
        v_before: (I, N, 2) their velocities then.
        fitness: (I, N) each particle's MFB's best fitness.
        pbest: (I, N, 2) each particle's best position after it.
        gbest: (I, 2) the swarm's best position after it.
        r1: (I, N) eq. 11's cognitive draws.
        r2: (I, N) eq. 11's social draws.
        v: (I, N, 2) the velocities of eq. 11.
        x: (I, N, 2) the positions of eq. 12.
    """

    x_before: np.ndarray
    v_before: np.ndarray
    fitness: np.ndarray
    pbest: np.ndarray
    gbest: np.ndarray
    r1: np.ndarray
    r2: np.ndarray
    v: np.ndarray
    x: np.ndarray


def pso_trace(settings: PsoSettings, on: bool) -> PsoTrace:
    """A :class:`PsoTrace` to fill (``on``) or an empty one.

    Args:
        settings: particles N and iterations I.
        on: whether to record.

    Returns:
        The trace arrays (zero-length when off).
    """
    i, n = (settings.iterations, settings.particles) if on else (0, 0)
    return PsoTrace(np.zeros((i, n, 2)), np.zeros((i, n, 2)), np.zeros((i, n)),
                    np.zeros((i, n, 2)), np.zeros((i, 2)), np.zeros((i, n)),
                    np.zeros((i, n)), np.zeros((i, n, 2)), np.zeros((i, n, 2)))


@numba.njit(cache=True)
def pso_draw_count(settings: PsoSettings, mfb_settings: MfbSettings) -> int:
    """How many uniform doubles one PSO-MFB choice uses.

    Args:
        settings: particles N and iterations I.
        mfb_settings: bats and MFB iterations.

    Returns:
        ``2 N``, then per iteration one MFB's draws and ``2 N``.
    """
    n = settings.particles
    return 2 * n + settings.iterations * (mfb_draw_count(n, mfb_settings) + 2 * n)


@numba.njit(cache=True)
def algorithm_1(problem: Problem, mfb_settings: MfbSettings, settings: PsoSettings,
                u: np.ndarray, seen: np.ndarray, trace: PsoTrace
                ) -> SwarmResult:
    """Algorithm 1: PSO (eq. 11-12) over the particles' MFB runs.

    A particle is ``x = [alpha, gamma]``. Every iteration each particle runs a whole
    MFB (lines 3-5, all particles at once); the particle whose best bat has the best
    fitness (lines 6-7) becomes gbest if that bat beats every earlier iteration's best:
    gbest is the best so far, as in standard PSO and eq. 11's text, where line 8 reads
    per iteration (docs/paper.md). Each MFB's walk (eq. 16) is centred on its z*.
    Velocities and positions follow eq. 11-12 (no inertia weight, as in the paper),
    clipped so that alpha stays in (0, 1) and gamma > 0.

    Args:
        problem: where to search.
        mfb_settings: the MFB's parameters.
        settings: the PSO's.
        u: :func:`pso_draw_count` uniforms in [0, 1).
        seen: (K, 2) buffer for the feasible candidates.
        trace: filled if not empty (:func:`pso_trace`).

    Returns:
        The :class:`SwarmResult`: whether a point was found, the best point, its fitness,
        the (alpha, gamma) that found it and the rows of ``seen`` used.
    """
    n = settings.particles
    on = len(trace.r1) > 0
    x = np.empty((n, 2))
    for p in range(n):  # line 2
        x[p, 0] = settings.alpha_min + (settings.alpha_max - settings.alpha_min) * u[2 * p]
        x[p, 1] = (settings.gamma_min
                   + (settings.gamma_start_max - settings.gamma_min) * u[2 * p + 1])
    v = np.zeros((n, 2))
    pbest = x.copy()
    pbest_fit = np.full(n, -math.inf)
    gbest = x[0].copy()
    gbest_fit = -math.inf
    found = False
    best_point = np.full(2, math.nan)
    best_ag = x[0].copy()
    per_mfb = mfb_draw_count(n, mfb_settings)
    start = 2 * n
    n_seen = 0
    empty = mfb_trace(0, mfb_settings, False)  # the MFBs of Algorithm 1 record nothing
    for it in range(settings.iterations):
        draws = mfb_draws(u[start:start + per_mfb], n, mfb_settings)
        r1 = u[start + per_mfb:start + per_mfb + n]
        r2 = u[start + per_mfb + n:start + per_mfb + 2 * n]
        start += per_mfb + 2 * n
        best_z, best_fit, n_seen = mfb(problem, mfb_settings, x[:, 0].copy(), x[:, 1].copy(),
                                       draws, seen, n_seen, empty)  # lines 3-5
        if on:
            trace.x_before[it] = x
            trace.v_before[it] = v
            trace.fitness[it] = best_fit
            trace.r1[it] = r1
            trace.r2[it] = r2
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
        if not settings.frozen:
            for p in range(n):
                for d in range(2):
                    v[p, d] = (v[p, d] + settings.c1 * r1[p] * (pbest[p, d] - x[p, d])
                               + settings.c2 * r2[p] * (gbest[d] - x[p, d]))  # eq. 11
                x[p, 0] = clip(x[p, 0] + v[p, 0], settings.alpha_min,
                                settings.alpha_max)  # eq. 12
                x[p, 1] = clip(x[p, 1] + v[p, 1], settings.gamma_min, settings.gamma_max)
        if on:
            trace.pbest[it] = pbest
            trace.gbest[it] = gbest
            trace.v[it] = v
            trace.x[it] = x
    return SwarmResult(found, best_point, gbest_fit, best_ag, n_seen)


def pso_mfb(problem: PlanningProblem, params: PlannerParams,
            rng: np.random.Generator, trace: list[dict[str, np.ndarray]] | None = None
            ) -> WaypointChoice:
    """Choose the next waypoint with the hybrid PSO-MFB of Algorithm 1 (:func:`algorithm_1`).

    Args:
        problem: the current point, goal, inflated obstacles and bounds.
        params: Table 2 parameters (iterations, particles, bats, c1, c2, ...).
        rng: the only source of randomness (one ``random`` call).
        trace: if given, one dict per PSO iteration is appended (the
            :class:`PsoTrace` fields of that iteration) so that tests can check eq. 11-12.

    Returns:
        The chosen waypoint (or None) with its fitness and the swarm's candidates.
        ``params.freeze_pso`` (an ablation, not the paper) skips eq. 11-12: the
        particles keep their first (alpha, gamma).
    """
    settings, inner = pso_settings(params), mfb_settings(params)
    u = rng.random(pso_draw_count(settings, inner))
    evaluations = settings.iterations * settings.particles * inner.bats * (1 + inner.iterations)
    seen = np.empty((evaluations, 2))
    record = pso_trace(settings, trace is not None)
    swarm = algorithm_1(kernel_problem(problem), inner, settings, u, seen, record)
    point, fit, ag = swarm.point, swarm.fitness, swarm.alpha_gamma
    if trace is not None:
        trace.extend({name: getattr(record, name)[i] for name in PsoTrace._fields}
                     for i in range(settings.iterations))
    cands = seen[:swarm.n_seen].copy()
    if not swarm.found:
        return WaypointChoice(None, 0.0, cands, float(ag[0]), float(ag[1]), evaluations)
    return WaypointChoice(point, float(fit), cands, float(ag[0]), float(ag[1]), evaluations)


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
    alpha = np.full(params.restarts, float(params.alpha))
    gamma = np.full(params.restarts, float(params.gamma))
    result = run_mfb(problem, alpha, gamma, params, rng)
    k = int(np.argmax(result.best_fitness))
    if result.best_fitness[k] <= 0.0:
        return WaypointChoice(None, 0.0, result.candidates, float(alpha[k]), float(gamma[k]),
                              result.evaluations)
    return WaypointChoice(result.best_points[k].copy(), float(result.best_fitness[k]),
                          result.candidates, float(alpha[k]), float(gamma[k]),
                          result.evaluations)
