#!/usr/bin/env python3
"""make bench: the timings, every sweep, then docs/results.md, in one process.

In order: ``scripts/bench_planner.py`` and ``scripts/bench_loop.py`` time the planners
and the closed loop in this process while the workers wait; then every sweep of
:data:`bench.suites.SWEEPS` runs as one sweep (``psomfb-bench --sweep all``, rows in
``logs/bench/results.jsonl``; the ablation's choice measure beside it in the same
pool of workers, started first, so the kernels load once a worker); then
``python -m bench.report`` writes docs/results.md, its figures and the README's
results block. An interrupted ``make bench`` resumes its sweep from the rows already
written. Prints each stage's wall time and the total; stops at the first timing stage
that fails (exit code its own, 130 if interrupted); a sweep that finds a crash or an
unreported collision still gets its report, and the exit code is 1.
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

from bench import report  # noqa: E402
from bench.ablation import choice_report  # noqa: E402
from scripts import bench_loop, bench_planner, benchmark  # noqa: E402
from sim.outputs import write_json_atomic  # noqa: E402

LOGS = ROOT / "logs"
RESULTS = LOGS / "bench" / "results.jsonl"


def main(argv: list[str] | None = None) -> int:
    """Run the stages; return the first failing stage's exit code, or 0.

    Args:
        argv: the command line (None: ``sys.argv``).

    Returns:
        The exit code.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes of the sweep")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--quick", action="store_true",
                        help="a small version of every stage (2 worlds a suite, 1 paper seed, "
                             "short timings), to see the format in a minute or two")
    args = parser.parse_args(argv)
    small = {"bench_planner": ["--seeds", "3"], "bench_loop": ["--seeds", "1", "--reps", "1",
                                                              "--pairs", "1"],
             "sweep": ["--worlds", "2", "--paper-seeds", "1"]} if args.quick else {}
    os.chdir(ROOT)
    (LOGS / "bench").mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    run = report.machine()
    pool = ProcessPoolExecutor(args.workers)
    stages = 5

    def stage(k: int, what: str) -> float:
        print(f"== [{k}/{stages}] {what}", flush=True)
        return time.perf_counter()

    def done(k: int, t0: float) -> None:
        print(f"== [{k}/{stages}] done in {time.perf_counter() - t0:.0f} s", flush=True)

    try:
        # Forked now, before any stage has run (no recording or renderer open yet).
        pool.submit(os.getpid).result()
        for k, (name, module) in enumerate((("bench_planner", bench_planner),
                                            ("bench_loop", bench_loop)), 1):
            t0 = stage(k, f"scripts/{name}.py")
            code = module.main(small.get(name, []))
            done(k, t0)
            if code:
                print(f"error: scripts/{name}.py exited with {code}", file=sys.stderr)
                return code
        t0 = stage(3, "bench/ablation.py (the choice measure, in a worker)")
        choice = pool.submit(choice_report, 3 if args.quick else 30)
        done(3, t0)
        t0 = stage(4, f"psomfb-bench --sweep all --out {RESULTS.relative_to(ROOT)}")
        sweep = ["--sweep", "all", "--out", str(RESULTS), *small.get("sweep", [])]
        code = benchmark.main(sweep + ["--no-progress"] * args.no_progress, pool)
        write_json_atomic(LOGS / "bench" / "ablation_choice.json", choice.result())
        done(4, t0)
    except KeyboardInterrupt:
        print("error: stopped", file=sys.stderr)
        return 130
    finally:
        pool.shutdown(wait=False, cancel_futures=True)  # nothing queued is run after a stop
    t0 = stage(5, "python -m bench.report")
    write_json_atomic(LOGS / "bench" / "run.json",
                      {**run, "seconds": round(time.perf_counter() - start),
                       "quick": args.quick})
    report.main([])
    done(5, t0)
    print(f"== make bench: {stages} stages in {time.perf_counter() - start:.0f} s")
    if code:
        print("error: the sweep found a crash or an unreported collision", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
