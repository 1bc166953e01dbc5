"""Ablations of the paper's waypoint choice, for the equal-budget comparison.

``random-ls``: as many candidates as PSO-MFB evaluates (``[planner] samples``, 750 by
default), drawn uniformly in the same window, repaired by the same Local Search and
scored by the same eq. 6; the best is the waypoint. It is what the swarm's search must
beat to be worth its equations.
"""

from __future__ import annotations

import numpy as np

from psomfb.bat import PlanningProblem, evaluate, kernel_problem, mfb_settings
from psomfb.hybrid import WaypointChoice
from psomfb.params import PlannerParams


def random_ls(problem: PlanningProblem, params: PlannerParams,
              rng: np.random.Generator) -> WaypointChoice:
    """The best of ``params.samples`` uniform candidates after Local Search.

    Args:
        problem: the current point, goal, inflated obstacles and window.
        params: samples, LS and objective parameters.
        rng: the only source of randomness.

    Returns:
        The chosen waypoint (or None) with its fitness and candidates.
    """
    lo, hi = problem.bounds[:2], problem.bounds[2:]
    z = rng.uniform(lo, hi, size=(params.samples, 2))
    ok = np.empty(len(z), dtype=bool)
    fit = np.empty(len(z))
    seen = np.empty((len(z), 2))
    n_seen = evaluate(kernel_problem(problem), mfb_settings(params), z, ok, fit, seen, 0)
    k = int(np.argmax(fit))
    if fit[k] <= 0.0:
        return WaypointChoice(None, 0.0, seen[:n_seen], 0.0, 0.0, params.samples)
    return WaypointChoice(z[k].copy(), float(fit[k]), seen[:n_seen], 0.0, 0.0,
                          params.samples)
