#!/usr/bin/env python3
"""Benchmark sweep: planners x scenarios x seeds in MuJoCo, one results row an episode.

Suites: ``paper`` (the two paper scenes), ``static`` and ``dynamic`` (seeded random
worlds, solvable by the oracle). Rows go to a CSV (rewritten atomically after every
episode); an interrupted sweep resumes without redoing finished rows of the same code
(each row carries a fingerprint of the sources and models it ran, ``code``; rows of
other code are run again). Episodes run on
local processes (default) or on a Ray cluster (``--backend ray [--ray-address ADDR]``,
a local Ray when no address is given): the rows are the same. Then summary tables are
printed and plots written under the results folder.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import os
import sys
import tempfile
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import nullcontext
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "disable")

from bench.ladder import RUNGS, on_rung  # noqa: E402
from bench.worlds import SUITE_OFFSETS, random_world, suite_spec, world_scenario  # noqa: E402
from planners.registry import PERCEPTIONS, PLANNERS, is_ablation, is_oracle  # noqa: E402
from planners.tangent_graph import shortest_path  # noqa: E402
from psomfb.objective import path_fitness  # noqa: E402
from sim.episode import run_episode  # noqa: E402
from world.scenario import load_scenario  # noqa: E402

FIELDS = ["suite", "scenario", "planner", "perception", "rung", "seed", "outcome", "reason",
          "path_length", "length_to_goal", "optimum", "length_ratio", "min_clearance",
          "collisions", "sim_time", "wall_time", "planning_time", "fitness",
          "swept_min_clearance", "contact_mismatches", "code"]
TIMING = ("wall_time", "planning_time")
#: Seconds between two rewrites of the results file during a sweep (and at its end):
#: a stopped sweep loses at most this much of its work.
SAVE_EVERY = 2.0
#: What an episode's result depends on: the fingerprint ``code`` of a row hashes them.
CODE_DIRS = ("psomfb", "perception", "planners", "world", "sim", "bench", "models")

#: The optimum is the shortest path among the obstacles inflated by r_MR plus the
#: clearance the path planners keep (m): the planner margin 2 cm + the path margin 3 cm.
CLEARANCE = 0.05


def code_fingerprint(root: Path = ROOT) -> str:
    """A short hash of the sources and models an episode runs (``.py``, ``.xml``, ``.toml``).

    Args:
        root: the repository.

    Returns:
        12 hex digits; any change to the code or the models changes it.
    """
    h = hashlib.sha256()
    for d in CODE_DIRS:
        for f in sorted((root / d).rglob("*")):
            if f.is_file() and f.suffix in (".py", ".xml", ".toml"):
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:12]


def suite_tasks(suite: str, worlds: int) -> list[tuple[str, str, dict[str, Any] | None]]:
    """(suite, scenario name, world document or None for a paper file) of a suite."""
    if suite == "paper":
        return [("paper", "paper-static", None), ("paper", "paper-dynamic", None)]
    if suite in ("paper-static", "paper-dynamic"):
        return [("paper", suite, None)]
    if suite not in SUITE_OFFSETS:
        raise ValueError(f"unknown suite {suite!r}")
    out = []
    for k in range(worlds):
        world = random_world(suite_spec(suite, k), SUITE_OFFSETS[suite] + k,
                             name=f"{suite}-{k}")
        out.append((suite, world["name"], world))
    return out



def run_one(task: tuple) -> dict[str, Any]:
    """Run one episode and return its results row.

    Args:
        task: ``(suite, scenario name, world or None, planner, seed, perception, rung)``.

    Returns:
        The row (see :data:`FIELDS`); lengths are ``length_to_goal``, completed to the goal.
    """
    suite, name, world, planner, seed, perception, rung = task
    if world is None:
        scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name.replace('-', '_')}.toml")
    else:
        scenario = world_scenario(world)
    optimum = None
    if not scenario.motion.moving.any():
        sp = shortest_path(scenario.start, scenario.goal, scenario.motion.center0,
                           scenario.motion.radii + scenario.robot_radius + CLEARANCE)
        optimum = None if sp is None else sp.length
    scenario = on_rung(scenario, rung)
    s = run_episode(scenario, seed=seed, planner=planner, perception=perception).summary(
        trajectory=False)
    ok = s["outcome"] == "goal"
    return {
        "suite": suite, "scenario": name, "planner": planner, "perception": perception,
        "rung": rung,
        "seed": seed, "outcome": s["outcome"], "reason": s["reason"],
        "path_length": s["path_length"], "length_to_goal": s["length_to_goal"],
        "optimum": optimum,
        "length_ratio": s["length_to_goal"] / optimum if ok and optimum else None,
        "min_clearance": s["min_clearance"], "collisions": s["collisions"],
        "sim_time": s["sim_time"], "wall_time": s["wall_time"],
        "planning_time": s["planning_time"],
        "fitness": path_fitness(s["length_to_goal"]) if ok else None,
        "swept_min_clearance": s["swept_min_clearance"],
        "contact_mismatches": s["contact_mismatches"],
    }


def key(row: dict[str, Any]) -> tuple[str, str, str, str, int]:
    """Identity of an episode in the results file."""
    return (str(row["scenario"]), str(row["planner"]), str(row["perception"]),
            str(row["rung"]), int(row["seed"]))


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of an existing results file (empty when absent)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """Write all rows atomically (temporary file, then rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            for row in sorted(rows, key=key):
                writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in FIELDS})
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def expected_cost(task: tuple) -> int:
    """Rank of a task's expected run time, the longest 0: OMPL, then dynamic, no prior.

    Args:
        task: ``(suite, scenario, world, planner, seed, perception, rung)``.

    Returns:
        0 (longest) to 7.
    """
    suite, _, _, planner, _, perception, _ = task
    return (4 * (not planner.startswith("ompl-")) + 2 * ("dynamic" not in suite)
            + (perception != "none"))


def run_sweep(tasks: list[tuple], out: Path, backend: str, workers: int,
              ray_address: str | None = None, progress: bool = True,
              pool: Executor | None = None) -> list[dict[str, Any]]:
    """Run the tasks not yet in ``out``; return all rows.

    Args:
        tasks: ``(suite, scenario, world, planner, seed, perception, rung)`` tuples.
        out: the results CSV (read for resuming, rewritten every ``SAVE_EVERY`` s).
        backend: ``"process"`` or ``"ray"``.
        workers: parallel episodes (process backend; Ray uses its cluster).
        ray_address: Ray cluster address (None: a local Ray).
        progress: show a progress bar.
        pool: worker processes for the process backend (None: ``workers`` new ones).

    Returns:
        Every row, old and new.
    """
    from tqdm import tqdm

    code = code_fingerprint()
    # rows of other code are not results of this code: they are run again
    found = read_rows(out)
    rows = [r for r in found if r.get("code") == code]
    if len(rows) < len(found):
        write_rows(out, rows)
    done = {key(r) for r in rows}
    # Longest first: a sampling planner's dynamic episode can outlast a whole sweep of
    # the others, and started last it would run alone on one core.
    todo = sorted((t for t in tasks if (t[1], t[3], t[5], t[6], t[4]) not in done),
                  key=expected_cost)
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), disable=not progress,
               desc="episodes", unit="ep")
    saved = time.monotonic()

    def finished(row: dict[str, Any]) -> None:
        nonlocal saved
        rows.append({**row, "code": code})
        bar.update(1)
        if time.monotonic() - saved >= SAVE_EVERY:
            write_rows(out, rows)
            saved = time.monotonic()

    try:
        if backend == "ray":
            import ray

            ray.init(address=ray_address, ignore_reinit_error=True, include_dashboard=False,
                     log_to_driver=False, num_cpus=None if ray_address else workers)
            remote = ray.remote(run_one)
            pending = [remote.remote(t) for t in todo]
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                finished(ray.get(ready[0]))
        else:
            with nullcontext(pool) if pool else ProcessPoolExecutor(workers) as executor:
                futures = [executor.submit(run_one, t) for t in todo]
                try:
                    for future in as_completed(futures):
                        finished(future.result())
                finally:  # a stopped sweep leaves nothing queued (in a shared pool too)
                    for future in futures:
                        future.cancel()
    finally:
        write_rows(out, rows)  # whatever finished, also when the sweep is stopped
    bar.close()
    return read_rows(out)


def summarise(rows: list[dict[str, Any]]) -> str:
    """Markdown tables: per suite and planner, and the paper's Table 4 / Table 7 views."""
    import numpy as np

    def num(v: Any) -> float | None:
        return None if v in ("", None) else float(v)

    lines = ["| suite | planner | perception | rung | episodes | success | collisions "
             "| mean length / optimum | mean length to goal (m) | mean planning (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple[str, str, str, int], list[dict]] = {}
    rung_order = {name: i for i, name in enumerate(RUNGS)}
    for r in rows:
        where = r["scenario"] if r["suite"] == "paper" else r["suite"]
        groups.setdefault((where, r["planner"], r["perception"], rung_order[r["rung"]]),
                          []).append(r)
    rung_names = list(RUNGS)
    for (suite, planner, perception, rung), rs in sorted(groups.items()):
        n = len(rs)
        succ = sum(r["outcome"] == "goal" for r in rs) / n
        coll = sum(r["outcome"] == "collision" for r in rs) / n
        ratios = [num(r["length_ratio"]) for r in rs if num(r["length_ratio"])]
        lengths = [num(r["length_to_goal"]) for r in rs if r["outcome"] == "goal"]
        plan = np.mean([num(r["planning_time"]) for r in rs])
        head = (f"| {suite} | {planner} | {perception} | {rung_names[rung]} | {n} | {succ:.0%} "
                f"| {coll:.0%} |")
        lines.append(head + (f" {np.mean(ratios):.4f} |" if ratios else " n/a |"))
        lines[-1] += (f" {np.mean(lengths):.3f} |" if lengths else " n/a |") + f" {plan:.3f} |"
    paper = [r for r in rows if r["scenario"] == "paper-static"]
    if paper:
        lines += ["", "| paper static scene | perception | runs | max fitness | min fitness "
                  "| mean fitness | best length to goal (m) | mean length to goal (m) |",
                  "|---|---|---|---|---|---|---|---|"]
        for planner, perception in sorted({(r["planner"], r["perception"]) for r in paper}):
            rs = [r for r in paper if r["planner"] == planner and r["perception"] == perception
                  and r["outcome"] == "goal"]
            if not rs:
                continue
            fit = [num(r["fitness"]) for r in rs]
            ln = [num(r["length_to_goal"]) for r in rs]
            lines.append(f"| {planner} | {perception} | {len(rs)} | {max(fit):.5f} | "
                         f"{min(fit):.5f} | {np.mean(fit):.5f} | {min(ln):.4f} | "
                         f"{np.mean(ln):.4f} |")
    failed = [r for r in rows if r["outcome"] != "goal"]
    if failed:
        lines += ["", "| failure | planner | perception | rung | seed | outcome | reason |",
                  "|---|---|---|---|---|---|---|"]
        for r in sorted(failed, key=lambda r: (r["planner"], r["suite"], r["scenario"])):
            lines.append(f"| {r['scenario']} | {r['planner']} | {r['perception']} | "
                         f"{r['rung']} | {r['seed']} | {r['outcome']} | {r['reason']} |")
    return "\n".join(lines)


def plots(rows: list[dict[str, Any]], folder: Path, prefix: str = "") -> list[Path]:
    """Distributions of length / optimum per planner on the static suites."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = []
    static = [r for r in rows if r["length_ratio"] not in ("", None)]
    if static:
        planners = sorted({r["planner"] for r in static})
        data = [[float(r["length_ratio"]) for r in static if r["planner"] == p] for p in planners]
        fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
        ax.boxplot(data, tick_labels=planners, showfliers=True)
        ax.set_ylabel("path length / exact optimum")
        ax.set_title("static scenes: executed length over the optimum (successful runs)")
        ax.tick_params(axis="x", rotation=20)
        fig.tight_layout()
        path = folder / f"{prefix}length_ratio.png"
        fig.savefig(path)
        plt.close(fig)
        out.append(path)
    return out


def ladder_figure(rows: list[dict[str, Any]], folder: Path, prefix: str = "") -> Path:
    """Success rate (goal, no collision) against the rung, one line per planner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rungs = [r for r in RUNGS if any(row["rung"] == r for row in rows)]
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for planner in sorted({r["planner"] for r in rows}):
        rates = []
        for rung in rungs:
            rs = [r for r in rows if r["planner"] == planner and r["rung"] == rung]
            rates.append(100.0 * sum(r["outcome"] == "goal" for r in rs) / max(len(rs), 1))
        ax.plot(rungs, rates, marker="o", label=planner)
    ax.set_ylabel("goal reached without collision (%)")
    ax.set_xlabel("realism rung")
    ax.set_title("realism ladder: dynamic worlds and the paper's dynamic scene")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = folder / f"{prefix}realism_ladder.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def path_figures(planners: list[str], folder: Path) -> list[Path]:
    """The paper scenes' executed paths, one line per planner (seed 0), as in Fig. 11-12."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    out = []
    for name in ("paper_static", "paper_dynamic"):
        scenario = load_scenario(ROOT / "models" / "scenarios" / f"{name}.toml")
        fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
        for c, r, mv in zip(scenario.motion.center0, scenario.motion.radii,
                            scenario.motion.moving, strict=True):
            ax.add_patch(Circle(c, r, fc="tab:red" if mv else "0.55", alpha=0.5))
            ax.add_patch(Circle(c, r + scenario.robot_radius, fc="none", ec="orange", lw=0.7,
                                ls="--"))
        for planner in planners:
            s = run_episode(scenario, seed=0, planner=planner).summary()
            traj = [row[1:] for row in s["trajectory"]]
            xs, ys = zip(*traj, strict=True)
            ax.plot(xs, ys, lw=1.3, label=f"{planner} ({s['path_length']:.3f} m, {s['outcome']})")
        ax.plot(*scenario.start, "ks")
        ax.plot(*scenario.goal, "g*", ms=12)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"{scenario.name}: obstacles at t = 0 (inflated: dashed), MuJoCo paths")
        fig.tight_layout()
        path = folder / f"paths_{scenario.name}.png"
        fig.savefig(path)
        plt.close(fig)
        out.append(path)
    return out


def main(argv: list[str] | None = None, pool: Executor | None = None) -> int:
    """Parse the command line, run the sweep, print tables.

    Args:
        argv: the command line (None: ``sys.argv``).
        pool: worker processes for the process backend (None: ``--workers`` new ones).

    Returns:
        The exit code (0).
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--planners", default=",".join(p for p in PLANNERS
                                                         if not is_ablation(p)))
    parser.add_argument("--suites", default="paper,static,cluttered,dynamic")
    parser.add_argument("--perceptions", default=",".join(PERCEPTIONS),
                        help="perception modes to sweep (oracles run once, under 'all')")
    parser.add_argument("--rungs", default="ideal",
                        help=f"realism ladder rungs to sweep ({', '.join(RUNGS)})")
    parser.add_argument("--seeds", type=int, default=1, help="planner seeds per world")
    parser.add_argument("--paper-seeds", type=int, default=3, help="seeds on the paper scenes")
    parser.add_argument("--worlds", type=int, default=6, help="random worlds per suite")
    parser.add_argument("--out", type=Path, default=ROOT / "logs" / "bench" / "results.csv")
    parser.add_argument("--backend", choices=("process", "ray"), default="process")
    parser.add_argument("--ray-address", default=None)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    planners = [p for p in args.planners.split(",") if p]
    perceptions = [p for p in args.perceptions.split(",") if p]
    rungs = [r for r in args.rungs.split(",") if r]
    for r in rungs:
        if r not in RUNGS:
            parser.error(f"unknown rung {r!r} (choose from {', '.join(RUNGS)})")
    for p in perceptions:
        if p not in PERCEPTIONS:
            parser.error(f"unknown perception {p!r} (choose from {', '.join(PERCEPTIONS)})")
    for p in planners:
        if p not in PLANNERS:
            parser.error(f"unknown planner {p!r} (choose from {', '.join(PLANNERS)})")
    if not args.out.parent.is_dir():
        args.out.parent.mkdir(parents=True)
    tasks = []
    for suite in [s for s in args.suites.split(",") if s]:
        for _, name, world in suite_tasks(suite, args.worlds):
            seeds = args.paper_seeds if suite.startswith("paper") else args.seeds
            tasks += [(suite, name, world, p, s, perc, rung) for p in planners
                      for s in range(seeds) for perc in perceptions for rung in rungs
                      if perc == perceptions[0] or not is_oracle(p)]
    rows = run_sweep(tasks, args.out, args.backend, args.workers, args.ray_address,
                     not args.no_progress, pool)
    print(summarise(rows))
    # Figures are named after the results file (results.csv: length_ratio.png, ...;
    # ladder.csv: ladder_realism_ladder.png), so the sweeps of make bench keep theirs.
    prefix = "" if args.out.stem == "results" else f"{args.out.stem}_"
    figures = plots(rows, args.out.parent, prefix)
    if len(rungs) > 1:
        figures.append(ladder_figure(rows, args.out.parent, prefix))
    if "paper" in args.suites.split(",") and not prefix:
        figures += path_figures(planners, args.out.parent)
    for p in figures:
        print(f"written {p}")
    print(f"written {args.out} ({len(rows)} rows)")
    return 0



def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
