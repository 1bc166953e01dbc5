"""The one registry: a planner's name -> the navigator that runs it.

Every planner the testbed knows is a row of :data:`REGISTRY`. The simulators ask for a
navigator by name here and import nothing else of the planners'.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planners.baselines import StraightLineNavigator, tangent_graph_path
from planners.global_path import make_global_planner
from planners.ompl_planner import OMPL_PLANNERS, make_ompl_planner
from planners.path_follower import MotionAwareNavigator, PathNavigator
from psomfb.navigator import Navigator, NavigatorConfig
from psomfb.params import PlannerParams

Factory = Callable[[PlannerParams, NavigatorConfig, np.random.Generator, int], Navigator]


@dataclass(frozen=True)
class Entry:
    """One planner of the registry.

    Attributes:
        name: the name ``--planner`` and ``[planner].algorithm`` take.
        kind: ``"paper"`` (the paper's method), ``"ours"`` (beyond the paper) or
            ``"baseline"``.
        summary: one line for the README and ``--help``.
        build: ``(params, config, rng, rays_per_sector) -> navigator``.
    """

    name: str
    kind: str
    summary: str
    build: Factory


def _paper(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
           rays_per_sector: int) -> Navigator:
    return Navigator(params, config, rng)


def _global(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
            rays_per_sector: int) -> Navigator:
    return MotionAwareNavigator(params, config, rng, make_global_planner(params, rng),
                                rays_per_sector)


def _straight(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
              rays_per_sector: int) -> Navigator:
    return StraightLineNavigator(params, config, rng)


def _tangent(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
             rays_per_sector: int) -> Navigator:
    return PathNavigator(params, config, rng, tangent_graph_path)


def _ompl(kind: str) -> Factory:
    def build(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
              rays_per_sector: int) -> Navigator:
        seed = int(rng.integers(0, 2**31 - 1))
        return PathNavigator(params, config, rng, make_ompl_planner(kind, params.budget, seed))

    return build


REGISTRY: dict[str, Entry] = {e.name: e for e in (
    Entry("pso-mfb", "paper", "the paper's Algorithm 3: PSO-MFB waypoints, Local Search, ODA",
          _paper),
    Entry("mfb", "paper", "Algorithm 3 with MFB alone (the paper's Table 4 baseline)", _paper),
    Entry("pso-mfb-global", "ours", "whole paths in several homotopy classes from the "
          "paper's parts, motion-aware ODA", _global),
    Entry("oda-only", "baseline", "straight to the goal, ODA reacting to every obstacle",
          _straight),
    Entry("tangent-graph", "baseline", "the exact shortest path among the inflated "
          "circles, followed and re-planned", _tangent),
    *(Entry(name, "baseline", f"OMPL's {cls} on the inflated circles", _ompl(name))
      for name, cls in OMPL_PLANNERS.items()),
)}

#: Planner names accepted by ``--planner`` and ``[planner].algorithm``.
PLANNERS = tuple(REGISTRY)


def make_navigator(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
                   rays_per_sector: int) -> Navigator:
    """The navigator of the planner ``params.algorithm`` names.

    Args:
        params: planner parameters.
        config: robot and arena.
        rng: the navigator's only source of randomness.
        rays_per_sector: the rangefinder fan's N (for planners that read the rays).

    Returns:
        The navigator (not yet reset).

    Raises:
        ValueError: the name is not in the registry.
    """
    entry = REGISTRY.get(params.algorithm)
    if entry is None:
        raise ValueError(f"unknown planner {params.algorithm!r} "
                         f"(choose from {', '.join(PLANNERS)})")
    return entry.build(params, config, rng, rays_per_sector)
