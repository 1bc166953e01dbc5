"""The belief map's records: named fields instead of long argument lists.

Each is a :class:`typing.NamedTuple` of scalars and arrays, which numba passes to and
returns from its kernels in nopython mode (attribute access by name) and which plain
Python runs unchanged under ``NUMBA_DISABLE_JIT=1``. Mutable state (the track table)
lives in the arrays a record holds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class BeliefSettings(NamedTuple):
    """How the belief map reads its rays and keeps its tracks (see :mod:`perception.belief`).

    Attributes:
        tolerance: a hit within this of a known surface is explained by it (m).
        gap: neighbouring hits farther apart than this belong to different obstacles (m).
        window: fixes used for a track's velocity.
        reach: a fit joins the track predicted within this (m, plus the track's
            motion since its last fix).
        settle_fixes: fixes before a still track becomes a landmark.
        still_speed: a track slower than this over ``settle_fixes`` is still (m/s).
        forget: a track unseen this long is dropped (s).
        moving_speed: a track faster than this over a full window moves (m/s).
        noisy: the ranging is noisy (its data sheet gives a noise): a track with three
            fixes is fitted with its known (median) radius, and only a track a full
            window has shown moving has a velocity.
    """

    tolerance: float = 0.03
    gap: float = 0.25
    window: int = 6
    reach: float = 0.4
    settle_fixes: int = 12
    still_speed: float = 0.02
    forget: float = 1.0
    moving_speed: float = 0.05
    noisy: bool = False

    def typed(self) -> BeliefSettings:
        """The same settings with each field of its declared type (one compiled kernel).

        Returns:
            The settings, floats as float, counts as int, ``noisy`` as bool.
        """
        return BeliefSettings(float(self.tolerance), float(self.gap), int(self.window),
                              float(self.reach), int(self.settle_fixes),
                              float(self.still_speed), float(self.forget),
                              float(self.moving_speed), bool(self.noisy))


class Scan(NamedTuple):
    """One scan of the rangefinder fan.

    Attributes:
        position: (2,) where it was taken (the rays' common origin).
        dirs: (R, 2) unit ray directions, in order around the robot.
        ranges: (R,) readings (-1: no hit).
        max_range: the rangefinders' cutoff (m); readings at or beyond it are no hit.
        t: when it was taken (s).
    """

    position: np.ndarray
    dirs: np.ndarray
    ranges: np.ndarray
    max_range: float
    t: float


class Known(NamedTuple):
    """The circles the belief already knows, put first in its map.

    Attributes:
        centres: (K, 2) the prior map's, then the landmarks'.
        radii: (K,) their radii.
        moving: (K,) their moving flags.
        margins: (K,) their margins (m).
        landmarks: how many of them (the last ones) are landmarks.
    """

    centres: np.ndarray
    radii: np.ndarray
    moving: np.ndarray
    margins: np.ndarray
    landmarks: int


class Fits(NamedTuple):
    """The circles one scan shows (:func:`perception.scan.scan_fits`), in the order found.

    Attributes:
        centres: (F, 2) fitted centres.
        radii: (F,) fitted radii.
        rms: (F,) RMS distance of each fit's hits to its circle.
        first: (F,) each fit's first hit in ``points``.
        count: (F,) its number of hits: its hits are ``points[first:first + count]``.
        points: (P, 2) the hits.
    """

    centres: np.ndarray
    radii: np.ndarray
    rms: np.ndarray
    first: np.ndarray
    count: np.ndarray
    points: np.ndarray


class Tracks(NamedTuple):
    """The track table's arrays (see :class:`perception.tracking.TrackTable`).

    Every track's last ``memory`` fixes, in rows of ring buffers (fix j of the track in
    slot s is in column ``j % memory``), and its fix count. Tracks are kept in
    ``order`` (slots, oldest track first); a dropped track's slot is free for the next
    new one.

    Attributes:
        ts: (S, memory) fix times (s).
        xs: (S, memory) fitted centres x.
        ys: (S, memory) fitted centres y.
        rs: (S, memory) fitted radii.
        es: (S, memory) fit residuals.
        fixes: (S,) fix counts.
        moved: (S,) 1 once a full window has shown the track moving.
        alive: (S,) 1 where the slot holds a track.
        order: (S,) the live tracks' slots, oldest first (the first ``size[0]``).
        size: (1,) the number of live tracks.
    """

    ts: np.ndarray
    xs: np.ndarray
    ys: np.ndarray
    rs: np.ndarray
    es: np.ndarray
    fixes: np.ndarray
    moved: np.ndarray
    alive: np.ndarray
    order: np.ndarray
    size: np.ndarray


class TrackMap(NamedTuple):
    """The believed map's arrays: the known circles, then the live tracks, in order.

    Attributes:
        centres: (M, 2) centres now.
        radii: (M,) radii.
        moving: (M,) believed to move.
        velocities: (M, 2) velocities (0 for the known circles).
        margins: (M,) margins for the estimates' uncertainty (m).
        fixes: (T,) the tracks' fix counts (the tracks only).
    """

    centres: np.ndarray
    radii: np.ndarray
    moving: np.ndarray
    velocities: np.ndarray
    margins: np.ndarray
    fixes: np.ndarray
