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
import signal
import sys
import time
from concurrent.futures import Executor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RERUN_ANALYTICS", "0")

from bench import report  # noqa: E402
from bench.ablation import choice_report  # noqa: E402
from bench.sweep import new_pool, stop_pool  # noqa: E402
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
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--workers", type=benchmark._count(1, benchmark.MAX_WORKERS),
                        default=os.cpu_count() or 1,
                        help="worker processes of the sweep (1 to 256)")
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
    pool = new_pool(args.workers)  # SIGINT is this process's to handle, not the workers'
    signal.signal(signal.SIGINT, _on_sigint)
    stages = 5

    def stage(k: int, what: str) -> float:
        _check_sigint()
        print(f"== [{k}/{stages}] {what}", flush=True)
        return time.perf_counter()

    def done(k: int, t0: float) -> None:
        _check_sigint()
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
        if code == 130:  # interrupted: the sweep said so, in one line
            _interrupted(pool, None)
        write_json_atomic(LOGS / "bench" / "ablation_choice.json", choice.result())
        done(4, t0)
    except (KeyboardInterrupt, SystemError) as exc:
        if not _by_sigint(exc):
            raise
        _interrupted(pool, "interrupted: make bench stopped; run again to resume its sweep "
                           f"from {RESULTS}")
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


_SIGINT = []  # set once SIGINT has come


def _on_sigint(signum: int, frame: object) -> None:
    """SIGINT: remember it, and raise KeyboardInterrupt as Python's own handler does.

    Python swallows an exception raised inside a ``__del__`` (and prints "Exception
    ignored"): the remembered signal still stops the run at the next stage boundary.
    """
    _SIGINT.append(signum)
    raise KeyboardInterrupt


def _check_sigint() -> None:
    """Raise KeyboardInterrupt if a SIGINT came and was swallowed on the way."""
    if _SIGINT:
        raise KeyboardInterrupt


def _by_sigint(exc: BaseException) -> bool:
    """Whether an exception is SIGINT's KeyboardInterrupt, as raised or as numba wraps it.

    A SIGINT that lands while a compiled kernel calls back into Python (numba
    unpickling a constant) surfaces as ``SystemError: ... returned a result with an
    exception set``, the KeyboardInterrupt only in its causes.

    Args:
        exc: the exception caught.

    Returns:
        True if it or one of its causes is a KeyboardInterrupt.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupted(pool: Executor, message: str | None) -> None:
    """End the run after SIGINT: the workers, one ``error:`` line, exit 130 at once.

    The workers are terminated (they ignore SIGINT; an episode left running would
    hold the exit). The process then ends with ``os._exit`` once stdout and stderr
    are flushed: no interpreter shutdown, so nothing still referenced (the OMPL
    bindings' nanobind objects, the stages' MuJoCo models) is torn down under a
    half-finished stage or reported as leaked. Every file this script writes is
    written atomically, so there is nothing left to flush but the two streams.

    Args:
        pool: the sweep's worker processes.
        message: the line to print (None: the stage printed its own).
    """
    stop_pool(pool)
    if message is not None:
        print(f"error: {message}", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)


def entry() -> None:
    """``python scripts/bench_all.py`` (``make bench``): exit with main's code, 130 on SIGINT."""
    try:
        code = main()
    except (KeyboardInterrupt, SystemError) as exc:  # in parsing or in the report
        if not _by_sigint(exc):
            raise
        print("error: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(130)
    sys.exit(code)


if __name__ == "__main__":
    entry()
