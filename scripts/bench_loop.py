#!/usr/bin/env python3
"""Closed-loop speed (make bench): the loop against MuJoCo's bare step, side by side.

Measures, in one process on models/scenarios/paper_dynamic.toml:
- bare ``mj_step`` of the compiled model with its rangefinders (the reference);
- physics + sensing + task alone (a fixed command, no planner);
- the whole loop per planner (``mfb``, ``pso-mfb``, ``pso-mfb-global``): microseconds
  per physics step, loop / bare, real-time factor, plan times (median, p99) and the
  planner's share of the wall time;
- the Rerun recording's overhead on top of the ``pso-mfb`` loop, from the same seeds
  run recorded and not, back to back (which goes first alternates), split into its part
  in the loop (the ticks' rows and the sends) and the time to open and close the file,
  and as microseconds and bare steps per physics step;
- the planning time of a whole episode on the paper's static scene;
- whole processes, start-up included: one that only imports MuJoCo and steps the scene's
  model as often as the default ``psomfb-run`` does, the same plus numba's fixed start-up
  (import, one cached kernel loaded and called), and ``psomfb-run`` itself without and
  with its recording (wall seconds, the best of ``--reps`` rounds, interleaved).

Every timing is the best of ``--reps`` rounds; each round times bare ``mj_step``, every
planner on every seed, and every seed recorded and plain back to back (``--pairs``
times: the recording's cost is the difference of two noisy times). On a shared
machine another tenant can slow a run by half for a minute, never speed one up: the
fastest round of each episode is the code's own cost, and a slow spell falls on all of
them alike. Ratios are of these bests, measured in the same run, except the recording's:
that is the median, over a seed's pairs, of a recorded run against the plain run right
beside it (a plain run's best can fall in a quiet minute its recorded partner missed).
Writes logs/bench_loop.json.
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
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
from sim.physics import bare_step_rate  # noqa: E402
from sim.recorder import RerunRecorder  # noqa: E402
from sim.scene import scene_xml  # noqa: E402
from world.assets import scenarios_dir  # noqa: E402
from world.scenario import load_scenario  # noqa: E402

PLANNERS = ("mfb", "pso-mfb", "pso-mfb-global")


def physics_only(scenario, seconds: float) -> tuple[float, float]:
    """Steps per second of the environment driven by a fixed command, and of bare mj_step."""
    env, task = make_environment(scenario)
    env.reset()
    bare = bare_step_rate(env.physics)
    command = np.array([0.2, 0.2])
    t0 = time.perf_counter()
    ticks = int(seconds / scenario.control_period)
    for _ in range(ticks):
        if env.step(command).last():
            break
    wall = time.perf_counter() - t0
    return task.log.physics_steps / wall, bare


def loop(scenario, planner: str, seed: int, recording: bool) -> dict[str, float | list]:
    """One episode's timings.

    The recording's cost is its opening, its tick calls (inside the loop) and its close.
    The summary it stores is made first, untimed: a run makes it whether it records or
    not. A garbage collection before the episode starts each one from the same state.

    Returns:
        ``us_per_step`` (the whole run, a recording's opening and closing included),
        ``loop_us_per_step`` (the loop alone), ``file_ms`` (opening and closing the
        recording, 0 without one), ``rtf``, ``share`` (the planner's), ``plan_times``
        and ``planning_time``.
    """
    episode = start_episode(scenario, seed, planner)
    closed = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        gc.collect()
        t0 = time.perf_counter()
        recorder = RerunRecorder(Path(tmp) / "b.rrd", episode) if recording else None
        opened = time.perf_counter() - t0
        run_loop(episode, recorder)
        looped = episode.wall_time
        if recorder is not None:
            summary = episode.summary()
            t0 = time.perf_counter()
            recorder.close(summary)
            closed = time.perf_counter() - t0
            episode.wall_time += opened + closed
    s = episode.summary()
    return {"us_per_step": 1e6 * episode.wall_time / s["physics_steps"],
            "loop_us_per_step": 1e6 * looped / s["physics_steps"],
            "file_ms": 1e3 * (opened + closed),
            "rtf": s["sim_time"] / episode.wall_time,
            "share": s["planning_time"] / episode.wall_time,
            "plan_times": list(episode.navigator.plan_times),
            "planning_time": s["planning_time"]}


#: A process that only imports MuJoCo and steps a model (argv: the MJCF file, the steps).
BARE_PROCESS = """import sys
import mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1])
d = mujoco.MjData(m)
for _ in range(int(sys.argv[2])):
    mujoco.mj_step(m, d)
"""
#: numba's fixed start-up: its import, one cached kernel loaded and called.
NUMBA_START = """import numba
import numpy as np


@numba.njit(cache=True)
def one(x):
    return x.sum()


one(np.ones(3))
"""


def whole_processes(scenario, reps: int) -> dict[str, float]:
    """Wall seconds of whole processes, start-up included (the best of ``reps`` rounds).

    Args:
        scenario: the paper's dynamic scene (the default of ``psomfb-run``).
        reps: rounds; each times every process once, in turn.

    Returns:
        ``{label: seconds}``: ``bare`` (import MuJoCo, step the scene's model as often as
        ``psomfb-run`` does), ``numba start-up + bare``, ``psomfb-run --no-rrd`` and
        ``psomfb-run`` (its recording written).
    """
    episode = start_episode(scenario)
    run_loop(episode)
    steps = episode.task.log.physics_steps
    run = [sys.executable, str(ROOT / "scripts" / "run_dynamic.py"), "--quiet"]
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "scene.xml").write_text(scene_xml(scenario))
        (folder / "bare.py").write_text(BARE_PROCESS)
        (folder / "floor.py").write_text(NUMBA_START + BARE_PROCESS)
        model = [str(folder / "scene.xml"), str(steps)]
        commands = {
            "bare": ([sys.executable, str(folder / "bare.py"), *model], None),
            "numba start-up + bare": ([sys.executable, str(folder / "floor.py"), *model],
                                      {**os.environ, "NUMBA_CACHE_DIR": str(folder / "nb")}),
            "psomfb-run --no-rrd": ([*run, "--no-rrd"], None),
            "psomfb-run": ([*run, "--rrd", str(folder / "r.rrd")], None)}
        for command, env in commands.values():  # once untimed: caches warm
            subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
        for _ in range(reps):
            for label, (command, env) in commands.items():
                t0 = time.perf_counter()
                subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
                best[label] = min(best.get(label, np.inf), time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--reps", type=int, default=4,
                        help="rounds of every timed episode; each one's fastest counts")
    parser.add_argument("--pairs", type=int, default=3,
                        help="recorded and plain pairs of every seed in each round: the "
                             "recording's cost is a difference of two noisy times")
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench_loop.json")
    args = parser.parse_args(argv)
    scenario = load_scenario(scenarios_dir() / "paper_dynamic.toml")
    static = load_scenario(scenarios_dir() / "paper_static.toml")
    rays = 12 * scenario.rays_per_sector
    alone_rates, bare_rates = [], []

    def reference() -> None:  # bare mj_step (and the loop without a planner), again
        for _ in range(args.reps):
            a, b = physics_only(scenario, 10.0)
            alone_rates.append(a)
            bare_rates.append(b)

    rows: dict[str, dict] = {}
    for planner in PLANNERS:  # warm-up: loads (or compiles) the numba kernels, untimed
        loop(scenario, planner, 0, False)
    loop(scenario, "pso-mfb", 0, True)  # and Rerun's first recording stream
    # What the process holds now (modules, kernels, MuJoCo's bindings) is left out of
    # the collections before each episode: they then sweep only what episodes made, in
    # about 1 ms instead of 90.
    gc.collect()
    gc.freeze()
    # Rounds: each times bare mj_step, every planner on every seed, and every seed
    # recorded and plain back to back; a slow spell of the machine then falls on all of
    # them alike, and each episode's fastest round counts.
    labels = [*PLANNERS, "pso-mfb + recording", "pso-mfb (beside recording)"]
    runs: dict[tuple[str, int], list[dict]] = {(lab, s): [] for lab in labels
                                               for s in range(args.seeds)}
    pair_ratios: list[list[float]] = [[] for _ in range(args.seeds)]
    loop_ratios: list[list[float]] = [[] for _ in range(args.seeds)]
    file_ms: list[list[float]] = [[] for _ in range(args.seeds)]
    for k in range(args.reps):
        reference()
        for planner in PLANNERS:
            for seed in range(args.seeds):
                runs[planner, seed].append(loop(scenario, planner, seed, False))
        for j in range(args.pairs):
            for seed in range(args.seeds):
                first = (k + j + seed) % 2 == 0
                pair = {}
                for recording in ((False, True) if first else (True, False)):
                    label = ("pso-mfb + recording" if recording
                             else "pso-mfb (beside recording)")
                    pair[recording] = loop(scenario, "pso-mfb", seed, recording)
                    runs[label, seed].append(pair[recording])
                pair_ratios[seed].append(pair[True]["us_per_step"]
                                         / pair[False]["us_per_step"] - 1.0)
                loop_ratios[seed].append(pair[True]["loop_us_per_step"]
                                         / pair[False]["us_per_step"] - 1.0)
                file_ms[seed].append(pair[True]["file_ms"])
    fastest = {key: min(r, key=lambda x: x["us_per_step"]) for key, r in runs.items()}
    runs_of = {lab: [fastest[lab, s] for s in range(args.seeds)] for lab in labels[:-1]}
    # The recording's cost: each recorded run against the plain run right beside it,
    # the median of a seed's pairs. (The fastest recorded run against the fastest plain
    # one, also kept, is thrown off when a plain run falls in a fast spell of the
    # machine that its recorded partner missed.)
    ratios = [float(np.median(r)) for r in pair_ratios]
    best_ratios = [fastest["pso-mfb + recording", s]["us_per_step"]
                   / fastest["pso-mfb (beside recording)", s]["us_per_step"] - 1.0
                   for s in range(args.seeds)]
    alone, bare = max(alone_rates), max(bare_rates)
    bare_us = 1e6 / bare
    for label, best in runs_of.items():
        plans = np.concatenate([r["plan_times"] for r in best]) if best else np.zeros(0)
        us = float(np.median([r["us_per_step"] for r in best]))
        rows[label] = {"us_per_step": us, "loop_over_bare": us / bare_us,
                       "real_time_factor": float(np.median([r["rtf"] for r in best])),
                       "plan_ms_median": 1e3 * float(np.median(plans)) if len(plans) else 0.0,
                       "plan_ms_p99": 1e3 * float(np.percentile(plans, 99)) if len(plans) else 0.0,
                       "planner_share": float(np.median([r["share"] for r in best]))}
    rows["pso-mfb + recording"]["recording_overhead"] = float(np.median(ratios))
    rows["pso-mfb + recording"]["recording_overhead_by_seed"] = ratios
    rows["pso-mfb + recording"]["recording_overhead_fastest_by_seed"] = best_ratios
    # The same pairs split: the recorded run's loop alone (its tick calls and the sends
    # between) against the plain run, and the time to open and close the file; and the
    # whole cost per physics step, in microseconds and in bare steps, on the fastest
    # plain loop (the table's).
    in_loop = [float(np.median(r)) for r in loop_ratios]
    per_file = [float(np.median(r)) for r in file_ms]
    plain_us = rows["pso-mfb"]["us_per_step"]
    rows["pso-mfb + recording"].update({
        "recording_in_loop": float(np.median(in_loop)), "recording_in_loop_by_seed": in_loop,
        "recording_file_ms": float(np.median(per_file)), "recording_file_ms_by_seed": per_file,
        "recording_us_per_step": float(np.median(ratios)) * plain_us,
        "recording_over_bare": float(np.median(ratios)) * plain_us / bare_us})
    static_planning = {p: float(np.median([min(loop(static, p, s, False)["planning_time"]
                                               for _ in range(args.reps))
                                           for s in range(args.seeds)]))
                       for p in ("pso-mfb", "pso-mfb-global")}
    gc.unfreeze()  # the frozen objects freed at exit as usual (nanobind checks for leaks)
    processes = whole_processes(scenario, args.reps)
    print(f"paper dynamic scene, {rays} rays, timestep {scenario.timestep} s, "
          f"control period {scenario.control_period} s, {args.seeds} seeds")
    print(f"bare mj_step: {bare_us:.1f} us ({bare:,.0f} steps/s); physics + sensing + task "
          f"alone: {1e6 / alone:.1f} us ({alone / bare:.2f} of bare's rate)")
    print(f"{'loop':22} {'us/step':>8} {'/ bare':>7} {'RTF':>6} {'plan med ms':>12} "
          f"{'plan p99 ms':>12} {'planner':>8}")
    for label, r in rows.items():
        print(f"{label:22} {r['us_per_step']:8.1f} {r['loop_over_bare']:7.1f} "
              f"{r['real_time_factor']:6.1f} {r['plan_ms_median']:12.2f} "
              f"{r['plan_ms_p99']:12.2f} {r['planner_share']:8.0%}")
    print(f"recording overhead on pso-mfb: {float(np.median(ratios)):.0%} (median over "
          f"{len(ratios)} seeds, {min(ratios):.0%} to {max(ratios):.0%}; each seed the "
          f"median of {args.reps * args.pairs} pairs, recorded and not, back to back; "
          f"fastest against fastest: {float(np.median(best_ratios)):.0%})")
    rec = rows["pso-mfb + recording"]
    print(f"  in the loop (the ticks' rows and the sends): {rec['recording_in_loop']:.0%} "
          f"({min(in_loop):.0%} to {max(in_loop):.0%}); opening and closing the file: "
          f"{rec['recording_file_ms']:.1f} ms a run ({min(per_file):.1f} to "
          f"{max(per_file):.1f}); in all "
          f"{rec['recording_us_per_step']:.1f} us a physics step, "
          f"{rec['recording_over_bare']:.2f} of a bare mj_step")
    print("paper static scene, planning per episode: " + ", ".join(
        f"{p} {t * 1e3:.1f} ms" for p, t in static_planning.items()))
    print("whole processes (s, start-up included): " + ", ".join(
        f"{label} {t:.2f} ({t / processes['bare']:.1f}x bare)"
        for label, t in processes.items()))
    args.out.parent.mkdir(exist_ok=True)
    write_json_atomic(args.out, {"bare_steps_per_second": bare, "physics_only_steps_per_second":
                                 alone, "rays": rays, "loops": rows,
                                 "paper_static_planning_s": static_planning,
                                 "process_seconds": processes})
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
