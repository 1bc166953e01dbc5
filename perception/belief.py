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

The scan's geometry (explained hits, clusters, fits, splits, contradictions) is one
compiled call, :func:`perception.scan.scan_fits`; the tracks are kept here.

Nothing here reads the simulator's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from perception.scan import scan_fits
from perception.tracking import Track, circle_rms, fit_centre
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
        prior_c = np.asarray(obs.prior_centers, dtype=float).reshape(-1, 2)
        prior_r = np.asarray(obs.prior_radii, dtype=float).reshape(-1)
        if self.landmarks:
            known_c = np.vstack([prior_c] + [lm.centre[None] for lm in self.landmarks])
            known_r = np.concatenate([prior_r, [lm.radius for lm in self.landmarks]])
        else:
            known_c, known_r = prior_c, prior_r
        contradicted, centres, radii, rms, first, count, points = scan_fits(
            p, self.dirs, ranges, self.max_range, self.gap, self.tolerance,
            np.ascontiguousarray(known_c), np.ascontiguousarray(known_r), len(self.landmarks))
        if contradicted.any():  # rays pass through them: not (or no longer) there
            self.landmarks = [lm for lm, bad in zip(self.landmarks, contradicted, strict=True)
                              if not bad]
        fits = [(centres[i], float(radii[i]), float(rms[i]),
                 points[first[i]:first[i] + count[i]]) for i in range(len(radii))]
        self._associate(t, p, fits)
        self._settle(t)
        self.tracks = [tr for tr in self.tracks if now - tr.times[-1] <= self.forget]
        self.sensed = self._sensed_map(now)
        prior = ObstacleMap.given(prior_c, prior_r, obs.prior_moving)
        return _concat(prior, self.sensed)

    def _associate(self, t: float, p: np.ndarray,
                   fits: list[tuple[np.ndarray, float, float, np.ndarray]]) -> None:
        taken: set[int] = set()
        # Each track's predicted centre now and how far it may have gone: once per tick.
        ahead, allowance = [], []
        for tr in self.tracks:
            vx, vy = tr.velocity(self.window)
            age = t - tr.times[-1]
            last = tr.centres[-1]
            ahead.append((float(last[0] + vx * age), float(last[1] + vy * age)))
            allowance.append(self.associate + math.hypot(vx, vy) * age)
        for centre, radius, rms, pts in fits:
            best, best_d = -1, np.inf
            cx, cy = float(centre[0]), float(centre[1])
            for i in range(len(ahead)):
                if i in taken:
                    continue
                d = math.hypot(ahead[i][0] - cx, ahead[i][1] - cy)
                if d < allowance[i] and d < best_d:
                    best, best_d = i, d
            if best < 0:
                self.tracks.append(BeliefTrack())
                best = len(self.tracks) - 1
            tr = self.tracks[best]
            if self.noisy and len(tr.radii) >= 3:
                known = _median(tr.radii[-self.window:])
                centre = fit_centre(pts, known, p)
                rms = circle_rms(pts, 0, len(pts), centre[0], centre[1], known)
            tr.add(t, centre)
            tr.radius = radius
            tr.radii.append(radius)
            tr.residuals.append(rms)
            taken.add(best)

    def _settle(self, t: float) -> None:
        """Still tracks seen long enough (and seen now) become landmarks."""
        still = []
        for tr in self.tracks:
            if len(tr.times) >= self.settle_fixes and tr.times[-1] == t:
                vx, vy = tr.velocity(self.settle_fixes)
                if math.hypot(vx, vy) <= self.still_speed:
                    c = np.array(tr.centres[-self.settle_fixes:])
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
            vx, vy = tr.velocity(self.window)
            age = t - tr.times[-1]
            k = min(n, self.window)
            noise = 2.0 * (sum(tr.residuals[-k:]) / k) + 0.01
            if n >= 3:
                span = tr.times[-k:]
                mean = sum(span) / k
                sv = noise / max(math.sqrt(sum((s - mean) ** 2 for s in span)), 1e-3)
            else:
                sv = 0.5  # velocity unknown: a generous allowance for its motion
            # A mover once a full window of fixes has shown it faster than moving_speed,
            # and from then on: a slow one's noisy estimate dipping under the threshold
            # does not make it still. Before (3 to window - 1 fixes) the short baseline's
            # estimate is not trusted to call it a mover: the planners treat it as still.
            tr.moved |= n >= self.window and math.hypot(vx, vy) > self.moving_speed
            if self.noisy and not tr.moved:
                # Through noisy ranging only a track shown to move has a velocity: the
                # slope of a few fits (two a control period apart, or a few of a
                # cluster half another obstacle's) is noise, and extrapolated while
                # the track is unseen it would carry a phantom anywhere.
                vx, vy = 0.0, 0.0
            last = tr.centres[-1]
            centres.append((last[0] + vx * age, last[1] + vy * age))
            radii.append(_median(tr.radii[-k:]))
            moving.append(n < 3 or tr.moved)
            vel.append((vx, vy))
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
