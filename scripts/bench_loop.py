#!/usr/bin/env python3
"""Closed-loop speed (make bench): real-time factor of the paper's dynamic episode.

Measures, on models/scenarios/paper_dynamic.toml:
- physics + sensing alone: physics steps per second with a fixed command (no planner);
- the whole loop (physics + sensing + planner), with and without the Rerun recording:
  real-time factor (sim_time / wall_time), steps per second and the planner's share.
Writes logs/bench_loop.json.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RERUN_ANALYTICS", "0")

from sim.episode import make_environment, run_loop, start_episode  # noqa: E402
from sim.outputs import write_json_atomic  # noqa: E402
from sim.recorder import RerunRecorder  # noqa: E402
from world.scenario import load_scenario  # noqa: E402


def physics_only(scenario, seconds: float) -> float:
    """Physics steps per second of the environment driven by a fixed command."""
    env, task = make_environment(scenario)
    env.reset()
    command = np.array([0.2, 0.2])
    t0 = time.perf_counter()
    ticks = int(seconds / scenario.control_period)
    for _ in range(ticks):
        if env.step(command).last():
            break
    wall = time.perf_counter() - t0
    return task.log.physics_steps / wall


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench_loop.json")
    args = parser.parse_args(argv)
    scenario = load_scenario(ROOT / "models" / "scenarios" / "paper_dynamic.toml")
    rays = 12 * scenario.rays_per_sector
    steps_alone = float(np.median([physics_only(scenario, 20.0) for _ in range(3)]))
    rows = {}
    for label, recording in (("no recording", False), ("with recording", True)):
        rtf, sps, share, walls = [], [], [], []
        for seed in range(args.seeds):
            episode = start_episode(scenario, seed)
            with tempfile.TemporaryDirectory() as tmp:
                recorder = RerunRecorder(Path(tmp) / "b.rrd", episode) if recording else None
                run_loop(episode, recorder)
                if recorder is not None:
                    t0 = time.perf_counter()
                    recorder.close(episode.summary())
                    episode.wall_time += time.perf_counter() - t0
            s = episode.summary()
            rtf.append(s["sim_time"] / episode.wall_time)
            sps.append(s["physics_steps"] / episode.wall_time)
            share.append(s["planning_time"] / episode.wall_time)
            walls.append(episode.wall_time)
        rows[label] = {"real_time_factor_median": float(np.median(rtf)),
                       "real_time_factor_min": float(np.min(rtf)),
                       "steps_per_second_median": float(np.median(sps)),
                       "planner_share_median": float(np.median(share)),
                       "wall_time_median": float(np.median(walls))}
    print(f"paper dynamic scene, {rays} rays, timestep {scenario.timestep} s, "
          f"control period {scenario.control_period} s, {args.seeds} seeds")
    print(f"physics + sensing alone: {steps_alone:,.0f} steps/s")
    print(f"{'loop':16} {'RTF median':>11} {'RTF min':>8} {'steps/s':>9} {'planner share':>14} "
          f"{'wall s':>7}")
    for label, r in rows.items():
        print(f"{label:16} {r['real_time_factor_median']:11.1f} {r['real_time_factor_min']:8.1f} "
              f"{r['steps_per_second_median']:9,.0f} {r['planner_share_median']:14.0%} "
              f"{r['wall_time_median']:7.3f}")
    args.out.parent.mkdir(exist_ok=True)
    write_json_atomic(args.out, {"physics_only_steps_per_second": steps_alone, "rays": rays,
                                 "loops": rows})
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
