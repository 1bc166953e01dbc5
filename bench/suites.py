"""What the benchmarks run: world suites, ablation variants and the named sweeps.

A sweep is worlds x planners x seeds x perception modes x realism rungs; each of its
episodes is a :class:`Task`, and each task gives one results row (:mod:`bench.sweep`).
Every benchmark of ``make bench`` is a :class:`SweepSpec` of :data:`SWEEPS`:

- ``default``: every planner on the paper's scenes and random static, cluttered and
  dynamic worlds, under each perception mode (what honest perception costs; the
  paper's Table 7 view; the OMPL baselines);
- ``global``: ``pso-mfb-global`` against the others on 24 cluttered and 24 dynamic
  worlds, ideal and realistic;
- ``ladder``: the realism ladder (:mod:`bench.ladder`) on the paper's dynamic scene
  and random dynamic worlds;
- ``stress``: 1000 random dynamic worlds (:func:`bench.worlds.stress_world`), every
  episode checked against the collision rule;
- ``crowd``: every planner among pedestrians (:func:`world.generators.crowd_world`,
  CrowdNav's circle and square crossings), ideal and realistic, with CrowdNav's figures;
- ``ablation``: the variants of :data:`VARIANTS` at equal evaluation budgets on the
  paper's static scene and random static worlds;
- ``ranked``: the difficulty-ranked suites (:mod:`bench.ranked`: static, dynamic and
  crowd worlds in easy, medium and hard bins), ideal and realistic.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, NamedTuple

from bench.ladder import RUNGS, on_rung
from bench.ranked import FAMILIES, RANKED_WORLDS, ranked_world
from bench.worlds import suite_world
from planners.registry import (
    PERCEPTIONS,
    PLANNER_CHOICES,
    PLANNERS,
    is_ablation,
    is_oracle,
    is_plugin,
    resolve,
)
from planners.tangent_graph import shortest_path
from world.assets import scenarios_dir
from world.generators import world_scenario
from world.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = scenarios_dir()  # the checkout's models/scenarios, or the installed ones

#: The paper's scenes, by suite name.
PAPER = ("paper-static", "paper-dynamic")
#: Every world suite a sweep can name (``paper`` is both paper scenes).
SUITES = ("paper", *PAPER, "static", "cluttered", "dynamic", "stress", "crowd", "ablation",
          *FAMILIES)

#: The optimum is the shortest path among the obstacles inflated by r_MR plus the
#: clearance the path planners keep (m): the planner margin 2 cm + the path margin 3 cm.
CLEARANCE = 0.05

#: Ablation variant -> (planner, parameter overrides): equal evaluation budgets.
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "pso-mfb": ("pso-mfb", {}),
    "mfb": ("mfb", {}),
    "mfb x25": ("mfb", {"restarts": 25}),
    "pso frozen": ("pso-mfb", {"freeze_pso": True}),
    "random + LS": ("random-ls", {"samples": 750}),
    "pso-mfb clamp": ("pso-mfb", {"velocity_clamp": 0.25}),
    "mfb x25 clamp": ("mfb", {"restarts": 25, "velocity_clamp": 0.25}),
}


class Task(NamedTuple):
    """One episode of a sweep; its fields (but ``index``) are the row's identity.

    Attributes:
        sweep: the sweep it belongs to (a key of :data:`SWEEPS`, or a custom name).
        suite: the world suite (:data:`SUITES`, ``paper`` resolved to its two scenes).
        index: the world's index in its suite (0 for a paper scene).
        planner: the planner's registry name.
        variant: the ablation variant (a key of :data:`VARIANTS`), or ``""``.
        seed: the planner seed.
        perception: ``[perception] prior``.
        rung: the realism rung (:data:`bench.ladder.RUNGS`).
    """

    sweep: str
    suite: str
    index: int
    planner: str
    variant: str
    seed: int
    perception: str
    rung: str


class SweepSpec(NamedTuple):
    """A sweep: worlds x planners (or variants) x seeds x perception modes x rungs.

    Attributes:
        name: the sweep's name (the rows' ``sweep``).
        suites: world suites.
        planners: planner names (ignored when ``variants`` is given).
        perceptions: perception modes (an oracle runs under the first only).
        rungs: realism rungs.
        seeds: planner seeds per random world (the stress suite: one, the world's own).
        paper_seeds: planner seeds on each paper scene.
        worlds: worlds per random suite.
        variants: ablation variants (then each variant's planner is swept).
    """

    name: str
    suites: tuple[str, ...]
    planners: tuple[str, ...]
    perceptions: tuple[str, ...] = ("static",)
    rungs: tuple[str, ...] = ("ideal",)
    seeds: int = 1
    paper_seeds: int = 3
    worlds: int = 6
    variants: tuple[str, ...] = ()


#: The default sweep's planners: every planner of the registry but the ablations and the
#: clairvoyant bound (a per-world reference, computed once a world, not a robot).
DEFAULT_PLANNERS = tuple(p for p in PLANNERS if not is_ablation(p) and p != "clairvoyant")

#: The sweeps of ``make bench``, in the order they are listed in docs/results.md.
SWEEPS: dict[str, SweepSpec] = {s.name: s for s in (
    SweepSpec("default", ("paper", "static", "cluttered", "dynamic"), DEFAULT_PLANNERS,
              perceptions=PERCEPTIONS),
    SweepSpec("global", ("paper", "cluttered", "dynamic"),
              ("pso-mfb", "mfb", "pso-mfb-global", "tangent-graph", "oracle", "ompl-bitstar"),
              rungs=("ideal", "realistic"), worlds=24),
    SweepSpec("ladder", ("paper-dynamic", "dynamic"),
              ("pso-mfb", "mfb", "pso-mfb-global", "oda-only", "tangent-graph", "oracle"),
              rungs=tuple(RUNGS)),
    SweepSpec("stress", ("stress",), ("pso-mfb", "pso-mfb-global"),
              rungs=("ideal", "realistic"), worlds=1000),
    SweepSpec("crowd", ("crowd",), DEFAULT_PLANNERS, rungs=("ideal", "realistic"), worlds=16),
    SweepSpec("ablation", ("paper-static", "ablation"), (), seeds=2, paper_seeds=10,
              worlds=8, variants=tuple(VARIANTS)),
    SweepSpec("ranked", FAMILIES, ("pso-mfb", "mfb", "pso-mfb-global", "oda-only",
                                   "tangent-graph", "oracle"),
              rungs=("ideal", "realistic"), worlds=RANKED_WORLDS),
)}


def sweep_tasks(spec: SweepSpec) -> list[Task]:
    """The episodes of a sweep, in a fixed order (the order of its rows).

    Args:
        spec: the sweep.

    Returns:
        One task per episode; an oracle only under the first perception mode.

    Raises:
        ValueError: an unknown suite, planner, variant, perception mode or rung.
    """
    _check(spec)
    runs = ([(VARIANTS[v][0], v) for v in spec.variants] if spec.variants
            else [(p, "") for p in spec.planners])
    tasks = []
    for suite in spec.suites:
        for name in PAPER if suite == "paper" else (suite,):
            if name in PAPER:
                worlds = [(0, s) for s in range(spec.paper_seeds)]
            elif name == "stress":  # each stress world is its own planner seed
                worlds = [(k, k) for k in range(spec.worlds)]
            else:
                worlds = [(k, s) for k in range(spec.worlds) for s in range(spec.seeds)]
            tasks += [Task(spec.name, name, k, planner, variant, seed, perception, rung)
                      for k, seed in worlds for planner, variant in runs
                      for perception in spec.perceptions for rung in spec.rungs
                      if perception == spec.perceptions[0] or not is_oracle(planner)]
    return tasks


def _check(spec: SweepSpec) -> None:
    for name in spec.planners:
        if is_plugin(name):  # a plug-in's module:Class: imported and checked here, once
            resolve(name)  # (PlannerError, a ValueError); a Ray worker imports it again
    for kind, names, known in (("suite", spec.suites, SUITES),
                               ("planner", spec.planners, PLANNER_CHOICES),
                               ("variant", spec.variants, VARIANTS),
                               ("perception", spec.perceptions, PERCEPTIONS),
                               ("rung", spec.rungs, RUNGS)):
        for name in names:
            if name not in known:
                raise ValueError(f"unknown {kind} {name!r} (choose from {', '.join(known)})")
    if not spec.perceptions or not spec.rungs:
        raise ValueError("a sweep needs at least one perception mode and one rung")


def task_world(task: Task) -> tuple[Scenario, float | None]:
    """The scenario a task runs (its world, variant and rung) and the world's optimum.

    Args:
        task: the episode.

    Returns:
        ``(scenario, optimum)``: the optimum is the exact shortest path among the
        obstacles inflated by r_MR + :data:`CLEARANCE` at t = 0 where no obstacle
        moves, else None.
    """
    if task.suite in PAPER:
        scenario = load_scenario(SCENARIOS / f"{task.suite.replace('-', '_')}.toml")
    elif task.suite in FAMILIES:
        scenario = world_scenario(ranked_world(task.suite, task.index))
    else:
        scenario = world_scenario(suite_world(task.suite, task.index))
    optimum = None
    if not scenario.motion.moving.any():
        sp = shortest_path(scenario.start, scenario.goal, scenario.motion.center0,
                           scenario.motion.radii + scenario.robot_radius + CLEARANCE)
        optimum = None if sp is None else sp.length
    if task.variant:
        scenario = variant(scenario, task.variant)
    return on_rung(scenario, task.rung), optimum


def variant(scenario: Scenario, name: str) -> Scenario:
    """The scenario with an ablation variant's planner and parameters.

    Args:
        scenario: the world.
        name: a key of :data:`VARIANTS`.

    Returns:
        The scenario whose ``[planner]`` is the variant's.
    """
    algorithm, overrides = VARIANTS[name]
    params = dataclasses.replace(scenario.planner, algorithm=algorithm, **overrides)
    return dataclasses.replace(scenario, planner=params)
