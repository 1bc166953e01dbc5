"""Compile the testbed's numba kernels into their on-disk cache (``make setup`` runs this).

The planner, perception and stepping kernels are compiled on their first call and cached
beside their sources (numba's ``cache=True``). Without this step the first episode on a
fresh install spends about a minute compiling; after it, the first ``make run`` is as fast
as the second. Each configuration below runs one short episode of the paper's scenes,
through the same command a user runs, so that every kernel a default run, the shipped
planners and the realism profiles need is compiled once. Later runs load them.

The first two configurations (the paper planner, and the global planner whose kernels
are its own) compile side by side, one process each, when the machine has two cores or
more; the others, whose kernels are mostly compiled by then, follow one by one. Every
process checks the cache when it starts (``psomfb.kernel_cache``), so none starts while
another is writing files it would check.

Run: ``python scripts/build_kernel_cache.py`` (prints one progress line per episode;
exit 0 when every episode ran, 1 with the failing command otherwise).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: How many of the first configurations compile side by side (their kernels differ most).
SIDE_BY_SIDE = 2
#: (scenario, extra arguments): each a configuration whose kernels differ.
CONFIGURATIONS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("paper_dynamic", ()),
    ("paper_dynamic", ("--planner", "pso-mfb-global")),
    ("paper_static", ("--planner", "mfb")),
    ("paper_dynamic", ("--profile", "realistic")),
    ("paper_dynamic", ("--perception", "none", "--planner", "pso-mfb-global")),
    ("paper_dynamic", ("--perception", "all", "--sensing", "geometric")),
    ("paper_static", ("--planner", "tangent-graph")),
)


def build(quiet: bool = False) -> int:
    """Run each configuration once, so that its kernels are compiled and cached.

    Args:
        quiet: print nothing but a failure.

    Returns:
        The exit code: 0 when every episode ran, 1 otherwise.
    """
    env = dict(os.environ, RERUN_ANALYTICS="0", MUJOCO_GL=os.environ.get("MUJOCO_GL", "disable"))
    start = time.perf_counter()
    total = len(CONFIGURATIONS)
    side_by_side = SIDE_BY_SIDE if (os.cpu_count() or 1) >= 2 else 1
    stages = [range(side_by_side)] + [[k] for k in range(side_by_side, total)]
    for stage in stages:
        running = []
        for k in stage:
            scenario, extra = CONFIGURATIONS[k]
            if not quiet:
                label = " ".join(extra) or "defaults"
                print(f"compiling kernels (once per install) {k + 1}/{total}: {scenario} "
                      f"{label}", flush=True)
            # the shipped scenario by name (world.assets.scenario_path)
            command = [sys.executable, str(ROOT / "scripts" / "run_dynamic.py"), "--scenario",
                       scenario, "--no-rrd", "--quiet", *extra]
            running.append((command, subprocess.Popen(command, cwd=ROOT, env=env)))
        for command, process in running:
            if process.wait() != 0:
                for _, other in running:
                    other.wait()
                print(f"error: kernel cache: {' '.join(command)} exited {process.returncode}",
                      file=sys.stderr)
                return 1
    if not quiet:
        print(f"kernel cache ready ({time.perf_counter() - start:.0f} s)", flush=True)
    return 0


def entry() -> None:
    """Console entry point."""
    sys.exit(build(quiet="--quiet" in sys.argv[1:]))


if __name__ == "__main__":
    entry()
