#!/usr/bin/env python3
"""Planner benchmark: planning time per waypoint and per static scene (make bench).

Runs Algorithm 3 geometrically (no physics) on the paper's static scene for each seed
and planner, and reports the planning time per call of the planner (median, p99), for
the whole scene, and the path lengths completed to the goal (``length_to_goal``: the
run stops within 5 cm of it). Writes logs/bench_planner.json.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from psomfb.objective import path_fitness  # noqa: E402
from sim.kinematic import run_kinematic  # noqa: E402
from sim.outputs import write_json_atomic  # noqa: E402
from world.assets import scenarios_dir  # noqa: E402
from world.scenario import load_scenario  # noqa: E402

EXACT_OPTIMUM = 14.5249
PAPER = {"pso-mfb": {"best": 14.7785, "minutes": 3.48}, "mfb": {"best": 14.793, "minutes": 0.553}}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench_planner.json")
    args = parser.parse_args(argv)
    scenario = load_scenario(scenarios_dir() / "paper_static.toml")
    results = {"hardware": f"{platform.processor() or platform.machine()}, "
                           f"{platform.python_implementation()} {platform.python_version()}",
               "scenario": scenario.name, "seeds": args.seeds, "planners": {}}
    print(f"paper static scene, {args.seeds} seeds, geometric run of Algorithm 3")
    print(f"{'planner':8} {'median ms/plan':>15} {'p99 ms/plan':>12} {'plans':>6} "
          f"{'scene s (mean)':>15} {'length mean':>12} {'min':>8} {'max':>8} {'fitness':>8}")
    for planner in ("pso-mfb", "mfb"):
        sc = scenario.with_planner(planner)
        run_kinematic(sc, seed=0)  # warm-up: loads (or compiles) the numba kernels, untimed
        runs = [run_kinematic(sc, seed=s) for s in range(args.seeds)]
        per_plan = np.concatenate([r.plan_times for r in runs]) * 1000.0
        scene = np.array([r.planning_time for r in runs])
        lengths = np.array([r.length_to_goal for r in runs])
        row = {
            "median_ms_per_plan": float(np.median(per_plan)),
            "p99_ms_per_plan": float(np.percentile(per_plan, 99)),
            "plans_per_scene": float(len(per_plan) / len(runs)),
            "scene_planning_s_mean": float(scene.mean()),
            "scene_planning_s_max": float(scene.max()),
            "lengths": lengths.tolist(),
            "length_mean": float(lengths.mean()),
            "fitness_mean": float(np.mean([path_fitness(x) for x in lengths])),
            "outcomes": [r.outcome for r in runs],
            "paper": PAPER[planner],
            "ratio_to_optimum_mean": float(lengths.mean() / EXACT_OPTIMUM),
        }
        results["planners"][planner] = row
        print(f"{planner:8} {row['median_ms_per_plan']:15.2f} {row['p99_ms_per_plan']:12.2f} "
              f"{row['plans_per_scene']:6.1f} {row['scene_planning_s_mean']:15.3f} "
              f"{row['length_mean']:12.4f} {lengths.min():8.4f} {lengths.max():8.4f} "
              f"{row['fitness_mean']:8.5f}")
    print(f"exact optimum {EXACT_OPTIMUM} m; paper PSO-MFB best 14.7785 m in 3.48 min (MATLAB)")
    args.out.parent.mkdir(exist_ok=True)
    write_json_atomic(args.out, results)
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
