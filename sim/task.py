"""The navigation Task: obstacles move by the motion laws, the episode ends on an outcome.

Besides MuJoCo's contacts, every physics step is checked by the contract's continuous
collision rule: the robot moves on the segment between its samples, each obstacle by
its motion law, and the exact minimum distance over the step (closed form for the
linear relative motion; for a circular obstacle its chord, with the sagitta
``r_c (1 - cos(w dt / 2))`` taken off as the error bound) is compared with the radii
sum. The sensors' noise, dropout and latency and the planner's latency are applied
here too, from seeded generators, so every run repeats bit for bit.
"""

from __future__ import annotations

import collections
import math
from collections import deque
from dataclasses import dataclass, field

import mujoco
import numba
import numpy as np
from dm_control.rl import control
from dm_env import specs

from psomfb.navigator import Observation
from psomfb.oda import sector_vector_geometric
from sim import stepping
from sim.physics import NavigationPhysics, nearest_per_sector
from world.scenario import Scenario

#: MuJoCo's contacts and the geometric rule may disagree only this close to touching (m).
CONTACT_TOLERANCE = 1e-6
#: Progress toward the goal smaller than this over ``stuck_window`` seconds is "stuck".
PROGRESS_EPS = 0.05
#: Control periods of obstacle placement computed at once (the laws are evaluated
#: element by element: the centres do not depend on how the times are batched).
PLACE_AHEAD_TICKS = 50
#: The compiled steps (``sim.stepping``) hand a step to the Python monitor when the robot
#: comes this close to contact distance (MuJoCo's margin); near misses farther out they
#: note themselves (m).
CONTACT_GUARD = 0.01
_NONE = np.zeros(0, dtype=int)
_NO_CONTACT = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
#: ``NavigationTask._prev`` when the last record's robot and obstacles are the compiled
#: steps' (in their state arrays), not yet read back.
_IN_STATE = object()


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


class Samples:
    """A growing float array of samples, one row a physics step.

    Appended to one row at a time (the Python monitor), or written a block of rows in
    place (the compiled steps: :meth:`tail`, then :meth:`commit`), and read as NumPy:
    ``len``, an index or a slice (a view of the rows so far), ``np.asarray``. A row
    counts once it is written whole, so a signal inside an append leaves the samples as
    they were. Rows already written never change.
    """

    def __init__(self, width: int | None = None, capacity: int = 512) -> None:
        """Empty samples.

        Args:
            width: values a row (None: one value, a 1D array).
            capacity: rows before the first growth (it doubles as needed).
        """
        self._shape = () if width is None else (width,)
        self._data = np.empty((capacity, *self._shape))
        self._n = 0

    def _reserve(self, extra: int) -> None:
        need = self._n + extra
        if need > len(self._data):
            grown = np.empty((max(need, 2 * len(self._data)), *self._shape))
            grown[:self._n] = self._data[:self._n]
            self._data = grown

    def append(self, row: float | np.ndarray) -> None:
        """Add one row."""
        self._reserve(1)
        self._data[self._n] = row
        self._n += 1

    def tail(self, k: int) -> np.ndarray:
        """Room for the next k rows, to be written in place and then :meth:`commit`-ted.

        Args:
            k: rows wanted.

        Returns:
            A writable (k, ...) view just past the last row.
        """
        self._reserve(k)
        return self._data[self._n:self._n + k]

    def commit(self, k: int) -> None:
        """Count the first k rows of the last :meth:`tail` as samples."""
        self._n += k

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, index: int | slice) -> np.ndarray:
        return self._data[:self._n][index]

    def __array__(self, dtype: np.dtype | None = None, copy: bool | None = None) -> np.ndarray:
        rows = self._data[:self._n]
        if dtype is not None and dtype != rows.dtype:
            return rows.astype(dtype)
        return rows.copy() if copy else rows


@dataclass
class EpisodeLog:
    """What the task saw at every physics step.

    Attributes:
        times: simulated time of each sample (s).
        positions: robot centre at each sample.
        clearances: smallest robot-obstacle surface distance at each sample (m).
        min_clearance: smallest robot-obstacle surface distance so far (m).
        contact_onsets: ``(time, obstacle index)`` each time MuJoCo reported a new
            robot-obstacle contact.
        near_misses: ``(time, obstacle index, clearance)`` each time the clearance to an
            obstacle fell below the near-miss distance (once per approach).
        mismatches: ``(time, mujoco_contact, geometric_collision)`` of every step where
            MuJoCo's contacts and the contract's continuous rule disagreed by more than
            ``CONTACT_TOLERANCE``: a MuJoCo contact while the robot is clear of every
            obstacle, or a dip below the radii sum between two steps that MuJoCo missed.
        physics_steps: number of physics steps taken.
        warnings: MuJoCo warning counts by name, at the end.
        swept_min_clearance: the continuous minimum of the collision rule (m).
        swept_onsets: ``(time, obstacle index)`` of collisions the continuous rule found
            between two steps, where MuJoCo's contacts saw none (tunnelling).
        contact_time: seconds with a MuJoCo robot-obstacle contact.
        max_penetration: deepest MuJoCo contact penetration (m).
        compiled_steps: steps recorded by the compiled stepping (``sim.stepping``); the
            others by the Python monitor. The same records either way.
        peak_contact_force: largest normal force MuJoCo's solver applied at a contact
            (N; read after the integration that applied it).
    """

    times: Samples = field(default_factory=Samples)
    positions: Samples = field(default_factory=lambda: Samples(2))
    clearances: Samples = field(default_factory=Samples)
    min_clearance: float = float("inf")
    contact_onsets: list[tuple[float, int]] = field(default_factory=list)
    near_misses: list[tuple[float, int, float]] = field(default_factory=list)
    mismatches: list[tuple[float, bool, bool]] = field(default_factory=list)
    physics_steps: int = 0
    warnings: dict[str, int] = field(default_factory=dict)
    swept_min_clearance: float = float("inf")
    swept_onsets: list[tuple[float, int]] = field(default_factory=list)
    contact_time: float = 0.0
    max_penetration: float = 0.0
    peak_contact_force: float = 0.0
    compiled_steps: int = 0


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
                 near_miss: float = 0.05, stuck_window: float = 20.0) -> None:
        """Create the task.

        Args:
            scenario: the world.
            sensing: ``"rangefinder"`` or ``"geometric"`` (default: the scenario's).
            near_miss: clearance (m) under which an approach is logged as a near miss.
            stuck_window: seconds without progress toward the goal before ``stuck``.
        """
        self.scenario = scenario
        self.sensing = sensing or scenario.sensing_mode
        self.near_miss = near_miss
        self.stuck_window = stuck_window
        self.detect_limit = scenario.robot_radius + scenario.sensing_range
        self.outcome: str | None = None
        self.reason = ""
        self.first_collision_time: float | None = None
        self.log = EpisodeLog()
        self._readings_now: tuple | None = None  # the last tick's readings (_observed)

    # ------------------------------------------------------------------ hooks

    def _after_integration(self, physics: NavigationPhysics, t: float) -> None:
        # The solver has just given the last step's contacts their forces (mj_step2):
        # the only moment they can be read. An episode ending on contact ends before.
        if self._touching.size:
            self.log.peak_contact_force = max(self.log.peak_contact_force,
                                              physics.robot_contact_force())
        self._place_obstacles(physics, t)

    def _place_obstacles(self, physics: NavigationPhysics, t: float) -> None:
        # The motion laws at the step's nominal time k * timestep (MuJoCo's clock adds
        # the step up and drifts in the last bits), computed PLACE_AHEAD_TICKS control
        # periods of steps at a time with the arithmetic of one at a time
        # (``MotionLaws.track``): memory follows the window, not the time limit. A still
        # world is placed once.
        if not self._any_moving and len(self._placed):
            return
        row = self._placement_rows(round(t / self.scenario.timestep), 1)
        physics.set_obstacle_positions(self._placed[row])

    def _placement_rows(self, k: int, n: int) -> int:
        """The row of ``self._placed`` for step k, with rows for steps k .. k + n - 1."""
        row = k - self._placed_from
        if row < 0 or row + n > len(self._placed):
            steps = k + np.arange(max(self._place_ahead, n))
            self._placed = self.scenario.motion.track(steps * self.scenario.timestep)
            self._placed_from, row = k, 0
        return row

    def _swept(self, p0: np.ndarray, p1: np.ndarray, c0: np.ndarray, c1: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        """Continuous clearance over one step.

        Returns:
            (M,) the minimum surface distance over the step, and (M,) the fraction of
            the step at which the distance first falls to the radii sum (where it does;
            elsewhere the fraction of the minimum).
        """
        rel = c0 - p0
        drift = (c1 - c0) - (p1 - p0)
        dd = np.einsum("ij,ij->i", drift, drift)
        rd = np.einsum("ij,ij->i", rel, drift)
        safe = np.where(dd > 0.0, dd, 1.0)
        s = np.where(dd > 0.0, np.clip(-rd / safe, 0.0, 1.0), 0.0)
        closest = rel + s[:, None] * drift
        dist = np.sqrt(np.einsum("ij,ij->i", closest, closest))
        reach = self._swept_reach
        # |rel + s drift| = reach: the smaller root, the moment of entry
        disc = rd ** 2 - dd * (np.einsum("ij,ij->i", rel, rel) - reach ** 2)
        entry = np.where(dd > 0.0, (-rd - np.sqrt(np.maximum(disc, 0.0))) / safe, 0.0)
        frac = np.where(dist < reach, np.clip(entry, 0.0, s), s)
        return dist - reach, frac

    def _monitor(self, physics: NavigationPhysics) -> None:
        log = self.log
        self._synced = False
        if self._prev is _IN_STATE:  # the last record is the compiled steps'
            state = self._fast_state
            self._prev = (self._prev_p.copy(), self._prev_c.copy(),
                          float(state[stepping.T_PREV]), float(state[stepping.LOW_PREV]))
        t = physics.now()
        p = physics.robot_position()
        log.times.append(t)
        log.positions.append(p)
        log.physics_steps += 1
        clear, lowest = physics.clearances_and_lowest()
        if len(clear) == 0:
            log.clearances.append(float("inf"))
            self._check_goal(physics, p, t)
            return
        centres = physics.obstacle_positions()
        swept, frac = clear, self._no_frac
        if self._prev is not None:
            # Over a step the distance can dip below both ends' by at most half the
            # relative displacement L: (d0 + d1 - L) / 2 bounds it from below. Only a
            # step whose bound could be a collision, or a new minimum, needs the
            # closed form.
            p0, c0, _, low0 = self._prev
            reach = math.hypot(p[0] - p0[0], p[1] - p0[1]) + self._obstacle_step
            if 0.5 * (low0 + lowest - reach) < min(log.swept_min_clearance, CONTACT_TOLERANCE):
                swept, frac = self._swept(p0, p, c0, centres)
                swept = np.minimum(swept, clear)
        t_prev = self._prev[2] if self._prev is not None else t
        self._prev = (p, centres, t, lowest)
        log.clearances.append(lowest)
        if lowest < log.min_clearance:
            log.min_clearance = lowest
        lowest_swept = lowest if swept is clear else float(swept.min())
        if lowest_swept < log.swept_min_clearance:
            log.swept_min_clearance = lowest_swept
        touching = physics.robot_obstacle_contacts()
        mujoco_contact = touching.size > 0
        if mujoco_contact:
            log.contact_time += t - t_prev
            log.max_penetration = max(log.max_penetration, physics.robot_contact_depth())
        # Tunnelling: the continuous rule dips below the radii sum between two steps at
        # neither of which MuJoCo reports the contact.
        tunnel = _NONE
        if lowest_swept < -CONTACT_TOLERANCE:
            dipped = np.flatnonzero(swept < -CONTACT_TOLERANCE)
            tunnel = np.setdiff1d(dipped, np.union1d(touching, self._touching))
            for i in tunnel:
                when = t_prev + float(frac[i]) * (t - t_prev)
                log.swept_onsets.append((when, int(i)))
                log.contact_onsets.append((when, int(i)))
                log.mismatches.append((when, False, True))
        if mujoco_contact and lowest > CONTACT_TOLERANCE:
            log.mismatches.append((t, True, False))
        if lowest < self.near_miss or self._any_close:
            close = clear < self.near_miss
            for i in np.flatnonzero(close & ~self._was_close):
                if clear[i] >= 0.0:
                    log.near_misses.append((t, int(i), float(clear[i])))
            self._was_close = close
            self._any_close = bool(np.count_nonzero(close))
        if mujoco_contact or self._touching.size:
            for i in np.setdiff1d(touching, self._touching):
                log.contact_onsets.append((t, int(i)))
            self._touching = touching
        hit = int(touching[0]) if mujoco_contact else (int(tunnel[0]) if len(tunnel) else -1)
        if hit >= 0 and self.outcome is None and self._end_on_contact:
            self.outcome = "collision"
            when = t if mujoco_contact else log.swept_onsets[-len(tunnel)][0]
            self.first_collision_time = when
            how = "touched" if mujoco_contact else "passed through (between two steps)"
            self.reason = f"robot {how} obstacles[{hit}] at t = {when:.3f} s"
            physics.halt = True
            return
        if hit >= 0 and self.first_collision_time is None:
            self.first_collision_time = log.contact_onsets[0][0]
        self._check_goal(physics, p, t)

    def _check_goal(self, physics: NavigationPhysics, p: np.ndarray, t: float) -> None:
        dist = math.hypot(self._goal[0] - p[0], self._goal[1] - p[1])
        if dist <= self.scenario.goal_tolerance and self.outcome is None:
            self.outcome = "goal"
            physics.halt = True
            return
        if dist < self._best_dist - PROGRESS_EPS:
            self._best_dist = dist
            self._best_time = t
        elif t - self._best_time > self.stuck_window and self.outcome is None:
            self.outcome = "stuck"
            self.reason = (f"no progress toward the goal for {self.stuck_window:g} s "
                           f"(closest {self._best_dist:.2f} m)")
            physics.halt = True

    def _batch(self, physics: NavigationPhysics, n: int) -> tuple[int, bool]:
        """Take up to n steps in one compiled call (``sim.stepping.advance``).

        Only while nothing is near: no obstacle within the contact threshold, no contact
        open, no outcome. The placement of the obstacles is the one
        :meth:`_place_obstacles` computes (same rows), the records (near misses
        included) those of :meth:`_monitor`.

        Returns:
            ``(steps taken, the last one left to the monitor)``; ``(0, False)`` to let
            the physics take the next step the plain way.
        """
        if self._fast is None or self.outcome is not None or self._touching.size:
            return 0, False
        log = self.log
        timestep = self.scenario.timestep
        t = physics.now()
        placed, row = self._no_rows, 0
        if self._any_moving:
            row = self._placement_rows(round(t / timestep) + 1, n)
            placed = self._placed
        state = self._fast_state
        if not self._synced:  # the monitor (or a reset) moved on since the last batch
            if self._prev is not None:
                p0, c0, t0, low0 = self._prev
                self._prev_p[:] = p0
                self._prev_c[:] = c0
                state[stepping.T_PREV], state[stepping.LOW_PREV] = t0, low0
                state[stepping.HAS_PREV] = 1.0
            else:
                state[stepping.HAS_PREV] = 0.0
            state[stepping.MIN_CLEAR] = log.min_clearance
            state[stepping.SWEPT_MIN] = log.swept_min_clearance
            state[stepping.BEST_DIST] = self._best_dist
            state[stepping.BEST_TIME] = self._best_time
            state[stepping.ANY_CLOSE] = 1.0 if self._any_close else 0.0
            self._synced = True
        room = n * len(self._clear_offset)
        if len(self._near_index) < room:
            self._near_times, self._near_clear = np.empty(room), np.empty(room)
            self._near_index = np.empty(room, dtype=np.int64)
        # the compiled steps write their records straight into the log's arrays
        times, positions, clears = log.times.tail(n), log.positions.tail(n), \
            log.clearances.tail(n)
        model, data = physics.stepping_addresses()
        step1, step2 = self._fast
        taken, pending, now, near = stepping.advance(
            step1, step2, model, data, n, t, timestep, placed, row, self._fast_xy,
            physics.robot_xpos_view(), self._clear_offset, self._swept_reach,
            self._obstacle_step, self._fast_threshold, CONTACT_TOLERANCE,
            self._goal[0], self._goal[1],
            self.scenario.goal_tolerance, PROGRESS_EPS, self.stuck_window, self._prev_p,
            self._prev_c, state, times, positions, clears, self.near_miss, self._was_close,
            self._near_times, self._near_index, self._near_clear,
            *physics.stepping_robot(), _NO_CONTACT)
        if now != physics.now():
            physics.check_warnings()  # MuJoCo reset the state it warned of
            raise RuntimeError(f"compiled steps' clock {now!r} is not MuJoCo's "
                               f"{physics.now()!r}")
        recorded = taken - int(pending)
        if recorded:
            log.times.commit(recorded)
            log.positions.commit(recorded)
            log.clearances.commit(recorded)
            log.physics_steps += recorded
            log.compiled_steps += recorded
            log.min_clearance = float(state[stepping.MIN_CLEAR])
            log.swept_min_clearance = float(state[stepping.SWEPT_MIN])
            self._best_dist = float(state[stepping.BEST_DIST])
            self._best_time = float(state[stepping.BEST_TIME])
            self._any_close = state[stepping.ANY_CLOSE] > 0.0
            if near:
                log.near_misses.extend(zip(self._near_times[:near].tolist(),
                                           self._near_index[:near].tolist(),
                                           self._near_clear[:near].tolist(), strict=True))
            if state[stepping.HAS_PREV] > 0.0:
                self._prev = _IN_STATE  # the monitor reads it back if it needs it
        return taken, pending

    # ------------------------------------------------------------------ Task API

    def initialize_episode(self, physics: NavigationPhysics) -> None:
        """Put the robot at the start, at rest, and the obstacles at t = 0."""
        physics.data.qpos[:] = 0.0
        physics.data.qvel[:] = 0.0
        physics.data.ctrl[:] = 0.0
        physics.data.time = 0.0
        physics.halt = False
        self.outcome = None
        self.reason = ""
        self.first_collision_time = None
        self.log = EpisodeLog()
        self._touching = np.zeros(0, dtype=int)
        self._was_close = np.zeros(len(self.scenario.obstacles), dtype=bool)
        self._any_close = False
        self._best_dist = float("inf")
        self._goal = (float(self.scenario.goal[0]), float(self.scenario.goal[1]))
        given = self.scenario.prior_obstacles()
        motion = self.scenario.motion
        self._prior_centers = motion.center0[given].copy()
        self._prior_radii = motion.radii[given].copy()
        self._prior_moving = motion.moving[given].copy()
        self._best_time = 0.0
        motion_law = self.scenario.motion
        # The continuous rule's reach: the radii sum plus the error bound of a circular
        # obstacle's chord over one step, its sagitta.
        half_turn = np.abs(motion_law.omega) * self.scenario.timestep / 2.0
        sagitta = np.where(motion_law.circular,
                           motion_law.orbit_radius * (1.0 - np.cos(half_turn)), 0.0)
        self._swept_reach = (motion_law.radii + self.scenario.robot_radius) + sagitta
        self._prev = None
        self._synced = False  # the compiled steps' state is to be written afresh
        self._no_frac = np.zeros(len(self.scenario.obstacles))
        # The farthest any obstacle moves in one step (its speed, a chord at most).
        speeds = np.array([o.speed for o in self.scenario.obstacles], dtype=float)
        self._obstacle_step = float(speeds.max(initial=0.0)) * self.scenario.timestep
        realism = self.scenario.realism
        self._end_on_contact = realism.on_contact == "end"
        period = self.scenario.control_period
        self._sensor_delay = round(realism.sensing_latency / period)
        self._command_delay = round(realism.planner_latency / period)
        self._readings: deque = deque(maxlen=self._sensor_delay + 1)
        self._commands: deque = deque([np.zeros(2)] * self._command_delay,
                                      maxlen=self._command_delay + 1)
        # The sensors' own random stream, independent of the planner's (same seed).
        self._sensor_rng = np.random.default_rng(
            np.random.SeedSequence(self.scenario.seed).spawn(1)[0])
        self._steps_per_tick = max(1, round(period / self.scenario.timestep))
        # Obstacle centres are computed this many steps ahead at a time.
        self._place_ahead = PLACE_AHEAD_TICKS * self._steps_per_tick
        self._placed = np.zeros((0, len(self.scenario.obstacles), 2))
        self._placed_from = 0
        self._any_moving = bool(motion.moving.any())
        physics.substep_before = self._after_integration
        physics.substep_after = self._monitor
        # The compiled steps need MuJoCo's entry points and the obstacles as one block.
        self._fast_xy = physics.obstacle_xy_view()
        self._fast = stepping.ENTRY_POINTS if self._fast_xy is not None else None
        physics.substep_batch = self._batch
        margin = float(physics.model.geom_margin.max(initial=0.0))
        self._fast_threshold = margin + CONTACT_GUARD
        self._near_times = self._near_clear = np.zeros(0)
        self._near_index = np.zeros(0, dtype=np.int64)
        self._fast_state = np.zeros(stepping.STATE_SIZE)
        self._prev_p = np.zeros(2)
        self._prev_c = np.zeros((len(self.scenario.obstacles), 2))
        self._clear_offset = physics.clearance_offsets()
        self._no_rows = np.zeros((0, len(self.scenario.obstacles), 2))
        physics.settle()
        self._monitor(physics)

    def before_step(self, action: np.ndarray, physics: NavigationPhysics) -> None:
        """Apply the velocity command: non-finite values become 0, the speed is capped.

        With ``[planner] latency`` of k control periods, the command applied now is the
        one given k steps ago (zero before then): a decision acts ``latency`` after the
        observation it was made from.
        """
        physics.halt = False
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
        return (physics.now(), physics.robot_position(), physics.robot_velocity(),
                self.scenario.goal.copy(), rays, ranges, occupied, prior)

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
