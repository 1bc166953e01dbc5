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
and believed map are :func:`perception.tracking.table_tick`. A tick is one compiled
call, :func:`belief_tick`: the scan, the contradicted landmarks left out, the track
update. When a track settles the call stops short and the landmark is made here (the
landmarks are kept here), then the map.

Nothing here reads the simulator's state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from perception.records import BeliefSettings, Known, Scan
from perception.scan import scan_fits
from perception.tracking import TrackTable, TrackView, believed_map, table_tick, tracks_of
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


@numba.njit(cache=True)
def _without(known: Known, contradicted: np.ndarray) -> Known:
    """The known circles less the contradicted landmarks (the last ``landmarks`` of them)."""
    k = len(known.radii)
    kept = np.ones(k, np.bool_)
    for j in range(known.landmarks):
        kept[k - known.landmarks + j] = not contradicted[j]
    return Known(known.centres[kept], known.radii[kept], known.moving[kept],
                 known.margins[kept], known.landmarks - int(contradicted.sum()))


@numba.njit(cache=True)
def belief_tick(scan: tuple, now: float, known: tuple, settings: tuple,
                table: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple:
    """One tick of the belief: the scan's fits, then the track update.

    Landmarks that the scan's rays run through are dropped from the known circles the
    map puts first, after the scan's hits were explained against them.

    The records come and go as plain tuples of their fields: numba's dispatcher types
    a plain tuple of arrays and numbers in C, a NamedTuple field by field in Python
    (2-3 us a record, a third of the tick). They are named again on the first line.

    Args:
        scan: the fields of a :class:`perception.records.Scan`: the rays, cast from
            where and when they were taken.
        now: the time of the map (s).
        known: the fields of a :class:`perception.records.Known`: the prior map's
            circles, then the landmarks.
        settings: the fields of a :class:`perception.records.BeliefSettings`.
        table: the track table's blocks (:attr:`TrackTable.blocks`), with room for
            the scan's fits (changed in place).

    Returns:
        ``(any_contradicted, contradicted, still, settling, *map)``: whether the rays
        ran through a landmark, and which; the tracks still long enough to settle (in
        track order) and whether any is;
        the fields of the believed :class:`perception.records.TrackMap` (empty while a
        track settles: the caller makes the landmark, drops the track and asks
        :func:`perception.tracking.believed_map`).
    """
    scan, known, settings = Scan(*scan), Known(*known), BeliefSettings(*settings)
    tracks = tracks_of(table[0], table[1], table[2])
    contradicted, fits = scan_fits(scan, known, settings)
    if contradicted.any():
        known = _without(known, contradicted)
    still, settling, m = table_tick(scan.t, now, scan.position, fits, known, settings, tracks)
    return (contradicted.any(), contradicted, still, settling, m.centres, m.radii, m.moving,
            m.velocities, m.margins, m.fixes)


class BeliefMap:
    """World model from the rangefinders and the prior map (see the module docstring)."""

    def __init__(self, rays_per_sector: int, max_range: float,
                 settings: BeliefSettings | None = None, latency: float = 0.0) -> None:
        """Create an empty belief.

        Args:
            rays_per_sector: the fan's N.
            max_range: the rangefinders' cutoff (m); readings at or beyond it are no hit.
            settings: how the rays are read and the tracks kept (default: the
                defaults of :class:`perception.records.BeliefSettings`).
            latency: the rangefinders' latency (s), from their data sheet: the rays
                delivered now were taken this long ago, from where the robot was then
                (its own past positions, remembered), and their fixes are dated then.
        """
        bearings = ray_bearings(rays_per_sector).ravel()
        self.dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
        self.max_range = float(max_range)
        self.settings = (BeliefSettings() if settings is None else settings).typed()
        self._settings_fields = tuple(self.settings)  # as belief_tick takes them
        self.latency = latency
        self.reset()

    def reset(self) -> None:
        """Forget every track and landmark."""
        self.table = TrackTable(max(self.settings.window, self.settings.settle_fixes))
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
        t, p = self._scan_pose(now, np.ascontiguousarray(obs.position, dtype=float))
        ranges = np.ascontiguousarray(obs.ray_ranges, dtype=float).ravel()
        prior = (np.ascontiguousarray(obs.prior_centers, dtype=float).reshape(-1, 2),
                 np.ascontiguousarray(obs.prior_radii, dtype=float).reshape(-1),
                 np.ascontiguousarray(obs.prior_moving, dtype=bool).reshape(-1))
        self.table.room(len(ranges))  # a scan has fewer fits than rays
        scan = (p, self.dirs, ranges, self.max_range, float(t))  # a Scan's fields
        any_contradicted, contradicted, still, settling, *believed = belief_tick(
            scan, now, tuple(self._known(*prior)), self._settings_fields, self.table.blocks)
        if any_contradicted:  # rays pass through them: not there
            self.landmarks = [lm for lm, bad
                              in zip(self.landmarks, contradicted, strict=True) if not bad]
            self._landmark_map = None
        if settling:  # still tracks seen long enough become landmarks
            self._settle(still)
            self.table.keep(now, self.settings.forget)
            believed = believed_map(now, self.settings, self._known(*prior), self.table.arrays)
        centres, radii, moving, velocities, margins, fixes = believed
        k = len(prior[1])
        self.sensed = ObstacleMap(centres[k:], radii[k:], moving[k:], velocities[k:],
                                  margins[k:])
        self.sensed_fixes = (np.concatenate([np.full(len(self.landmarks),
                                                     self.settings.settle_fixes), fixes])
                             if self.landmarks else fixes)
        return ObstacleMap(centres, radii, moving, velocities, margins)

    @property
    def tracks(self) -> list[TrackView]:
        """Copies of the live tracks (their remembered fixes), oldest track first."""
        return self.table.views()

    def _settle(self, still: np.ndarray) -> None:
        """The tracks marked ``still`` (in track order) become landmarks and are dropped."""
        for index in np.flatnonzero(still):
            c = self.table.centres(int(index), self.settings.settle_fixes)
            spread = float(np.linalg.norm(c.std(axis=0)))
            self.landmarks.append(Landmark(
                c.mean(axis=0), self.table.median_radius(int(index), self.settings.settle_fixes),
                spread))
        self.table.keep(0.0, np.inf, still)
        self._landmark_map = None

    def _known(self, prior_c: np.ndarray, prior_r: np.ndarray, prior_moving: np.ndarray
               ) -> Known:
        """The given obstacles, then the landmarks."""
        if not self.landmarks:
            return Known(prior_c, prior_r, prior_moving, np.zeros(len(prior_r)), 0)
        lm = self._landmarks()
        return Known(np.concatenate([prior_c, lm.centers]), np.concatenate([prior_r, lm.radii]),
                     np.concatenate([prior_moving, lm.moving]),
                     np.concatenate([np.zeros(len(prior_r)), lm.margins]), len(self.landmarks))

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

