"""Obstacles and their motion laws (paper eq. 7-10), and the collision rule's distances.

The laws are normative: t is simulated time since the episode began.

- static: ``p(t) = center``
- linear (eq. 7-8): ``p(t) = center + speed t (cos h, sin h)``, ``h = heading_deg``
- circular (eq. 9-10): ``r_c = |center - orbit_center|``, ``a0 = atan2(center - orbit_center)``,
  ``w = speed / r_c`` (negated when clockwise),
  ``p(t) = orbit_center + r_c (cos(a0 + w t), sin(a0 + w t))``
- waypoints: the polyline ``P0 = center, P1 .. Pn = waypoints`` travelled at ``speed`` by
  arc length ``s = speed t``. ``loop``: the closed polyline ``P0 .. Pn, P0``, repeated
  (``s mod`` its length); ``pingpong``: ``P0 .. Pn`` and back to ``P0``, repeated;
  ``once``: ``P0 .. Pn``, then still at ``Pn``. The velocity is ``speed`` times the unit
  direction of the current segment (0 once arrived, 0 on a path of length 0); at a corner
  the next segment's. Zero-length segments are passed over.
- bounce: the free linear motion ``u(t) = center + speed t (cos h, sin h)`` folded into the
  box ``[xmin + r, xmax - r] x [ymin + r, ymax - r]`` (``[arena] bounds`` shrunk by the
  obstacle's radius: specular reflection where the circle touches a wall). Per axis, with
  ``lo``, ``hi`` and ``L = hi - lo``: ``w = (u - lo) mod 2L``,
  ``p = lo + (w if w <= L else 2L - w)``; the velocity's component is ``+-`` that of ``u``,
  ``+`` where ``w < L``, ``-`` otherwise.
- random-walk: on the physics steps ``t_k = k dt`` (``dt = [sim] timestep``): heading
  ``theta_0 = heading_deg``, ``theta_{k+1} = theta_k + radians(turn_std_deg) sqrt(dt) z_k``;
  unfolded ``u_0 = center``, ``u_{k+1} = u_k + speed dt (cos theta_k, sin theta_k)``;
  ``p = fold(u)`` as for bounce, ``u`` interpolated linearly between ``u_k`` and
  ``u_{k+1}`` at a time between steps; the velocity on ``[t_k, t_{k+1})`` is
  ``speed (cos theta_k, sin theta_k)`` with the fold's signs. ``z_k`` are standard
  normals, drawn in order from
  ``np.random.default_rng(np.random.SeedSequence(world_seed, spawn_key=(0x57A1C, i)))``
  for the obstacle of index ``i`` in the file: same ``[sim] world_seed``, same walk.
- pedestrian: no law of t. Its motion comes from the physics (the social-force model,
  :mod:`world.social_force`, integrated by the simulator); here it stands at ``center``
  with velocity 0, and the simulator supplies its real positions.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

MOTIONS = ("static", "linear", "circular", "waypoints", "bounce", "random-walk", "pedestrian")
WAYPOINT_MODES = ("loop", "pingpong", "once")
#: ``spawn_key`` prefix of the random walks' streams (one stream per obstacle index).
WALK_STREAM = 0x57A1C
#: Physics steps of a random walk generated at a time (the walk is lazy).
WALK_CHUNK = 4096
#: Chunks of a random walk kept whole (older ones are regenerated when asked again).
WALK_CACHE = 4


@dataclass(frozen=True)
class Obstacle:
    """A cylinder standing on the floor.

    Attributes:
        center: position at t = 0.
        radius: physical radius r_Obs.
        motion: one of :data:`MOTIONS`.
        speed: m/s along the path (a pedestrian's preferred speed).
        heading_deg: direction of a linear, bouncing or walking obstacle at t = 0.
        orbit_center: centre of a circular obstacle's orbit.
        clockwise: orbit direction.
        waypoints: the points a ``waypoints`` obstacle visits after ``center``.
        mode: ``loop``, ``pingpong`` or ``once`` (``waypoints``).
        turn_std_deg: standard deviation of a random walk's heading, degrees per
            sqrt(second).
        goals: a pedestrian's goals, visited in turn (cycled).
        mass: a pedestrian's mass (kg).
    """

    center: tuple[float, float]
    radius: float
    motion: str = "static"
    speed: float = 0.0
    heading_deg: float = 0.0
    orbit_center: tuple[float, float] | None = None
    clockwise: bool = False
    waypoints: tuple[tuple[float, float], ...] = ()
    mode: str = "loop"
    turn_std_deg: float = 0.0
    goals: tuple[tuple[float, float], ...] = ()
    mass: float = 70.0


def fold(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fold free positions into a box by specular reflection (the bounce law).

    Per axis, ``L = hi - lo``, ``w = (u - lo) mod 2L``, ``p = lo + (w if w <= L else
    2L - w)``; the sign is +1 where ``w < L`` and -1 otherwise.

    Args:
        u: (..., 2) unfolded positions.
        lo: (..., 2) lower corner of the box the centre stays in (broadcast against u).
        hi: (..., 2) upper corner, ``hi > lo``.

    Returns:
        ``(p, sign)``: (..., 2) folded positions and the (..., 2) signs by which a
        velocity of ``u`` becomes that of ``p``.
    """
    span = hi - lo
    w = np.mod(u - lo, 2.0 * span)
    p = lo + np.where(w <= span, w, 2.0 * span - w)
    return p, np.where(w < span, 1.0, -1.0)


class _Polylines:
    """The waypoints law, vectorised over the obstacles that patrol a polyline."""

    def __init__(self, obstacles: list[Obstacle]) -> None:
        paths = []
        for o in obstacles:
            pts = [tuple(o.center), *(tuple(p) for p in o.waypoints)]
            if o.mode == "loop":
                pts = [*pts, pts[0]]
            elif o.mode == "pingpong":
                pts = [*pts, *pts[-2::-1]]
            paths.append(np.array(pts, dtype=float).reshape(-1, 2))
        k = max(len(p) for p in paths)
        verts = np.stack([np.vstack([p, np.repeat(p[-1:], k - len(p), axis=0)]) for p in paths])
        seg = np.diff(verts, axis=1)  # (W, K - 1, 2); the padding has length 0
        length = np.hypot(seg[..., 0], seg[..., 1])
        self.verts = verts
        self.dirs = np.divide(seg, length[..., None], out=np.zeros_like(seg),
                              where=length[..., None] > 0)
        self.cum = np.concatenate([np.zeros((len(paths), 1)), np.cumsum(length, axis=1)],
                                  axis=1)
        self.total = self.cum[:, -1]
        self.last_seg = np.array([len(p) - 2 for p in paths])
        self.once = np.array([o.mode == "once" for o in obstacles])
        self.speed = np.array([o.speed for o in obstacles], dtype=float)
        self.end = np.array([p[-1] for p in paths])

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, W, 2) positions and velocities at the times (T,)."""
        s = self.speed[None] * times[:, None]
        cyclic = np.mod(s, np.where(self.total > 0, self.total, 1.0))
        s = np.where(self.once, np.minimum(s, self.total), np.where(self.total > 0, cyclic, 0.0))
        j = np.minimum((self.cum[None, :, 1:] <= s[..., None]).sum(axis=-1), self.last_seg)
        w = np.broadcast_to(np.arange(len(self.speed)), j.shape)
        d = self.dirs[w, j]
        pos = self.verts[w, j] + (s - self.cum[w, j])[..., None] * d
        arrived = (self.once & (s >= self.total))[..., None]
        pos = np.where(arrived, self.end[None], pos)
        vel = np.where(arrived, 0.0, self.speed[None, :, None] * d)
        return pos, vel


class _Walks:
    """The random-walk law, generated lazily in chunks of physics steps.

    Chunk c holds steps ``c C .. c C + C - 1`` (``C = WALK_CHUNK``). Each chunk's start is
    kept (the generators' states and the carried ``theta``, ``u``: a few hundred bytes a
    walker), the steps of the last :data:`WALK_CACHE` chunks used are kept whole, and an
    older chunk asked again is regenerated from its start with the same arithmetic: the
    same bits, whatever the order or batching of the times asked, in memory that does not
    grow with the episode.
    """

    def __init__(self, obstacles: list[Obstacle], index: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, world_seed: int, timestep: float) -> None:
        self.dt = timestep
        self.lo, self.hi = lo, hi
        self.speed = np.array([o.speed for o in obstacles], dtype=float)
        self.step_len = self.speed * timestep
        self.turn = np.radians([o.turn_std_deg for o in obstacles]) * np.sqrt(timestep)
        rngs = [np.random.default_rng(np.random.SeedSequence(
            world_seed, spawn_key=(WALK_STREAM, int(i)))) for i in index]
        theta0 = np.radians([o.heading_deg for o in obstacles]).astype(float)
        u0 = np.array([o.center for o in obstacles], dtype=float).reshape(-1, 2)
        #: chunk c's start: (bit generators' states, theta_{cC}, u_{cC})
        self.starts = [([g.bit_generator.state for g in rngs], theta0, u0)]
        self.cache: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def _generate(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """Chunk c's (W, C + 1) headings and (W, C + 1, 2) free positions, from its start."""
        states, theta_c, u_c = self.starts[c]
        z = np.empty((len(states), WALK_CHUNK))
        after = []
        for row, state in enumerate(states):
            bits = np.random.PCG64()
            bits.state = state
            np.random.Generator(bits).standard_normal(out=z[row])
            after.append(bits.state)
        # theta_{k+1} = theta_k + turn z_k and u_{k+1} = u_k + step_k: sequential sums
        # that carry the chunk's start in front, the arithmetic of one sum from t = 0
        theta = np.cumsum(np.concatenate([theta_c[:, None], self.turn[:, None] * z], axis=1),
                          axis=1)
        step = self.step_len[:, None, None] * np.stack(
            (np.cos(theta[:, :-1]), np.sin(theta[:, :-1])), axis=-1)
        u = np.cumsum(np.concatenate([u_c[:, None], step], axis=1), axis=1)
        if len(self.starts) == c + 1:
            self.starts.append((after, theta[:, -1].copy(), u[:, -1].copy()))  # not views
        return theta, u

    def _chunk(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """Chunk c, from the cache or generated (every chunk before it started first)."""
        if c in self.cache:
            self.cache.move_to_end(c)
            return self.cache[c]
        while len(self.starts) <= c:  # the starts up to c, generating in order
            self._chunk(len(self.starts) - 1)
        self.cache[c] = self._generate(c)
        while len(self.cache) > WALK_CACHE:
            self.cache.popitem(last=False)
        return self.cache[c]

    def at(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(T, W, 2) positions and velocities at the times (T,)."""
        r = np.maximum(times, 0.0) / self.dt
        k = np.floor(r + 1e-9).astype(np.int64)  # t = k dt computed in floats is step k
        frac = np.clip(r - k, 0.0, 1.0)[:, None, None]
        n = len(self.speed)
        theta, u0, u1 = np.empty((len(k), n)), np.empty((len(k), n, 2)), np.empty((len(k), n, 2))
        chunk, offset = np.divmod(k, WALK_CHUNK)  # u_{k+1} is column offset + 1 of the chunk
        for c in np.unique(chunk):
            rows = chunk == c
            th, uu = self._chunk(int(c))
            theta[rows] = th[:, offset[rows]].T
            u0[rows] = uu[:, offset[rows]].transpose(1, 0, 2)
            u1[rows] = uu[:, offset[rows] + 1].transpose(1, 0, 2)
        u = u0 + frac * (u1 - u0)
        p, sign = fold(u, self.lo, self.hi)
        heading = np.stack((np.cos(theta), np.sin(theta)), axis=-1)
        return p, sign * self.speed[None, :, None] * heading


class ObstacleMotion:
    """The contract's motion laws (paper eq. 7-10 and section 9), vectorised over obstacles.

    Attributes:
        radii, center0: (M,) radii and (M, 2) centres at t = 0.
        linear, circular, pedestrian: (M,) bool, the law of each obstacle.
        moving: (M,) bool, a law other than static with speed > 0 (pedestrians too).
        kinematic: (M,) bool, moving and not a pedestrian: its path is the law whatever it
            touches (infinite mass).
        closed_form: (M,) bool, False for random-walk and pedestrian (the laws that are not
            a closed form of t).
    """

    def __init__(self, obstacles: tuple[Obstacle, ...], bounds: np.ndarray | None = None,
                 world_seed: int = 0, timestep: float = 0.005) -> None:
        """Precompute per-obstacle arrays.

        Args:
            obstacles: the scenario's obstacles.
            bounds: ``[xmin, ymin, xmax, ymax]``, the walls bouncing and walking obstacles
                reflect off (required when there are any).
            world_seed: seed of the random walks.
            timestep: the physics step (s) on which the random walks turn.

        Raises:
            ValueError: bouncing or walking obstacles without bounds.
        """
        n = len(obstacles)
        self.radii = np.array([o.radius for o in obstacles], dtype=float).reshape(n)
        self.center0 = np.array([o.center for o in obstacles], dtype=float).reshape(n, 2)
        kind = np.array([MOTIONS.index(o.motion) for o in obstacles], dtype=int).reshape(n)
        self.linear = kind == 1
        self.circular = kind == 2
        self.waypoints = kind == 3
        self.bounce = kind == 4
        self.random_walk = kind == 5
        self.pedestrian = kind == 6
        self.moving = np.array([o.motion != "static" and o.speed > 0 for o in obstacles],
                               dtype=bool).reshape(n)
        self.kinematic = self.moving & ~self.pedestrian
        self.closed_form = ~(self.random_walk | self.pedestrian)
        speed = np.array([o.speed for o in obstacles], dtype=float).reshape(n)
        self.speed = speed
        heading = np.radians([o.heading_deg for o in obstacles]).reshape(n)
        self.lin_vel = speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        orbit = np.array([o.orbit_center if o.orbit_center is not None else o.center
                          for o in obstacles], dtype=float).reshape(n, 2)
        self.orbit_center = orbit
        rel = self.center0 - orbit
        self.orbit_radius = np.hypot(rel[:, 0], rel[:, 1])
        self.phase0 = np.arctan2(rel[:, 1], rel[:, 0])
        sign = np.array([-1.0 if o.clockwise else 1.0 for o in obstacles]).reshape(n)
        safe_r = np.where(self.orbit_radius > 0, self.orbit_radius, 1.0)
        self.omega = np.where(self.circular, sign * speed / safe_r, 0.0)
        self.bounce_vel = np.where(self.bounce[:, None], self.lin_vel, 0.0)
        self.lin_vel[~self.linear] = 0.0
        self.any_circular = bool(self.circular.any())
        self.bounds = None if bounds is None else np.asarray(bounds, dtype=float).reshape(4)
        folded = self.bounce | self.random_walk
        if folded.any() and self.bounds is None:
            raise ValueError("bounce and random-walk obstacles need bounds")
        if folded.any():
            self.fold_lo = self.bounds[None, :2] + self.radii[:, None]
            self.fold_hi = self.bounds[None, 2:] - self.radii[:, None]
        self._laws: list[tuple[np.ndarray, object]] = []  # (indices, law with .at(times))
        self._bounce_index = np.flatnonzero(self.bounce)
        self._new = bool((self.waypoints | folded).any())
        if self.waypoints.any():
            idx = np.flatnonzero(self.waypoints)
            self._laws.append((idx, _Polylines([obstacles[i] for i in idx])))
        if self.random_walk.any():
            idx = np.flatnonzero(self.random_walk)
            self._laws.append((idx, _Walks([obstacles[i] for i in idx], idx,
                                           self.fold_lo[idx], self.fold_hi[idx],
                                           world_seed, timestep)))

    def _section9(self, times: np.ndarray, pos: np.ndarray, vel: np.ndarray | None) -> None:
        """Overwrite, in (T, M, 2) ``pos`` (and ``vel``), the rows of the section-9 laws."""
        b = self._bounce_index
        if len(b):
            u = self.center0[None, b] + self.bounce_vel[None, b] * times[:, None, None]
            p, sign = fold(u, self.fold_lo[b], self.fold_hi[b])
            pos[:, b] = p
            if vel is not None:
                vel[:, b] = sign * self.bounce_vel[None, b]
        for idx, law in self._laws:
            p, v = law.at(times)  # type: ignore[attr-defined]
            pos[:, idx] = p
            if vel is not None:
                vel[:, idx] = v

    def positions(self, t: float) -> np.ndarray:
        """Obstacle centres at time t.

        Linear (eq. 7-8): ``p = center + speed t (cos h, sin h)``. Circular (eq. 9-10):
        ``p = orbit_center + r_c (cos(a0 + w t), sin(a0 + w t))``. Waypoints, bounce and
        random-walk: the laws of the module's docstring. Pedestrians: ``center`` (the
        simulator supplies their real positions).

        Args:
            t: simulated seconds since the episode began.

        Returns:
            (M, 2) centres.
        """
        if not self.any_circular:
            out = self.center0 + self.lin_vel * t
        else:
            a = self.phase0 + self.omega * t
            circ = self.orbit_center + self.orbit_radius[:, None] * np.column_stack(
                (np.cos(a), np.sin(a)))
            out = np.where(self.circular[:, None], circ, self.center0 + self.lin_vel * t)
        if self._new:
            self._section9(np.array([float(t)]), out[None], None)
        return out

    def track(self, times: np.ndarray) -> np.ndarray:
        """Obstacle centres at many times at once (the laws of :meth:`positions`).

        Args:
            times: (T,) simulated times.

        Returns:
            (T, M, 2) centres.
        """
        t = np.asarray(times, dtype=float)[:, None]
        lin = self.center0[None] + self.lin_vel[None] * t[..., None]
        if self.any_circular:
            a = self.phase0[None] + self.omega[None] * t
            circ = self.orbit_center[None] + self.orbit_radius[None, :, None] * np.stack(
                (np.cos(a), np.sin(a)), axis=-1)
            lin = np.where(self.circular[None, :, None], circ, lin)
        if self._new:
            self._section9(t[:, 0], lin, None)
        return lin

    def clearances(self, times: np.ndarray, positions: np.ndarray,
                   robot_radius: float) -> np.ndarray:
        """Surface-to-surface distances of a robot trajectory to every obstacle.

        The contract's collision rule: the robot collides with obstacle i at time t
        where this is negative. Pedestrians are taken at ``center`` (the laws of
        :meth:`track`): the simulator measures them where the physics put them.

        Args:
            times: (T,) sample times.
            positions: (T, 2) robot centres at those times.
            robot_radius: r_MR.

        Returns:
            (T, M) distances (m).
        """
        centres = self.track(times)
        return (np.linalg.norm(centres - np.asarray(positions)[:, None, :], axis=2)
                - self.radii - robot_radius)

    def velocities(self, t: float) -> np.ndarray:
        """Obstacle velocities at time t (the derivatives of :meth:`positions`).

        Args:
            t: simulated seconds since the episode began.

        Returns:
            (M, 2) velocities (m/s); 0 for pedestrians (see :meth:`positions`).
        """
        if not self.any_circular:
            out = self.lin_vel.copy()  # zero for the static ones
        else:
            a = self.phase0 + self.omega * t
            rw = self.orbit_radius * self.omega  # zero off the circular ones
            out = np.where(self.circular[:, None],
                           rw[:, None] * np.column_stack((-np.sin(a), np.cos(a))), self.lin_vel)
        if self._new:
            self._section9(np.array([float(t)]), np.empty((1, *out.shape)), out[None])
        return out

    def velocities_at(self, times: np.ndarray) -> np.ndarray:
        """Obstacle velocities at many times at once (the laws of :meth:`velocities`).

        Args:
            times: (T,) simulated times.

        Returns:
            (T, M, 2) velocities (m/s).
        """
        t = np.asarray(times, dtype=float)[:, None]
        lin = np.broadcast_to(self.lin_vel[None], (len(t), *self.lin_vel.shape))
        if not self.any_circular:
            out = lin.copy()
        else:
            a = self.phase0[None] + self.omega[None] * t
            rw = self.orbit_radius * self.omega
            circ = rw[None, :, None] * np.stack((-np.sin(a), np.cos(a)), axis=-1)
            out = np.where(self.circular[None, :, None], circ, lin)
        if self._new:
            self._section9(t[:, 0], np.empty_like(out), out)
        return out
