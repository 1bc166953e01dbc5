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

The scan's geometry (explained hits, clusters, fits, splits, contradictions) is
:func:`perception.scan.scan_fits`; the tracks live in a
:class:`perception.tracking.TrackTable`, whose association, stillness test, forgetting
and believed map are :func:`perception.tracking.table_tick`. A tick makes both in one
compiled call (:func:`scan_and_tick`) unless a landmark is contradicted or the table
must grow, when they are two; the landmarks are kept here.

Nothing here reads the simulator's state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from perception.scan import scan_fits
from perception.tracking import TrackTable, TrackView, empty_map, table_tick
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


#: What :func:`scan_and_tick` did: the map is made; a track settles (the caller makes
#: the landmarks); a landmark is contradicted, or the table has no room for the fits
#: (nothing was changed: the caller makes the two calls).
DONE, SETTLING, CONTRADICTED, NO_ROOM = 0, 1, 2, 3


@numba.njit(cache=True)
def scan_and_tick(position: np.ndarray, dirs: np.ndarray, ranges: np.ndarray,
                  max_range: float, gap: float, tolerance: float, known_c: np.ndarray,
                  known_r: np.ndarray, known_moving: np.ndarray, known_margins: np.ndarray,
                  landmarks: int, t: float, now: float, noisy: bool, window: int,
                  reach: float, settle_fixes: int, still_speed: float, forget: float,
                  moving_speed: float, f: np.ndarray, n: np.ndarray, size: np.ndarray
                  ) -> tuple:
    """One tick's scan and track update in one call: ``scan_fits``, then ``table_tick``.

    Args:
        position: (2,) where the scan was taken.
        dirs: (R, 2) unit ray directions.
        ranges: (R,) readings (-1: no hit).
        max_range: the cutoff (m).
        gap: neighbouring hits farther apart start a new run (m).
        tolerance: a hit this close to a known surface is explained (m).
        known_c: (K, 2) the known circles: the prior's, then the landmarks.
        known_r: (K,) their radii.
        known_moving: (K,) their moving flags.
        known_margins: (K,) their margins.
        landmarks: how many of the known circles (the last ones) are landmarks.
        t: the scan's time (s).
        now: the time of the map (s).
        noisy: the ranging is noisy.
        window: fixes of a velocity.
        reach: the association distance (m).
        settle_fixes: fixes of the stillness test.
        still_speed: m/s.
        forget: seconds unseen before a track is dropped.
        moving_speed: m/s.
        f: the track table's float block.
        n: its integer block.
        size: its track count, (1,).

    Returns:
        ``(status, still, centres, radii, moving, velocities, margins, fixes)``:
        ``status`` one of ``DONE``, ``SETTLING``, ``CONTRADICTED``, ``NO_ROOM``; the rest
        as ``table_tick`` gives it (``DONE``, ``SETTLING``) or empty.
    """
    contradicted, centres, radii, rms, first, count, points = scan_fits(
        position, dirs, ranges, max_range, gap, tolerance, known_c, known_r, landmarks)
    if contradicted.any() or size[0] + len(radii) > n.shape[1]:
        status = CONTRADICTED if contradicted.any() else NO_ROOM
        return (status, contradicted) + empty_map()
    still, settling, c, r, mv, v, mg, fixes = table_tick(
        t, now, position[0], position[1], centres, radii, rms, first, count, points, noisy,
        window, reach, settle_fixes, still_speed, forget, moving_speed, known_c, known_r,
        known_moving, known_margins, f, n, size)
    return (SETTLING if settling else DONE), still, c, r, mv, v, mg, fixes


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
        self.table = TrackTable(max(self.window, self.settle_fixes))
        self.landmarks: list[Landmark] = []
        self.sensed = ObstacleMap.given(np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))
        self.sensed_fixes = np.zeros(0, dtype=int)
        self._landmark_map: ObstacleMap | None = None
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
        prior_c = np.ascontiguousarray(obs.prior_centers, dtype=float).reshape(-1, 2)
        prior_r = np.ascontiguousarray(obs.prior_radii, dtype=float).reshape(-1)
        prior_moving = np.ascontiguousarray(obs.prior_moving, dtype=bool).reshape(-1)
        known = self._known(prior_c, prior_r, prior_moving)
        table = self.table
        status, still, *out = scan_and_tick(
            p, self.dirs, ranges, self.max_range, self.gap, self.tolerance, *known,
            len(self.landmarks), t, now, self.noisy, self.window, self.associate,
            self.settle_fixes, self.still_speed, self.forget, self.moving_speed, table.f,
            table.n, table.size)
        if status == CONTRADICTED or status == NO_ROOM:  # the scan and the tick apart
            contradicted, *fits = scan_fits(p, self.dirs, ranges, self.max_range, self.gap,
                                            self.tolerance, known[0], known[1],
                                            len(self.landmarks))
            if self.landmarks and contradicted.any():  # rays pass through them: not there
                self.landmarks = [lm for lm, bad
                                  in zip(self.landmarks, contradicted, strict=True) if not bad]
                self._landmark_map = None
                known = self._known(prior_c, prior_r, prior_moving)
            still, settling, *out = table.tick(
                t, now, p, tuple(fits), self.window, self.associate, self.noisy,
                self.settle_fixes, self.still_speed, self.forget, self.moving_speed, known)
            status = SETTLING if settling else DONE
        settling = status == SETTLING
        if settling:  # still tracks seen long enough become landmarks
            self._settle(still)
            self.table.keep(now, self.forget)
            known = self._known(prior_c, prior_r, prior_moving)
            out = self.table.after(now, self.window, self.moving_speed, self.noisy, known)
        centres, radii, moving, velocities, margins, fixes = out
        believed = ObstacleMap(centres, radii, moving, velocities, margins)
        k = len(prior_r)
        self.sensed = ObstacleMap(centres[k:], radii[k:], moving[k:], velocities[k:],
                                  margins[k:])
        self.sensed_fixes = (np.concatenate([np.full(len(self.landmarks), self.settle_fixes),
                                             fixes]) if self.landmarks else fixes)
        return believed

    @property
    def tracks(self) -> list[TrackView]:
        """Copies of the live tracks (their remembered fixes), oldest track first."""
        return self.table.views()

    def _settle(self, still: np.ndarray) -> None:
        """The tracks marked ``still`` (in track order) become landmarks and are dropped."""
        for index in np.flatnonzero(still):
            c = self.table.centres(int(index), self.settle_fixes)
            spread = float(np.linalg.norm(c.std(axis=0)))
            self.landmarks.append(Landmark(c.mean(axis=0),
                                           _median(self.table.radii(int(index),
                                                                    self.settle_fixes)),
                                           spread))
        self.table.keep(0.0, np.inf, still)
        self._landmark_map = None

    def _known(self, prior_c: np.ndarray, prior_r: np.ndarray, prior_moving: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The given obstacles, then the landmarks: centres, radii, moving, margins."""
        if not self.landmarks:
            return prior_c, prior_r, prior_moving, np.zeros(len(prior_r))
        lm = self._landmarks()
        return (np.concatenate([prior_c, lm.centers]), np.concatenate([prior_r, lm.radii]),
                np.concatenate([prior_moving, lm.moving]),
                np.concatenate([np.zeros(len(prior_r)), lm.margins]))

    def _landmarks(self) -> ObstacleMap:
        """The landmarks as a map (still; margin twice their spread, at most 0.3 m)."""
        if self._landmark_map is None:
            n = len(self.landmarks)
            self._landmark_map = ObstacleMap(
                np.array([lm.centre for lm in self.landmarks], dtype=float).reshape(n, 2),
                np.array([lm.radius for lm in self.landmarks], dtype=float),
                np.zeros(n, dtype=bool), np.zeros((n, 2)),
                np.array([min(2.0 * lm.spread, 0.3) for lm in self.landmarks], dtype=float))
        return self._landmark_map

