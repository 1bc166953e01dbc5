"""The one sweep runner: tasks -> results rows, resumable, on local processes or Ray.

A sweep's rows go to one JSON-lines file, one row a line (the schema is
docs/benchmarks.md's), appended as each episode finishes: an interrupted sweep keeps
every row it finished, whole (a line cut off by a kill is dropped when the file is read
again), and run again it runs only the tasks that have no row yet. Rows carry
``code``, a fingerprint of the sources and models that ran them; rows of other code
are run again. When the sweep is complete the file is rewritten in the tasks' order, so
an interrupted and resumed sweep leaves the same file as one run straight through (but
for the timings).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from contextlib import nullcontext
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from tqdm import tqdm

from bench.suites import ROOT, Task, task_world
from psomfb.objective import path_fitness
from sim.episode import run_episode
from world.scenario import Scenario

#: The fields of a row, in order (docs/benchmarks.md explains each).
FIELDS = ("sweep", "suite", "index", "scenario", "planner", "variant", "perception", "rung",
          "seed", "outcome", "reason", "path_length", "length_to_goal", "optimum", "length_ratio",
          "fitness", "min_clearance", "swept_min_clearance", "collisions",
          "caught_between_steps", "undetected", "contact_mismatches", "mujoco_warnings",
          "sim_time", "within_limit", "wall_time", "planning_time", "plans",
          "evaluations_per_plan", "path", "crash", "code")
#: The fields that identify a row (a task's fields of the same names).
KEY = Task._fields
#: Fields that depend on the machine, not only on the code.
TIMING = ("wall_time", "planning_time")
#: What an episode's result depends on: the fingerprint ``code`` of a row hashes them.
CODE_DIRS = ("psomfb", "perception", "planners", "world", "sim", "bench", "models")
#: The paper scenes' seed-0 rows keep their executed path, one point every this many
#: physics steps (and the last), for the figures.
PATH_EVERY = 20


class Backend(NamedTuple):
    """Where a sweep's episodes run.

    Attributes:
        kind: ``"process"`` (local worker processes) or ``"ray"``.
        workers: parallel episodes of the process backend (a local Ray's CPUs).
        pool: worker processes to use instead of ``workers`` new ones (left open).
        ray_address: the Ray cluster (None: a local Ray).
    """

    kind: str = "process"
    workers: int = os.cpu_count() or 1
    pool: Executor | None = None
    ray_address: str | None = None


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


def overlaps(scenario: Scenario, traj: np.ndarray) -> bool:
    """Whether the robot overlaps an obstacle anywhere on a grid 4x finer than its samples.

    The contract's collision rule recomputed from the trajectory alone: the robot is
    interpolated linearly between its samples, the obstacles placed by their motion
    laws. Only the sample intervals where an overlap is possible are refined: between
    two samples the clearance to obstacle j can fall below the larger of its two end
    values by at most the robot's move plus ``speed_j`` times the interval (a chord is
    no longer than its arc), so an interval whose bound stays clear cannot hold an
    overlapping grid point.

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


def run_task(task: Task) -> dict[str, Any]:
    """Run one episode and return its results row (a crash is a row too).

    Args:
        task: the episode.

    Returns:
        The row (:data:`FIELDS` but ``code``); lengths are ``length_to_goal``, completed
        to the goal; ``undetected`` is whether the collision rule, recomputed from the
        trajectory on a 4x finer grid (:func:`overlaps`), finds an overlap the episode
        did not report.
    """
    row: dict[str, Any] = dict.fromkeys(FIELDS)
    row.update(task._asdict())
    try:
        scenario, optimum = task_world(task)
        row["scenario"] = scenario.name
        episode = run_episode(scenario, seed=task.seed, planner=task.planner,
                              perception=task.perception)
        s = episode.summary(trajectory=False)
        traj = episode.trajectory()
    except Exception:  # a crash is a finding, not the end of the sweep
        row.update(outcome="crash", reason=traceback.format_exc(limit=1).strip().splitlines()[-1],
                   crash=traceback.format_exc(limit=3))
        return row
    ok = s["outcome"] == "goal"
    overlap = bool(len(scenario.obstacles) and len(traj) > 1 and overlaps(scenario, traj))
    row.update({k: s[k] for k in ("outcome", "reason", "path_length", "length_to_goal",
                                  "min_clearance", "swept_min_clearance", "collisions",
                                  "contact_mismatches", "mujoco_warnings", "sim_time",
                                  "wall_time", "planning_time", "plans")})
    row.update(
        optimum=optimum,
        length_ratio=s["length_to_goal"] / optimum if ok and optimum else None,
        fitness=path_fitness(s["length_to_goal"]) if ok else None,
        caught_between_steps=sum(e["kind"] == "swept" for e in s["collision_events"]),
        undetected=overlap and s["outcome"] != "collision",
        within_limit=s["sim_time"] <= scenario.time_limit + scenario.timestep,
        evaluations_per_plan=s["fitness_evaluations"] / max(s["plans"], 1),
    )
    if task.suite.startswith("paper") and task.seed == 0:
        keep = np.r_[np.arange(0, len(traj) - 1, PATH_EVERY), len(traj) - 1]
        row["path"] = np.round(traj[keep, 1:], 4).tolist()
    return row


def key(row: dict[str, Any] | Task) -> tuple:
    """Identity of an episode: a task's and its row's are equal.

    Args:
        row: a results row or a task.

    Returns:
        The values of :data:`KEY`.
    """
    if isinstance(row, Task):
        return tuple(getattr(row, k) for k in KEY)
    return tuple(row[k] for k in KEY)


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The whole rows of a results file (empty when absent; a cut-off last line dropped).

    Args:
        path: the JSON-lines file.

    Returns:
        Its rows, in file order.
    """
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:  # the tail of a sweep killed mid-write
            continue
    return rows


def write_rows(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Write rows as the whole file, atomically (temporary file, then rename).

    Args:
        path: the JSON-lines file.
        rows: the rows, in the order they are to appear.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.writelines(_line(r) for r in rows)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _line(row: dict[str, Any]) -> str:
    return json.dumps({k: _plain(row.get(k)) for k in FIELDS},
                      allow_nan=False) + "\n"


def _plain(value: Any) -> Any:
    """JSON's value for a row's: non-finite numbers become null, NumPy scalars Python's."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def expected_cost(task: Task) -> int:
    """Rank of a task's expected run time, the longest 0: OMPL, then moving worlds.

    Args:
        task: the episode.

    Returns:
        0 (longest) to 7.
    """
    moving = task.suite in ("dynamic", "stress", "paper-dynamic")
    return 4 * (not task.planner.startswith("ompl-")) + 2 * (not moving) + (
        task.perception != "none")


def run_sweep(tasks: list[Task], out: Path, backend: Backend | None = None,
              progress: bool = True) -> list[dict[str, Any]]:
    """Run the tasks that have no row in ``out`` yet; return every task's row.

    Args:
        tasks: the episodes.
        out: the JSON-lines results file (read to resume, appended to, and rewritten in
            the tasks' order at the end).
        backend: where the episodes run (None: local processes, one a core).
        progress: show a progress bar (episodes done, time left).

    Returns:
        The rows of ``tasks``, in their order (rows of other tasks stay in the file).
    """
    backend = backend or Backend()
    code = code_fingerprint()
    found = read_rows(out)
    # rows of other code are not results of this code: they are run again
    rows = {key(r): r for r in found if r.get("code") == code}
    if len(rows) < len(found) or (out.exists() and not out.read_text().endswith("\n")):
        write_rows(out, rows.values())
    todo = sorted((t for t in tasks if key(t) not in rows), key=expected_cost)
    # Longest first: a sampling planner's dynamic episode can outlast a whole sweep of
    # the others, and started last it would run alone on one core.
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), disable=not progress,
               desc="episodes", unit="ep", dynamic_ncols=True)
    with out.open("a") as f:
        def finished(task: Task, row: dict[str, Any]) -> None:
            line = _line({**row, "code": code})
            f.write(line)  # one whole line, flushed: a stop loses no finished row
            f.flush()
            rows[key(task)] = json.loads(line)  # the row as the file holds it
            bar.update(1)

        try:
            _dispatch(todo, backend, finished)
        finally:
            bar.close()
    ordered = [rows[key(t)] for t in tasks]
    wanted = {key(t) for t in tasks}
    write_rows(out, [r for r in read_rows(out) if key(r) not in wanted] + ordered)
    return ordered


def _dispatch(todo: list[Task], backend: Backend,
              finished: Callable[[Task, dict[str, Any]], None]) -> None:
    """Run the tasks on the backend, calling ``finished`` as each row arrives."""
    if backend.kind == "ray":
        import ray  # optional: the ``ray`` extra

        ray.init(address=backend.ray_address, ignore_reinit_error=True,
                 include_dashboard=False, log_to_driver=False,
                 num_cpus=None if backend.ray_address else backend.workers)
        remote = ray.remote(run_task)
        pending = {remote.remote(t): t for t in todo}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                finished(pending.pop(ready[0]), ray.get(ready[0]))
        finally:
            for ref in pending:
                ray.cancel(ref)
        return
    if backend.kind != "process":
        raise ValueError(f"unknown backend {backend.kind!r}")
    with nullcontext(backend.pool) if backend.pool else ProcessPoolExecutor(
            backend.workers) as executor:
        futures = {executor.submit(run_task, t): t for t in todo}
        try:
            for future in as_completed(futures):
                finished(futures[future], future.result())
        finally:  # a stopped sweep leaves nothing queued (in a shared pool too)
            for future in futures:
                future.cancel()
