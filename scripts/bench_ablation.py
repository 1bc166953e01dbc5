#!/usr/bin/env python3
"""Ablation at equal evaluation budgets: what each part of the paper's method contributes.

Variants of the waypoint choice, each with the number of fitness evaluations it spends
per choice (every candidate scored counts, feasible or not):

- ``pso-mfb``: the paper's Algorithm 1 (5 PSO iterations x 5 particles x an MFB of 5
  bats over 1 + 5 iterations = 750);
- ``mfb``: MFB alone at its own budget (30), Table 4's baseline;
- ``mfb x25``: 25 independent MFB runs with the fixed (alpha, gamma) = (0.9, 0.9), the
  best kept (750);
- ``pso frozen``: PSO-MFB with eq. 11-12 skipped (750);
- ``random + LS``: 750 uniform candidates in the same window, the same Local Search (750);
- ``pso-mfb clamp``, ``mfb x25 clamp``: eq. 14's velocity capped at a quarter of the
  window's half-width, a common bat-algorithm practice (non-default, named so).

Two measures: (1) the fitness (eq. 6) of the waypoint each variant chooses from the
same planning states (the current points of the paper's static scene, as a PSO-MFB run
visits them), over many seeds; (2) closed-loop MuJoCo episodes: ``length_to_goal`` on
the paper's static scene and on random static worlds, and success.
Writes logs/bench_ablation.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import nullcontext
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")

from bench.worlds import WorldSpec, random_world, world_scenario  # noqa: E402
from planners.ablation import random_ls  # noqa: E402
from psomfb.bat import PlanningProblem  # noqa: E402
from psomfb.hybrid import mfb_only, pso_mfb  # noqa: E402
from psomfb.local_search import Obstacles  # noqa: E402
from sim.episode import run_episode  # noqa: E402
from sim.kinematic import run_kinematic  # noqa: E402
from sim.outputs import write_json_atomic  # noqa: E402
from world.scenario import Scenario, load_scenario  # noqa: E402

#: name -> (algorithm, parameter overrides)
VARIANTS: dict[str, tuple[str, dict]] = {
    "pso-mfb": ("pso-mfb", {}),
    "mfb": ("mfb", {}),
    "mfb x25": ("mfb", {"restarts": 25}),
    "pso frozen": ("pso-mfb", {"freeze_pso": True}),
    "random + LS": ("random-ls", {"samples": 750}),
    "pso-mfb clamp": ("pso-mfb", {"velocity_clamp": 0.25}),
    "mfb x25 clamp": ("mfb", {"restarts": 25, "velocity_clamp": 0.25}),
}
CHOOSERS = {"pso-mfb": pso_mfb, "mfb": mfb_only, "random-ls": random_ls}


def variant(scenario: Scenario, name: str) -> Scenario:
    """The scenario with a variant's planner."""
    algorithm, overrides = VARIANTS[name]
    params = dataclasses.replace(scenario.planner, algorithm=algorithm, **overrides)
    return dataclasses.replace(scenario, planner=params)


def planning_states(scenario: Scenario) -> list[PlanningProblem]:
    """The problems a PSO-MFB run of the paper's static scene solves, in order."""
    run = run_kinematic(scenario.with_planner("pso-mfb", 0, "all"))
    obstacles = Obstacles.inflate(scenario.motion.center0, scenario.motion.radii,
                                  scenario.robot_radius + scenario.planner.margin)
    return [PlanningProblem.around(p, scenario.goal, obstacles, scenario.known_bounds(),
                                   scenario.planner.search_radius)
            for p in run.planned_path[:-1]]


def choice_fitness(scenario: Scenario, seeds: int) -> dict[str, dict[str, float]]:
    """Mean chosen-waypoint fitness and evaluations per choice, per variant."""
    problems = planning_states(scenario)
    table = {}
    for name in VARIANTS:
        params = variant(scenario, name).planner
        choose = CHOOSERS[params.algorithm]
        fit, evals = [], []
        for k, problem in enumerate(problems):
            for s in range(seeds):
                rng = np.random.default_rng(np.random.SeedSequence([s, k]))
                c = choose(problem, params, rng)
                fit.append(c.fitness)
                evals.append(c.evaluations)
        fit_arr = np.array(fit).reshape(len(problems), seeds)
        table[name] = {"evaluations": float(np.mean(evals)),
                       "fitness_mean": float(fit_arr.mean()),
                       "per_state": fit_arr.mean(axis=1).tolist()}
    best = np.max([t["per_state"] for t in table.values()], axis=0)
    for t in table.values():
        ratio = np.array(t["per_state"]) / best
        t["fitness_vs_best"] = float(np.mean(ratio))
        t["states_within_0.1pct"] = float(np.mean(ratio >= 0.999))
    return table


def episode(task: tuple[str, str, dict | None, int]) -> dict:
    """One MuJoCo episode of a variant: (variant, scene name, world or None, seed)."""
    name, scene, world, seed = task
    base = (load_scenario(ROOT / "models" / "scenarios" / "paper_static.toml") if world is None
            else world_scenario(world))
    s = run_episode(variant(base, name), seed=seed).summary()
    return {"variant": name, "scene": scene, "seed": seed, "outcome": s["outcome"],
            "length_to_goal": s["length_to_goal"],
            "evaluations_per_plan": s["fitness_evaluations"] / max(s["plans"], 1)}


def main(argv: list[str] | None = None, pool: Executor | None = None) -> int:
    """Run both measures and print the table.

    Args:
        argv: the command line (None: ``sys.argv``).
        pool: worker processes to run the episodes in (None: ``--workers`` new ones).

    Returns:
        The exit code (0).
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=30, help="seeds per planning state")
    parser.add_argument("--episodes", type=int, default=10, help="seeds on the paper scene")
    parser.add_argument("--worlds", type=int, default=8, help="random static worlds")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench_ablation.json")
    args = parser.parse_args(argv)
    scenario = load_scenario(ROOT / "models" / "scenarios" / "paper_static.toml")
    fitness = choice_fitness(scenario, args.seeds)
    worlds = [random_world(WorldSpec(obstacles=8), 5000 + k, name=f"ablation-{k}")
              for k in range(args.worlds)]
    tasks = [(n, "paper-static", None, s) for n in VARIANTS for s in range(args.episodes)]
    tasks += [(n, w["name"], w, s) for n in VARIANTS for w in worlds for s in range(2)]
    with nullcontext(pool) if pool else ProcessPoolExecutor(args.workers) as workers:
        rows = list(workers.map(episode, tasks, chunksize=2))
    print("| variant | evaluations / choice | chosen fitness / best variant's (mean over "
          "states) | states within 0.1 % of the best "
          "| paper static: length to goal (m), mean | best | random static: success "
          "| length to goal (m), mean |")
    print("|---|---|---|---|---|---|---|---|")
    report = {"fitness": fitness, "episodes": rows, "table": {}}
    for name in VARIANTS:
        paper = [r for r in rows if r["variant"] == name and r["scene"] == "paper-static"]
        rand = [r for r in rows if r["variant"] == name and r["scene"] != "paper-static"]
        ok = [r for r in rand if r["outcome"] == "goal"]
        plen = [r["length_to_goal"] for r in paper if r["outcome"] == "goal"]
        row = {"evaluations": fitness[name]["evaluations"],
               "fitness_mean": fitness[name]["fitness_mean"],
               "states_within": fitness[name]["states_within_0.1pct"],
               "fitness_vs_best": fitness[name]["fitness_vs_best"],
               "paper_length_mean": float(np.mean(plen)) if plen else None,
               "paper_length_best": float(np.min(plen)) if plen else None,
               "paper_success": len(plen) / max(len(paper), 1),
               "random_success": len(ok) / max(len(rand), 1),
               "random_length_mean": float(np.mean([r["length_to_goal"] for r in ok]))
               if ok else None}
        report["table"][name] = row
        def fmt(v: float | None) -> str:
            return "n/a" if v is None else f"{v:.4f}"

        print(f"| {name} | {row['evaluations']:.0f} | {row['fitness_vs_best']:.4f} | "
              f"{row['states_within']:.0%} | {fmt(row['paper_length_mean'])} | "
              f"{fmt(row['paper_length_best'])} | {row['random_success']:.0%} | "
              f"{fmt(row['random_length_mean'])} |")
    args.out.parent.mkdir(exist_ok=True)
    write_json_atomic(args.out, report)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
