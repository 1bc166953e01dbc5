"""The one registry: a planner's name -> the navigator that runs it.

Every planner the testbed knows is a row of :data:`REGISTRY`. The simulators ask for a
navigator by name here and import nothing else of the planners'. The registry also
gives each navigator its world model, by the perception mode: the prior map as given
(``"all"``, the paper's idealisation), or the belief built from the rays
(``"static"``, ``"none"``). Planners whose entry says ``oracle`` receive the true
obstacles as well, through :meth:`TruthMap.observe_truth`; no other planner does. The
``clairvoyant`` oracle's :class:`~planners.clairvoyant.FutureMap` is also handed their
future (``observe_future``).

A planner of the user's own module is named ``module:Class`` (or ``module:factory``),
Python's entry-point syntax, wherever a registry name is accepted; :func:`resolve`
turns either kind of name into an :class:`Entry` (docs/custom_planner.md). A plug-in is
never an oracle: it gets the observation and the perception mode's world model only.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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


#: A plug-in planner's name: ``module:attribute``, both dotted Python names (the
#: entry-point syntax of ``importlib.metadata``, without extras).
PLUGIN_NAME = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*")


class PlannerError(ValueError):
    """A planner name that names no usable planner; the message says why, in one line."""


def is_plugin(name: str) -> bool:
    """Whether a planner name is a plug-in's ``module:Class`` (not a registry name).

    Nothing is imported: the name's form alone decides (registry names hold no colon).

    Args:
        name: a planner name.

    Returns:
        True for a name with a colon.
    """
    return ":" in name


class PlannerNames(tuple):
    """The registry's names, as ``argparse`` choices that also let ``module:Class`` through.

    Iterating (``--help``, argparse's "invalid choice" line) lists the registry's names
    exactly as :data:`PLANNERS` does; ``in`` is also true for any name of the plug-in
    form, which :func:`resolve` checks afterwards (one ``error:`` line, exit 2).
    """

    def __contains__(self, name: object) -> bool:
        """A registry name, or a name of the plug-in form (resolved later).

        Args:
            name: the flag's value.

        Returns:
            True if argparse should accept it.
        """
        return tuple.__contains__(self, name) or (isinstance(name, str) and is_plugin(name))


#: ``--planner``'s choices: :data:`PLANNERS`, and any ``module:Class``.
PLANNER_CHOICES = PlannerNames(PLANNERS)


def _plugin_build(name: str, target: Any) -> Factory:
    """The registry factory of a plug-in: ``target(params, config, rng, world)``, checked.

    Args:
        name: the plug-in's name (for the error).
        target: a :class:`Navigator` subclass, or a callable taking the same arguments
            and returning a :class:`Navigator`.

    Returns:
        A :data:`Factory` (``rays_per_sector`` is not passed on: the observation's
        ``ray_ranges`` has that shape).
    """
    def build(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
              rays_per_sector: int, world: WorldModel) -> Navigator:
        """Call the plug-in; refuse what is not a navigator.

        Args:
            params: planner parameters.
            config: robot and arena.
            rng: the episode's generator.
            rays_per_sector: unused.
            world: the world model.

        Returns:
            The plug-in's navigator.

        Raises:
            PlannerError: the plug-in raised, or returned no :class:`Navigator`.
        """
        try:
            nav = target(params, config, rng, world)
        except Exception as exc:  # the user's code: reported in one line, not a traceback
            raise PlannerError(f"planner {name!r}: building it raised {exc!r}") from None
        if not isinstance(nav, Navigator):
            raise PlannerError(f"planner {name!r}: returned {type(nav).__name__}, not a "
                               f"psomfb.navigator.Navigator")
        return nav

    return build


def resolve(name: str) -> Entry:
    """The planner a name names: a registry entry, or a plug-in's ``module:Class``.

    A plug-in's module is imported with :func:`importlib.import_module` (so it must be
    on ``sys.path``: installed, on ``PYTHONPATH``, or in the folder a command was run
    from); the attribute after the colon (dotted: ``module:Outer.Inner``) must be a
    :class:`~psomfb.navigator.Navigator` subclass, built as ``Class(params, config,
    rng, world)``, or a callable taking those arguments and returning a navigator. A
    plug-in is never an oracle.

    Args:
        name: ``--planner``'s or ``[planner] algorithm``'s value.

    Returns:
        The entry (for a plug-in: name ``name``, kind ``"plugin"``, summary the first
        line of its docstring).

    Raises:
        PlannerError: an unknown registry name (the message lists them), a name not of
            the ``module:Class`` form, a module that cannot be imported, no such
            attribute, or an attribute that is no navigator.
    """
    entry = REGISTRY.get(name)
    if entry is not None:
        return entry
    if not is_plugin(name):
        raise PlannerError(f"unknown planner {name!r} (choose from {', '.join(PLANNERS)})")
    if not PLUGIN_NAME.fullmatch(name):
        raise PlannerError(f"planner {name!r}: not a registry name nor module:Class "
                           f"(dotted Python names on both sides of one colon)")
    module_name, _, attribute = name.partition(":")
    try:
        target: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        missing = exc.name or module_name
        if module_name == missing or module_name.startswith(missing + "."):
            raise PlannerError(f"planner {name!r}: no module named {module_name!r} (it must "
                               f"be importable: installed, on PYTHONPATH, or in the folder "
                               f"psomfb-run or psomfb-bench runs in)") from None
        raise PlannerError(f"planner {name!r}: importing {module_name} failed: "
                           f"{exc}") from None
    except Exception as exc:  # the user's module raised (a SyntaxError too)
        raise PlannerError(f"planner {name!r}: importing {module_name} failed: "
                           f"{exc!r}") from None
    path = module_name
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise PlannerError(f"planner {name!r}: {path} has no attribute {part!r}")
        target = getattr(target, part)
        path += f".{part}" if path != module_name else f":{part}"
    if isinstance(target, type):
        if not issubclass(target, Navigator):
            raise PlannerError(f"planner {name!r}: {target.__qualname__} is not a subclass of "
                               f"psomfb.navigator.Navigator")
    elif not callable(target):
        raise PlannerError(f"planner {name!r}: a {type(target).__name__}, not a Navigator "
                           f"subclass or a factory returning one")
    doc = (getattr(target, "__doc__", None) or "").strip()
    summary = doc.splitlines()[0] if doc else f"the plug-in {name}"
    return Entry(name, "plugin", summary, _plugin_build(name, target))


def is_oracle(name: str) -> bool:
    """Whether the planner of this name is an oracle (given the true obstacles).

    Args:
        name: a planner name (a plug-in's ``module:Class`` is never an oracle; its
            module is not imported).

    Returns:
        True for oracles.
    """
    return False if is_plugin(name) else REGISTRY[name].oracle


def is_ablation(name: str) -> bool:
    """Whether the planner of this name is an ablation of the paper's method.

    Args:
        name: a planner name (a plug-in is never one; its module is not imported).

    Returns:
        True for ablations (left out of the default benchmark sweep).
    """
    return False if is_plugin(name) else REGISTRY[name].kind == "ablation"


def make_navigator(params: PlannerParams, config: NavigatorConfig, rng: np.random.Generator,
                   rays_per_sector: int, perception: str = "all",
                   max_range: float = 4.0, noise_std: float = 0.0,
                   sensing_latency: float = 0.0) -> Navigator:
    """The navigator of the planner ``params.algorithm`` names (a registry name or a plug-in).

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
        PlannerError: the name names no planner (:func:`resolve`), or a plug-in's
            construction failed.
        ValueError: the perception mode is unknown.
    """
    entry = resolve(params.algorithm)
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
