"""The pedestrians' social-force model (Helbing and Molnar 1995), vectorised over people.

D. Helbing and P. Molnar, "Social force model for pedestrian dynamics", Phys. Rev. E 51,
4282 (1995), doi:10.1103/PhysRevE.51.4282 (arXiv:cond-mat/9805244); "HM eq. n" below is
that paper's equation n. Pedestrian a at r_a with velocity v_a walks toward its current
goal and is repelled by the other pedestrians, the robot, the static obstacles and the
arena's walls. Its acceleration (HM eq. 9 without the attraction and fluctuation terms,
and with the mass left to the physics, which applies ``mass * dv/dt``) is::

    dv_a/dt = (v0_a e_a - v_a) / tau                                   (HM eq. 2)
            + sum_b w(e_a, -f_ab) f_ab                                 (HM eq. 3, 4, 7, 8)
            + sum_B F_aB                                               (HM eq. 5)

- e_a = (g_a - r_a) / |g_a - r_a|, g_a the current goal (HM eq. 1); 0 within
  ``goal_radius`` of it, so that a walker whose goal cycles back onto itself comes to rest.
- f_ab = -grad_r V0 exp(-b / sigma), r = r_a - r_b, with the semi-minor axis of the
  ellipse through a whose foci are b and b's next step, s_b = v_b step_time (HM eq. 4):
  ``2 b = sqrt((|r| + |r - s_b|)^2 - |s_b|^2)``. The gradient is taken in closed form
  (:func:`_ellipse_axis`). b is measured between the centres, as HM 1995 calibrated V0
  and sigma for (their pedestrians are points): the discs' radii enter through MuJoCo's
  contacts, not here (measuring b from the surfaces with the same constants multiplies
  every pair's force by exp((R_a + R_b) / sigma), e^2 for two 0.3 m walkers, and drives
  a crowd to several metres a second). b is every other pedestrian and the robot (its
  own velocity in s_b).
- w(e, f) = 1 where e . f >= |f| cos(phi), else c (HM eq. 7): a source of force outside the
  field of view 2 phi counts c times.
- F_aB = U0 / R exp(-d / R) n (HM eq. 5 with U_aB = U0 exp(-d / R)), d the signed
  distance from the walker's centre to the nearest point of the static circle or the wall
  and n the unit normal there, pointing away from it. HM weight only the pedestrians'
  interactions (eq. 8): borders count whole, wherever they are.
- The speed cap of HM eq. 11-12, v_max = 1.3 v0_a, as a physics can apply it to an
  acceleration: a walker does not choose to go faster than v_max (a shove by a contact
  is MuJoCo's and is not capped). Given the step dt the caller integrates over
  (v <- v + a dt), the acceleration is cut so that w = v + a dt is scaled back to
  max(v_max, |v|) where it is faster (HM eq. 12 on that step): a walker's own forces
  never take it past v_max, nor further past it once a contact has. Without dt (the
  continuous-time rule), once a walker is at v_max the part of its acceleration along
  its velocity is dropped if positive; a finite step then still overshoots v_max by up
  to |a| dt.

Left out: the fluctuation term of HM eq. 10 (the walkers are deterministic: the same world
gives the same walk) and the attraction terms of HM eq. 6 (no friends or shop windows in
the testbed).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = ["DEFAULTS", "Crowd", "SocialForceParams", "Surroundings", "current_targets",
           "next_targets", "social_acceleration"]

#: Below this (m), a length counts as zero: its direction is undefined and its term is 0.
_TINY = 1e-9
#: Below this (m), b counts as 0: (|r| + |q|)^2 - |s|^2 loses b to rounding at ~1e-8 m.
_B_MIN = 1e-6


class SocialForceParams(NamedTuple):
    """The model's constants, with their sources.

    Attributes:
        tau: relaxation time tau_a (s) of the driving term: 0.5 s, HM 1995 (simulations).
        v0: V^0_ab (m^2/s^2), strength of the pedestrian-pedestrian (and robot) potential:
            2.1, HM 1995.
        sigma: sigma (m), its range: 0.3 m, HM 1995.
        step_time: Delta t (s), how far ahead the other's step stretches the ellipse:
            2 s, HM 1995.
        u0: U^0_aB (m^2/s^2), strength of the obstacle and wall potential: 10, HM 1995.
        r_wall: R (m), its range: 0.2 m, HM 1995.
        view_angle_deg: phi (deg), half the field of view (2 phi = 200 deg), HM 1995.
        behind_weight: c, the weight of a force whose source is outside the field of
            view: 0.5, HM 1995.
        goal_radius: a goal counts as reached within this distance (m) of the walker's
            centre. Ours: 0.3 m, a person's body radius (CrowdNav's humans are 0.3 m and
            reach their goal when it is within their radius), below the distance a
            walker at 1.3 m/s covers in the relaxation time (0.65 m), so a goal is
            reached, not merely passed near.
        max_speed_factor: v_max / v0_a, the fastest a walker chooses to go: 1.3, HM 1995
            (eq. 11-12).
    """

    tau: float = 0.5
    v0: float = 2.1
    sigma: float = 0.3
    step_time: float = 2.0
    u0: float = 10.0
    r_wall: float = 0.2
    view_angle_deg: float = 100.0
    behind_weight: float = 0.5
    goal_radius: float = 0.3
    max_speed_factor: float = 1.3


class Crowd(NamedTuple):
    """The pedestrians now.

    Attributes:
        positions: (P, 2) centres r_a (m).
        velocities: (P, 2) velocities v_a (m/s).
        radii: (P,) disc radii R_a (m); the social force does not use them (the bodies'
            extent is MuJoCo's contacts', see the module docstring).
        speeds: (P,) preferred speeds v0_a (m/s).
        targets: (P, 2) each one's current goal (m).
    """

    positions: np.ndarray
    velocities: np.ndarray
    radii: np.ndarray
    speeds: np.ndarray
    targets: np.ndarray


class Surroundings(NamedTuple):
    """What repels the pedestrians besides each other.

    Attributes:
        robot_position: (2,) the robot's centre (m): where it is, not where it plans to be.
        robot_velocity: (2,) its velocity (m/s), which stretches its ellipse.
        robot_radius: its disc radius (m); not used by the social force either.
        static_centres: (S, 2) the static obstacles' centres (m); S may be 0.
        static_radii: (S,) their radii (m).
        bounds: (4,) xmin, ymin, xmax, ymax (m): the arena's four walls.
    """

    robot_position: np.ndarray
    robot_velocity: np.ndarray
    robot_radius: float
    static_centres: np.ndarray
    static_radii: np.ndarray
    bounds: np.ndarray


#: The published constants (the default of :func:`social_acceleration`).
DEFAULTS = SocialForceParams()
#: The walls' inward normals, in the order of :attr:`Surroundings.bounds`, as x + iy.
_WALL_NORMALS = np.array([1.0, 1.0j, -1.0, -1.0j])


def _as_complex(xy: np.ndarray) -> np.ndarray:
    """(n, 2) points as n complex numbers x + iy, without a copy where possible."""
    return np.ascontiguousarray(xy, dtype=float).reshape(-1, 2).view(np.complex128)[:, 0]


def _ellipse_axis(r: np.ndarray, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """HM eq. 4's semi-minor axis b and its gradient with respect to r, in closed form.

    ``2 b = sqrt((|r| + |q|)^2 - |s|^2)``, q = r - s. Differentiating,
    ``db/dr = (|r| + |q|) / (4 b) (r/|r| + q/|q|)`` (with s = 0: b = |r|, db/dr = r/|r|).
    Where b is 0 (a on the segment from b to b's next step: in b's way) the gradient has
    no limit (it points sideways, to either side of the segment); there it is taken as
    r/|r|, its direction and length where s = 0, so that a walker standing in another's
    way is pushed on ahead of it rather than not at all.

    Args:
        r: r_a - r_b as complex x + iy, any shape.
        step: s = v_b step_time as complex, broadcastable against r.

    Returns:
        b (real) and db/dr (complex), of the broadcast shape.
    """
    q = r - step
    nr, nq = np.abs(r), np.abs(q)
    total = nr + nq
    two_b = np.sqrt(np.maximum(total * total - (step * step.conj()).real, 0.0))  # HM eq. 4
    away = r / np.maximum(nr, _TINY)
    grad = np.where(two_b > 2.0 * _B_MIN,
                    total / (2.0 * np.maximum(two_b, _B_MIN)) * (away + q / np.maximum(nq, _TINY)),
                    away)
    return 0.5 * two_b, grad


def social_acceleration(crowd: Crowd, around: Surroundings,
                        params: SocialForceParams = DEFAULTS, dt: float = 0.0) -> np.ndarray:
    """Each pedestrian's dv/dt under the social forces (HM 1995 eq. 1-5, 7-9).

    The robot repels like one more pedestrian (its own velocity stretches its ellipse) and
    is not pushed here: it is the robot. No fluctuation; the speed cap as the module
    docstring says. The simulator applies ``mass * dv/dt`` as a force.

    Args:
        crowd: the pedestrians now (P of them, P may be 0).
        around: the robot, the static obstacles and the walls.
        params: the model's constants (default :data:`DEFAULTS`, HM 1995's).
        dt: the step (s) the caller integrates the acceleration over, v <- v + a dt
            (the physics timestep), for the speed cap to hold on that step; 0 (default):
            the continuous-time cap, which a finite step overshoots by up to |a| dt.

    Returns:
        (P, 2) accelerations (m/s^2).
    """
    xy = np.ascontiguousarray(crowd.positions, dtype=float).reshape(-1, 2)
    pos = _as_complex(xy)  # 2-D vectors as x + iy from here on
    vel = _as_complex(crowd.velocities)
    n = len(pos)

    # HM eq. 1: the desired direction e_a, 0 within goal_radius of the goal.
    to_goal = _as_complex(crowd.targets) - pos
    dist = np.abs(to_goal)
    e = to_goal / np.maximum(dist, _TINY)
    e[dist <= params.goal_radius] = 0.0
    # HM eq. 2: relaxation toward the desired velocity v0_a e_a.
    acc = (np.asarray(crowd.speeds, dtype=float).reshape(-1) * e - vel) / params.tau

    # HM eq. 3-4: every other pedestrian and the robot (last column) repel through
    # V_ab = V0 exp(-b / sigma), b the semi-minor axis of the ellipse of centres HM 1995
    # calibrated V0 and sigma with; f_ab = -dV/db db/dr = V0/sigma exp(-b/sigma) db/dr.
    src = np.concatenate((pos, _as_complex(around.robot_position)))
    src_vel = np.concatenate((vel, _as_complex(around.robot_velocity)))
    b, grad = _ellipse_axis(pos[:, None] - src, params.step_time * src_vel)
    mag = np.exp(-b / params.sigma)
    mag.flat[::n + 2] = 0.0  # the diagonal (a, a): no one repels themself
    f = (params.v0 / params.sigma) * mag * grad
    # HM eq. 7-8: w = 1 where the source, in direction -f, is in the field of view:
    # e_a . (-f) >= |f| cos(phi), e . f being Re(conj(e) f).
    cos_phi = math.cos(math.radians(params.view_angle_deg))
    seen = (e.conj()[:, None] * f).real <= -cos_phi * np.abs(f)
    acc += (np.where(seen, 1.0, params.behind_weight) * f).sum(axis=1)

    # HM eq. 5 with U = U0 exp(-d/R): (U0/R) exp(-d/R) along the normal, away from the
    # border, d the signed distance from the walker's centre to the nearest border point.
    k = params.u0 / params.r_wall
    bounds = np.asarray(around.bounds, dtype=float).reshape(4)
    to_wall = np.concatenate((xy - bounds[:2], bounds[2:] - xy), axis=1)  # x-xmin, .., ymax-y
    acc += k * np.exp(-to_wall / params.r_wall) @ _WALL_NORMALS
    centres = _as_complex(around.static_centres)
    if len(centres):
        rel = pos[:, None] - centres  # (P, S) from each circle's centre to the walker
        d_c = np.abs(rel)
        rim = np.asarray(around.static_radii, dtype=float).reshape(-1)
        acc += (k * np.exp((rim - d_c) / params.r_wall) / np.maximum(d_c, _TINY)
                * rel).sum(axis=1)
    # HM eq. 11-12: a walker does not choose to go faster than v_max = 1.3 v0 (a shove
    # by a contact is MuJoCo's, and is not capped: the limit is max(v_max, |v|)).
    speed = np.abs(vel)
    v_max = params.max_speed_factor * np.asarray(crowd.speeds, dtype=float).reshape(-1)
    if dt > 0.0:
        # HM eq. 12 on the step: w = v + a dt scaled back to the limit where faster.
        w = vel + dt * acc
        limit = np.maximum(v_max, speed)
        fast = np.abs(w)
        over = fast > limit
        acc[over] = (w[over] * (limit[over] / fast[over]) - vel[over]) / dt
    else:
        # in continuous time: at v_max, the part of a along v is dropped if positive.
        heading = vel / np.maximum(speed, _TINY)
        along = (acc * heading.conj()).real
        over = (speed >= v_max) & (along > 0.0)
        acc[over] -= along[over] * heading[over]
    return np.stack((acc.real, acc.imag), axis=1)


def _flat_goals(goals: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ragged goal lists as one (sum G_a, 2) array, each one's offset and count."""
    counts = np.fromiter(map(len, goals), dtype=int, count=len(goals))
    if len(goals) and counts.min() < 1:
        raise ValueError("every pedestrian needs at least one goal")
    flat = (np.concatenate(goals, axis=0, dtype=float).reshape(-1, 2) if len(goals)
            else np.zeros((0, 2)))
    offsets = np.cumsum(counts) - counts
    return flat, offsets, counts


def current_targets(goal_index: np.ndarray, goals: list[np.ndarray]) -> np.ndarray:
    """Each pedestrian's current goal, for :attr:`Crowd.targets`.

    Args:
        goal_index: (P,) each one's goal index (as :func:`next_targets` returns).
        goals: goals[a] is pedestrian a's (G_a, 2) list of goals.

    Returns:
        (P, 2) the goals goals[a][goal_index[a]].
    """
    flat, offsets, counts = _flat_goals(goals)
    return flat[offsets + np.asarray(goal_index, dtype=int).reshape(-1) % np.maximum(counts, 1)]


def next_targets(positions: np.ndarray, goal_index: np.ndarray, goals: list[np.ndarray],
                 goal_radius: float) -> np.ndarray:
    """Each pedestrian's goal index, advanced (cycled) where its current goal is reached.

    A goal is reached when the walker's centre is within ``goal_radius`` of it; the index
    then moves to the next goal, and from the last back to the first. One step per call.

    Args:
        positions: (P, 2) the pedestrians' centres.
        goal_index: (P,) each one's current goal index.
        goals: goals[a] is pedestrian a's (G_a, 2) list of goals, G_a >= 1.
        goal_radius: the reach (m), :attr:`SocialForceParams.goal_radius`.

    Returns:
        (P,) int goal indices.
    """
    flat, offsets, counts = _flat_goals(goals)
    index = np.asarray(goal_index, dtype=int).reshape(-1) % np.maximum(counts, 1)
    gap = np.asarray(positions, dtype=float).reshape(-1, 2) - flat[offsets + index]
    reached = np.hypot(gap[:, 0], gap[:, 1]) <= goal_radius
    return np.where(reached, (index + 1) % np.maximum(counts, 1), index)
