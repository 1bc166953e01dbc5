#!/usr/bin/env python3
"""psomfb-bench: sweep worlds x planners x seeds x perception x realism in MuJoCo.

One row an episode, in one JSON-lines results file (the row schema is in
docs/benchmarks.md). ``--sweep`` names a benchmark of ``make bench`` (``default``,
``global``, ``ladder``, ``stress``, ``ablation``, or ``all`` of them); the other flags
override that sweep's own settings. An interrupted sweep resumes from the rows already
written (rows of other code are run again). Episodes run on local processes (default)
or on Ray (``--backend ray [--ray-address ADDR]``): the rows are the same; on a cluster
each task carries its resolved scenario and the code travels in Ray's runtime environment,
so a node without the checkout runs it (docs/benchmarks.md, "Ray"). Prints the
sweep's tables; exit 1 if an episode crashed or a collision went unreported.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from concurrent.futures import Executor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
if os.getcwd() not in sys.path:  # a plug-in planner's module:Class from the folder run in
    sys.path.append(os.getcwd())  # (docs/custom_planner.md), after the testbed's packages
os.environ.setdefault("MUJOCO_GL", "disable")

from bench.report import sweep_tables  # noqa: E402
from bench.suites import SWEEPS, SweepSpec, Task, sweep_tasks  # noqa: E402
from bench.sweep import (  # noqa: E402
    Backend,
    ResultsError,
    SweepInterrupted,
    check_out,
    run_sweep,
)
from sim.outputs import program_name  # noqa: E402
from world.assets import default_logs_dir  # noqa: E402

DEFAULT_OUT = default_logs_dir() / "bench" / "results.jsonl"  # ./logs/bench installed
#: The most parallel episodes: each worker is a process of some 300 MB (a million was a
#: fork bomb).
MAX_WORKERS = 256


def _names(text: str | None) -> tuple[str, ...] | None:
    return None if text is None else tuple(x for x in text.split(",") if x)


def _count(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer >= ``minimum`` (and <= ``maximum`` if given)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be <= {maximum}, got {value}")
        return value

    return parse


def parser() -> argparse.ArgumentParser:
    """The command line of ``psomfb-bench``.

    Returns:
        The parser; every sweep setting defaults to None (the named sweep's own).
    """
    p = argparse.ArgumentParser(prog=program_name("psomfb-bench", "benchmark.py"),
                                description=(__doc__ or "").split("\n")[0])
    p.add_argument("--sweep", default="default",
                   help=f"a named sweep ({', '.join(SWEEPS)}) or 'all'; comma-separated")
    p.add_argument("--suites", help="world suites: paper, paper-static, paper-dynamic, "
                   "static, cluttered, dynamic, stress, ablation")
    p.add_argument("--planners", help="planner names (comma-separated); module:Class for a "
                   "planner of your own (docs/custom_planner.md)")
    p.add_argument("--planner", dest="planners", help="the same, one name (bench_stress's flag)")
    p.add_argument("--variants", help="ablation variants (the ablation sweep's)")
    p.add_argument("--perceptions", help="perception modes (oracles run under the first)")
    p.add_argument("--perception", dest="perceptions", help="the same, one mode")
    p.add_argument("--rungs", "--profiles", "--profile", dest="rungs",
                   help="realism rungs: ideal, drive, sensors, latency, realistic")
    p.add_argument("--seeds", type=_count(0), help="planner seeds per random world")
    p.add_argument("--paper-seeds", type=_count(0), help="planner seeds on each paper scene")
    p.add_argument("--worlds", "--episodes", dest="worlds", type=_count(0),
                   help="worlds per random suite (the stress suite: episodes)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the results file (JSON lines)")
    p.add_argument("--backend", choices=("process", "ray"), default="process")
    p.add_argument("--ray-address", default=None,
                   help="a running Ray cluster (host:port of its head, or 'auto'); the code "
                   "and scenarios travel with the tasks (default: a local Ray of --workers CPUs)")
    p.add_argument("--workers", type=_count(1, MAX_WORKERS), default=os.cpu_count() or 1,
                   help=f"parallel episodes (1 to {MAX_WORKERS}; default: one a core)")
    p.add_argument("--no-progress", action="store_true")
    return p


def specs(args: argparse.Namespace) -> list[SweepSpec]:
    """The sweeps the command line asks for: named sweeps with the flags' overrides.

    Args:
        args: the parsed command line.

    Returns:
        The sweeps, in order.

    Raises:
        ValueError: an unknown sweep name.
    """
    names = list(SWEEPS) if args.sweep == "all" else list(_names(args.sweep) or ())
    out = []
    for name in names:
        if name not in SWEEPS:
            raise ValueError(f"unknown sweep {name!r} (choose from {', '.join(SWEEPS)}, all)")
        given = {"suites": _names(args.suites), "planners": _names(args.planners),
                 "variants": _names(args.variants), "perceptions": _names(args.perceptions),
                 "rungs": _names(args.rungs), "seeds": args.seeds,
                 "paper_seeds": args.paper_seeds, "worlds": args.worlds}
        out.append(SWEEPS[name]._replace(**{k: v for k, v in given.items() if v is not None}))
    return out


def main(argv: list[str] | None = None, pool: Executor | None = None) -> int:
    """Parse the command line, run the sweeps, print their tables.

    Args:
        argv: the command line (None: ``sys.argv``).
        pool: worker processes for the process backend (None: ``--workers`` new ones).

    Returns:
        The exit code: 0; 1 if an episode crashed or a collision went undetected; 2
        for bad input (a flag, through argparse; a results file that cannot be used,
        with one ``error:`` line, nothing written); 130 on SIGINT (one ``error:``
        line; the rows finished are kept and a new run resumes from them).
    """
    cli = parser()
    args = cli.parse_args(argv)
    tasks: list[Task] = []
    try:
        for spec in specs(args):
            tasks += sweep_tasks(spec)
    except ValueError as e:
        cli.error(str(e))
    if not tasks:
        cli.error("the sweep has no episodes (no sweep named, or every count is 0)")
    try:
        check_out(args.out)
        args.out.parent.mkdir(parents=True, exist_ok=True)
    except ResultsError as e:
        return _error(str(e), 2)
    except OSError as e:  # the folder could not be made
        return _error(f"{args.out}: cannot write: {e.strerror or e}", 2)
    try:
        rows = run_sweep(tasks, args.out,
                         Backend(args.backend, args.workers, pool, args.ray_address),
                         progress=not args.no_progress)
    except ResultsError as e:  # a results file that is not one: left as it is
        return _error(str(e), 2)
    except SweepInterrupted as e:
        return _error(f"interrupted: {e.done} of {e.total} episodes done, results kept in "
                      f"{e.out}; run again to resume", 130)
    except KeyboardInterrupt:
        return _error(f"interrupted; the rows finished are in {args.out}; run again to "
                      "resume", 130)
    except OSError as e:  # a full disk, a file-size limit: the whole rows stay in the file
        return _error(f"{args.out}: cannot write: {e.strerror or e}; the rows finished "
                      "are kept, run again to resume", 1)
    try:
        print(sweep_tables(rows))
        print(f"written {args.out} ({len(rows)} rows)")
    except BrokenPipeError:  # e.g. piped into head: the rows are written all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    bad = [r for r in rows if r["outcome"] == "crash" or r["undetected"]]
    for r in bad:
        print(f"error: {r['scenario']} {r['planner']} seed {r['seed']}: "
              f"{r['outcome']}: {r['reason'] or 'collision not reported'}", file=sys.stderr)
    return 1 if bad else 0


def _error(message: str, code: int) -> int:
    """Print one ``error:`` line on stderr; return the exit code."""
    print(f"error: {message}", file=sys.stderr, flush=True)
    return code


def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    try:
        code = main()
    except KeyboardInterrupt:  # before the sweep began (parsing, the worlds)
        code = _error("interrupted before the sweep began", 130)
    sys.exit(code)


if __name__ == "__main__":
    entry()
