#!/usr/bin/env python3
"""Every benchmark of ``make bench``, in order, in one process with one pool of workers.

The stages are the scripts' own ``main`` with the arguments listed in :data:`STAGES`
(each also runs alone: ``python scripts/<script>.py <arguments>``). Run together, they
share the imports and one set of worker processes, started before anything else: each
worker loads the compiled kernels once for all the sweeps, not once a sweep. The
timing benchmarks (``bench_planner``, ``bench_loop``) run in this process while the
workers wait. Stops at the first stage that fails, with its exit code; prints each
stage's wall time and the total.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RERUN_ANALYTICS", "0")

from scripts import (  # noqa: E402
    bench_ablation,
    bench_loop,
    bench_planner,
    bench_stress,
    benchmark,
)

#: (script, arguments) in the order they run.
STAGES: list[tuple[str, list[str]]] = [
    ("bench_planner", []),
    ("bench_loop", []),
    ("bench_stress", []),
    ("bench_stress", ["--planner", "pso-mfb-global", "--out", "logs/bench_stress_global.json"]),
    ("bench_stress", ["--planner", "pso-mfb", "--profile", "realistic",
                      "--out", "logs/bench_stress_realistic.json"]),
    ("bench_stress", ["--planner", "pso-mfb-global", "--profile", "realistic",
                      "--out", "logs/bench_stress_global_realistic.json"]),
    ("bench_ablation", []),
    ("benchmark", []),
    ("benchmark", ["--suites", "paper,cluttered,dynamic", "--worlds", "24",
                   "--paper-seeds", "3", "--seeds", "1", "--perceptions", "static",
                   "--rungs", "ideal,realistic", "--planners",
                   "pso-mfb,mfb,pso-mfb-global,tangent-graph,oracle,ompl-bitstar",
                   "--out", "logs/bench/global.csv"]),
    ("benchmark", ["--suites", "paper-dynamic,dynamic", "--paper-seeds", "3", "--seeds", "1",
                   "--perceptions", "static", "--rungs",
                   "ideal,drive,sensors,latency,realistic", "--planners",
                   "pso-mfb,mfb,pso-mfb-global,oda-only,tangent-graph,oracle",
                   "--out", "logs/bench/ladder.csv"]),
]
#: The scripts whose ``main`` takes the shared pool (the others time one process).
_POOLED = {"bench_stress", "bench_ablation", "benchmark"}
_MODULES = {"bench_planner": bench_planner, "bench_loop": bench_loop,
            "bench_stress": bench_stress, "bench_ablation": bench_ablation,
            "benchmark": benchmark}


def main(argv: list[str] | None = None) -> int:
    """Run the stages; return the first failing stage's exit code, or 0.

    Args:
        argv: the command line (None: ``sys.argv``).

    Returns:
        The exit code.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes of the sweeps")
    args = parser.parse_args(argv)
    os.chdir(ROOT)  # the stages' --out paths are the repository's
    start = time.perf_counter()
    pool = ProcessPoolExecutor(args.workers)
    try:
        # Forked now, before any stage has run (no recording or renderer open yet):
        # all the workers start at the first submit.
        pool.submit(os.getpid).result()
        for k, (name, stage_argv) in enumerate(STAGES, 1):
            command = " ".join(["scripts/" + name + ".py", *stage_argv])
            print(f"== [{k}/{len(STAGES)}] {command}", flush=True)
            t0 = time.perf_counter()
            run = _MODULES[name].main
            code = run(stage_argv, pool) if name in _POOLED else run(stage_argv)
            print(f"== [{k}/{len(STAGES)}] done in {time.perf_counter() - t0:.0f} s", flush=True)
            if code:
                print(f"error: {command} exited with {code}", file=sys.stderr)
                return code
    except KeyboardInterrupt:
        print("error: stopped", file=sys.stderr)
        return 130
    finally:
        pool.shutdown(wait=False, cancel_futures=True)  # nothing queued is run after a stop
    print(f"== make bench: {len(STAGES)} stages in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
