"""Obstacles and their motion laws (paper eq. 7-10), and the collision rule's distances.

The laws are normative: t is simulated time since the episode began.

- static: ``p(t) = center``
- linear (eq. 7-8): ``p(t) = center + speed t (cos h, sin h)``, ``h = heading_deg``
- circular (eq. 9-10): ``r_c = |center - orbit_center|``, ``a0 = atan2(center - orbit_center)``,
  ``w = speed / r_c`` (negated when clockwise),
  ``p(t) = orbit_center + r_c (cos(a0 + w t), sin(a0 + w t))``
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MOTIONS = ("static", "linear", "circular")


@dataclass(frozen=True)
class Obstacle:
    """A cylinder standing on the floor.

    Attributes:
        center: position at t = 0.
        radius: physical radius r_Obs.
        motion: ``static``, ``linear`` or ``circular``.
        speed: m/s along the path.
        heading_deg: direction of a linear obstacle.
        orbit_center: centre of a circular obstacle's orbit.
        clockwise: orbit direction.
    """

    center: tuple[float, float]
    radius: float
    motion: str = "static"
    speed: float = 0.0
    heading_deg: float = 0.0
    orbit_center: tuple[float, float] | None = None
    clockwise: bool = False



class ObstacleMotion:
    """The contract's motion laws (paper eq. 7-10), vectorised over obstacles."""

    def __init__(self, obstacles: tuple[Obstacle, ...]) -> None:
        """Precompute per-obstacle arrays.

        Args:
            obstacles: the scenario's obstacles.
        """
        n = len(obstacles)
        self.radii = np.array([o.radius for o in obstacles], dtype=float).reshape(n)
        self.center0 = np.array([o.center for o in obstacles], dtype=float).reshape(n, 2)
        kind = np.array([MOTIONS.index(o.motion) for o in obstacles], dtype=int).reshape(n)
        self.linear = kind == 1
        self.circular = kind == 2
        self.moving = np.array([o.motion != "static" and o.speed > 0 for o in obstacles],
                               dtype=bool).reshape(n)
        speed = np.array([o.speed for o in obstacles], dtype=float).reshape(n)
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
        self.lin_vel[~self.linear] = 0.0
        self.any_circular = bool(self.circular.any())

    def positions(self, t: float) -> np.ndarray:
        """Obstacle centres at time t.

        Linear (eq. 7-8): ``p = center + speed t (cos h, sin h)``. Circular (eq. 9-10):
        ``p = orbit_center + r_c (cos(a0 + w t), sin(a0 + w t))``.

        Args:
            t: simulated seconds since the episode began.

        Returns:
            (M, 2) centres.
        """
        if not self.any_circular:
            return self.center0 + self.lin_vel * t
        a = self.phase0 + self.omega * t
        circ = self.orbit_center + self.orbit_radius[:, None] * np.column_stack(
            (np.cos(a), np.sin(a)))
        return np.where(self.circular[:, None], circ, self.center0 + self.lin_vel * t)

    def track(self, times: np.ndarray) -> np.ndarray:
        """Obstacle centres at many times at once (the laws of :meth:`positions`).

        Args:
            times: (T,) simulated times.

        Returns:
            (T, M, 2) centres.
        """
        t = np.asarray(times, dtype=float)[:, None]
        lin = self.center0[None] + self.lin_vel[None] * t[..., None]
        if not self.any_circular:
            return lin
        a = self.phase0[None] + self.omega[None] * t
        circ = self.orbit_center[None] + self.orbit_radius[None, :, None] * np.stack(
            (np.cos(a), np.sin(a)), axis=-1)
        return np.where(self.circular[None, :, None], circ, lin)

    def clearances(self, times: np.ndarray, positions: np.ndarray,
                   robot_radius: float) -> np.ndarray:
        """Surface-to-surface distances of a robot trajectory to every obstacle.

        The contract's collision rule: the robot collides with obstacle i at time t
        where this is negative.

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
            (M, 2) velocities (m/s).
        """
        if not self.any_circular:
            return self.lin_vel.copy()  # zero for the static ones
        a = self.phase0 + self.omega * t
        rw = self.orbit_radius * self.omega  # zero off the circular ones
        return np.where(self.circular[:, None],
                        rw[:, None] * np.column_stack((-np.sin(a), np.cos(a))), self.lin_vel)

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
            return lin.copy()
        a = self.phase0[None] + self.omega[None] * t
        rw = self.orbit_radius * self.omega
        circ = rw[None, :, None] * np.stack((-np.sin(a), np.cos(a)), axis=-1)
        return np.where(self.circular[None, :, None], circ, lin)
