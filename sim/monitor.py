"""The episode monitor: CONTRACT.md section 1's collision rule and the episode's outcome.

One implementation, compiled, used by every path that produces samples of the robot
and the obstacles: the MuJoCo task's scan of a control tick's steps rolled out at once,
its step by step path near the obstacles, and the kinematic backend's ticks. For each
sample (time, robot centre, obstacle centres, which obstacles the backend's detector
reports in contact) :func:`check_samples` applies, in this order:

- the clearances: centre distance minus the radii sum, their smallest so far;
- the continuous rule: between two samples the robot moves on the segment joining them
  and each obstacle by its motion law; the exact minimum over the step is taken in
  closed form for the linear relative motion (a circular obstacle's chord, its sagitta
  ``r_c (1 - cos(w dt / 2))`` added to the radii sum as the error bound). Only a step
  whose lower bound ``(d0 + d1 - L) / 2`` (L the relative displacement) could be a
  collision or a new minimum needs the closed form (L bounded by the robot's
  displacement plus the farthest any obstacle moved, both measured). A dip below the radii sum at
  neither end of which the detector saw the contact is a collision (tunnelling);
- the contact bookkeeping: onsets (a contact that breaks and closes again before the
  robot has been :data:`CONTACT_REARM` clear of that obstacle is the same contact),
  the time in contact, the deepest penetration, the
  disagreements of the detector and the rule (mismatches);
- near misses: an approach opens when a clearance falls under the near-miss distance
  and closes when it is back over it; one event when it opens (its clearance then), one
  when it closes (the smallest clearance of the approach);
- the outcome: a collision (where the episode ends on contact), the goal (centre within
  the tolerance), stuck (no 5 cm of progress toward the goal for ``stuck_window``).

Each sample checked is written as a row of records; events go to a buffer in the
state, drained by the caller after each call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

#: Outcome codes (the ``outcome`` of :data:`SCALARS`).
RUNNING, GOAL, COLLISION, STUCK = 0, 1, 2, 3
#: Event kinds of :attr:`MonitorState.events` (rows ``kind, time, obstacle, value``):
#: a near miss (value: its clearance), a contact onset the detector saw, a collision
#: found between two samples by the continuous rule (tunnelling; also a contact onset
#: and a mismatch), a detector contact while the rule sees the robot clear (mismatch),
#: the end of an approach under the near-miss distance (value: its smallest clearance;
#: an approach still open at the end is in :attr:`MonitorState.approach_low`).
NEAR_MISS, CONTACT, SWEPT, FALSE_CONTACT, NEAR_MISS_END = 0, 1, 2, 3, 4
#: A contact with an obstacle is a new onset only once the robot has been this far from it
#: (m) since the last contact: the solver's contact with an obstacle that keeps pushing
#: breaks and closes again by micrometres, which is one contact, not many.
CONTACT_REARM = 0.005
#: How a collision happened (the ``how`` of :data:`SCALARS`).
TOUCHED, PASSED_THROUGH = 0, 1


class MonitorRule(NamedTuple):
    """The monitor's settings, fixed for an episode.

    Attributes:
        offset: (M,) robot radius + each obstacle's radius (m).
        reach: (M,) ``offset`` plus each obstacle's chord error over one step (m).
        goal: (2,) the goal.
        goal_tolerance: reached when the centre is this close (m).
        progress_eps: progress toward the goal smaller than this is none (m).
        stuck_window: seconds without progress before the outcome is ``stuck``.
        near_miss: clearance under which an approach is a near miss (m).
        tolerance: the detector and the rule may disagree this close to touching (m).
        end_on_contact: a collision ends the episode.
        swept: apply the continuous rule between samples (off: the samples alone).
        columns: (3,) where a sample's state row holds its time and the robot's x, y.
        origin: (2,) added to the state's x, y to give the robot centre (the robot
            body's position, for MuJoCo's slide joints).
    """

    offset: np.ndarray
    reach: np.ndarray
    goal: np.ndarray
    goal_tolerance: float
    progress_eps: float
    stuck_window: float
    near_miss: float
    tolerance: float
    end_on_contact: bool
    swept: bool
    columns: np.ndarray
    origin: np.ndarray


#: The monitor's scalars, one record (:attr:`MonitorState.scalars`): the last sample's
#: time and smallest clearance (``has_prev``: there is one), the smallest clearance at
#: the samples and over the steps (the continuous rule), the closest the robot came to
#: the goal and when (the stuck rule), an approach open (near misses), a contact at
#: the last sample, the seconds in contact and the deepest penetration, the outcome
#: (:data:`RUNNING` ...), the obstacle hit, how (:data:`TOUCHED` ...) and when (nan:
#: none), the first contact onset's time (nan: none), the events written.
SCALARS = np.dtype([
    ("has_prev", np.bool_), ("t_prev", np.float64), ("low_prev", np.float64),
    ("min_clearance", np.float64), ("swept_min", np.float64),
    ("best_dist", np.float64), ("best_time", np.float64),
    ("any_close", np.bool_), ("in_contact", np.bool_),
    ("contact_time", np.float64), ("max_penetration", np.float64),
    ("outcome", np.int64), ("hit", np.int64), ("how", np.int64),
    ("first_collision", np.float64), ("first_onset", np.float64), ("n_events", np.int64)])


class MonitorState(NamedTuple):
    """What the monitor carries from sample to sample (arrays, updated in place).

    Attributes:
        scalars: (1,) a record of :data:`SCALARS` (``state.scalars[0]["outcome"]``).
        prev_p, prev_c: (2,), (M, 2) the robot and the obstacles at the last sample.
        was_close: (M,) each obstacle's approach is open (under the near-miss distance).
        touched: (M,) the detector reported a contact with it, and the robot has not
            been :data:`CONTACT_REARM` clear of it since.
        touching: (M,) the detector's contacts at the last sample.
        events: (K, 4) event rows (see the kinds); ``n_events`` of them are written.
        approach_low: (M,) the smallest clearance of each obstacle's approach so far
            (of the open one where ``was_close``, else of the last one).
    """

    scalars: np.ndarray
    prev_p: np.ndarray
    prev_c: np.ndarray
    was_close: np.ndarray
    touched: np.ndarray
    touching: np.ndarray
    events: np.ndarray
    approach_low: np.ndarray


class Snapshots(NamedTuple):
    """Samples to check, one row each.

    Attributes:
        states: (n, k) the backend's states (``MonitorRule.columns`` says where the
            time and the robot's position are; MuJoCo's ``mjSTATE_FULLPHYSICS``).
        centres: (n, M, 2) obstacle centres.
        touching: (n, M) the backend's detector reports the robot in contact.
        depth: (n,) its deepest penetration (m).
    """

    states: np.ndarray
    centres: np.ndarray
    touching: np.ndarray
    depth: np.ndarray


def new_state(n_obstacles: int, events: int) -> MonitorState:
    """The state before the first sample.

    Args:
        n_obstacles: M.
        events: room for this many events between two drains.

    Returns:
        A fresh state.
    """
    scalars = np.zeros(1, dtype=SCALARS)
    for name in ("min_clearance", "swept_min", "best_dist"):
        scalars[name] = math.inf
    for name in ("first_collision", "first_onset"):
        scalars[name] = math.nan
    scalars["hit"] = -1
    return MonitorState(
        scalars=scalars, prev_p=np.zeros(2), prev_c=np.zeros((n_obstacles, 2)),
        was_close=np.zeros(n_obstacles, dtype=np.bool_),
        touched=np.zeros(n_obstacles, dtype=np.bool_),
        touching=np.zeros(n_obstacles, dtype=np.bool_), events=np.zeros((events, 4)),
        approach_low=np.full(n_obstacles, math.inf))


def event_room(n_samples: int, n_obstacles: int) -> int:
    """Events that ``n_samples`` samples can produce at most (one buffer's size)."""
    return n_samples * (3 * n_obstacles + 1)


@numba.njit(cache=True)
def surface_gaps(centres: np.ndarray, robot: np.ndarray, offset: np.ndarray,
                 out: np.ndarray) -> float:
    """Fill ``out`` with the robot-obstacle clearances; return the smallest (inf if none).

    The clearance of CONTRACT.md's collision rule: centre distance minus the radii sum.

    Args:
        centres: (M, 2) obstacle centres.
        robot: (2,) or more: the robot centre (x, y first).
        offset: (M,) the radii sums.
        out: (M,) written.

    Returns:
        The smallest clearance.
    """
    lowest = math.inf
    for i in range(centres.shape[0]):
        dx = centres[i, 0] - robot[0]
        dy = centres[i, 1] - robot[1]
        out[i] = math.sqrt(dx * dx + dy * dy) - offset[i]
        if out[i] < lowest:
            lowest = out[i]
    return lowest


@numba.njit(cache=True)
def _event(state: MonitorState, kind: int, t: float, index: int, value: float) -> None:
    scalars = state.scalars[0]
    k = scalars["n_events"]
    state.events[k, 0] = kind
    state.events[k, 1] = t
    state.events[k, 2] = index
    state.events[k, 3] = value
    scalars["n_events"] = k + 1
    if (kind == CONTACT or kind == SWEPT) and math.isnan(scalars["first_onset"]):
        scalars["first_onset"] = t


@numba.njit(cache=True)
def swept_gap(rel: np.ndarray, drift: np.ndarray, reach: float) -> tuple[float, float]:
    """The continuous rule over one step for one obstacle (closed form).

    The obstacle's centre relative to the robot's is ``rel + s drift`` at the fraction
    s of the step: its smallest norm is at ``s* = clip(-rel.drift / |drift|^2, 0, 1)``.

    Args:
        rel: (2,) obstacle centre minus robot centre at the step's start.
        drift: (2,) the change of ``rel`` over the step.
        reach: the radii sum plus the chord error.

    Returns:
        ``(smallest distance minus reach, fraction of the step)``: the fraction at which
        the distance first falls to ``reach`` where it does, else that of the minimum.
    """
    dd = drift[0] * drift[0] + drift[1] * drift[1]
    rd = rel[0] * drift[0] + rel[1] * drift[1]
    s = 0.0
    if dd > 0.0:
        s = min(max(-rd / dd, 0.0), 1.0)
    cx = rel[0] + s * drift[0]
    cy = rel[1] + s * drift[1]
    dist = math.sqrt(cx * cx + cy * cy)
    if dist >= reach:
        return dist - reach, s
    # |rel + s drift| = reach: the smaller root is the moment of entry
    entry = 0.0
    if dd > 0.0:
        disc = rd * rd - dd * ((rel[0] * rel[0] + rel[1] * rel[1]) - reach * reach)
        entry = (-rd - math.sqrt(max(disc, 0.0))) / dd
    return dist - reach, min(max(entry, 0.0), s)


@numba.njit(cache=True)
def check_samples(rule: MonitorRule, state: MonitorState, samples: Snapshots,
                  out: np.ndarray, start: int, quiet_above: float) -> int:
    """Check samples in order, updating ``state`` and writing ``out``; stop at an outcome.

    Args:
        rule: the settings.
        state: the monitor's state (updated).
        samples: the samples, in time order.
        out: (start + n, 4) the records of the samples checked, sample j in row
            ``start + j``: its time, the robot's x, y, the smallest clearance (inf
            without obstacles).
        start: the first row of ``out`` written.
        quiet_above: stop before a sample whose smallest clearance is at or under this
            (m; ``-inf``: never). The scan of a tick rolled out at once uses it: beyond
            it the backend's detector could report a contact the samples do not carry.

    Returns:
        How many samples were checked (and recorded): all, or up to the one with an
        outcome (included), or up to the first under ``quiet_above`` (excluded).
    """
    m = rule.offset.shape[0]
    sc = state.scalars[0]
    clear = np.empty(m)
    swept = np.empty(m)
    frac = np.empty(m)
    rel = np.empty(2)
    drift = np.empty(2)
    n = samples.states.shape[0]
    robot = np.empty(2)
    # the chord error the exact check allows for (reach over the radii sum), which the
    # cheap bound below must allow for too
    slack = 0.0
    for i in range(m):
        slack = max(slack, rule.reach[i] - rule.offset[i])
    t_col, x_col, y_col = rule.columns[0], rule.columns[1], rule.columns[2]
    for j in range(n):
        t = samples.states[j, t_col]
        px = rule.origin[0] + samples.states[j, x_col]
        py = rule.origin[1] + samples.states[j, y_col]
        robot[0] = px
        robot[1] = py
        centres = samples.centres[j]
        # clearances: centre distance minus the radii sum
        lowest = surface_gaps(centres, robot, rule.offset, clear)
        if lowest <= quiet_above:
            return j
        row = start + j
        out[row, 0] = t
        out[row, 1] = px
        out[row, 2] = py
        out[row, 3] = lowest
        if m > 0:
            # the continuous rule: over a step the distance can dip below both ends' by
            # at most half the relative displacement L, so (d0 + d1 - L) / 2 bounds it
            swept_low = lowest
            for i in range(m):
                swept[i] = clear[i]
                frac[i] = 0.0
            if rule.swept and sc["has_prev"]:
                # the farthest any obstacle moved over the step, measured: a law's
                # obstacle or a pedestrian the physics moves, whatever its speed
                farthest = 0.0
                for i in range(m):
                    farthest = max(farthest, math.hypot(centres[i, 0] - state.prev_c[i, 0],
                                                        centres[i, 1] - state.prev_c[i, 1]))
                moved = math.hypot(px - state.prev_p[0], py - state.prev_p[1]) + farthest
                bound = 0.5 * (sc["low_prev"] + lowest - moved) - slack
                if bound < min(sc["swept_min"], rule.tolerance):
                    for i in range(m):
                        rel[0] = state.prev_c[i, 0] - state.prev_p[0]
                        rel[1] = state.prev_c[i, 1] - state.prev_p[1]
                        drift[0] = (centres[i, 0] - state.prev_c[i, 0]) - (px - state.prev_p[0])
                        drift[1] = (centres[i, 1] - state.prev_c[i, 1]) - (py - state.prev_p[1])
                        gap, f = swept_gap(rel, drift, rule.reach[i])
                        frac[i] = f
                        swept[i] = min(gap, clear[i])
                        if swept[i] < swept_low:
                            swept_low = swept[i]
            t_prev = sc["t_prev"] if sc["has_prev"] else t
            state.prev_p[0] = px
            state.prev_p[1] = py
            state.prev_c[:, :] = centres
            sc["t_prev"] = t
            sc["low_prev"] = lowest
            sc["has_prev"] = True
            if lowest < sc["min_clearance"]:
                sc["min_clearance"] = lowest
            if swept_low < sc["swept_min"]:
                sc["swept_min"] = swept_low
            # the detector's contacts
            touching = samples.touching[j]
            contact = False
            first_touch = -1
            was_touching = False
            for i in range(m):
                was_touching = was_touching or state.touching[i]
                if touching[i]:
                    if not contact:
                        first_touch = i
                    contact = True
            if contact:
                sc["contact_time"] += t - t_prev
                sc["max_penetration"] = max(sc["max_penetration"], samples.depth[j])
            # tunnelling: a dip below the radii sum between two samples at neither of
            # which the detector reports the contact
            first_tunnel = -1
            tunnel_time = 0.0
            if swept_low < -rule.tolerance:
                for i in range(m):
                    if swept[i] < -rule.tolerance and not touching[i] \
                            and not state.touching[i]:
                        when = t_prev + frac[i] * (t - t_prev)
                        _event(state, SWEPT, when, i, 0.0)
                        if first_tunnel < 0:
                            first_tunnel = i
                            tunnel_time = when
            if contact and lowest > rule.tolerance:
                _event(state, FALSE_CONTACT, t, -1, 0.0)
            # near misses: once per approach (and the contacts' re-arming, while any
            # obstacle touched is not yet clear again)
            if lowest < rule.near_miss or sc["any_close"] or contact:
                any_close = False
                for i in range(m):
                    close = clear[i] < rule.near_miss
                    if close and not state.was_close[i]:
                        state.approach_low[i] = clear[i]
                        if clear[i] >= 0.0:
                            _event(state, NEAR_MISS, t, i, clear[i])
                    elif close:
                        state.approach_low[i] = min(state.approach_low[i], clear[i])
                    elif state.was_close[i]:  # one slot: an approach opens or closes
                        _event(state, NEAR_MISS_END, t, i, state.approach_low[i])
                    state.was_close[i] = close
                    if clear[i] > CONTACT_REARM:
                        state.touched[i] = False  # clear again: the next touch is new
                    any_close = any_close or close or state.touched[i]
                sc["any_close"] = any_close
            if contact or was_touching:
                for i in range(m):
                    # the solver's contact may break and close again by micrometres while
                    # the obstacle keeps pushing: one onset until the robot is clear again
                    if touching[i] and not state.touching[i] and not state.touched[i]:
                        _event(state, CONTACT, t, i, 0.0)
                    state.touching[i] = touching[i]
                    state.touched[i] = state.touched[i] or touching[i]
                sc["in_contact"] = contact
            hit = first_touch if contact else first_tunnel
            if hit >= 0 and sc["outcome"] == RUNNING and rule.end_on_contact:
                sc["outcome"] = COLLISION
                sc["hit"] = hit
                sc["how"] = TOUCHED if contact else PASSED_THROUGH
                sc["first_collision"] = t if contact else tunnel_time
                return j + 1
            if hit >= 0 and math.isnan(sc["first_collision"]):
                sc["first_collision"] = sc["first_onset"]
        # the goal, and the stuck rule
        dist = math.hypot(rule.goal[0] - px, rule.goal[1] - py)
        if dist <= rule.goal_tolerance and sc["outcome"] == RUNNING:
            sc["outcome"] = GOAL
            return j + 1
        if dist < sc["best_dist"] - rule.progress_eps:
            sc["best_dist"] = dist
            sc["best_time"] = t
        elif t - sc["best_time"] > rule.stuck_window and sc["outcome"] == RUNNING:
            sc["outcome"] = STUCK
            return j + 1
    return n


@numba.njit(cache=True)
def check_fields(rule: tuple, state: tuple, samples: tuple, out: np.ndarray, start: int,
                 quiet_above: float) -> int:
    """:func:`check_samples` with its records given as plain tuples of their fields.

    The entry the stepping calls once a tick (or a step): numba types a plain tuple in
    C, a NamedTuple in Python (several microseconds a call); the records are rebuilt
    here, by name, at no cost.

    Args:
        rule, state, samples: ``tuple(MonitorRule)``, ``tuple(MonitorState)``,
            ``tuple(Snapshots)``.
        out, start, quiet_above: as :func:`check_samples`'s.

    Returns:
        As :func:`check_samples`.
    """
    return check_samples(MonitorRule(*rule), MonitorState(*state), Snapshots(*samples), out,
                         start, quiet_above)
