"""The one registry: a planner's name -> the navigator that runs it.

Every planner the testbed knows is a row of :data:`REGISTRY`. The simulators ask for a
navigator by name here and import nothing else of the planners'. The registry also
gives each navigator its world model, by the perception mode: the prior map as given
(``"all"``, the paper's idealisation), or the belief built from the rays
(``"static"``, ``"none"``). Planners whose entry says ``oracle`` receive the true
obstacles as well, through :meth:`TruthMap.observe_truth`; no other planner does. The
``clairvoyant`` oracle's :class:`~planners.clairvoyant.FutureMap` is also handed their
future (``observe_future``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.belief import BeliefMap
from perception.records import BeliefSettings
from planners.ablation import random_ls
from planners.baselines import StraightLineNavigator, tangent_graph_path
from planners.clairvoyant import ClairvoyantNavigator, FutureMap
from planners.global_path import GlobalPlanner
from planners.path_follower import MotionAwareNavigator, PathNavigator
from psomfb.navigator import (
    GivenMap,
    Navigator,
    NavigatorConfig,
    Observation,
    ObstacleMap,
    WorldModel,
)
from psomfb.params import PlannerParams

#: What the planner may know without sensing it (``[perception] prior``).
PERCEPTIONS = ("static", "all", "none")

Factory = Callable[[PlannerParams, NavigatorConfig, np.random.Generator, int, WorldModel],
                   Navigator]


class TruthMap:
    """An oracle's world model: the true obstacles, handed over by the testbed each tick."""

    def __init__(self) -> None:
        """Start with no truth."""
        self.reset()

    def reset(self) -> None:
        """Forget the truth."""
        self.truth = ObstacleMap.given(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))

    def observe_truth(self, truth: ObstacleMap) -> None:
        """The truth channel: every obstacle's true state at this tick.

        Args:
            truth: the true obstacles.
        """
        self.truth = truth

    def update(self, obs: Observation) -> ObstacleMap:
        """The truth last handed over.

        Args:
            obs: the observation (unused: an oracle does not need to sense).

        Returns:
            The true obstacles.
        """
        return self.truth


@dataclass(frozen=True)
class Entry:
    """One planner of the registry.

    Attributes:
        name: the name ``--planner`` and ``[planner].algorithm`` take.
        kind: ``"paper"`` (the paper's method), ``"ours"`` (beyond the paper),
            ``"baseline"``, ``"ablation"`` or ``"oracle"``.
        summary: one line for the README and ``--help``.
        build: ``(params, config, rng, rays_per_sector, world) -> navigator``.
        oracle: the planner is given the true obstacles (a reference, not a robot).
    """

    name: str
    kind: str
    summary: str
    build: Factory
    oracle: bool = False


def _paper(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
           rays_per_sector: int, world: WorldModel) -> Navigator:
    return Navigator(params, config, rng, world)


def _random_ls(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
               rays_per_sector: int, world: WorldModel) -> Navigator:
    return Navigator(params, config, rng, world, plan=random_ls)


def _global(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
            rays_per_sector: int, world: WorldModel) -> Navigator:
    return MotionAwareNavigator(params, config, rng,
                                GlobalPlanner(params, rng, config.max_speed, config.max_accel),
                                world=world)


def _clairvoyant(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
                 rays_per_sector: int, world: WorldModel) -> Navigator:
    return ClairvoyantNavigator(params, config, rng, world)  # type: ignore[arg-type]


def _straight(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
              rays_per_sector: int, world: WorldModel) -> Navigator:
    return StraightLineNavigator(params, config, rng, world)


def _tangent(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
             rays_per_sector: int, world: WorldModel) -> Navigator:
    return PathNavigator(params, config, rng, tangent_graph_path, world)


#: The OMPL baselines: planner name -> OMPL planner class (built by
#: :func:`planners.ompl_planner.make_ompl_planner`).
OMPL_PLANNERS = {"ompl-rrtstar": "RRTstar", "ompl-bitstar": "BITstar", "ompl-prmstar": "PRMstar"}


def _ompl(kind: str) -> Factory:
    def build(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
              rays_per_sector: int, world: WorldModel) -> Navigator:
        """The OMPL path follower of ``kind``, seeded from ``rng``.

        Args:
            params: planner parameters (``ompl_iterations``, ``budget``).
            config: the navigator's configuration.
            rng: the episode's generator (one draw seeds OMPL).
            rays_per_sector: unused (the factories' common signature).
            world: the world model.

        Returns:
            A :class:`~planners.path_follower.PathNavigator` planning with OMPL.
        """
        # imported here, not at the top: only the ompl-* planners need OMPL's bindings,
        # which take a while to import
        from planners.ompl_planner import make_ompl_planner

        seed = int(rng.integers(0, 2**31 - 1))
        planner = make_ompl_planner(OMPL_PLANNERS[kind], params.ompl_iterations, seed,
                                    params.budget)
        return PathNavigator(params, config, rng, planner, world)

    return build


REGISTRY: dict[str, Entry] = {e.name: e for e in (
    Entry("pso-mfb", "paper", "the paper's Algorithm 3: PSO-MFB waypoints, Local Search, ODA",
          _paper),
    Entry("mfb", "paper", "Algorithm 3 with MFB alone (the paper's Table 4 baseline)", _paper),
    Entry("random-ls", "ablation", "Algorithm 3 with uniform samples in the window + Local "
          "Search instead of the swarm (the equal-budget ablation)", _random_ls),
    Entry("pso-mfb-global", "ours", "the tangent graph's shortest routes in several "
          "homotopy classes, timed against the tracked movers (go, wait or step aside), "
          "the paper's PSO-MFB step where no route exists, ODA by time to contact", _global),
    Entry("oda-only", "baseline", "straight to the goal, ODA reacting to every obstacle",
          _straight),
    Entry("tangent-graph", "baseline", "the exact shortest path among the inflated "
          "circles of the believed map, followed and re-planned", _tangent),
    Entry("oracle", "oracle", "the tangent-graph follower given the true obstacles every "
          "tick: a reference no robot can reach", _tangent, oracle=True),
    Entry("clairvoyant", "oracle", "given every obstacle's future (not pedestrians': "
          "their present), a timed path at max speed by safe-interval planning: a bound "
          "on what any planner keeping the clearance can reach", _clairvoyant, oracle=True),
    *(Entry(name, "baseline", f"OMPL's {cls} on the inflated circles", _ompl(name))
      for name, cls in OMPL_PLANNERS.items()),
)}

#: Planner names accepted by ``--planner`` and ``[planner].algorithm``.
PLANNERS = tuple(REGISTRY)


def is_oracle(name: str) -> bool:
    """Whether the planner of this name is an oracle (given the true obstacles).

    Args:
        name: a planner name.

    Returns:
        True for oracles.
    """
    return REGISTRY[name].oracle


def is_ablation(name: str) -> bool:
    """Whether the planner of this name is an ablation of the paper's method.

    Args:
        name: a planner name.

    Returns:
        True for ablations (left out of the default benchmark sweep).
    """
    return REGISTRY[name].kind == "ablation"


def make_navigator(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
                   rays_per_sector: int, perception: str = "all",
                   max_range: float = 4.0, noise_std: float = 0.0,
                   sensing_latency: float = 0.0) -> Navigator:
    """The navigator of the planner ``params.algorithm`` names.

    Args:
        params: planner parameters.
        config: robot and arena.
        rng: the navigator's only source of randomness.
        rays_per_sector: the rangefinder fan's N (for planners that read the rays).
        perception: ``"all"`` (the map is the prior as given), ``"static"`` or
            ``"none"`` (the map is believed from the rays and the prior).
        max_range: the rangefinders' cutoff (m).
        noise_std: the rangefinders' noise (m), from their data sheet: the belief's
            tolerances and its velocity window grow with it.
        sensing_latency: the rangefinders' latency (s), from their data sheet: the
            belief places each scan where and when it was taken.

    Returns:
        The navigator (not yet reset).

    Raises:
        ValueError: the name or the perception mode is unknown.
    """
    entry = REGISTRY.get(params.algorithm)
    if entry is None:
        raise ValueError(f"unknown planner {params.algorithm!r} "
                         f"(choose from {', '.join(PLANNERS)})")
    if perception not in PERCEPTIONS:
        raise ValueError(f"unknown perception {perception!r}")
    world: WorldModel
    if entry.name == "clairvoyant":
        world = FutureMap()
    elif entry.oracle:
        world = TruthMap()
    elif perception == "all":
        world = GivenMap()
    else:
        world = BeliefMap(rays_per_sector, max_range,
                          BeliefSettings(tolerance=0.03 + 3.0 * noise_std,
                                         window=6 if noise_std == 0.0 else 15,
                                         noisy=noise_std > 0.0),
                          latency=sensing_latency)
    return entry.build(params, config, rng, rays_per_sector, world)
