"""The ablation's first measure: the waypoint each variant chooses from the same states.

Every variant of :data:`bench.suites.VARIANTS` chooses the next waypoint from the
planning states a PSO-MFB run of the paper's static scene visits (its current points,
as the kinematic backend's run plans them), over many seeds; what is compared is the
fitness (eq. 6) of the choice and the evaluations it spent. The second measure, the
variants' closed-loop episodes, is the ``ablation`` sweep's rows.
"""

from __future__ import annotations

import numpy as np

from bench.suites import SCENARIOS, VARIANTS, variant
from planners.ablation import random_ls
from psomfb.bat import PlanningProblem
from psomfb.hybrid import mfb_only, pso_mfb
from psomfb.local_search import Obstacles
from sim.kinematic import run_kinematic
from world.scenario import Scenario, load_scenario

CHOOSERS = {"pso-mfb": pso_mfb, "mfb": mfb_only, "random-ls": random_ls}


def planning_states(scenario: Scenario) -> list[PlanningProblem]:
    """The problems a PSO-MFB run of the paper's static scene solves, in order.

    Args:
        scenario: the paper's static scene.

    Returns:
        One problem per waypoint the run chose.
    """
    run = run_kinematic(scenario.with_planner("pso-mfb", 0, "all"))
    obstacles = Obstacles.inflate(scenario.motion.center0, scenario.motion.radii,
                                  scenario.robot_radius + scenario.planner.margin)
    return [PlanningProblem.around(p, scenario.goal, obstacles, scenario.known_bounds(),
                                   scenario.planner.search_radius)
            for p in run.planned_path[:-1]]


def choice_fitness(scenario: Scenario, seeds: int) -> dict[str, dict[str, float]]:
    """Mean chosen-waypoint fitness and evaluations per choice, per variant.

    Args:
        scenario: the paper's static scene.
        seeds: seeds per planning state.

    Returns:
        Variant -> ``evaluations`` (mean per choice), ``fitness_mean``, ``per_state``
        (mean fitness per state), ``fitness_vs_best`` (mean over states of its fitness
        over the best variant's) and ``states_within_0.1pct`` (share of states where it
        is within 0.1 % of the best).
    """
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


def choice_report(seeds: int = 30) -> dict:
    """The choice measure on the paper's static scene, as ``make bench`` writes it.

    Args:
        seeds: seeds per planning state.

    Returns:
        ``{"seeds": seeds, "variants": choice_fitness(...)}``.
    """
    scenario = load_scenario(SCENARIOS / "paper_static.toml")
    return {"seeds": seeds, "variants": choice_fitness(scenario, seeds)}
