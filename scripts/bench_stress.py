#!/usr/bin/env python3
"""Stress run (make bench): many random dynamic episodes in MuJoCo, checked step by step.

For each episode: does it end with one of the four outcomes within its time limit; did
the robot ever overlap an obstacle without the testbed reporting the collision
("undetected": the contract's rule recomputed independently from the trajectory, on a
grid four times finer than the physics step, the robot interpolated between its
samples and the obstacles placed by their motion laws); how many collisions only the
continuous rule caught (between two steps); did MuJoCo's contacts and the rule disagree
on any step; did anything crash. Writes logs/bench_stress.json.
"""

from __future__ import annotations

import argparse
import collections
import os
import sys
import time
import traceback
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import nullcontext
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")

from bench.worlds import WorldSpec, random_world, world_scenario  # noqa: E402
from planners.registry import PERCEPTIONS, PLANNERS  # noqa: E402
from sim.episode import run_episode  # noqa: E402
from sim.outputs import write_json_atomic  # noqa: E402
from world.realism import PROFILES  # noqa: E402

OUTCOMES = ("goal", "collision", "timeout", "stuck")


def overlaps(scenario, traj: np.ndarray) -> bool:
    """Whether the robot overlaps an obstacle anywhere on a grid 4x finer than its samples.

    The robot is interpolated linearly between its samples, the obstacles placed by
    their motion laws. Only the sample intervals where an overlap is possible are
    refined: between two samples the clearance to obstacle j can fall below the larger
    of its two end values by at most the robot's move plus ``speed_j`` times the
    interval (a chord is no longer than its arc), so an interval whose bound stays
    clear cannot hold an overlapping grid point.

    Args:
        scenario: the episode's scenario.
        traj: (K, 3) ``[t, x, y]`` samples, K >= 2.

    Returns:
        True if some grid point has the robot more than 1 um inside an obstacle.
    """
    motion, r = scenario.motion, scenario.robot_radius
    times = traj[:, 0]
    ends = motion.clearances(times, traj[:, 1:], r)  # (K, M)
    move = np.hypot(*np.diff(traj[:, 1:], axis=0).T)  # robot, per interval
    speeds = np.array([o.speed for o in scenario.obstacles], dtype=float)
    bound = np.maximum(ends[:-1], ends[1:]) - move[:, None] - np.diff(times)[:, None] * speeds
    risky = (bound < -1e-6).any(axis=1)  # (K - 1,)
    if not risky.any():
        return False
    t = np.linspace(times[0], times[-1], 4 * (len(traj) - 1) + 1)
    interval = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(risky) - 1)
    near = risky[interval] | risky[np.clip(interval - 1, 0, None)]  # points on a boundary
    t = t[near]
    robot = np.column_stack([np.interp(t, times, traj[:, 1]), np.interp(t, times, traj[:, 2])])
    return bool((motion.clearances(t, robot, r).min(axis=1) < -1e-6).any())


def one(seed: int, planner: str = "pso-mfb", profile: str = "ideal",
        perception: str | None = None) -> dict:
    """Run and check one random dynamic episode (``perception`` None: the default)."""
    rng = np.random.default_rng(seed)
    spec = WorldSpec(obstacles=int(rng.integers(4, 11)), dynamic=float(rng.uniform(0.5, 1.0)),
                     speed=(0.05, 0.3), time_limit=60.0)
    try:
        scenario = world_scenario(random_world(spec, seed)).with_planner(profile=profile)
        episode = run_episode(scenario, seed=seed, planner=planner, perception=perception)
        s = episode.summary(trajectory=False)
    except Exception:  # a crash is a finding, not the end of the sweep
        return {"seed": seed, "crash": traceback.format_exc(limit=3)}
    traj = episode.trajectory()  # the summary's trajectory, as an array
    undetected = 0
    if len(scenario.obstacles) and len(traj) > 1:
        overlap = overlaps(scenario, traj)
        undetected = int(overlap and s["outcome"] != "collision")
    swept = sum(e["kind"] == "swept" for e in s["collision_events"])
    return {"seed": seed, "perception": episode.scenario.perception,
            "outcome": s["outcome"], "undetected": undetected, "swept": swept,
            "mismatches": s["contact_mismatches"], "sim_time": s["sim_time"],
            "within_limit": s["sim_time"] <= scenario.time_limit + scenario.timestep,
            "warnings": s["mujoco_warnings"], "reason": s["reason"]}


def main(argv: list[str] | None = None, pool: Executor | None = None) -> int:
    """Run the stress sweep and print what it found.

    Args:
        argv: the command line (None: ``sys.argv``).
        pool: worker processes to run the episodes in (None: ``--workers`` new ones).

    Returns:
        The exit code: 1 if an episode crashed or a collision went undetected.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--planner", default="pso-mfb", choices=PLANNERS)
    parser.add_argument("--profile", default="ideal", choices=PROFILES)
    parser.add_argument("--perception", default=None, choices=PERCEPTIONS,
                        help="what the planner is given (default: the worlds' own, static)")
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench_stress.json")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    with nullcontext(pool) if pool else ProcessPoolExecutor(args.workers) as workers:
        rows = list(workers.map(one, range(args.episodes), [args.planner] * args.episodes,
                             [args.profile] * args.episodes,
                             [args.perception] * args.episodes, chunksize=4))
    wall = time.perf_counter() - t0
    crashes = [r for r in rows if "crash" in r]
    ok = [r for r in rows if "crash" not in r]
    outcomes = collections.Counter(r["outcome"] for r in ok)
    report = {
        "episodes": len(rows), "planner": args.planner, "wall_time": wall,
        "outcomes": {k: outcomes.get(k, 0) for k in OUTCOMES},
        "profile": args.profile,
        "perception": ok[0]["perception"] if ok else args.perception,
        "undetected_collisions": sum(r["undetected"] for r in ok),
        "caught_between_steps": sum(r["swept"] for r in ok),
        "contact_mismatch_steps": sum(r["mismatches"] for r in ok),
        "over_time_limit": sum(not r["within_limit"] for r in ok),
        "mujoco_warnings": sum(bool(r["warnings"]) for r in ok),
        "crashes": len(crashes), "crash_details": crashes[:5],
        "failures": [{"seed": r["seed"], "outcome": r["outcome"], "reason": r["reason"]}
                     for r in ok if r["outcome"] != "goal"],
    }
    args.out.parent.mkdir(exist_ok=True)
    write_json_atomic(args.out, report)  # first: a reader that stops early loses no file
    try:
        _print_report(report, args, wall)
    except BrokenPipeError:  # e.g. piped into head: the report is written all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0 if not crashes and report["undetected_collisions"] == 0 else 1


def _print_report(report: dict, args: argparse.Namespace, wall: float) -> None:
    """The sweep's summary and every failure with its reason, on standard output."""
    print(f"stress: {report['episodes']} random dynamic episodes, planner {args.planner}, profile "
          f"{args.profile}, perception {report['perception']}, in "
          f"{wall:.0f} s ({args.workers} workers)")
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in report["outcomes"].items()))
    print(f"undetected collisions {report['undetected_collisions']}, caught between steps "
          f"{report['caught_between_steps']}, contact/rule "
          f"mismatch steps {report['contact_mismatch_steps']}, over time limit "
          f"{report['over_time_limit']}, episodes with MuJoCo warnings "
          f"{report['mujoco_warnings']}, crashes {report['crashes']}")
    for f in report["failures"]:
        print(f"  seed {f['seed']}: {f['outcome']}: {f['reason']}")
    print(f"written {args.out}")


if __name__ == "__main__":
    sys.exit(main())
