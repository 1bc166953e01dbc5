"""The navigation Task: obstacles move by the motion laws, the episode ends on an outcome.

Every physics step is checked by :mod:`sim.monitor` (CONTRACT.md's continuous
collision rule beside MuJoCo's contacts, near misses, the goal, the stuck rule). A
control tick's steps are rolled out at once (``mujoco.rollout``, the obstacles placed by
their laws per step) and the returned states scanned by the monitor; where the robot
comes near enough an obstacle for MuJoCo to find a contact, the tick goes back to the
state before that step and takes the rest one step at a time, MuJoCo's contacts read
after each (MuJoCo is deterministic: the replayed steps are the ones rolled out). The
sensors' noise, dropout and latency and the planner's latency are applied here too,
from seeded generators, so every run repeats bit for bit.
"""

from __future__ import annotations

import collections
import math
import os
import tempfile
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numba
import numpy as np
from dm_control.rl import control
from dm_env import specs

from psomfb.navigator import Observation
from psomfb.oda import sector_vector_geometric
from sim import monitor
from sim.crowd import CrowdDriver
from sim.physics import NavigationPhysics, nearest_per_sector
from world.scenario import Scenario

#: MuJoCo's contacts and the geometric rule may disagree only this close to touching (m).
CONTACT_TOLERANCE = 1e-6
#: Progress toward the goal smaller than this over ``stuck_window`` seconds is "stuck".
PROGRESS_EPS = 0.05
#: Control periods of obstacle placement computed at once (the laws are evaluated
#: element by element: the centres do not depend on how the times are batched).
PLACE_AHEAD_TICKS = 50
#: A rolled-out step is replayed one step at a time from the first state at which the
#: robot is this close to contact distance (MuJoCo's margin) or closer (m).
CONTACT_GUARD = 0.01
#: CrowdNav's discomfort distance: the robot closer than this to a person (surface to
#: surface) makes the person uncomfortable (m).
DISCOMFORT_DISTANCE = 0.2
#: The world's noise stream (the sensors' and the pose's): a SeedSequence of the world's
#: digest (:meth:`world.scenario.Scenario.world_digest`: its name, description and world
#: seed) with this tag and the run's seed as its spawn key. A planner is given its seed,
#: never the file: nothing it receives lets it rebuild the stream.
NOISE_STREAM = 0x5E_4503


def noise_generators(world_digest: bytes, seed: int) -> tuple[np.random.Generator,
                                                             np.random.Generator]:
    """The sensors' and the pose estimate's generators of a run (independent streams).

    Args:
        world_digest: the scenario's :meth:`~world.scenario.Scenario.world_digest`.
        seed: the run's planner seed.

    Returns:
        ``(sensors, pose)``.
    """
    root = np.random.SeedSequence(int.from_bytes(world_digest, "big"),
                                  spawn_key=(NOISE_STREAM, int(seed)))
    sensors, pose = root.spawn(2)
    return np.random.default_rng(sensors), np.random.default_rng(pose)


@numba.njit(cache=True)
def _speed(vx: float, vy: float) -> float:
    """``np.hypot(vx, vy)`` for two floats (numba's hypot is the C library's, as NumPy's)."""
    return math.hypot(vx, vy)


@numba.njit(cache=True)
def _noisy_rays(rays: np.ndarray, noise: np.ndarray, lost: np.ndarray,
                max_range: float) -> np.ndarray:
    """Readings with their noise and dropout: NumPy's expressions of ``_read_sensors``.

    A ray that hit and is not lost reads ``max(reading + noise, 0)``, or no hit (-1)
    from ``max_range`` on; the others read no hit.
    """
    out = np.empty_like(rays)
    for i in range(rays.size):
        r = rays.flat[i]
        noisy = max(r + noise.flat[i], 0.0)
        out.flat[i] = noisy if r >= 0.0 and not lost.flat[i] and noisy < max_range else -1.0
    return out


class Track:
    """The episode's samples, one row a physics step: time, robot x, y, smallest clearance.

    Written a block of rows in place by the monitor (:meth:`storage`, then
    :meth:`commit`, the block starting at row :attr:`write_at` of the storage); read
    through :class:`Column` views or :meth:`read`. A row counts once it is committed, so
    a signal inside a write leaves the samples as they were. Rows already written never
    change.

    Memory is bounded: at most ``keep`` rows are held in memory (2 MiB by default, the
    last rows written); older rows go, 32 bytes each, to a spill file that has no name
    (``tempfile.TemporaryFile`` in ``TMPDIR``: removed by the system when the file is
    closed or the process ends, however it ends). An episode shorter than ``keep``
    steps (5.5 simulated minutes at the default 0.005 s step) never touches the disk.
    Reading rows back from the spill gives the same float64 values.
    """

    WIDTH = 4
    #: Rows held in memory before the older ones are spilled (2 MiB of 4-number rows).
    KEEP = 1 << 16

    def __init__(self, capacity: int = 512, keep: int | None = None, width: int = 4) -> None:
        """Empty samples.

        Args:
            capacity: rows before the first growth (it doubles as needed, up to ``keep``).
            keep: rows held in memory at most (more are spilled); default: 2 MiB of rows
                (:data:`KEEP` rows of the default width).
            width: numbers a row (4: the robot's samples; the obstacles' logged centres
                are rows of 2 numbers an obstacle).
        """
        self.WIDTH = max(1, int(width))
        default = max(1, (self.KEEP * 4) // self.WIDTH)
        self.keep = max(1, int(default if keep is None else keep))
        self._data = np.empty((min(capacity, self.keep), self.WIDTH))
        self._n = 0  # rows in memory, after the spilled ones
        self._spilled = 0  # rows in the spill file
        self._file: Any = None

    def storage(self, extra: int) -> np.ndarray:
        """The in-memory buffer, with room for ``extra`` rows from :attr:`write_at` on.

        Args:
            extra: rows wanted.

        Returns:
            The buffer (the same array until it has to grow or spill).
        """
        if self._n and self._n + extra > self.keep:
            self._spill()
        need = self._n + extra
        if need > len(self._data):
            grown = np.empty((max(need, min(2 * len(self._data), self.keep)), self.WIDTH))
            grown[:self._n] = self._data[:self._n]
            self._data = grown
        return self._data

    @property
    def write_at(self) -> int:
        """The buffer row of :meth:`storage` where the next sample is written."""
        return self._n

    @property
    def spilled(self) -> int:
        """Rows moved to the spill file so far."""
        return self._spilled

    def _spill(self) -> None:
        """Append the rows in memory to the spill file; the buffer starts again empty.

        A spill that cannot be written (no temporary folder, a full disk) keeps the rows
        in memory, as before spilling existed: the run goes on, its memory grows.
        """
        data = np.ascontiguousarray(self._data[:self._n]).tobytes()
        try:
            if self._file is None:
                self._file = tempfile.TemporaryFile(prefix="psomfb-track-")
            done = os.pwrite(self._file.fileno(), data, self._spilled * self.WIDTH * 8)
        except OSError:
            done = -1
        if done != len(data):
            self.keep = 1 << 62  # no more spills: the buffer grows (doubling) instead
            return
        self._spilled += self._n  # only once written: a signal before leaves both as were
        self._n = 0

    def commit(self, k: int) -> None:
        """Count the next k rows written in :meth:`storage` as samples."""
        self._n += k

    def read(self, start: int, stop: int) -> np.ndarray:
        """(stop - start, 4) rows ``start .. stop - 1`` (a view where all are in memory).

        Args:
            start: first row, 0 <= start.
            stop: one past the last row, <= ``len(self)``.

        Returns:
            The rows (a view of the buffer when they are all in memory, else a new array).
        """
        start, stop = max(0, start), min(stop, len(self))
        if stop <= start:
            return np.zeros((0, self.WIDTH))
        s = self._spilled
        if start >= s:
            return self._data[start - s:stop - s]
        out = np.empty((stop - start, self.WIDTH))
        upto = min(stop, s)
        raw = os.pread(self._file.fileno(), (upto - start) * self.WIDTH * 8,
                       start * self.WIDTH * 8)
        out[:upto - start] = np.frombuffer(raw, dtype=np.float64).reshape(-1, self.WIDTH)
        if stop > s:
            out[upto - start:] = self._data[:stop - s]
        return out

    def blocks(self, size: int = 1 << 15, start: int = 0) -> Iterator[np.ndarray]:
        """The rows from ``start`` on, in blocks of at most ``size`` (memory: one block).

        Args:
            size: rows a block.
            start: the first row.

        Yields:
            (k, 4) consecutive rows.
        """
        end = len(self)
        for lo in range(start, end, size):
            yield self.read(lo, min(lo + size, end))

    def rows(self) -> np.ndarray:
        """(n, 4) the rows so far (a view while none are spilled, else read back)."""
        return self.read(0, len(self))

    def path_length(self) -> float:
        """``psomfb.objective.path_length`` of the rows' (x, y), read block by block.

        The same float, bit for bit: the segment lengths are NumPy's of the whole array
        (row by row), summed in the order of NumPy's pairwise summation (each subtree of
        its recursion up to a block summed by NumPy itself).

        Returns:
            The length of the executed trajectory (m); 0 for fewer than two rows.
        """
        n = len(self) - 1  # segments
        if n < 1:
            return 0.0

        def segments(lo: int, count: int) -> np.ndarray:
            xy = self.read(lo, lo + count + 1)[:, 1:3]
            return np.linalg.norm(np.diff(xy, axis=0), axis=1)

        return float(pairwise_sum(segments, 0, n))

    def close(self) -> None:
        """Drop the spill file (the rows it held can no longer be read)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __len__(self) -> int:
        return self._spilled + self._n


#: Elements NumPy's pairwise summation sums in one leaf (``PW_BLOCKSIZE``).
PAIRWISE_LEAF = 128
#: Elements :func:`pairwise_sum` hands to NumPy at once (a subtree of the recursion).
PAIRWISE_BLOCK = 1 << 15


def pairwise_sum(values: Callable[[int, int], np.ndarray], start: int, n: int) -> float:
    """``np.sum`` of n float64 values given block by block: the same float, bit for bit.

    NumPy sums a contiguous float64 array by halving it (the first half a multiple of
    8 long) down to leaves of at most 128 values; every subtree depends on its length
    only, so a subtree of at most :data:`PAIRWISE_BLOCK` values summed by NumPy is the
    subtree the whole sum would have had.

    Args:
        values: ``values(lo, count)`` gives values ``lo .. lo + count - 1``.
        start: the first value's index.
        n: how many.

    Returns:
        Their sum.
    """
    if n <= PAIRWISE_BLOCK:
        return float(np.add.reduce(np.ascontiguousarray(values(start, n), dtype=np.float64)))
    half = n // 2
    half -= half % 8
    return pairwise_sum(values, start, half) + pairwise_sum(values, start + half, n - half)


class Column:
    """One quantity of a :class:`Track`, read as NumPy.

    ``len``, an index or a slice (rows read back from the spill as needed),
    ``np.asarray``.
    """

    def __init__(self, track: Track, index: int | slice) -> None:
        """A view of ``track``'s column(s) ``index``."""
        self._track = track
        self._index = index

    def __len__(self) -> int:
        return len(self._track)

    def __getitem__(self, index: int | slice) -> np.ndarray:
        n = len(self._track)
        if isinstance(index, slice):
            start, stop, step = index.indices(n)
            if step == 1:
                return self._track.read(start, stop)[:, self._index]
            return self._track.rows()[:, self._index][index]
        i = int(index)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"sample {index} out of range ({n} samples)")
        return self._track.read(i, i + 1)[0, self._index]

    def __array__(self, dtype: np.dtype | None = None, copy: bool | None = None) -> np.ndarray:
        rows = self._track.rows()[:, self._index]
        if dtype is not None and dtype != rows.dtype:
            return rows.astype(dtype)
        return rows.copy() if copy else rows


@dataclass
class EpisodeLog:
    """What the task saw at every physics step.

    Attributes:
        track: the samples, one row a physics step (read through the three below).
        times: simulated time of each sample (s).
        positions: robot centre at each sample.
        clearances: smallest robot-obstacle surface distance at each sample (m).
        min_clearance: smallest robot-obstacle surface distance so far (m).
        contact_onsets: ``(time, obstacle index)`` each time MuJoCo reported a new
            robot-obstacle contact.
        near_misses: ``(time, obstacle index, clearance)`` each time the clearance to an
            obstacle fell below the near-miss distance (once per approach; the
            clearance at that first sample, the approach's onset).
        near_miss_lows: index in ``near_misses`` -> the smallest clearance of that
            approach, once it has closed (see :meth:`near_miss_min`).
        mismatches: ``(time, mujoco_contact, geometric_collision)`` of every step where
            MuJoCo's contacts and the contract's continuous rule disagreed by more than
            ``CONTACT_TOLERANCE``: a MuJoCo contact while the robot is clear of every
            obstacle, or a dip below the radii sum between two steps that MuJoCo missed.
        physics_steps: samples checked: the physics steps taken plus the state at t = 0.
        warnings: MuJoCo warning counts by name, at the end.
        swept_min_clearance: the continuous minimum of the collision rule (m).
        swept_onsets: ``(time, obstacle index)`` of collisions the continuous rule found
            between two steps, where MuJoCo's contacts saw none (tunnelling).
        contact_time: seconds with a MuJoCo robot-obstacle contact.
        max_penetration: deepest MuJoCo contact penetration (m).
        rolled_steps: steps of ticks rolled out at once and scanned (the others were
            taken one at a time). The same records either way.
        peak_contact_force: largest normal force MuJoCo's solver applied at a contact
            (N; read after the integration that applied it).
    """

    track: Track = field(default_factory=Track)
    #: The monitor's record of scalars (``sim.monitor.SCALARS``) the figures are read from.
    figures: np.ndarray = field(default_factory=lambda: monitor.new_state(0, 0).scalars)
    contact_onsets: list[tuple[float, int]] = field(default_factory=list)
    near_misses: list[tuple[float, int, float]] = field(default_factory=list)
    near_miss_lows: dict[int, float] = field(default_factory=dict)
    #: obstacle index -> index in ``near_misses`` of its approach still open
    open_near_misses: dict[int, int] = field(default_factory=dict)
    #: The monitor's smallest clearance of each obstacle's approach (a view, updated in place).
    approach_low: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mismatches: list[tuple[float, bool, bool]] = field(default_factory=list)
    warnings: dict[str, int] = field(default_factory=dict)
    swept_onsets: list[tuple[float, int]] = field(default_factory=list)
    peak_contact_force: float = 0.0
    rolled_steps: int = 0
    #: The centres of the obstacles without a closed-form law (the task's
    #: ``free_obstacles``, in order), a row a sample: x, y of each (spilled as ``track``).
    free_track: Track | None = None
    people_min_clearance: float = math.inf
    discomfort_steps: int = 0
    estimate_ticks: int = 0
    estimate_error_sum: float = 0.0
    estimate_error_max: float = 0.0

    def __post_init__(self) -> None:
        self.times = Column(self.track, 0)
        self.positions = Column(self.track, slice(1, 3))
        self.clearances = Column(self.track, 3)

    @property
    def physics_steps(self) -> int:
        """Samples checked: the physics steps taken plus the state at t = 0 (one more)."""
        return len(self.track)

    def near_miss_min(self, k: int) -> float:
        """The closest approach (smallest clearance at the physics steps) of a near miss.

        Args:
            k: the near miss's index in :attr:`near_misses`.

        Returns:
            The smallest clearance from its onset until the clearance was back over the
            near-miss distance, or until now if it has not been (m; negative if the
            approach became a contact).
        """
        if k in self.near_miss_lows:
            return self.near_miss_lows[k]
        obstacle = self.near_misses[k][1]
        if self.open_near_misses.get(obstacle) == k and obstacle < len(self.approach_low):
            return float(self.approach_low[obstacle])
        return self.near_misses[k][2]

    @property
    def min_clearance(self) -> float:
        """Smallest robot-obstacle surface distance so far (m)."""
        return float(self.figures[0]["min_clearance"])

    @property
    def swept_min_clearance(self) -> float:
        """The continuous minimum of the collision rule so far (m)."""
        return float(self.figures[0]["swept_min"])

    @property
    def contact_time(self) -> float:
        """Seconds with a MuJoCo robot-obstacle contact."""
        return float(self.figures[0]["contact_time"])

    @property
    def max_penetration(self) -> float:
        """Deepest MuJoCo contact penetration (m)."""
        return float(self.figures[0]["max_penetration"])


def monitor_rule(scenario: Scenario, physics: NavigationPhysics, near_miss: float,
                 stuck_window: float) -> monitor.MonitorRule:
    """The monitor's settings for a scenario's MuJoCo episode.

    Args:
        scenario: the world.
        physics: its physics (the radii as compiled, where states hold the robot).
        near_miss: clearance (m) under which an approach is a near miss.
        stuck_window: seconds without progress toward the goal before ``stuck``.

    Returns:
        The rule: the continuous check on, ending on contact as the realism asks.
    """
    motion = scenario.motion
    # The continuous rule's reach: the radii sum plus the error bound of a circular
    # obstacle's chord over one step, its sagitta.
    half_turn = np.abs(motion.omega) * scenario.timestep / 2.0
    sagitta = np.where(motion.circular, motion.orbit_radius * (1.0 - np.cos(half_turn)), 0.0)
    columns, origin = physics.state_columns()
    return monitor.MonitorRule(
        offset=np.asarray(physics.clearance_offsets(), dtype=float),
        reach=(motion.radii + scenario.robot_radius) + sagitta,
        goal=np.asarray(scenario.goal, dtype=float).copy(),
        goal_tolerance=float(scenario.goal_tolerance), progress_eps=PROGRESS_EPS,
        stuck_window=float(stuck_window), near_miss=float(near_miss),
        tolerance=CONTACT_TOLERANCE, end_on_contact=scenario.realism.on_contact == "end",
        swept=True, columns=columns, origin=origin)


def drain_events(events: np.ndarray, log: EpisodeLog) -> None:
    """Append the monitor's event rows to the log's lists, in order.

    Args:
        events: (k, 4) rows ``kind, time, obstacle, value`` (:mod:`sim.monitor`).
        log: the episode's log.
    """
    for kind, t, i, value in events.tolist():
        if kind == monitor.NEAR_MISS:
            log.open_near_misses[int(i)] = len(log.near_misses)
            log.near_misses.append((t, int(i), value))
        elif kind == monitor.NEAR_MISS_END:
            k = log.open_near_misses.pop(int(i), None)
            if k is not None:  # (an approach that began in contact has no near miss)
                log.near_miss_lows[k] = value
        elif kind == monitor.CONTACT:
            log.contact_onsets.append((t, int(i)))
        elif kind == monitor.SWEPT:
            log.swept_onsets.append((t, int(i)))
            log.contact_onsets.append((t, int(i)))
            log.mismatches.append((t, False, True))
        else:
            log.mismatches.append((t, True, False))


def outcome_and_reason(state: monitor.MonitorState, stuck_window: float) -> tuple[str, str]:
    """The outcome the monitor decided, and its reason as the run summary gives it.

    Args:
        state: the monitor's state, with an outcome.
        stuck_window: the stuck rule's window (s).

    Returns:
        ``(outcome, reason)``.
    """
    scalars = state.scalars[0]
    outcome = int(scalars["outcome"])
    if outcome == monitor.GOAL:
        return "goal", ""
    if outcome == monitor.STUCK:
        return "stuck", (f"no progress toward the goal for {stuck_window:g} s "
                         f"(closest {float(scalars['best_dist']):.2f} m)")
    how = ("touched" if scalars["how"] == monitor.TOUCHED
           else "passed through (between two steps)")
    return "collision", (f"robot {how} obstacles[{int(scalars['hit'])}] at "
                         f"t = {float(scalars['first_collision']):.3f} s")


class NavigationTask(control.Task):
    """Drive the disc robot to the goal among the scenario's obstacles.

    Observations (all in the world frame): ``position``, ``velocity``, ``goal``,
    ``time``, ``ray_ranges`` (12 x N, -1 for no hit), ``sector_ranges`` (12, ``inf``
    where nothing is sensed), ``sector_occupied`` (12, Vs from the rangefinders or from
    the paper's virtual sensors), and the prior map the perception mode gives:
    ``prior_centers`` (K x 2), ``prior_radii`` (K), ``prior_moving`` (K). Under
    ``perception = "all"`` the prior is every obstacle at this instant, and
    ``obstacle_positions`` (M x 2) is there too; otherwise nothing else about the
    obstacles is observed. Action: the planar velocity command (vx, vy),
    clipped to ``max_speed``. Reward: 1 once the goal is reached, else 0.
    """

    def __init__(self, scenario: Scenario, sensing: str | None = None,
                 near_miss: float = 0.05, stuck_window: float = 20.0,
                 roll_out: bool = True) -> None:
        """Create the task.

        Args:
            scenario: the world.
            sensing: ``"rangefinder"`` or ``"geometric"`` (default: the scenario's).
            near_miss: clearance (m) under which an approach is logged as a near miss.
            stuck_window: seconds without progress toward the goal before ``stuck``.
            roll_out: roll a tick's steps out at once where nothing can happen (False:
                every step one at a time, MuJoCo's contacts read after each; the same
                run, slower). The attribute of that name can be changed at any time.
        """
        self.roll_out = roll_out
        self.scenario = scenario
        self.sensing = sensing or scenario.sensing_mode
        self.near_miss = near_miss
        self.stuck_window = stuck_window
        self.detect_limit = scenario.robot_radius + scenario.sensing_range
        self.outcome: str | None = None
        self.reason = ""
        self.log = EpisodeLog()
        self._readings_now: tuple | None = None  # the last tick's readings (_observed)
        #: Obstacles without a closed-form law (their centres are logged every step),
        #: and the pedestrians (set at each episode's start).
        self.free_obstacles = np.zeros(0, dtype=int)
        self.pedestrians = np.zeros(0, dtype=int)
        self._crowd: CrowdDriver | None = None

    @property
    def first_collision_time(self) -> float | None:
        """When the robot first collided (s; None: it has not)."""
        when = float(self.log.figures[0]["first_collision"])
        return None if math.isnan(when) else when

    # ------------------------------------------------------------------ stepping

    def _placement_rows(self, physics: NavigationPhysics, k: int, n: int) -> int:
        """The row of ``self._placed`` for step k, with rows for steps k .. k + n - 1.

        The motion laws at the steps' nominal times k * timestep (MuJoCo's clock adds
        the step up and drifts in the last bits), computed PLACE_AHEAD_TICKS control
        periods of steps at a time with the arithmetic of one at a time
        (``MotionLaws.track``): memory follows the window, not the time limit. The
        rollout's controls (the velocity command) are made for the same window.
        """
        row = k - self._placed_from
        if row < 0 or row + n > len(self._placed):
            motion, kin = self.scenario.motion, self._kinematic
            times = (k + np.arange(max(self._place_ahead, n))) * self.scenario.timestep
            self._placed = motion.track(times)
            self._placed_kin = np.ascontiguousarray(self._placed[:, kin])
            self._velocity_kin = np.ascontiguousarray(motion.velocities_at(times)[:, kin])
            self._controls = physics.rollout_controls(len(times))
            self._placed_from, row = k, 0
        return row

    def _place(self, physics: NavigationPhysics, row: int) -> None:
        """Put the kinematic movers where their laws have them at row ``row`` of the window."""
        physics.place_obstacles(self._kinematic_slots, self._placed_kin[row],
                                self._velocity_kin[row])

    def _advance(self, physics: NavigationPhysics, n: int) -> None:
        """Take n physics steps, every one checked by the monitor (the physics' stepper).

        The steps are rolled out at once where the tick starts clear of every obstacle
        (no constraint in MuJoCo, no contact open, no outcome); the monitor scans their
        states and stops at the first where MuJoCo could report a contact. From the
        state before it, the rest is taken one step at a time with MuJoCo's contacts.
        The rangefinders are cast once, for the state after the last step (an episode
        that ended within the tick leaves them as they were).
        """
        k0 = round(physics.now() / self._timestep)
        row = self._placement_rows(physics, k0, n + 1)
        placed = self._placed[row:row + n + 1]  # the obstacles at steps k0 .. k0 + n
        scalars = self._scalars
        physics.steps_begin()
        try:
            done = 0
            if (self.roll_out and self._crowd is None and self.outcome is None
                    and not scalars["in_contact"] and not physics.constrained()):
                # The first step's first half is the last settle (nothing found there):
                # its second half here, the other steps rolled out from its state.
                start = physics.get_state(self._start)
                physics.integrate()
                states = self._states[:n]
                physics.roll_out(self._controls[row + 1:row + n], states)
                done = self._check((states, placed[1:], self._untouched[:n],
                                    self._no_depth[:n]), n, self._quiet_above)
                self.log.rolled_steps += done
                # Back to the last state checked (the data holds the last rolled out),
                # to be settled: its positions and contacts as MuJoCo computes them.
                if done < n or self.outcome is not None:
                    physics.set_state(states[done - 1] if done else start)
                self._place(physics, row + done)
                if done == n and self.outcome is None:  # the tick is done: rays too
                    physics.steps_end()
                    physics.settle()
                    return
                physics.settle()
            for j in range(done, n):
                if self.outcome is not None:
                    break
                if self._crowd is not None:
                    self._crowd.push(physics)
                physics.integrate()
                if scalars["in_contact"]:
                    # the solver has just given the contacts their forces: read them now
                    self.log.peak_contact_force = max(self.log.peak_contact_force,
                                                      physics.robot_contact_force())
                self._place(physics, row + j + 1)
                physics.settle()
                if self._crowd is not None:
                    self._crowd.advance_goals(physics)
                self._check(self._snapshot(physics), 1, -math.inf)
        finally:
            physics.steps_end()
        if self.outcome is None:
            physics.cast_rays()

    def _snapshot(self, physics: NavigationPhysics) -> tuple:
        """The sample of the state now (the robot, the obstacles, MuJoCo's contacts).

        Returns:
            The fields of a one-row :class:`~sim.monitor.Snapshots`.
        """
        snap = self._one
        physics.get_state(snap.states[0])
        snap.centres[0] = physics.obstacle_positions()
        touching = physics.robot_obstacle_contacts()
        snap.touching[0] = False
        snap.depth[0] = 0.0
        if touching.size:
            snap.touching[0, touching] = True
            snap.depth[0] = physics.robot_contact_depth()
        return self._one_fields

    def _check(self, samples: tuple, n: int, quiet_above: float) -> int:
        """Run the monitor over n samples, recording them in the log (its lists: events).

        Args:
            samples: the fields of a :class:`~sim.monitor.Snapshots` of n rows.
            n: how many.
            quiet_above: as :func:`sim.monitor.check_samples`'s.

        Returns:
            The samples checked (see :func:`sim.monitor.check_samples`).
        """
        track = self.log.track
        first = track.write_at + track.spilled
        done = monitor.check_fields(self._rule_fields, self._state_fields, samples,
                                    track.storage(n), track.write_at, quiet_above)
        track.commit(done)
        free = self.log.free_track
        if done and free is not None:
            rows = free.storage(done)
            rows[free.write_at:free.write_at + done] = (
                samples[1][:done][:, self.free_obstacles].reshape(done, -1))
            free.commit(done)
        if done and len(self.pedestrians):
            self._note_people(track.read(first, first + done)[:, 1:3],
                              samples[1][:done][:, self.pedestrians])
        scalars = self._scalars
        if scalars["n_events"]:
            drain_events(self._state.events[:scalars["n_events"]], self.log)
            scalars["n_events"] = 0
        if scalars["outcome"] != monitor.RUNNING and self.outcome is None:
            self.outcome, self.reason = outcome_and_reason(self._state, self.stuck_window)
        return done

    def _note_people(self, robot: np.ndarray, people: np.ndarray) -> None:
        """CrowdNav's figures over samples: the closest approach, the discomfort count.

        Args:
            robot: (k, 2) the robot's centres.
            people: (k, P, 2) the pedestrians' centres.
        """
        gaps = (np.linalg.norm(people - robot[:, None, :], axis=2)
                - self._people_offset).min(axis=1)
        log = self.log
        log.people_min_clearance = min(log.people_min_clearance, float(gaps.min()))
        log.discomfort_steps += int((gaps < DISCOMFORT_DISTANCE).sum())

    # ------------------------------------------------------------------ Task API

    def initialize_episode(self, physics: NavigationPhysics) -> None:
        """Put the robot at the start, at rest, and the obstacles at t = 0."""
        physics.data.qpos[:] = 0.0
        physics.data.qvel[:] = 0.0
        physics.data.ctrl[:] = 0.0
        physics.data.time = 0.0
        self.outcome = None
        self.reason = ""
        self.log = EpisodeLog()
        scenario = self.scenario
        given = scenario.prior_obstacles()
        motion = scenario.motion
        self._prior_centers = motion.center0[given].copy()
        self._prior_radii = motion.radii[given].copy()
        self._prior_moving = motion.moving[given].copy()
        realism = scenario.realism
        period = scenario.control_period
        self._sensor_delay = round(realism.sensing_latency / period)
        self._command_delay = round(realism.planner_latency / period)
        self._readings: deque = deque(maxlen=self._sensor_delay + 1)
        self._commands: deque = deque([np.zeros(2)] * self._command_delay,
                                      maxlen=self._command_delay + 1)
        # The world's noise: the sensors' and the pose's streams, which no planner input
        # reproduces (see :func:`noise_generators`).
        self._sensor_rng, self._pose_rng = noise_generators(scenario.world_digest(),
                                                            scenario.seed)
        # The pose estimate's error: Ornstein-Uhlenbeck per axis, sampled each tick,
        # started from its stationary law.
        self._pose_keep = math.exp(-period / realism.pose_noise_time)
        self._pose_kick = realism.pose_noise * math.sqrt(1.0 - self._pose_keep ** 2)
        self._pose_on = realism.pose_noise > 0.0
        self._pose_error = (self._pose_rng.normal(0.0, realism.pose_noise, 2)
                            if self._pose_on else np.zeros(2))
        steps_per_tick = max(1, round(period / scenario.timestep))
        # Obstacle centres are computed this many steps ahead at a time.
        self._place_ahead = PLACE_AHEAD_TICKS * steps_per_tick
        m = len(scenario.obstacles)
        self._placed = np.zeros((0, m, 2))
        self._placed_from = 0
        self._rule = monitor_rule(scenario, physics, self.near_miss,
                                  self.stuck_window)
        # The buffers of the monitor: its state, a tick's rolled-out states, one sample.
        n = steps_per_tick + 1
        self._state = monitor.new_state(m, monitor.event_room(n, m))
        self.log.figures = self._state.scalars
        self.log.approach_low = self._state.approach_low
        self._scalars = self._state.scalars[0]  # a view of the record
        self._rule_fields, self._state_fields = tuple(self._rule), tuple(self._state)
        self._states = np.empty((n, physics.state_size()))
        self._start = np.empty(physics.state_size())
        self._untouched = np.zeros((n, m), dtype=bool)
        self._no_depth = np.zeros(n)
        self._one = monitor.Snapshots(states=np.zeros((1, physics.state_size())),
                                      centres=np.zeros((1, m, 2)),
                                      touching=np.zeros((1, m), dtype=bool),
                                      depth=np.zeros(1))
        self._one_fields = tuple(self._one)
        # MuJoCo can find a contact only within its margin of the surface.
        margin = float(physics.model.geom_margin.max(initial=0.0))
        self._quiet_above = margin + CONTACT_GUARD
        self._timestep = scenario.timestep
        physics.stepper = self._advance
        self._kinematic = np.flatnonzero(motion.kinematic)
        self._kinematic_slots = physics.obstacle_slots(self._kinematic)
        self.free_obstacles = np.flatnonzero(motion.moving & ~motion.closed_form)
        if len(self.free_obstacles):
            self.log.free_track = Track(width=2 * len(self.free_obstacles))
        self.pedestrians = np.flatnonzero(motion.pedestrian)
        self._people_offset = motion.radii[self.pedestrians] + scenario.robot_radius
        self._crowd = CrowdDriver(scenario) if len(self.pedestrians) else None
        row = self._placement_rows(physics, 0, 1)
        self._place(physics, row)
        if self._crowd is not None:
            self._crowd.start(physics, self._placed[row])
        physics.settle()
        self._check(self._snapshot(physics), 1, -math.inf)

    def before_step(self, action: np.ndarray, physics: NavigationPhysics) -> None:
        """Apply the velocity command: non-finite values become 0, the speed is capped.

        With ``[planner] latency`` of k control periods, the command applied now is the
        one given k steps ago (zero before then): a decision acts ``latency`` after the
        observation it was made from.
        """
        v = np.array(action, dtype=float).reshape(2)  # a copy: the caller keeps its array
        if not (math.isfinite(v[0]) and math.isfinite(v[1])):
            v = np.where(np.isfinite(v), v, 0.0)
        speed = _speed(float(v[0]), float(v[1]))
        if speed > self.scenario.max_speed:
            v = v * (self.scenario.max_speed / speed)
        self._commands.append(v)
        physics.set_command(self._commands[0])

    def after_step(self, physics: NavigationPhysics) -> None:
        """Nothing to do: the per-step monitor already updated the episode."""

    def sector_vector(self, physics: NavigationPhysics, rays: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Vs and the nearest range per sector, by the configured sensing.

        Args:
            physics: the physics.
            rays: (12, N) readings to use (default: the rangefinders' now).

        Returns:
            ``(occupied, ranges)``, both (12,).
        """
        if self.sensing == "geometric":
            return sector_vector_geometric(
                physics.robot_position(), physics.obstacle_positions(),
                physics.obstacle_radii, self.scenario.robot_radius,
                self.scenario.sensing_range)
        ranges = nearest_per_sector(physics.ray_ranges() if rays is None else rays,
                                    self.detect_limit)
        return np.isfinite(ranges), ranges

    def _read_sensors(self, physics: NavigationPhysics
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Read this tick's rays, with noise and dropout; return the readings delivered now.

        Every ray draws its noise and its dropout each tick, whatever it reads, so the
        stream of draws (and with it the run) is the same for the same seed.
        """
        realism = self.scenario.realism
        if self.sensing != "geometric" and realism.noise_std == 0.0 and realism.dropout == 0.0:
            rays, ranges = physics.rays_and_nearest(self.detect_limit)
            self._readings.append((rays, ranges, np.isfinite(ranges)))
            return self._readings[0]
        rays = physics.ray_ranges()
        if realism.noise_std > 0.0 or realism.dropout > 0.0:
            noise = self._sensor_rng.normal(0.0, realism.noise_std, rays.shape)
            lost = self._sensor_rng.random(rays.shape) < realism.dropout
            rays = _noisy_rays(rays, noise, lost, self.scenario.max_range)
        occupied, ranges = self.sector_vector(physics, rays)
        self._readings.append((rays, ranges, occupied))
        return self._readings[0]

    def _observed(self, physics: NavigationPhysics) -> tuple:
        """The tick's readings, once: the sensors (drawing their noise), the robot, the prior."""
        rays, ranges, occupied = self._read_sensors(physics)
        prior = (physics.obstacle_positions().copy() if self.scenario.perception == "all"
                 else self._prior_centers)
        return (physics.now(), self._estimated_position(physics), physics.robot_velocity(),
                self.scenario.goal.copy(), rays, ranges, occupied, prior)

    def _estimated_position(self, physics: NavigationPhysics) -> np.ndarray:
        """Where the robot believes it is this tick: the truth plus the pose error.

        The error follows an Ornstein-Uhlenbeck process per axis, standard deviation
        ``pose_noise``, correlation time ``pose_noise_time``, advanced once a tick
        (``e <- a e + pose_noise sqrt(1 - a^2) z``, ``a = exp(-period / time)``).
        Without pose noise, the truth itself.

        Returns:
            (2,) the position the planner is given.
        """
        truth = physics.robot_position()
        if not self._pose_on:
            return truth
        if self.log.estimate_ticks:
            self._pose_error = (self._pose_keep * self._pose_error
                                + self._pose_kick * self._pose_rng.standard_normal(2))
        err = float(np.hypot(self._pose_error[0], self._pose_error[1]))
        log = self.log
        log.estimate_ticks += 1
        log.estimate_error_sum += err
        log.estimate_error_max = max(log.estimate_error_max, err)
        return truth + self._pose_error

    def get_observation(self, physics: NavigationPhysics) -> collections.OrderedDict:
        """The observation dict (see the class docstring); called once per control tick."""
        self._readings_now = self._observed(physics)
        return self.observation_dict()

    def observation_dict(self) -> collections.OrderedDict:
        """The observation dict of the readings last taken (no new reading, no draw).

        Returns:
            What :meth:`get_observation` returned, or would have, for the last tick read
            (by it or by :meth:`robot_observation`).
        """
        now, position, velocity, goal, rays, ranges, occupied, prior = self._readings_now
        obs = collections.OrderedDict()
        obs["time"] = np.array(now)
        obs["position"] = position
        obs["velocity"] = velocity
        obs["goal"] = goal
        obs["ray_ranges"] = rays
        obs["sector_ranges"] = ranges
        obs["sector_occupied"] = occupied
        obs["prior_centers"] = prior
        obs["prior_radii"] = self._prior_radii
        obs["prior_moving"] = self._prior_moving
        if self.scenario.perception == "all":  # last, as in observation_spec
            obs["obstacle_positions"] = prior
        return obs

    def robot_observation(self, physics: NavigationPhysics) -> Observation:
        """:meth:`get_observation` as the robot's :class:`~psomfb.navigator.Observation`.

        The same readings (one draw of the sensors' noise, as for the dict) in the form
        :func:`sim.navigation.robot_observation` makes of the dict, without the dict
        (:meth:`observation_dict` makes it if wanted): the episode loop's own step
        (``NavigationEnvironment.step_robot``).

        Args:
            physics: the physics.

        Returns:
            The observation the navigator takes.
        """
        self._readings_now = readings = self._observed(physics)
        now, position, velocity, goal, rays, ranges, occupied, prior = readings
        return Observation(time=now, position=position, goal=goal,
                           prior_centers=prior.reshape(-1, 2), prior_radii=self._prior_radii,
                           prior_moving=self._prior_moving, sector_occupied=occupied,
                           sector_ranges=ranges, ray_ranges=rays, velocity=velocity)

    def get_reward(self, physics: NavigationPhysics) -> float:
        """1 once the goal is reached, else 0."""
        return 1.0 if self.outcome == "goal" else 0.0

    def get_termination(self, physics: NavigationPhysics) -> float | None:
        """End the episode (discount 0) on goal, collision or stuck."""
        return 0.0 if self.outcome is not None else None

    def action_spec(self, physics: NavigationPhysics) -> specs.BoundedArray:
        """(vx, vy) in m/s, each within +-max_speed (the norm is capped too)."""
        s = self.scenario.max_speed
        return specs.BoundedArray((2,), np.float64, -s, s, name="velocity")

    def observation_spec(self, physics: NavigationPhysics) -> collections.OrderedDict:
        """Array specs of :meth:`get_observation` (reads nothing, draws nothing)."""
        n = int(self.scenario.prior_obstacles().sum())
        obs = collections.OrderedDict(
            time=np.zeros(()), position=np.zeros(2), velocity=np.zeros(2), goal=np.zeros(2),
            ray_ranges=np.zeros((12, self.scenario.rays_per_sector)),
            sector_ranges=np.zeros(12), sector_occupied=np.zeros(12, dtype=bool),
            prior_centers=np.zeros((n, 2)), prior_radii=np.zeros(n),
            prior_moving=np.zeros(n, dtype=bool))
        if self.scenario.perception == "all":
            obs["obstacle_positions"] = np.zeros((len(self.scenario.obstacles), 2))
        return collections.OrderedDict(
            (k, specs.Array(np.shape(v), np.asarray(v).dtype, name=k)) for k, v in obs.items())

    def warnings(self, physics: NavigationPhysics) -> dict[str, int]:
        """MuJoCo's warning counters that are non-zero (``data.warning``)."""
        out = {}
        for i in range(mujoco.mjtWarning.mjNWARNING):
            n = int(physics.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out
