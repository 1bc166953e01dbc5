#!/usr/bin/env python3
"""Ray against the process backend: one sweep's wall time on 1, 2 and 4 local Ray workers.

Runs one fixed list of ``--episodes`` episodes (default 500) through
:func:`bench.sweep.run_sweep` several times, each time into a fresh results file in a
temporary folder: first on the process backend with one worker a core
(``os.cpu_count()``), then on a local Ray of each ``--ray-workers`` CPU count (default
1, 2 and 4). Each configuration's time is the whole ``run_sweep`` call measured with
``time.perf_counter()`` (all that ``run_sweep`` does, before the episodes too, is in
it): for Ray it includes the start of the local Ray (``ray.init``, its raylet and worker
processes, which import the project afresh) but not its shutdown afterwards (each Ray is
shut down, untimed, before the next one starts; a sweep leaves the Ray it started
running). Then every configuration's rows must equal the process backend's, field by
field, but the timings (:data:`bench.sweep.TIMING`); ``code`` too.

The episodes: ``pso-mfb`` on worlds 0..N-1 of the ``static`` suite (8 static obstacles,
each world generated from its index; :func:`bench.worlds.suite_world` gives a world for
any index), planner seed 0, ``static`` perception, the ``ideal`` rung. They are among
the cheapest episodes a sweep has (some 0.1-0.3 s each: no moving obstacles, no sampling
planner) and deterministic: a backend's own costs (its start, its dispatch of each task)
show against short episodes, and the rows can be compared exactly. The ``ablation``
suite is as cheap but is the same kind of world; ``oda-only`` is no cheaper and is not
the paper's planner.

Writes ``logs/bench/ray_timing.json`` (``--out``) atomically: the machine, date, commit,
the episodes, and per configuration its backend, workers, seconds, episodes per second
and ``ratio`` (its seconds over the process backend's); prints a small table. Exit 0;
1 if a configuration's rows differ from the process backend's (one ``error:`` line
naming the first differing task and field); 2 for bad options (argparse) or an output
path that cannot be written; 3 if Ray cannot be imported or started, or fails during a
sweep (one ``error:`` line); nothing is written unless the exit is 0.
"""

from __future__ import annotations

import argparse
import datetime
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

from bench.report import commit, machine  # noqa: E402
from bench.suites import Task  # noqa: E402
from bench.sweep import (  # noqa: E402
    FIELDS,
    TIMING,
    Backend,
    ResultsError,
    SweepInterrupted,
    check_out,
    code_fingerprint,
    facts_path,
    key,
    run_sweep,
    sweep_facts,
)
from sim.outputs import write_json_atomic  # noqa: E402

DEFAULT_OUT = ROOT / "logs" / "bench" / "ray_timing.json"
#: The rows' ``sweep``.
SWEEP = "ray-timing"
#: The most episodes ``--episodes`` takes.
MAX_EPISODES = 100_000
#: The most CPUs of one local Ray (as ``psomfb-bench --workers``).
MAX_WORKERS = 256
#: The episodes' fixed fields (all but ``index``).
TASK = {"sweep": SWEEP, "suite": "static", "planner": "pso-mfb", "variant": "", "seed": 0,
        "perception": "static", "rung": "ideal"}


def timing_tasks(episodes: int) -> list[Task]:
    """The timed episodes: ``pso-mfb`` on the static suite's worlds 0..episodes-1.

    Args:
        episodes: how many, >= 1.

    Returns:
        The tasks, in index order.
    """
    return [Task(index=k, **TASK) for k in range(episodes)]


def row_mismatch(reference: list[dict[str, Any]], rows: list[dict[str, Any]]) -> str | None:
    """The first difference between two sweeps' rows, but in the timings.

    Rows are compared in order, field by field (:data:`bench.sweep.FIELDS` in order,
    then any other field either row has), leaving out :data:`bench.sweep.TIMING`.

    Args:
        reference: the process backend's rows.
        rows: another configuration's rows of the same tasks.

    Returns:
        None if they agree; else a sentence naming the first differing task and field
        (or that the rows are of other tasks, or fewer or more of them).
    """
    if len(rows) != len(reference):
        return f"{len(rows)} rows where the process backend has {len(reference)}"
    for ref, row in zip(reference, rows, strict=True):
        task = ", ".join(f"{k}={v!r}" for k, v in zip(Task._fields, key(ref), strict=True))
        if key(row) != key(ref):
            return f"task ({task}): its row is of another task, {key(row)}"
        fields = [*FIELDS, *sorted((ref.keys() | row.keys()) - set(FIELDS))]
        for field in fields:
            if field in TIMING:
                continue
            a, b = ref.get(field), row.get(field)
            if a != b or (field in ref) != (field in row):
                hint = " (the code changed between the sweeps)" if field == "code" else ""
                return (f"task ({task}): field {field!r}: {_short(b)} where the process "
                        f"backend has {_short(a)}{hint}")
    return None


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _count(minimum: int, maximum: int) -> Any:
    """An argparse type: an integer from ``minimum`` to ``maximum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not minimum <= value <= maximum:
            raise argparse.ArgumentTypeError(f"must be {minimum} to {maximum}, got {value}")
        return value

    return parse


def _worker_list(text: str) -> list[int]:
    """An argparse type: comma-separated CPU counts of local Rays, 1 to MAX_WORKERS each."""
    parse = _count(1, MAX_WORKERS)
    values = [parse(x.strip()) for x in text.split(",") if x.strip()]
    if not values:
        raise argparse.ArgumentTypeError(f"{text!r}: no worker counts")
    if len(set(values)) < len(values):
        raise argparse.ArgumentTypeError(f"{text!r}: a worker count is repeated")
    return values


def parser() -> argparse.ArgumentParser:
    """The command line of ``scripts/bench_ray.py``.

    Returns:
        The parser.
    """
    p = argparse.ArgumentParser(prog="bench_ray.py", description=(__doc__ or "").split("\n")[0])
    p.add_argument("--episodes", type=_count(1, MAX_EPISODES), default=500,
                   help=f"episodes of the sweep (1 to {MAX_EPISODES}; default 500)")
    p.add_argument("--ray-workers", type=_worker_list, default=[1, 2, 4],
                   help="CPUs of each local Ray timed, comma-separated (default 1,2,4)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help="the JSON written (default logs/bench/ray_timing.json)")
    return p


class RayFailed(RuntimeError):
    """A local Ray could not start, or failed during a sweep; the message says which."""


def time_sweep(tasks: list[Task], backend: Backend,
               out: Path) -> tuple[float, list[dict[str, Any]]]:
    """One configuration: the whole :func:`bench.sweep.run_sweep` call, timed.

    A Ray the sweep started is shut down afterwards, untimed (the next configuration
    then starts its own, of its own CPU count).

    Args:
        tasks: the episodes.
        backend: where they run.
        out: a fresh results file.

    Returns:
        ``(seconds, rows)``: ``time.perf_counter()`` around ``run_sweep`` (a Ray's
        start-up included), and the rows in the tasks' order.

    Raises:
        RayFailed: Ray could not start or failed (an error of Ray's: its class or a
            frame of its traceback; other errors pass, as the process backend's do).
        SweepInterrupted: SIGINT.
    """
    start = time.perf_counter()
    if backend.kind != "ray":
        rows = run_sweep(tasks, out, backend, progress=False)
        return time.perf_counter() - start, rows
    import ray

    try:
        rows = run_sweep(tasks, out, backend, progress=False)
        seconds = time.perf_counter() - start
    except Exception as exc:
        if not _from_ray(exc, ray):  # this project's error (a bug): its traceback stands
            raise
        what = "failed during the sweep" if ray.is_initialized() else "cannot start"
        message = (str(exc).strip().splitlines() or [""])[0]
        raise RayFailed(f"a local Ray of {backend.workers} CPU(s) {what}: "
                        f"{type(exc).__name__}: {message}") from None
    finally:
        ray.shutdown()
    return seconds, rows


def _from_ray(exc: BaseException, ray: Any) -> bool:
    """Whether an exception is Ray's: of its package, or raised inside its code.

    Args:
        exc: the exception.
        ray: the ``ray`` module.

    Returns:
        True if its class is Ray's or a frame of its traceback is in Ray's files.
    """
    if type(exc).__module__.split(".")[0] == "ray":
        return True
    package = Path(ray.__file__).resolve().parent
    tb = exc.__traceback__
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).resolve().is_relative_to(package):
            return True
        tb = tb.tb_next
    return False


def main(argv: list[str] | None = None) -> int:
    """Time the sweep on each configuration, check the rows, write and print the figures.

    Args:
        argv: the command line (None: ``sys.argv``).

    Returns:
        The exit code: 0; 1 if a configuration's rows differ from the process
        backend's; 2 for a bad option (argparse) or an output that cannot be written; 3
        if Ray cannot be imported, cannot start or fails; 130 on SIGINT. One ``error:``
        line on stderr for each but 0 and argparse's; nothing written but on 0.
    """
    args = parser().parse_args(argv)
    if args.out.is_dir():
        return _error(f"{args.out}: is a folder, not a file", 2)
    try:
        check_out(args.out)  # a path the JSON could be written to (tried now, not at the end)
    except ResultsError as e:
        return _error(str(e), 2)
    try:
        import ray  # noqa: F401  (optional: the ``ray`` extra)
    except Exception as exc:  # ImportError, or a broken install's own error
        return _error(f"Ray cannot be imported: {type(exc).__name__}: {exc}", 3)
    tasks = timing_tasks(args.episodes)
    process = Backend("process", os.cpu_count() or 1)
    configurations = [process, *(Backend("ray", w) for w in args.ray_workers)]
    results = []
    try:
        with tempfile.TemporaryDirectory(prefix="bench-ray-") as folder:
            # the worlds' facts computed once, untimed, and given to every configuration:
            # the times are the episodes'
            worlds = facts_path(Path(folder) / "facts.jsonl")
            sweep_facts(tasks, worlds, process, code_fingerprint(), progress=False)
            for backend in configurations:
                out = Path(folder) / f"{backend.kind}-{backend.workers}.jsonl"
                shutil.copyfile(worlds, facts_path(out))
                seconds, rows = time_sweep(tasks, backend, out)
                results.append((backend, seconds, rows))
    except RayFailed as e:
        return _error(str(e), 3)
    except ResultsError as e:  # the temporary folder's results file
        return _error(str(e), 2)
    except (SweepInterrupted, KeyboardInterrupt):
        return _error("interrupted; nothing written", 130)
    reference = results[0][2]
    for backend, _, rows in results[1:]:
        mismatch = row_mismatch(reference, rows)
        if mismatch:
            return _error(f"{backend.kind} with {backend.workers} worker(s): {mismatch}", 1)
    base = results[0][1]
    report = {
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "commit": commit(),
        "episodes": args.episodes,
        "tasks": {**TASK, "indices": f"0..{args.episodes - 1}",
                  "description": f"pso-mfb on the static suite's worlds 0..{args.episodes - 1}, "
                                 "seed 0, static perception, ideal rung"},
        "outcomes": dict(Counter(r["outcome"] for r in reference)),
        "timing": "time.perf_counter() around the whole run_sweep call, progress=False, a "
                  "fresh results file each (the worlds' facts computed before, untimed); a "
                  "local Ray's start-up included, its shutdown not",
        "configurations": [
            {"backend": b.kind, "workers": b.workers, "seconds": round(s, 3),
             "episodes_per_second": round(args.episodes / s, 3), "ratio": round(s / base, 3)}
            for b, s, _ in results],
        "rows_equal": True,
    }
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_json_atomic(args.out, report)
    except OSError as e:
        return _error(f"{args.out}: cannot write: {e.strerror or e}", 2)
    print(f"{SWEEP}: {report['tasks']['description']} ({args.episodes} episodes)")
    print(f"{'backend':8} {'workers':>7} {'seconds':>9} {'episodes/s':>11} {'ratio':>6}")
    for c in report["configurations"]:
        print(f"{c['backend']:8} {c['workers']:7d} {c['seconds']:9.2f} "
              f"{c['episodes_per_second']:11.2f} {c['ratio']:6.2f}")
    print(f"rows equal to the process backend's (every field but {', '.join(TIMING)})")
    print(f"written {args.out}")
    return 0


def _error(message: str, code: int) -> int:
    """Print one ``error:`` line on stderr; return the exit code."""
    print(f"error: {message}", file=sys.stderr, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
