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
import multiprocessing
import os
import signal
import stat
import sys
import tempfile
import time
import traceback
import zipfile
from collections.abc import Callable, Iterable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from tqdm import tqdm

from bench.suites import ROOT, Task, task_world
from bench.world_facts import FACT_FIELDS, time_ratio, world_facts
from psomfb.objective import path_fitness
from sim.episode import run_episode
from world.scenario import Scenario

#: The fields of a row, in order (docs/benchmarks.md explains each).
FIELDS = ("sweep", "suite", "index", "scenario", "planner", "variant", "perception", "rung",
          "seed", "outcome", "reason", "path_length", "length_to_goal", "optimum", "length_ratio",
          "fitness", "min_clearance", "swept_min_clearance", "pedestrian_min_clearance",
          "discomfort_share", "collisions",
          "caught_between_steps", "undetected", "contact_mismatches", "mujoco_warnings",
          "sim_time", "within_limit", "wall_time", "planning_time", "plans",
          "evaluations_per_plan", "time_ratio", *FACT_FIELDS, "path", "crash", "code")
#: The fields that identify a row (a task's fields of the same names).
KEY = Task._fields
#: Fields that depend on the machine, not only on the code.
TIMING = ("wall_time", "planning_time")
#: The fields of a world's row in the worlds file beside the results (:func:`facts_path`).
WORLD_FIELDS = ("suite", "index", *FACT_FIELDS, "error", "facts_time", "code")
#: What an episode's result depends on: the fingerprint ``code`` of a row hashes them.
CODE_DIRS = ("psomfb", "perception", "planners", "world", "sim", "bench", "models")
#: The paper scenes' seed-0 rows keep their executed path, one point every this many
#: physics steps (and the last), for the figures.
PATH_EVERY = 20


class ResultsError(ValueError):
    """A results file the sweep cannot resume from or write to; the message names it."""


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by SIGINT: the rows finished are in the file, whole.

    Attributes:
        done: tasks of the sweep that have their row.
        total: tasks of the sweep.
        out: the results file.
    """

    def __init__(self, done: int, total: int, out: Path) -> None:
        super().__init__(f"{done} of {total} episodes done")
        self.done, self.total, self.out = done, total, out


def ignore_interrupts() -> None:
    """A worker's initializer: SIGINT is the parent's to handle.

    A Ctrl-C in a terminal goes to the whole process group; the parent stops the
    sweep (and ends the workers), so a worker must neither die with a traceback of
    its own nor abandon an episode half-way on its own.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def new_pool(workers: int) -> ProcessPoolExecutor:
    """Worker processes for sweeps, SIGINT left to the parent (:func:`ignore_interrupts`).

    Args:
        workers: processes, >= 1.

    Returns:
        The pool; end it with :func:`stop_pool` on an interrupt.
    """
    return ProcessPoolExecutor(workers, initializer=ignore_interrupts)


def stop_pool(pool: Executor) -> None:
    """End a process pool now: nothing queued runs, running episodes are ended.

    The workers are terminated (SIGTERM: no interpreter shutdown in them, so no
    extension's leak report either), then the pool is shut down.

    Args:
        pool: a :class:`ProcessPoolExecutor` (another executor is only shut down).
    """
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if terminate is not None:
        terminate()
    elif isinstance(pool, ProcessPoolExecutor):
        # Before 3.14 an executor does not expose its workers; they are this process's
        # multiprocessing children (the sweeps start no others), which the public
        # multiprocessing.active_children() lists.
        for process in multiprocessing.active_children():
            process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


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


def overlaps(scenario: Scenario, traj: np.ndarray,
             obstacle_paths: dict[int, np.ndarray] | None = None) -> bool:
    """Whether the robot overlaps an obstacle anywhere on a grid 4x finer than its samples.

    The contract's collision rule recomputed from the trajectory alone: the robot is
    interpolated linearly between its samples, the obstacles placed by their motion
    laws, or, for an obstacle whose rows ``obstacle_paths`` gives (the laws without a
    closed form: ``random-walk``, ``pedestrian``, whose places come from the physics),
    interpolated linearly between those rows. A pedestrian without rows is not checked
    (its law holds no place but its start). Only the sample intervals where an overlap
    is possible are refined: between two samples the clearance to obstacle j can fall
    below the larger of its two end values by at most the robot's move plus obstacle
    j's (``speed_j`` times the interval for a law, a chord being no longer than its
    arc; its rows' own move for an obstacle given by rows), so an interval whose bound
    stays clear cannot hold an overlapping grid point.

    Args:
        scenario: the episode's scenario.
        traj: (K, 3) ``[t, x, y]`` samples, K >= 2.
        obstacle_paths: obstacle index -> (K, 3) ``[t, x, y]`` rows at the trajectory's
            times (``episode.obstacle_trajectories()``); None: none.

    Returns:
        True if some grid point has the robot more than 1 um inside an obstacle.

    Raises:
        ValueError: rows whose times are not the trajectory's.
    """
    motion, r = scenario.motion, scenario.robot_radius
    times = traj[:, 0]
    paths = obstacle_paths or {}
    given = np.array(sorted(paths), dtype=int)
    rows = np.stack([np.asarray(paths[j], dtype=float) for j in given]) if len(given) else (
        np.zeros((0, len(times), 3)))  # (J, K, 3)
    if rows.shape[1:] != traj.shape or not np.array_equal(rows[:, :, 0],
                                                          np.broadcast_to(times, rows.shape[:2])):
        raise ValueError("obstacle rows must be [t, x, y] at the trajectory's times")
    unchecked = motion.pedestrian.copy()
    unchecked[given] = False

    def clearances(t: np.ndarray, robot: np.ndarray) -> np.ndarray:
        """(T, M) clearances: the laws', the given rows' (interpolated) in their columns."""
        out = motion.clearances(t, robot, r)
        if len(given):
            k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
            w = ((t - times[k]) / (times[k + 1] - times[k]))[None, :, None]
            centres = rows[:, k, 1:] * (1 - w) + rows[:, k + 1, 1:] * w  # (J, T, 2)
            out[:, given] = (np.linalg.norm(centres - robot[None], axis=2).T
                             - motion.radii[given] - r)
        out[:, unchecked] = np.inf
        return out

    ends = clearances(times, traj[:, 1:])  # (K, M)
    move = np.hypot(*np.diff(traj[:, 1:], axis=0).T)  # robot, per interval
    speeds = np.array([o.speed for o in scenario.obstacles], dtype=float)
    reach = np.diff(times)[:, None] * speeds  # (K - 1, M): obstacles' move, by their laws
    if len(given):
        reach[:, given] = np.linalg.norm(np.diff(rows[:, :, 1:], axis=1), axis=2).T
    bound = np.maximum(ends[:-1], ends[1:]) - move[:, None] - reach
    risky = (bound < -1e-6).any(axis=1)  # (K - 1,)
    if not risky.any():
        return False
    t = np.linspace(times[0], times[-1], 4 * (len(traj) - 1) + 1)
    interval = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(risky) - 1)
    near = risky[interval] | risky[np.clip(interval - 1, 0, None)]  # points on a boundary
    t = t[near]
    robot = np.column_stack([np.interp(t, times, traj[:, 1]), np.interp(t, times, traj[:, 2])])
    return bool((clearances(t, robot).min(axis=1) < -1e-6).any())


def run_task(task: Task, world: tuple[Scenario, float | None] | None = None) -> dict[str, Any]:
    """Run one episode and return its results row (a crash is a row too).

    Args:
        task: the episode.
        world: the task's ``(scenario, optimum)`` as :func:`bench.suites.task_world`
            gives it, resolved elsewhere (a Ray task's, :class:`TaskPayload`); None:
            resolved here.

    Returns:
        The row (:data:`FIELDS` but ``code``); lengths are ``length_to_goal``, completed
        to the goal; ``undetected`` is whether the collision rule, recomputed from the
        trajectory on a 4x finer grid (:func:`overlaps`), finds an overlap the episode
        did not report.
    """
    row: dict[str, Any] = dict.fromkeys(FIELDS)
    row.update(task._asdict())
    try:
        scenario, optimum = task_world(task) if world is None else world
        row["scenario"] = scenario.name
        episode = run_episode(scenario, seed=task.seed, planner=task.planner,
                              perception=task.perception)
        s = episode.summary(trajectory=False)
        traj = episode.trajectory()
        # the places of the obstacles without a closed form (pedestrians: the physics')
        paths = episode.obstacle_trajectories()
    except Exception:  # a crash is a finding, not the end of the sweep
        row.update(outcome="crash", reason=traceback.format_exc(limit=1).strip().splitlines()[-1],
                   crash=traceback.format_exc(limit=3))
        return row
    ok = s["outcome"] == "goal"
    overlap = bool(len(scenario.obstacles) and len(traj) > 1
                   and overlaps(scenario, traj, paths))
    row.update({k: s[k] for k in ("outcome", "reason", "path_length", "length_to_goal",
                                  "min_clearance", "swept_min_clearance", "collisions",
                                  "contact_mismatches", "mujoco_warnings", "sim_time",
                                  "wall_time", "planning_time", "plans")})
    # CrowdNav's discomfort figures (None without pedestrians, or from a simulator
    # that does not give them)
    row.update({k: s.get(k) for k in ("pedestrian_min_clearance", "discomfort_share")})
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


def check_out(path: Path) -> None:
    """Refuse a results path the sweep could not write (before anything is written).

    Args:
        path: the JSON-lines file.

    Raises:
        ResultsError: it is a folder or not a regular file, or a part of its folder
            is a file, or its folder cannot be written.
    """
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):  # absent, or under a file (below)
        info = None
    except OSError as exc:
        raise ResultsError(f"{path}: cannot use: {exc.strerror or exc}") from None
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise ResultsError(f"{path}: is a folder, not a results file")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise ResultsError(f"{path}: not a regular file")
    folder = path.absolute().parent
    while not os.path.lexists(folder):  # the first part that exists must be a folder
        folder = folder.parent
    if not folder.is_dir():
        raise ResultsError(f"{path}: {folder} is not a folder")
    try:  # tried, not asked (os.access says yes to root in /proc or /sys)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ResultsError(f"{path}: cannot write in {folder}: {exc.strerror or exc}") from None


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The whole rows of a results file (empty when absent; a cut-off last line dropped).

    Only the last line may be cut off (a sweep killed mid-write): the start of a
    row's line, with no newline. Anything else that is not a row is an error: the
    file is not this tool's to overwrite.

    Args:
        path: the JSON-lines file.

    Returns:
        Its rows, in file order.

    Raises:
        ResultsError: naming the file and the line: not UTF-8, not a JSON object with
            a row's fields, or unreadable.
    """
    return _read(path)[0]


def _read(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """The rows of a results file, and whether it ends with a whole line (or is absent)."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return [], True
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ResultsError(f"{path}: line {line}: not UTF-8 text, not a results file") from None
    lines = text.split("\n")
    tail = lines.pop()  # "" when the file ends with a newline
    rows = [_row(path, number, line) for number, line in enumerate(lines, 1)]
    if tail:
        try:
            rows.append(_row(path, len(lines) + 1, tail))  # a whole row, but its newline
        except ResultsError:
            if not _ROW_START.startswith(tail[:len(_ROW_START)]):
                raise
    return rows, not tail


def _row(path: Path, number: int, line: str) -> dict[str, Any]:
    """One line of a results file as a row, or ResultsError naming the line."""
    try:
        row = json.loads(line)
    except (ValueError, RecursionError):  # not JSON, a number too long, nested too deep
        row = None
    if not isinstance(row, dict) or not _ROW_KEYS <= row.keys():
        raise ResultsError(f"{path}: line {number}: not a results row")
    if not all(isinstance(row[k], str | int) and not isinstance(row[k], bool)
               for k in KEY) or not isinstance(row["code"], str | None):
        raise ResultsError(f"{path}: line {number}: a malformed results row (its "
                           f"{', '.join(KEY)} and code)")
    return row


#: How every row's line begins (json.dumps of FIELDS in order); what a cut-off tail shows.
_ROW_START = '{"' + FIELDS[0] + '": '
#: What a line must hold to be a row: its identity, outcome and code (a row of code
#: from before a field was added lacks that field; it is run again, being other code's).
_ROW_KEYS = frozenset((*KEY, "outcome", "code"))


def write_rows(path: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Write rows as the whole file, atomically (temporary file, then rename).

    Args:
        path: the JSON-lines file.
        rows: the rows, in the order they are to appear.
    """
    _write_lines(path, (_line(r) for r in rows))


def _write_lines(path: Path, lines: Iterable[str]) -> None:
    """Write lines as the whole file, atomically (temporary file, then rename)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.writelines(lines)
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
    moving = task.suite in ("dynamic", "stress", "paper-dynamic", "crowd", "ranked-dynamic",
                            "ranked-crowd")
    return 4 * (not task.planner.startswith("ompl-")) + 2 * (not moving) + (
        task.perception != "none")


def facts_path(out: Path) -> Path:
    """The worlds file beside a results file (``results.jsonl`` -> ``results.worlds.jsonl``).

    Args:
        out: the results file.

    Returns:
        Where the sweep keeps its worlds' facts (:mod:`bench.world_facts`), one world a
        line, so that a resumed sweep does not compute them again.
    """
    return out.with_name(f"{out.stem}.worlds{out.suffix or '.jsonl'}")


def task_facts(task: Task, world: Scenario | None = None) -> dict[str, Any]:
    """The facts of a task's world (:func:`bench.world_facts.world_facts`), as a world's row.

    Args:
        task: any episode of the world (its suite and index name the world).
        world: the world's scenario, resolved elsewhere (a Ray task's); None: here.

    Returns:
        ``{"suite", "index", **facts, "error", "facts_time"}``; a world whose facts
        raise gets ``error`` (the exception's type and message) and None facts (its
        episodes crash too, and say so in their rows).
    """
    t0 = time.perf_counter()
    row: dict[str, Any] = {"suite": task.suite, "index": task.index}
    try:
        row.update(world_facts(task_world(task)[0] if world is None else world), error=None)
    except Exception as exc:  # a world that cannot be built is its episodes' crash
        row.update(dict.fromkeys(FACT_FIELDS), error=f"{type(exc).__name__}: {exc}")
    row["facts_time"] = time.perf_counter() - t0
    return row


def world_key(row: dict[str, Any] | Task) -> tuple[str, int]:
    """A world's identity: its suite and index (a task's, or a row's).

    Args:
        row: a results row, a world's row or a task.

    Returns:
        ``(suite, index)``.
    """
    if isinstance(row, Task):
        return row.suite, row.index
    return row["suite"], row["index"]


def _read_worlds(path: Path, code: str) -> tuple[dict[tuple[str, int], dict[str, Any]], bool]:
    """The worlds file's rows of this code, and whether it holds nothing else, whole."""
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        return {}, True
    except UnicodeDecodeError:
        raise ResultsError(f"{path}: not UTF-8 text, not a worlds file") from None
    except OSError as exc:
        raise ResultsError(f"{path}: cannot read: {exc.strerror or exc}") from None
    lines = text.split("\n")
    tail = lines.pop()
    found: dict[tuple[str, int], dict[str, Any]] = {}
    clean = not tail
    for number, line in enumerate([*lines, tail] if tail else lines, 1):
        try:
            row = json.loads(line)
        except (ValueError, RecursionError):
            row = None
        if not isinstance(row, dict) or not {"suite", "index", "code"} <= row.keys():
            if number > len(lines):  # a last line cut off by a kill
                break
            raise ResultsError(f"{path}: line {number}: not a world's row")
        if row["code"] == code:
            found[world_key(row)] = row
        else:
            clean = False
    return found, clean


def _world_line(row: dict[str, Any]) -> str:
    return json.dumps({k: _plain(row.get(k)) for k in WORLD_FIELDS}, allow_nan=False) + "\n"


def sweep_facts(tasks: list[Task], path: Path, backend: Backend, code: str,
                progress: bool = True) -> dict[tuple[str, int], dict[str, Any]]:
    """The facts of every world the tasks run in: read from ``path``, the rest computed.

    Each world's facts are computed once (one job a world, on the sweep's backend) and
    appended to ``path`` as they finish; rows of other code are dropped.

    Args:
        tasks: the episodes whose worlds are wanted.
        path: the worlds file (:func:`facts_path`).
        backend: where the jobs run.
        code: the code's fingerprint (:func:`code_fingerprint`).
        progress: show a progress bar.

    Returns:
        ``{(suite, index): world row}`` for the tasks' worlds.
    """
    found, clean = _read_worlds(path, code)
    if not clean:
        _write_lines(path, [_world_line(r) for r in found.values()])
    first: dict[tuple[str, int], Task] = {}
    for t in tasks:
        first.setdefault(world_key(t), t)
    todo = [t for k, t in first.items() if k not in found]
    if todo:
        bar = tqdm(total=len(first), initial=len(first) - len(todo), disable=not progress,
                   desc="worlds", unit="world", dynamic_ncols=True,
                   mininterval=0.1 if sys.stderr.isatty() else 30.0)
        with path.open("a") as f:
            def finished(task: Task, row: dict[str, Any]) -> None:
                line = _world_line({**row, "code": code})
                f.write(line)
                f.flush()
                found[world_key(task)] = json.loads(line)
                bar.update(1)

            try:
                _dispatch(todo, backend, finished, task_facts, facts_payload, run_facts_payload)
            finally:
                bar.close()
    return {k: found[k] for k in first}


def with_facts(row: dict[str, Any], world: dict[str, Any]) -> dict[str, Any]:
    """An episode's row with its world's facts and its time over the clairvoyant time.

    Args:
        row: the episode's row.
        world: its world's row (:func:`sweep_facts`).

    Returns:
        The row with :data:`~bench.world_facts.FACT_FIELDS` and ``time_ratio``.
    """
    out = {**row, **{k: world.get(k) for k in FACT_FIELDS}}
    out["time_ratio"] = time_ratio(out)
    return out


def run_sweep(tasks: list[Task], out: Path, backend: Backend | None = None,
              progress: bool = True) -> list[dict[str, Any]]:
    """Run the tasks that have no row in ``out`` yet; return every task's row.

    First the facts of the worlds those tasks run in (:func:`sweep_facts`, kept in
    :func:`facts_path`), then the episodes; every row carries its world's facts.

    Args:
        tasks: the episodes.
        out: the JSON-lines results file (read to resume, appended to, and rewritten in
            the tasks' order at the end).
        backend: where the episodes run (None: local processes, one a core).
        progress: show a progress bar (episodes done, time left).

    Returns:
        The rows of ``tasks``, in their order (rows of other tasks stay in the file).

    Raises:
        ResultsError: ``out`` or its worlds file cannot be written or holds lines that
            are not rows (raised before anything is written).
        SweepInterrupted: SIGINT; the rows finished are in ``out``, whole.
        ValueError: fewer than one worker.
    """
    backend = backend or Backend()
    if backend.workers < 1:
        raise ValueError(f"workers must be >= 1, got {backend.workers}")
    check_out(out)
    check_out(facts_path(out))
    code = code_fingerprint()
    found, whole = _read(out)
    _read_worlds(facts_path(out), code)  # refused before anything is written
    # rows of other code are not results of this code: they are run again
    rows = {key(r): r for r in found if r.get("code") == code}
    if len(rows) < len(found) or not whole:
        write_rows(out, rows.values())
    todo = sorted((t for t in tasks if key(t) not in rows), key=expected_cost)
    # Longest first: a sampling planner's dynamic episode can outlast a whole sweep of
    # the others, and started last it would run alone on one core.
    try:
        worlds = sweep_facts(todo, facts_path(out), backend, code, progress) if todo else {}
    except KeyboardInterrupt:
        raise SweepInterrupted(sum(key(t) in rows for t in tasks), len(tasks), out) from None
    # on a terminal the bar redraws in place; into a log file (make bench > log) each
    # redraw is a line, so there it is written every 30 s only
    on_terminal = sys.stderr.isatty()
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), disable=not progress,
               desc="episodes", unit="ep", dynamic_ncols=True,
               mininterval=0.1 if on_terminal else 30.0)
    with out.open("a") as f:
        def finished(task: Task, row: dict[str, Any]) -> None:
            line = _line({**with_facts(row, worlds[world_key(task)]), "code": code})
            f.write(line)  # one whole line, flushed: a stop loses no finished row
            f.flush()
            rows[key(task)] = json.loads(line)  # the row as the file holds it
            bar.update(1)

        try:
            _dispatch(todo, backend, finished)
        except KeyboardInterrupt:
            raise SweepInterrupted(sum(key(t) in rows for t in tasks), len(tasks),
                                   out) from None
        finally:
            bar.close()
    ordered = [rows[key(t)] for t in tasks]
    wanted = {key(t) for t in tasks}
    write_rows(out, [r for r in read_rows(out) if key(r) not in wanted] + ordered)
    return ordered


#: AF_UNIX's limit on a socket's path (bytes, the terminating NUL excluded).
AF_UNIX_PATH_MAX = 107
#: The longest path Ray puts below its temporary folder: a session (date, time,
#: microseconds, a process id of up to 7 digits), then its plasma store's socket.
RAY_SOCKET_TAIL = len("/session_2026-12-22_07-57-31_123456_4194304/sockets/plasma_store")


def ray_socket_fits(folder: str) -> bool:
    """Whether Ray's sockets below ``folder`` fit AF_UNIX's path limit.

    Args:
        folder: a candidate Ray temporary folder (absolute).

    Returns:
        True if ``folder`` plus :data:`RAY_SOCKET_TAIL` is at most
        :data:`AF_UNIX_PATH_MAX` bytes.
    """
    return len(os.fsencode(folder)) + RAY_SOCKET_TAIL <= AF_UNIX_PATH_MAX


def ray_temp_dir() -> str:
    """A short folder for a local Ray's sockets, whatever ``$TMPDIR`` is.

    Ray puts its sockets under ``$RAY_TMPDIR``, else ``$TMPDIR``, else ``/tmp``; a
    long ``$TMPDIR`` makes a socket path longer than AF_UNIX's 107 bytes and Ray
    cannot start. The folder is ``$RAY_TMPDIR/ray`` when that is set and fits
    (:func:`ray_socket_fits`); otherwise ``/tmp/ray-<uid>`` (mode 0700), or a new
    ``/tmp/ray-XXXXXXXX`` if that name is taken by someone else. ``$TMPDIR`` is never
    used.

    Returns:
        The folder (absolute), to pass as ``ray.init(_temp_dir=...)``.

    Raises:
        OSError: no short folder can be made under ``/tmp``.
    """
    given = os.environ.get("RAY_TMPDIR")
    if given and ray_socket_fits(folder := os.path.join(os.path.abspath(given), "ray")):
        return folder
    folder = f"/tmp/ray-{os.getuid()}"
    try:
        os.mkdir(folder, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return tempfile.mkdtemp(prefix="ray-", dir="/tmp")
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid():
        return tempfile.mkdtemp(prefix="ray-", dir="/tmp")
    return folder


class TaskPayload(NamedTuple):
    """A Ray task, self-contained: the episode and its world, resolved by the driver.

    A worker node needs no scenario file nor the suites' generators' inputs: the
    scenario (its variant and rung applied) travels pickled with the task (some 5 kB).
    The code travels with the runtime environment (:func:`code_package`).

    Attributes:
        task: the episode.
        world: ``(scenario, optimum)`` of :func:`bench.suites.task_world`; None when
            resolving it failed on the driver (the worker resolves it again and
            records the crash, as the process backend does).
    """

    task: Task
    world: tuple[Scenario, float | None] | None


def task_payload(task: Task) -> TaskPayload:
    """The self-contained form of a task (its world resolved here).

    Args:
        task: the episode.

    Returns:
        The payload; its ``world`` is None if :func:`bench.suites.task_world` raised.
    """
    try:
        return TaskPayload(task, task_world(task))
    except Exception:  # the worker's run_task turns the same error into the crash row
        return TaskPayload(task, None)


def run_payload(payload: TaskPayload) -> dict[str, Any]:
    """A Ray worker's entry point: :func:`run_task` on a payload's resolved world.

    Args:
        payload: the task and its world.

    Returns:
        The task's row, as :func:`run_task` gives it.
    """
    return run_task(payload.task, payload.world)


def facts_payload(task: Task) -> TaskPayload:
    """The self-contained form of a world's facts job (its scenario resolved here).

    Args:
        task: an episode of the world.

    Returns:
        The payload (as :func:`task_payload`).
    """
    return task_payload(task)


def run_facts_payload(payload: TaskPayload) -> dict[str, Any]:
    """A Ray worker's entry point for a world's facts (:func:`bench.world_facts.task_facts`).

    Args:
        payload: an episode of the world, and the world.

    Returns:
        The world's row.
    """
    return task_facts(payload.task, None if payload.world is None else payload.world[0])


#: The source and model files that travel to a Ray cluster's workers (by suffix), and
#: the compiled kernels (numba's cache beside the sources, keyed on the source text:
#: a worker node loads them instead of compiling for a minute).
PACKAGE_SUFFIXES = (".py", ".xml", ".toml")
KERNEL_SUFFIXES = (".nbi", ".nbc")
#: numba's cache manifest of :mod:`psomfb.kernel_cache` (checked by digest on the worker).
KERNEL_MANIFEST = "psomfb-kernels.json"


def code_package(folder: Path, root: Path = ROOT) -> Path:
    """The code a Ray worker runs, as a zip for ``runtime_env={"working_dir": ...}``.

    It holds :data:`CODE_DIRS` (sources, models) and the compiled kernels found beside
    the sources; nothing else of the checkout (no results, docs, tests, venv, git).
    Entries carry a fixed date, so the same code gives the same bytes and Ray uploads
    it once per cluster (Ray names a package by its content's hash).

    Args:
        folder: where to write the zip.
        root: the repository.

    Returns:
        The zip's path (``folder/psomfb-code.zip``).
    """
    out = folder / "psomfb-code.zip"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        for d in CODE_DIRS:
            for f in sorted((root / d).rglob("*")):
                cached = f.parent.name == "__pycache__"
                if not f.is_file() or (
                        f.suffix not in (KERNEL_SUFFIXES if cached else PACKAGE_SUFFIXES)
                        and not (cached and f.name == KERNEL_MANIFEST)):
                    continue
                entry = zipfile.ZipInfo(f.relative_to(root).as_posix(), (1980, 1, 1, 0, 0, 0))
                entry.compress_type = zipfile.ZIP_DEFLATED
                entry.external_attr = 0o644 << 16
                z.writestr(entry, f.read_bytes(), compresslevel=1)
    return out


#: The driver's settings a worker's episode depends on, passed on when set.
WORKER_ENV = ("MUJOCO_GL", "RERUN_ANALYTICS", "NUMBA_DISABLE_JIT")


def ray_runtime_env(package: Path) -> dict[str, Any]:
    """Ray's runtime environment for a sweep's tasks on a cluster.

    Args:
        package: the code's zip (:func:`code_package`).

    Returns:
        ``{"working_dir": <zip>, "env_vars": {...}}``: every worker runs in the
        unpacked code (on its ``sys.path``), with :data:`WORKER_ENV` as the driver's.
    """
    env = {k: os.environ[k] for k in WORKER_ENV if k in os.environ}
    return {"working_dir": str(package), "env_vars": env}


def _dispatch_ray(todo: list[Task], backend: Backend,
                  finished: Callable[[Task, dict[str, Any]], None],
                  pack: Callable[[Task], TaskPayload] = task_payload,
                  unpack: Callable[[TaskPayload], dict[str, Any]] = run_payload) -> None:
    """Run the tasks on Ray: local (``num_cpus=workers``) or the cluster at the address.

    On a cluster every task is a :class:`TaskPayload` and carries the code in its
    runtime environment (:func:`code_package`): a node without the checkout runs it.
    """
    import ray  # optional: the ``ray`` extra

    started = not ray.is_initialized()
    with tempfile.TemporaryDirectory(prefix="psomfb-ray-") as folder:
        if not started:  # the caller's Ray, with the caller's runtime environment
            options: dict[str, Any] = {}
        elif backend.ray_address:  # nodes that may lack the checkout: the code travels
            # (a job's runtime environment: Ray uploads a local zip at ray.init only)
            options = {"runtime_env": ray_runtime_env(code_package(Path(folder)))}
        else:
            options = {"num_cpus": backend.workers, "_temp_dir": ray_temp_dir()}
        # "local": a new Ray of its own, even where $RAY_ADDRESS or a `ray start` of
        # this temp folder names a cluster
        ray.init(address=backend.ray_address or "local", ignore_reinit_error=True,
                 include_dashboard=False, log_to_driver=False, **options)
        remote = ray.remote(unpack)
        pending = {remote.remote(pack(t)): t for t in todo}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                finished(pending.pop(ready[0]), ray.get(ready[0]))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            pending.clear()
            if started:  # a Ray this sweep started ends with it
                ray.shutdown()
            raise
        finally:
            for ref in pending:
                ray.cancel(ref)


def _dispatch(todo: list[Task], backend: Backend,
              finished: Callable[[Task, dict[str, Any]], None],
              work: Callable[[Task], dict[str, Any]] = run_task,
              pack: Callable[[Task], TaskPayload] = task_payload,
              unpack: Callable[[TaskPayload], dict[str, Any]] = run_payload) -> None:
    """Run the tasks on the backend, calling ``finished`` as each row arrives.

    ``work(task)`` gives a task's row in a worker process; on Ray, ``unpack(pack(task))``
    does (the payload resolved on the driver): an episode's row by default, a world's
    facts with :func:`facts_payload` and :func:`run_facts_payload`.
    """
    if backend.kind == "ray":
        _dispatch_ray(todo, backend, finished, pack, unpack)
        return
    if backend.kind != "process":
        raise ValueError(f"unknown backend {backend.kind!r}")
    executor = backend.pool or new_pool(backend.workers)
    futures = {executor.submit(work, t): t for t in todo}
    try:
        for future in as_completed(futures):
            finished(futures[future], future.result())
    except KeyboardInterrupt:
        if backend.pool is None:  # its own workers end now, mid-episode
            stop_pool(executor)
        raise
    finally:  # a stopped sweep leaves nothing queued (in a shared pool too)
        for future in futures:
            future.cancel()
        if backend.pool is None:
            executor.shutdown(wait=True)
