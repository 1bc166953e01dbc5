"""Build a baseline navigator by name."""

from __future__ import annotations

import numpy as np

from baselines.agents import PathNavigator, StraightLineNavigator, tangent_graph_path
from psomfb.navigator import Navigator, NavigatorConfig
from psomfb.params import PlannerParams


def make_baseline(params: PlannerParams, config: NavigatorConfig,
                  rng: np.random.Generator) -> Navigator:
    """The navigator of a baseline planner.

    Args:
        params: planner parameters; ``params.algorithm`` names the baseline.
        config: robot and arena.
        rng: random generator (its first draw seeds OMPL).

    Returns:
        The navigator.
    """
    name = params.algorithm
    if name == "oda-only":
        return StraightLineNavigator(params, config, rng)
    if name == "tangent-graph":
        return PathNavigator(params, config, rng, tangent_graph_path)
    if name.startswith("ompl-"):
        from baselines.ompl_planner import make_ompl_planner

        seed = int(rng.integers(0, 2**31 - 1))
        return PathNavigator(params, config, rng, make_ompl_planner(name, params.budget, seed))
    raise ValueError(f"unknown baseline {name!r}")
