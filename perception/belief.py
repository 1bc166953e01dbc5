"""The robot's belief about the obstacles, built from its rays and the map it was given.

One world model for both honest perception modes; they differ only in what the
observation brings as the prior map:

- ``"static"``: the static obstacles are given (a building plan). Ray hits that lie on
  a given obstacle's surface are explained by it and set aside; the rest are what the
  robot learns of the obstacles it was not told about.
- ``"none"``: nothing is given; every obstacle comes from the rays.

Each tick the unexplained hits are grouped into clusters of neighbouring rays, a
cluster that is not one circle is split where two surfaces meet (a local maximum of
the range), each cluster is fitted with a circle, and the fits are associated with
tracks by their predicted centres. A track's velocity is the least-squares slope of
its centre over its last fixes. A track that has been seen long enough and stands
still becomes a *landmark*, remembered after it leaves the rays' reach, until rays
pass through where it was believed to be (a contradiction). Moving tracks are
forgotten when unseen for ``forget`` seconds; meanwhile they are extrapolated along
their velocity, with a margin that grows with the estimate's uncertainty.

The belief knows its rangefinders' data sheet, not the noise drawn: with noisy ranging
a track's centre is fitted with its known (median) radius once it has three fixes, and
only a track a full window has shown moving has a velocity; with sensing latency each
scan is cast from the robot's pose when it was taken and its fixes are dated then.

Nothing here reads the simulator's state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception.tracking import Track, cluster_rays, fit_centre, fit_circle
from psomfb.navigator import Observation, ObstacleMap
from psomfb.sectors import ray_bearings


@dataclass
class Landmark:
    """A still obstacle learnt from the rays and remembered.

    Attributes:
        centre: (2,) believed centre.
        radius: believed radius (m).
        spread: uncertainty of the centre (m).
    """

    centre: np.ndarray
    radius: float
    spread: float


@dataclass(eq=False)  # tracks are told apart by identity, not by value
class BeliefTrack(Track):
    """A track with the fit residuals that measure its uncertainty.

    Attributes:
        residuals: RMS distance of each fix's hit points to its circle (m).
        radii: every fix's radius (m).
        moved: a full window of fixes has shown it faster than ``moving_speed`` (it is
            believed to move from then on).
    """

    residuals: list[float] = field(default_factory=list)
    radii: list[float] = field(default_factory=list)
    moved: bool = False


def _median(values: list[float]) -> float:
    """The median of a short list (as ``np.median``: the mean of the middle two if even)."""
    v = sorted(values)
    m = len(v) // 2
    return float(v[m]) if len(v) % 2 else float((v[m - 1] + v[m]) / 2.0)


def _rms(pts: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """RMS distance (m) of hit points to a circle."""
    return float(np.sqrt(np.mean((np.linalg.norm(pts - centre, axis=1) - radius) ** 2)))


def _ray_circle_entry(origin: np.ndarray, dirs: np.ndarray, centres: np.ndarray,
                      radii: np.ndarray) -> np.ndarray:
    """(R, L) distance along each ray to where it enters each circle (inf: misses)."""
    rel = centres - origin  # (L, 2)
    b = dirs @ rel.T  # (R, L)
    c = (rel ** 2).sum(axis=1) - radii ** 2  # (L,)
    disc = b ** 2 - c
    root = np.sqrt(np.maximum(disc, 0.0))
    entry = b - root
    return np.where((disc > 0.0) & (entry > 0.0) & (c > 0.0), entry, np.inf)


class BeliefMap:
    """World model from the rangefinders and the prior map (see the module docstring)."""

    def __init__(self, rays_per_sector: int, max_range: float, tolerance: float = 0.03,
                 window: int = 6, associate: float = 0.4, forget: float = 1.0,
                 moving_speed: float = 0.05, settle_fixes: int = 12,
                 still_speed: float = 0.02, gap: float = 0.25,
                 noisy: bool = False, latency: float = 0.0) -> None:
        """Create an empty belief.

        Args:
            rays_per_sector: the fan's N.
            max_range: the rangefinders' cutoff (m); readings at or beyond it are no hit.
            tolerance: a hit within this of a known surface is explained by it (m).
            window: fixes used for a track's velocity.
            associate: a fit joins the track predicted within this (m, plus the
                track's motion since its last fix).
            forget: a moving track unseen this long is dropped (s).
            moving_speed: a track faster than this is believed to move (m/s).
            settle_fixes: fixes before a still track becomes a landmark.
            still_speed: a track slower than this over ``settle_fixes`` is still (m/s).
            gap: neighbouring hits farther apart than this belong to different obstacles.
            noisy: the ranging is noisy (its data sheet gives a noise). Once a track
                has three fixes its centre is fitted with the median of its radii
                (:func:`perception.tracking.fit_centre`), not freely: a free fit's
                centre slides along the line of sight. Only a track a full window has
                shown moving has a velocity (the slope of fewer noisy fits is noise).
            latency: the rangefinders' latency (s), from their data sheet: the rays
                delivered now were taken this long ago, from where the robot was then
                (its own past positions, remembered), and their fixes are dated then.
        """
        bearings = ray_bearings(rays_per_sector).ravel()
        self.dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
        self.bearings = bearings
        self.max_range = max_range
        self.tolerance = tolerance
        self.window = window
        self.associate = associate
        self.forget = forget
        self.moving_speed = moving_speed
        self.settle_fixes = settle_fixes
        self.still_speed = still_speed
        self.gap = gap
        self.noisy = noisy
        self.latency = latency
        self.reset()

    def reset(self) -> None:
        """Forget every track and landmark."""
        self.tracks: list[BeliefTrack] = []
        self.landmarks: list[Landmark] = []
        self.sensed = ObstacleMap.given(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))
        self.sensed_fixes = np.zeros(0, dtype=int)
        self._poses: list[tuple[float, np.ndarray]] = []

    def _scan_pose(self, now: float, position: np.ndarray) -> tuple[float, np.ndarray]:
        """When and from where the rays delivered now were taken (the latency back)."""
        if self.latency <= 0.0:
            return now, position
        self._poses.append((now, position))
        taken = now - self.latency
        while len(self._poses) > 1 and self._poses[1][0] <= taken + 1e-9:
            self._poses.pop(0)  # the pose at (or the last before) the scan is the first
        return self._poses[0]

    # ------------------------------------------------------------------ per tick

    def update(self, obs: Observation) -> ObstacleMap:
        """Take one tick's rays; return the prior map plus what the rays showed.

        Args:
            obs: the observation (``ray_ranges`` required).

        Returns:
            The believed map: the prior, then the landmarks, then the live tracks.
        """
        now = float(obs.time)
        t, p = self._scan_pose(now, np.asarray(obs.position, dtype=float))
        ranges = np.asarray(obs.ray_ranges, dtype=float).ravel()
        hit = (ranges >= 0.0) & (ranges < self.max_range)
        pts = p + np.where(hit, ranges, 0.0)[:, None] * self.dirs
        prior_c = np.asarray(obs.prior_centers, dtype=float).reshape(-1, 2)
        prior_r = np.asarray(obs.prior_radii, dtype=float).reshape(-1)
        keep = hit.copy()
        if len(prior_r) and hit.any():
            keep &= ~self._explained(pts, prior_c, prior_r)
        if self.landmarks:
            lc = np.array([lm.centre for lm in self.landmarks])
            lr = np.array([lm.radius for lm in self.landmarks])
            keep &= ~self._explained(pts, lc, lr)
            self._forget_contradicted(p, ranges, hit, lc, lr)
        fits = self._consistent(p, ranges, hit, self._fits(p, ranges, keep))
        self._associate(t, p, fits)
        self._settle(t)
        self.tracks = [tr for tr in self.tracks if now - tr.times[-1] <= self.forget]
        self.sensed = self._sensed_map(now)
        prior = ObstacleMap.given(prior_c, prior_r, obs.prior_moving)
        return _concat(prior, self.sensed)

    def _explained(self, pts: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """(R,) True where a hit lies on one of the circles' surfaces."""
        d = np.linalg.norm(pts[:, None, :] - centres[None], axis=2) - radii[None]
        return (np.abs(d) <= self.tolerance).any(axis=1)

    def _forget_contradicted(self, p: np.ndarray, ranges: np.ndarray, hit: np.ndarray,
                             centres: np.ndarray, radii: np.ndarray) -> None:
        """Drop landmarks that rays pass through: the obstacle is not (or no longer) there."""
        entry = _ray_circle_entry(p, self.dirs, centres, radii)  # (R, L)
        reach = entry < self.max_range - self.tolerance
        beyond = np.where(hit, ranges, np.inf)[:, None] > entry + self.tolerance
        contradicted = (reach & beyond).sum(axis=0) >= 2
        if contradicted.any():
            self.landmarks = [lm for lm, bad in zip(self.landmarks, contradicted, strict=True)
                              if not bad]

    def _fits(self, p: np.ndarray, ranges: np.ndarray, keep: np.ndarray
              ) -> list[tuple[np.ndarray, float, float, np.ndarray]]:
        """(centre, radius, rms residual, hit points) of every circle the kept hits show."""
        out = []
        stack = [pts for _, pts in cluster_rays(p, self.bearings, ranges, self.max_range,
                                                self.gap, keep)]
        while stack:
            pts = stack.pop()
            if len(pts) < 3:
                continue
            centre, radius = fit_circle(pts)
            rms = _rms(pts, centre, radius)
            if rms > self.tolerance / 2 and len(pts) >= 6:
                # Two surfaces side by side: split where they meet, the farthest interior hit.
                d = np.linalg.norm(pts - p, axis=1)
                k = 2 + int(np.argmax(d[2:-2]))
                stack.extend([pts[:k + 1], pts[k:]])
                continue
            if np.all(np.isfinite(centre)) and 0.01 < radius <= 3.0:
                out.append((centre, radius, rms, pts))
        return out

    def _consistent(self, p: np.ndarray, ranges: np.ndarray, hit: np.ndarray,
                    fits: list[tuple[np.ndarray, float, float, np.ndarray]]
                    ) -> list[tuple[np.ndarray, float, float, np.ndarray]]:
        """The fits no two rays pass through, and that leave the robot outside.

        A circle fitted to a few hits of two surfaces can be far larger than either; the
        rays of the same tick that run on through it show it is not there.
        """
        if not fits:
            return fits
        centres = np.array([f[0] for f in fits])
        radii = np.array([f[1] for f in fits])
        entry = _ray_circle_entry(p, self.dirs, centres, radii)  # (R, L)
        reach = entry < self.max_range - self.tolerance
        beyond = np.where(hit, ranges, np.inf)[:, None] > entry + self.tolerance
        through = (reach & beyond).sum(axis=0) >= 2
        outside = np.linalg.norm(centres - p, axis=1) > radii
        return [f for f, bad, out in zip(fits, through, outside, strict=True) if out and not bad]

    def _associate(self, t: float, p: np.ndarray,
                   fits: list[tuple[np.ndarray, float, float, np.ndarray]]) -> None:
        taken: set[int] = set()
        # Each track's predicted centre now and how far it may have gone: once per tick.
        ahead, allowance = [], []
        for tr in self.tracks:
            v = tr.velocity(self.window)
            age = t - tr.times[-1]
            ahead.append(tr.centres[-1] + v * age)
            allowance.append(self.associate + float(np.hypot(v[0], v[1])) * age)
        for centre, radius, rms, pts in fits:
            best, best_d = -1, np.inf
            for i in range(len(ahead)):
                if i in taken:
                    continue
                d = float(np.hypot(*(ahead[i] - centre)))
                if d < allowance[i] and d < best_d:
                    best, best_d = i, d
            if best < 0:
                self.tracks.append(BeliefTrack())
                best = len(self.tracks) - 1
            tr = self.tracks[best]
            if self.noisy and len(tr.radii) >= 3:
                known = _median(tr.radii[-self.window:])
                centre = fit_centre(pts, known, p)
                rms = _rms(pts, centre, known)
            tr.times.append(t)
            tr.centres.append(centre)
            tr.radius = radius
            tr.radii.append(radius)
            tr.residuals.append(rms)
            taken.add(best)

    def _settle(self, t: float) -> None:
        """Still tracks seen long enough (and seen now) become landmarks."""
        still = []
        for tr in self.tracks:
            if len(tr.times) >= self.settle_fixes and tr.times[-1] == t:
                c = np.array(tr.centres[-self.settle_fixes:])
                speed = float(np.linalg.norm(tr.velocity(self.settle_fixes)))
                if speed <= self.still_speed:
                    spread = float(np.linalg.norm(c.std(axis=0)))
                    self.landmarks.append(Landmark(c.mean(axis=0),
                                                   _median(tr.radii[-self.settle_fixes:]),
                                                   spread))
                    still.append(tr)
        if still:
            self.tracks = [tr for tr in self.tracks if all(tr is not s for s in still)]

    def _sensed_map(self, t: float) -> ObstacleMap:
        """Landmarks, then live tracks extrapolated to ``t``, with their margins."""
        centres, radii, moving, vel, margin = [], [], [], [], []
        self.sensed_fixes = np.array([self.settle_fixes] * len(self.landmarks)
                                     + [len(tr.times) for tr in self.tracks], dtype=int)
        for lm in self.landmarks:
            centres.append(lm.centre)
            radii.append(lm.radius)
            moving.append(False)
            vel.append(np.zeros(2))
            margin.append(min(2.0 * lm.spread, 0.3))
        for tr in self.tracks:
            n = len(tr.times)
            v = tr.velocity(self.window)
            age = t - tr.times[-1]
            k = min(n, self.window)
            noise = 2.0 * float(np.add.reduce(np.array(tr.residuals[-k:])) / k) + 0.01
            if n >= 3:
                span = np.array(tr.times[-k:])
                sv = noise / max(float(np.sqrt(((span - span.sum() / k) ** 2).sum())), 1e-3)
            else:
                sv = 0.5  # velocity unknown: a generous allowance for its motion
            # A mover once a full window of fixes has shown it faster than moving_speed,
            # and from then on: a slow one's noisy estimate dipping under the threshold
            # does not make it still. Before (3 to window - 1 fixes) the short baseline's
            # estimate is not trusted to call it a mover: the planners treat it as still.
            tr.moved |= n >= self.window and float(np.linalg.norm(v)) > self.moving_speed
            if self.noisy and not tr.moved:
                # Through noisy ranging only a track shown to move has a velocity: the
                # slope of a few fits (two a control period apart, or a few of a
                # cluster half another obstacle's) is noise, and extrapolated while
                # the track is unseen it would carry a phantom anywhere.
                v = np.zeros(2)
            centres.append(tr.centres[-1] + v * age)
            radii.append(_median(tr.radii[-k:]))
            moving.append(n < 3 or tr.moved)
            vel.append(v)
            margin.append(min(noise + sv * (age + 0.05), 0.5))
        n = len(centres)
        return ObstacleMap(np.array(centres, dtype=float).reshape(n, 2),
                           np.array(radii, dtype=float), np.array(moving, dtype=bool),
                           np.array(vel, dtype=float).reshape(n, 2),
                           np.array(margin, dtype=float))


def _concat(a: ObstacleMap, b: ObstacleMap) -> ObstacleMap:
    if not len(b.radii):
        return a
    return ObstacleMap(np.vstack([a.centers, b.centers]), np.concatenate([a.radii, b.radii]),
                       np.concatenate([a.moving, b.moving]),
                       np.vstack([a.velocities, b.velocities]),
                       np.concatenate([a.margins, b.margins]))
