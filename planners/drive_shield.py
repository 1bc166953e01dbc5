"""A velocity command the drive can take back: sent only if braking after it stays clear.

The robot knows its own drive (its acceleration limit, the servo's time constant and
the command latency; the realism keys of the scenario). A command is safe when the
drive, taking the command already in flight for the latency, then this one for a
control period, then a stop command until it has stopped, keeps the robot's disc
``SHIELD_MARGIN`` clear of every still obstacle on the map, and when the command kept
for ``MOVER_HOLD`` seconds keeps it as clear of the movers, each moving on along its
estimated velocity (a stop does not save the robot from a mover). An unsafe command is
replaced by the safe one nearest to it among turned and slowed versions of it (and
the stop); if none is safe, by the one that keeps the most clearance. Under an
instant drive the stop is immediate and the shield lets every command through that
does not already overlap; under a lagging one it keeps a route change from carrying
the robot into the obstacle it was passing.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from psomfb.geometry import row_norms

#: Clearance (m) the braking trajectory must keep from the still obstacles.
SHIELD_MARGIN = 0.01
#: Integration step (s) of the drive's rollout.
ROLLOUT_DT = 0.01
#: Turns (degrees) of the wanted command the shield tries, nearest first.
TURNS = (0.0, 20.0, -20.0, 40.0, -40.0, 60.0, -60.0, 90.0, -90.0, 120.0, -120.0,
         150.0, -150.0, 180.0)
#: Seconds a command is held against the movers' predicted motion (no stop after).
MOVER_HOLD = 0.5
#: Fractions of the wanted speed the shield tries.
SPEEDS = (1.0, 0.5)


@dataclass(frozen=True)
class Drive:
    """The robot's drive as the robot knows it.

    Attributes:
        max_accel: per-axis acceleration limit (m/s^2; inf: instant).
        lag: velocity servo time constant (s): ``dv/dt = (u - v) / lag``, clipped.
        latency: seconds from a decision to the command acting (the previous command
            acts meanwhile).
        period: control period (s).
        max_speed: speed cap (m/s).
    """

    max_accel: float
    lag: float
    latency: float
    period: float
    max_speed: float


class Phases(NamedTuple):
    """A rollout's drive and its phases, in rollout steps.

    Attributes:
        accel: per-axis acceleration limit (m/s^2; 1e9 for an instant drive).
        lag: servo time constant (s), at least one rollout step.
        latency_steps: steps the command in flight acts.
        command_steps: steps the candidate acts.
        stop_steps: steps of the stop command after it (0: none).
    """

    accel: float
    lag: float
    latency_steps: int
    command_steps: int
    stop_steps: int


class Keepoff(NamedTuple):
    """The obstacles a rollout must keep clear of.

    Attributes:
        centers: (N, 2) centres now.
        keep_off: (N,) the distance each centre must keep from the robot's.
        velocities: (N, 2) their velocities (0: still).
        still: (N,) which are still (judged along the command and the stop after it).
    """

    centers: np.ndarray
    keep_off: np.ndarray
    velocities: np.ndarray
    still: np.ndarray


_TURNS = np.deg2rad(np.array(TURNS))


def rollout(drive: Drive, velocity: np.ndarray, in_flight: np.ndarray,
            commands: np.ndarray, hold: float | None = None) -> np.ndarray:
    """Displacements of the robot under each candidate command, then a stop.

    Args:
        drive: the drive.
        velocity: (2,) the robot's velocity now.
        in_flight: (2,) the command acting during the latency.
        commands: (K, 2) candidate commands, each held for one period.
        hold: hold each command this long instead, with no stop after (s).

    Returns:
        (K, S, 2) displacement from the robot's position after each rollout step.
    """
    return _rollout(np.asarray(velocity, dtype=float), np.asarray(in_flight, dtype=float),
                    np.ascontiguousarray(commands, dtype=float), _phases(drive, hold))


@functools.lru_cache(maxsize=64)
def _phases(drive: Drive, hold: float | None) -> Phases:
    """The rollout's acceleration, lag and its steps of latency, command and stop (cached)."""
    a = drive.max_accel if np.isfinite(drive.max_accel) else 1e9
    lag = max(drive.lag, ROLLOUT_DT)
    n_lat = int(round(drive.latency / ROLLOUT_DT))
    if hold is not None:
        return Phases(float(a), float(lag), n_lat, max(1, int(round(hold / ROLLOUT_DT))), 0)
    n_cmd = max(1, int(round(drive.period / ROLLOUT_DT)))
    n_stop = int(np.ceil((drive.max_speed / a + 4.0 * lag) / ROLLOUT_DT))
    return Phases(float(a), float(lag), n_lat, n_cmd, n_stop)


@numba.njit(cache=True)
def _rollout(velocity: np.ndarray, in_flight: np.ndarray, commands: np.ndarray,
             phases: Phases) -> np.ndarray:
    """The drive integrated per axis: ``dv/dt = clip((u - v) / lag, -accel, accel)``."""
    accel, lag, dt = phases.accel, phases.lag, ROLLOUT_DT
    n_lat, n_cmd, n_stop = phases.latency_steps, phases.command_steps, phases.stop_steps
    k = commands.shape[0]
    steps = n_lat + n_cmd + n_stop
    out = np.empty((k, steps, 2))
    for c in range(k):
        for ax in range(2):
            v = velocity[ax]
            x = 0.0
            for s in range(steps):
                if s < n_lat:
                    u = in_flight[ax]
                elif s < n_lat + n_cmd:
                    u = commands[c, ax]
                else:
                    u = 0.0
                dv = min(max((u - v) / lag, -accel), accel) * dt
                x += (v + 0.5 * dv) * dt
                v += dv
                out[c, s, ax] = x
    return out


@numba.njit(cache=True)
def _least_gaps(path: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                velocities: np.ndarray, dt: float) -> np.ndarray:
    """(K,) least ``distance - radius`` over each candidate's path and the obstacles."""
    k, steps = path.shape[0], path.shape[1]
    out = np.full(k, np.inf)
    for c in range(k):
        best = np.inf
        for s in range(steps):
            t = (s + 1) * dt
            for j in range(len(radii)):
                dx = path[c, s, 0] - centers[j, 0] - t * velocities[j, 0]
                dy = path[c, s, 1] - centers[j, 1] - t * velocities[j, 1]
                g = np.sqrt(dx * dx + dy * dy) - radii[j]
                if g < best:
                    best = g
        out[c] = best
    return out


def _reach(drive: Drive, velocity: np.ndarray, in_flight: np.ndarray,
           velocities: np.ndarray) -> float:
    """A bound (m) on how much nearer any candidate's rollout can bring robot and obstacle.

    Each axis's velocity stays between its value now and the commands', so the speed
    stays under sqrt(2) times the largest of them; a mover goes on at its own speed.
    """
    speed = max(math.hypot(velocity[0], velocity[1]), math.hypot(in_flight[0], in_flight[1]),
                drive.max_speed)
    mover = float(row_norms(velocities).max(initial=0.0))
    return math.sqrt(2.0) * speed * _span(drive) + mover * MOVER_HOLD


@functools.lru_cache(maxsize=64)
def _span(drive: Drive) -> float:
    """Seconds the longest rollout of :func:`_reach` lasts (latency, command or hold, stop)."""
    braking = _phases(drive, None)
    n_hold = _phases(drive, MOVER_HOLD).command_steps
    return (braking.latency_steps + max(braking.command_steps + braking.stop_steps, n_hold)
            + 2) * ROLLOUT_DT


def _holding(wanted: np.ndarray) -> bool:
    """Whether the wanted command is a stop (no speed to turn or slow)."""
    return float(np.hypot(wanted[0], wanted[1])) <= 1e-9


def candidates(wanted: np.ndarray, max_speed: float) -> np.ndarray:
    """The commands the shield tries, in order of preference.

    Args:
        wanted: (2,) the velocity command the navigator asked for.
        max_speed: the robot's top speed (m/s); a holding robot tries it every way.

    Returns:
        (K, 2) the wanted command first, then turned and slowed versions of it, then stop.
    """
    if _holding(wanted):
        wanted, speed = np.array([max_speed, 0.0]), max_speed  # holding: any way out
        first = [np.zeros(2)]
    else:
        speed = float(np.hypot(wanted[0], wanted[1]))
        first = [np.asarray(wanted, float)]
    heading = np.arctan2(wanted[1], wanted[0])
    ang = heading + _TURNS
    unit = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    out = [f * speed * unit for f in SPEEDS]
    return np.vstack([np.array(first), *out, np.zeros((1, 2))])


def shield(drive: Drive, position: np.ndarray, velocity: np.ndarray, in_flight: np.ndarray,
           wanted: np.ndarray, centers: np.ndarray, radii: np.ndarray,
           velocities: np.ndarray | None = None) -> np.ndarray:
    """The wanted command if braking after it stays clear, else the nearest safe one.

    Args:
        drive: the robot's drive.
        position: (2,) the robot's centre.
        velocity: (2,) its velocity.
        in_flight: (2,) the command acting until this one does.
        wanted: (2,) the command the navigator wants.
        centers: (N, 2) the map's obstacles.
        radii: (N,) their radii (and margins) plus the robot's radius.
        velocities: (N, 2) their velocities (default: all still); the ones with a
            velocity are movers, judged along it.

    Returns:
        (2,) the command to send.
    """
    wanted = np.asarray(wanted, dtype=float)
    if len(radii) == 0:
        return wanted
    centers = np.ascontiguousarray(centers, dtype=float)
    radii = np.ascontiguousarray(radii, dtype=float)
    velocities = (np.zeros_like(centers) if velocities is None
                  else np.ascontiguousarray(velocities, dtype=float))
    clear_now = row_norms(centers - position) - radii
    if clear_now.min() - _reach(drive, velocity, in_flight, velocities) > SHIELD_MARGIN:
        return wanted  # nothing within reach of any candidate: every one is safe
    still = ~np.any(velocities != 0.0, axis=1)
    # Each obstacle must be kept SHIELD_MARGIN clear; one the robot is already within
    # the margin of, only no nearer than now (it does not excuse nearing the others).
    need = np.minimum(SHIELD_MARGIN, clear_now - 1e-6)
    rollouts = (drive, position, velocity, in_flight)
    obstacles = Keepoff(centers, radii + need, velocities, still)
    first = np.zeros((1, 2)) if _holding(wanted) else wanted[None]  # candidates' first
    if _gaps(*rollouts, first, obstacles)[0] >= 0.0:
        return wanted  # the wanted command is safe (the others need not be made)
    cands = candidates(wanted, drive.max_speed)
    gap = _gaps(*rollouts, cands, obstacles)
    safe = np.flatnonzero(gap >= 0.0)
    if len(safe):
        return cands[safe[np.argmin(row_norms(cands[safe] - wanted))]]
    return cands[int(np.argmax(gap))]


def _gaps(drive: Drive, position: np.ndarray, velocity: np.ndarray, in_flight: np.ndarray,
          cands: np.ndarray, obstacles: Keepoff) -> np.ndarray:
    """(K,) each candidate's least ``distance - keep_off`` over its rollout and the obstacles.

    ``keep_off`` is the distance each obstacle's centre must keep from the robot's: its
    radius, the robot's, and the margin it must be kept beyond.

    The still obstacles are judged along the command and the stop after it, the movers
    along the command kept for ``MOVER_HOLD`` as they move on (inf: no obstacle).
    """
    # The records as plain tuples: numba's dispatcher types those in C, a NamedTuple
    # field by field in Python (2-3 us a record, on every tick); named again inside.
    return _gaps_kernel(np.asarray(position, dtype=float), np.asarray(velocity, dtype=float),
                        np.asarray(in_flight, dtype=float),
                        np.ascontiguousarray(cands, dtype=float), tuple(obstacles),
                        tuple(_phases(drive, None)), tuple(_phases(drive, MOVER_HOLD)))


@numba.njit(cache=True)
def _gaps_kernel(position: np.ndarray, velocity: np.ndarray, in_flight: np.ndarray,
                 cands: np.ndarray, obstacles: tuple, braking: tuple, holding: tuple
                 ) -> np.ndarray:
    """:func:`_gaps` compiled: the two rollouts and their gaps.

    ``obstacles`` holds a :class:`Keepoff`'s fields, ``braking`` and ``holding`` a
    :class:`Phases`' each.
    """
    centers, keep_off, velocities, still = Keepoff(*obstacles)
    braking, holding = Phases(*braking), Phases(*holding)
    gap = np.full(len(cands), np.inf)
    if still.any():  # the command, then the stop: the still obstacles must stay clear
        path = position + _rollout(velocity, in_flight, cands, braking)
        gap = _least_gaps(path, centers[still], keep_off[still], velocities[still], ROLLOUT_DT)
    moving = ~still
    if moving.any():  # the command kept for MOVER_HOLD: clear of the movers as predicted
        path = position + _rollout(velocity, in_flight, cands, holding)
        gap = np.minimum(gap, _least_gaps(path, centers[moving], keep_off[moving],
                                          velocities[moving], ROLLOUT_DT))
    return gap
