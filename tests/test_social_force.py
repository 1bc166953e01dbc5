"""The pedestrians' social force (Helbing and Molnar 1995): each term by hand, then walks.

HM eq. n is equation n of D. Helbing and P. Molnar, Phys. Rev. E 51, 4282 (1995). The
expected numbers are worked in each test from the formulas (docs/pedestrians.md), with
the published constants: tau 0.5 s, V0 2.1 m^2/s^2, sigma 0.3 m, Delta t 2 s,
U0 10 m^2/s^2, R 0.2 m, phi 100 deg, c 0.5, v_max = 1.3 v0. Every distance is from the
walker's centre, as HM calibrated the constants for (their pedestrians are points): the
pair potential is V0 exp(-b / sigma), b between the centres; a wall or an obstacle
repels with U0/R exp(-d / R), d from the centre to its nearest point. The radii do not
enter the social force (MuJoCo's contacts keep the discs apart in the simulator).
"""

import math

import numpy as np
import pytest

from world.social_force import (
    Crowd,
    SocialForceParams,
    Surroundings,
    current_targets,
    next_targets,
    social_acceleration,
)

P = SocialForceParams()
FAR = 1000.0  # the walls and the robot this far away add exactly 0 (exp underflows)
NO_STATICS = (np.zeros((0, 2)), np.zeros(0))


def _around(robot=(FAR, FAR), robot_velocity=(0.0, 0.0), robot_radius=0.3,
            statics=NO_STATICS, bounds=(-FAR, -FAR, FAR, FAR)):
    return Surroundings(np.array(robot, float), np.array(robot_velocity, float), robot_radius,
                        np.asarray(statics[0], float), np.asarray(statics[1], float),
                        np.array(bounds, float))


def _crowd(positions, velocities, radii, speeds, targets):
    return Crowd(*(np.array(x, float) for x in (positions, velocities, radii, speeds, targets)))


def _standing(position, radius=0.3):
    """A pedestrian who stays put (velocity 0, goal under its feet): no driving term."""
    return _crowd([position], [(0.0, 0.0)], [radius], [1.0], [position])


def _pair_force(ra, rb, vb):
    """f_ab by hand (HM eq. 3-4): V0/sigma exp(-b/sigma) db/dr, r = r_a - r_b."""
    rx, ry = ra[0] - rb[0], ra[1] - rb[1]
    sx, sy = vb[0] * P.step_time, vb[1] * P.step_time
    qx, qy = rx - sx, ry - sy
    nr, nq = math.hypot(rx, ry), math.hypot(qx, qy)
    b = 0.5 * math.sqrt((nr + nq) ** 2 - (sx * sx + sy * sy))
    g = (nr + nq) / (4.0 * b)
    mag = P.v0 / P.sigma * math.exp(-b / P.sigma)
    return mag * g * (rx / nr + qx / nq), mag * g * (ry / nr + qy / nq)


def _weight(e, f):
    """HM eq. 7 with the source in direction -f."""
    seen = -(e[0] * f[0] + e[1] * f[1]) >= math.hypot(*f) * math.cos(math.radians(100.0))
    return 1.0 if seen else 0.5


# --- each term, by hand ------------------------------------------------------------------

def test_two_pedestrians_facing_each_other_by_hand():
    # a at (0, 0) walks +x at 1 m/s (prefers 1.3) to (10, 0); b at (3, 0.4) walks toward
    # a at (-0.8, 0.1) m/s (prefers 1.2) to (-10, 0.4). Both below 1.3 v0: no cap.
    crowd = _crowd([(0, 0), (3, 0.4)], [(1, 0), (-0.8, 0.1)], [0.25, 0.3], [1.3, 1.2],
                   [(10, 0), (-10, 0.4)])
    acc = social_acceleration(crowd, _around())

    # on a: r = a - b = (-3, -0.4); b's step s = 2 (-0.8, 0.1) = (-1.6, 0.2);
    # q = r - s = (-1.4, -0.6); |r| = sqrt(9.16), |q| = sqrt(2.32), |s|^2 = 2.6.
    nr, nq = math.sqrt(9.16), math.sqrt(2.32)
    b = 0.5 * math.sqrt((nr + nq) ** 2 - 2.6)  # HM eq. 4, between the centres
    mag = 2.1 / 0.3 * math.exp(-b / 0.3)  # -dV/db
    g = (nr + nq) / (4 * b)  # db/dr = g (r/|r| + q/|q|)
    fx, fy = mag * g * (-3 / nr - 1.4 / nq), mag * g * (-0.4 / nr - 0.6 / nq)
    assert fx < 0 and -(1 * fx) >= math.hypot(fx, fy) * math.cos(math.radians(100))  # b in view
    drive = ((1.3 * 1 - 1) / 0.5, (0 - 0) / 0.5)  # e_a = (1, 0)
    assert acc[0] == pytest.approx([drive[0] + fx, drive[1] + fy], abs=1e-9)

    # on b: r = b - a = (3, 0.4); a's step s = (2, 0); q = (1, 0.4); |s|^2 = 4.
    nr, nq = math.sqrt(9.16), math.sqrt(1.16)
    b = 0.5 * math.sqrt((nr + nq) ** 2 - 4)
    mag = 2.1 / 0.3 * math.exp(-b / 0.3)
    g = (nr + nq) / (4 * b)
    fx, fy = mag * g * (3 / nr + 1 / nq), mag * g * (0.4 / nr + 0.4 / nq)
    assert fx > 0 and -(-1 * fx) >= math.hypot(fx, fy) * math.cos(math.radians(100))
    drive = ((1.2 * -1 - -0.8) / 0.5, (0 - 0.1) / 0.5)  # e_b = (-1, 0)
    assert acc[1] == pytest.approx([drive[0] + fx, drive[1] + fy], abs=1e-9)
    # the two forces are not opposite: each ellipse stretches along the other's step
    assert not np.allclose(acc[0] - [0.6, 0.0], -(acc[1] - [-0.8, -0.2]), atol=1e-3)
    # the radii do not enter the social force: other discs, the same accelerations
    crowd = crowd._replace(radii=np.array([0.1, 0.5]))
    assert social_acceleration(crowd, _around()) == pytest.approx(acc, abs=1e-12)


def test_two_standing_walkers_repel_by_their_centre_distance():
    # neither moves (s = 0): b = |r| = 1.1 m between the centres, db/dr = r/|r|: each is
    # pushed 7 exp(-1.1/0.3) = 0.179 m/s^2 straight away from the other, whatever the radii
    crowd = _crowd([(0, 0), (1.1, 0)], [(0, 0), (0, 0)], [0.2, 0.3], [1.0, 1.0],
                   [(0, 0), (1.1, 0)])
    acc = social_acceleration(crowd, _around())
    assert acc[0] == pytest.approx([-7 * math.exp(-1.1 / 0.3), 0.0], abs=1e-12)
    assert acc[1] == pytest.approx([7 * math.exp(-1.1 / 0.3), 0.0], abs=1e-12)


def test_the_driving_term_alone_relaxes_toward_the_preferred_velocity():
    # HM eq. 1-2: e = (3, 4)/5; (1.5 e - v)/0.5 with v = (0.2, -0.1).
    crowd = _crowd([(0, 0)], [(0.2, -0.1)], [0.3], [1.5], [(3, 4)])
    acc = social_acceleration(crowd, _around())
    assert acc[0] == pytest.approx([(0.9 - 0.2) / 0.5, (1.2 + 0.1) / 0.5], abs=1e-12)
    # at the goal (within goal_radius) e = 0: it brakes, -v/tau
    crowd = _crowd([(2.9, 3.9)], [(0.2, -0.1)], [0.3], [1.5], [(3, 4)])
    assert social_acceleration(crowd, _around())[0] == pytest.approx([-0.4, 0.2], abs=1e-12)
    # integrated, v(t) = v0 e + (v(0) - v0 e) exp(-t / tau): after 1 s the gap is e^-2
    # of the first; the goal far along e so that e does not turn
    pos, vel = np.zeros(2), np.array([0.2, -0.1])
    for _ in range(1000):
        crowd = _crowd([pos], [vel], [0.3], [1.5], [(3e6, 4e6)])
        vel = vel + 0.001 * social_acceleration(crowd, _around())[0]
        pos = pos + 0.001 * vel
    expected = np.array([0.9, 1.2]) + (np.array([0.2, -0.1]) - [0.9, 1.2]) * math.exp(-2)
    assert vel == pytest.approx(expected, abs=2e-3)


@pytest.mark.parametrize(("position", "normal"), [
    ((-5 + 0.4, 0.5), (1, 0)),   # the xmin wall at -5
    ((0.5, -6 + 0.4), (0, 1)),   # the ymin wall at -6
    ((6 - 0.4, 0.5), (-1, 0)),   # the xmax wall at 6
    ((0.5, 7 - 0.4), (0, -1)),   # the ymax wall at 7
])
def test_a_wall_at_centre_distance_d_pushes_along_its_normal(position, normal):
    # HM eq. 5: U0/R exp(-d/R) = 50 exp(-2) for the walker's centre d = 0.4 m from the
    # wall, whatever its radius; the other walls are 5.5 m or more away:
    # 50 exp(-5.5/0.2) < 1e-10
    for radius in (0.3, 0.1):
        acc = social_acceleration(_standing(position, radius), _around(bounds=(-5, -6, 6, 7)))
        assert acc[0] == pytest.approx(50 * math.exp(-2) * np.array(normal), abs=1e-9)


def test_a_static_obstacle_pushes_along_the_normal_from_its_centre():
    # obstacle at (1, 2), radius 0.5; the walker's centre 1.05 m from its centre along
    # (0.6, -0.8): d = 1.05 - 0.5 = 0.55 m to its surface, push 50 exp(-2.75) along
    # (0.6, -0.8), whatever the walker's radius
    where = (1 + 0.6 * 1.05, 2 - 0.8 * 1.05)
    for radius in (0.3, 0.1):
        acc = social_acceleration(_standing(where, radius), _around(statics=([(1, 2)], [0.5])))
        assert acc[0] == pytest.approx(50 * math.exp(-2.75) * np.array([0.6, -0.8]),
                                       abs=1e-12)
    # its centre inside the circle (d = 0.4 - 0.5 = -0.1 m) it pushes harder, still
    # outward: 50 exp(0.5)
    where = (1 + 0.6 * 0.4, 2 - 0.8 * 0.4)
    acc = social_acceleration(_standing(where), _around(statics=([(1, 2)], [0.5])))
    assert acc[0] == pytest.approx(50 * math.exp(0.5) * np.array([0.6, -0.8]), abs=1e-12)


@pytest.mark.parametrize(("bearing_deg", "weight"), [(0, 1.0), (60, 1.0), (95, 1.0),
                                                    (105, 0.5), (150, 0.5), (180, 0.5)])
def test_field_of_view_a_neighbour_behind_counts_c(bearing_deg, weight):
    # a walks +x at its preferred speed (no driving term, below the cap); b stands 1 m
    # away at the bearing: its force on a is 7 exp(-1/0.3) away from b, times w
    # (HM eq. 7), w = 1 within phi = 100 deg of e_a = (1, 0), else c = 0.5
    u = (math.cos(math.radians(bearing_deg)), math.sin(math.radians(bearing_deg)))
    crowd = _crowd([(0, 0), u], [(1.3, 0), (0, 0)], [0.3, 0.3], [1.3, 1.0], [(50, 0), u])
    acc = social_acceleration(crowd, _around())
    mag = 7 * math.exp(-1 / 0.3)
    assert acc[0] == pytest.approx([-weight * mag * u[0], -weight * mag * u[1]], abs=1e-12)


def test_the_robot_repels_like_a_pedestrian_with_its_velocity_and_is_not_pushed():
    walker = ([(0, 0)], [(1.0, 0.2)], [0.3], [1.3], [(8, 0)])
    robot = dict(robot=(1.5, 0.5), robot_velocity=(-0.6, 0.1), robot_radius=0.25)
    acc = social_acceleration(_crowd(*walker), _around(**robot))
    assert acc.shape == (1, 2)  # the robot gets no row: it is not pushed
    # by hand: the robot's ellipse stretched by its own step, b between the centres
    f = _pair_force((0, 0), (1.5, 0.5), (-0.6, 0.1))
    drive = ((1.3 - 1.0) / 0.5, (0 - 0.2) / 0.5)
    assert acc[0] == pytest.approx([drive[0] + f[0], drive[1] + f[1]], abs=1e-9)
    # the same as a pedestrian there with the robot's velocity
    two = _crowd([(0, 0), (1.5, 0.5)], [(1.0, 0.2), (-0.6, 0.1)], [0.3, 0.25], [1.3, 1.0],
                 [(8, 0), (1.5, 0.5)])
    assert social_acceleration(two, _around())[0] == pytest.approx(acc[0], abs=1e-12)
    # and its radius does not enter (its body is MuJoCo's)
    robot["robot_radius"] = 0.6
    assert social_acceleration(_crowd(*walker), _around(**robot)) == pytest.approx(acc, abs=1e-12)


def test_a_walker_standing_in_anothers_way_is_pushed_on_ahead():
    # a walks +x at 1 m/s: its step (2, 0) covers b standing at (1, 0), where the ellipse
    # collapses (b = 0, no gradient); b is pushed straight away from a instead, at the
    # potential's full slope: 7 exp(-0/0.3) = 7
    crowd = _crowd([(0, 0), (1, 0)], [(1, 0), (0, 0)], [0.3, 0.3], [1.0, 1.0],
                   [(9, 0), (1, 0)])
    assert social_acceleration(crowd, _around())[1] == pytest.approx([7.0, 0.0], abs=1e-9)
    # off the line by a millimetre the true gradient pushes b sideways, out of the way
    crowd = _crowd([(0, 0), (1, 0.001)], [(1, 0), (0, 0)], [0.3, 0.3], [1.0, 1.0],
                   [(9, 0), (1, 0.001)])
    acc = social_acceleration(crowd, _around())[1]
    assert acc[1] > 10 * abs(acc[0])
    # two walkers on the same spot, and no walkers at all: finite, no NaN
    crowd = _crowd([(1, 1), (1, 1)], [(0.5, 0), (0, 0)], [0.3] * 2, [1.3] * 2, [(5, 0)] * 2)
    assert np.isfinite(social_acceleration(crowd, _around())).all()
    assert np.isfinite(social_acceleration(crowd, _around(), dt=0.005)).all()
    empty = _crowd(np.zeros((0, 2)), np.zeros((0, 2)), [], [], np.zeros((0, 2)))
    assert social_acceleration(empty, _around()).shape == (0, 2)


# --- the speed cap (HM eq. 11-12), v_max = 1.3 v0 ----------------------------------------

# a walks +x to (50, 0), preferring 1.3 m/s: v_max = 1.69 m/s. b stands behind it at
# (-0.3, -0.1): r = a - b = (0.3, 0.1), b = |r| = sqrt(0.1); b is at 198 deg, outside the
# field of view (c = 0.5): the push is 0.5 * 7 exp(-sqrt(0.1)/0.3) along r/|r|, forward.
_PUSH = 3.5 * math.exp(-math.sqrt(0.1) / 0.3)
_PUSH_XY = (_PUSH * 0.3 / math.sqrt(0.1), _PUSH * 0.1 / math.sqrt(0.1))  # (1.157, 0.386)


def _pushed_from_behind(speed):
    return _crowd([(0, 0), (-0.3, -0.1)], [(speed, 0), (0, 0)], [0.3, 0.3], [1.3, 1.0],
                  [(50, 0), (-0.3, -0.1)])


def test_a_walker_below_the_cap_is_pushed_faster_by_a_neighbour_behind():
    # at its preferred 1.3 m/s (no driving term) the whole push counts, forward included
    for dt in (0.0, 0.005):
        acc = social_acceleration(_pushed_from_behind(1.3), _around(), dt=dt)[0]
        assert acc == pytest.approx(_PUSH_XY, abs=1e-12)
        assert acc[0] > 1.0


def test_a_walker_at_the_cap_gains_no_speed_from_a_neighbour_behind():
    # at 1.3 v0 = 1.69 m/s: drive (1.3 - 1.69)/0.5 = -0.78 along x, plus the push:
    # along v, 1.157 - 0.78 = 0.377 > 0. The continuous-time cap drops it: (0, 0.386)
    v_max = 1.3 * 1.3
    crowd = _pushed_from_behind(v_max)
    acc = social_acceleration(crowd, _around())[0]
    assert acc == pytest.approx([0.0, _PUSH_XY[1]], abs=1e-12)
    # on a step dt = 0.005 (HM eq. 12): w = v + a dt = (1.69 + 0.377 dt, 0.386 dt) is
    # faster than 1.69, so it is scaled back to 1.69: a = (1.69 w/|w| - v) / dt
    dt = 0.005
    wx, wy = v_max + (_PUSH_XY[0] - 0.78) * dt, _PUSH_XY[1] * dt
    scale = v_max / math.hypot(wx, wy)
    acc = social_acceleration(crowd, _around(), dt=dt)[0]
    assert acc == pytest.approx([(scale * wx - v_max) / dt, scale * wy / dt], abs=1e-9)
    assert acc[0] <= 0.0  # no speed gained along its velocity
    assert math.hypot(v_max + acc[0] * dt, acc[1] * dt) == pytest.approx(v_max, abs=1e-12)
    # no cap (an unreachable v_max): the same walker is pushed on, faster
    free = social_acceleration(crowd, _around(), P._replace(max_speed_factor=1e9), dt=dt)[0]
    assert free == pytest.approx([_PUSH_XY[0] - 0.78, _PUSH_XY[1]], abs=1e-12)


def test_a_walker_shoved_past_the_cap_is_not_snapped_back():
    # a contact left a at 2 m/s > v_max: its own forces slow it at the driving term's
    # rate, (1.3 - 2)/0.5 = -1.4 plus the push 1.157, not down to 1.69 in one step
    crowd = _pushed_from_behind(2.0)
    expected = [_PUSH_XY[0] - 1.4, _PUSH_XY[1]]
    assert social_acceleration(crowd, _around())[0] == pytest.approx(expected, abs=1e-12)
    assert social_acceleration(crowd, _around(), dt=0.005)[0] == pytest.approx(expected,
                                                                              abs=1e-12)


# --- one call for the crowd = the terms summed one pair at a time ------------------------

def test_vectorised_equals_the_sum_of_pairwise_terms():
    rng = np.random.default_rng(np.random.SeedSequence(39))
    n = 12
    pos = rng.uniform(1, 9, (n, 2))
    vel = rng.normal(0, 0.8, (n, 2))
    radii = rng.uniform(0.2, 0.35, n)
    speeds = rng.uniform(0.8, 1.6, n)
    targets = rng.uniform(0, 10, (n, 2))
    # walkers 0-3 at 1.4 v0 toward their goals, walkers 4-7 0.25 m behind them: shoved
    # on past the cap (which drops that shove) or not, as the sums fall
    heading = targets[:4] - pos[:4]
    heading /= np.hypot(heading[:, 0], heading[:, 1])[:, None]
    vel[:4] = 1.4 * speeds[:4, None] * heading
    pos[4:8] = pos[:4] - 0.25 * heading
    statics = (rng.uniform(1, 9, (3, 2)), rng.uniform(0.2, 0.6, 3))
    robot, robot_vel, robot_r = (5.0, 5.0), (0.4, -0.3), 0.3
    bounds = (0.0, 0.0, 10.0, 10.0)
    crowd = Crowd(pos, vel, radii, speeds, targets)
    around = _around(robot, robot_vel, robot_r, statics, bounds)
    acc = social_acceleration(crowd, around)
    dt = 0.05
    stepped = social_acceleration(crowd, around, dt=dt)
    behind = capped = capped_step = 0
    for a in range(n):
        ax, ay = targets[a, 0] - pos[a, 0], targets[a, 1] - pos[a, 1]
        dist = math.hypot(ax, ay)
        e = (ax / dist, ay / dist) if dist > 0.3 else (0.0, 0.0)
        total = [(speeds[a] * e[0] - vel[a, 0]) / 0.5, (speeds[a] * e[1] - vel[a, 1]) / 0.5]
        others = [(pos[b], vel[b]) for b in range(n) if b != a]
        for rb, vb in [*others, (robot, robot_vel)]:
            f = _pair_force(pos[a], rb, vb)
            w = _weight(e, f)
            behind += w == 0.5
            total[0] += w * f[0]
            total[1] += w * f[1]
        for c, rad in zip(*statics, strict=True):
            dx, dy = pos[a, 0] - c[0], pos[a, 1] - c[1]
            d_c = math.hypot(dx, dy)
            push = 50 * math.exp(-(d_c - rad) / 0.2)  # centre to the circle's surface
            total[0] += push * dx / d_c
            total[1] += push * dy / d_c
        x, y = pos[a]  # centre to each wall
        total[0] += 50 * (math.exp(-x / 0.2) - math.exp(-(10 - x) / 0.2))
        total[1] += 50 * (math.exp(-y / 0.2) - math.exp(-(10 - y) / 0.2))
        # the cap on a step: w = v + a dt scaled back to max(1.3 v0, |v|) where faster
        speed, v_max = math.hypot(*vel[a]), 1.3 * speeds[a]
        wx, wy = vel[a, 0] + dt * total[0], vel[a, 1] + dt * total[1]
        limit = max(v_max, speed)
        step = total
        if math.hypot(wx, wy) > limit:
            capped_step += 1
            k = limit / math.hypot(wx, wy)
            step = [(k * wx - vel[a, 0]) / dt, (k * wy - vel[a, 1]) / dt]
        assert stepped[a] == pytest.approx(step, rel=1e-9, abs=1e-9), a
        # the continuous-time cap: at 1.3 v0 or faster, a positive part along v dropped
        hx, hy = vel[a, 0] / speed, vel[a, 1] / speed
        along = total[0] * hx + total[1] * hy
        if speed >= v_max and along > 0:
            capped += 1
            total = [total[0] - along * hx, total[1] - along * hy]
        assert acc[a] == pytest.approx(total, rel=1e-9, abs=1e-9), a
    # some sources were behind their walker, some walkers capped: all of it was tested
    assert behind > 0 and capped > 0 and capped_step > 0


# --- goals in turn -----------------------------------------------------------------------

def test_next_targets_advances_within_the_radius_and_cycles():
    goals = [np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[1.0, 1.0]]),
             np.array([[2.0, 2.0], [3.0, 3.0], [4.0, 4.0]])]
    positions = np.array([[4.8, 0.1], [1.0, 1.29], [2.0, 2.31]])
    index = next_targets(positions, np.array([1, 0, 0]), goals, 0.3)
    # 0: at its last goal (0.22 m away): back to the first; 1: its only goal: stays 0;
    # 2: 0.31 m from its goal: not yet
    assert index.tolist() == [0, 0, 0]
    assert next_targets(positions, np.array([0, 0, 2]), goals, 0.3).tolist() == [0, 0, 2]
    assert next_targets(np.array([[0, 0.2], [9, 9], [2.1, 2.1]]), np.array([0, 0, 0]),
                        goals, 0.3).tolist() == [1, 0, 1]
    assert current_targets(np.array([1, 0, 2]), goals).tolist() == [[5, 0], [1, 1], [4, 4]]


# --- walks: semi-implicit Euler, dt 0.005, no MuJoCo (so no contacts) ---------------------

def _walk(pos, speeds, goals, around, seconds, params=P, dt=0.005):
    """Integrate the crowd: v += a dt (the cap on that step), then x += v dt; the goal
    index by next_targets. Returns the positions and the velocities at every step."""
    pos = np.array(pos, float)
    vel = np.zeros_like(pos)
    radii = np.full(len(pos), 0.3)
    index = np.zeros(len(pos), int)
    track, speeds_now, indices = [], [], []
    for _ in range(int(round(seconds / dt))):
        index = next_targets(pos, index, goals, P.goal_radius)
        crowd = Crowd(pos, vel, radii, np.array(speeds, float), current_targets(index, goals))
        vel = vel + dt * social_acceleration(crowd, around, params, dt=dt)
        pos = pos + dt * vel
        track.append(pos)
        speeds_now.append(np.hypot(vel[:, 0], vel[:, 1]))
        indices.append(index)
    return np.array(track), np.array(speeds_now), np.array(indices)


def test_a_walker_goes_round_a_static_obstacle_and_reaches_its_goal():
    # the obstacle (radius 0.5) sits 0.1 m off the straight line from (0, 0) to (6, 0);
    # the walker's disc (0.3) must never enter it: the social force alone keeps it out
    # (its centre came to 0.44 m from the obstacle's surface)
    around = _around(statics=([(3.0, 0.1)], [0.5]), bounds=(-2, -4, 8, 4))
    track, _, _ = _walk([(0, 0)], [1.3], [np.array([[6.0, 0.0]])], around, 20.0)
    path = track[:, 0]
    surface = np.hypot(path[:, 0] - 3.0, path[:, 1] - 0.1) - 0.5 - 0.3
    assert surface.min() > 0.0  # never inside
    beside = np.argmin(np.abs(path[:, 0] - 3.0))
    assert path[beside, 1] < 0.1 - 0.8  # it went round, on the side the offset leaves open
    assert np.hypot(path[:, 0] - 6.0, path[:, 1]).min() < P.goal_radius


def test_two_crossing_walkers_keep_their_centres_apart_pass_and_both_arrive():
    # a from (-4, 0) to (4, 0) at 1.3 m/s, b from (0, -4 * 1.1/1.3) to (0, 4) at 1.1 m/s:
    # alone, each covers v0 (t - tau (1 - exp(-t/tau))) from rest, so both would reach
    # the origin at the same instant (centres 0 apart). The social force holds them
    # off: at their closest their centres were 0.18 m apart (b between centres V0
    # exp(-b/sigma) / sigma there is 7 exp(-0.6) = 3.8 m/s^2, beyond the driving term's
    # 2.6 m/s^2 at most); 0.15 m leaves room for the integrator. The discs (0.6 m) do
    # overlap here: in the simulator MuJoCo's contacts keep them apart.
    around = _around(bounds=(-6, -6, 6, 6))
    starts, ends = [(-4, 0), (0, -4 * 1.1 / 1.3)], [(4, 0), (0, 4)]
    goals = [np.array([end], float) for end in ends]
    track, _, _ = _walk(starts, [1.3, 1.1], goals, around, 20.0)
    centres = np.hypot(*(track[:, 0] - track[:, 1]).T)
    assert centres.min() > 0.15
    assert np.hypot(*(track[-1] - ends).T).max() < P.goal_radius
    # they passed each other (a crossed b's line x = 0, b crossed a's y = 0) and did meet
    assert track[-1, 0, 0] > 0 and track[-1, 1, 1] > 0
    assert centres.min() < 1.5


def test_two_walkers_head_on_step_aside_without_touching():
    # face to face on lines 5 cm apart: each steps to the side the offset opens and the
    # discs never touch (the elliptical force acts from metres ahead: their centres
    # came no closer than 0.98 m)
    around = _around(bounds=(-6, -6, 6, 6))
    starts, ends = [(-4, 0), (4, 0.05)], [(4, 0), (-4, 0.05)]
    goals = [np.array([end], float) for end in ends]
    track, _, _ = _walk(starts, [1.3, 1.1], goals, around, 20.0)
    centres = np.hypot(*(track[:, 0] - track[:, 1]).T)
    assert centres.min() > 0.6
    closest = np.argmin(centres)
    assert track[closest, 0, 1] < 0 < 0.05 < track[closest, 1, 1]
    assert np.hypot(*(track[-1] - ends).T).max() < P.goal_radius


def test_a_circle_of_twenty_crossing_walkers_never_exceeds_the_speed_cap():
    # 20 walkers on a circle of radius 4 m, each to the opposite point, preferred speeds
    # 1.0-1.5 m/s, starts off the circle by up to 5 cm (else the symmetry would hold
    # them in a jam). The crowd at the centre shoves them on: without the cap some go
    # faster than 1.3 v0 (2.2 v0 measured), and with the continuous-time cap alone
    # (social_acceleration without dt) a step still overshoots it (1.375 v0 measured).
    # With the cap on the step, none does by its own forces (there are no contacts here).
    n = 20
    rng = np.random.default_rng(np.random.SeedSequence(3920))
    angle = 2 * np.pi * np.arange(n) / n
    circle = 4.0 * np.stack((np.cos(angle), np.sin(angle)), axis=1)
    starts = circle + rng.uniform(-0.05, 0.05, (n, 2))
    goals = [np.array([-point]) for point in circle]
    speeds = rng.uniform(1.0, 1.5, n)
    track, fast, _ = _walk(starts, speeds, goals, _around(), 20.0)
    assert (fast <= 1.3 * speeds + 1e-6).all()
    # every one of them arrived (came within the goal radius of its goal)
    to_goal = np.hypot(*(track - -circle).transpose(2, 0, 1))
    assert (to_goal.min(axis=0) < P.goal_radius).all()
    # the same crossing without the cap (an unreachable v_max): some walker goes faster
    _, free, _ = _walk(starts, speeds, goals, _around(), 20.0,
                       params=P._replace(max_speed_factor=1e9))
    assert (free > 1.3 * speeds + 0.05).any()


def test_a_walker_reaches_its_goals_in_turn():
    goals = [np.array([[3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])]
    track, _, indices = _walk([(0, 0)], [1.3], goals, _around(bounds=(-3, -3, 6, 6)), 30.0)
    switches = np.flatnonzero(np.diff(indices[:, 0])) + 1
    # goal 0, 1, 2, then 0 again ...: each switch to the next, cycled
    assert indices[switches, 0].tolist()[:4] == [1, 2, 0, 1]
    for k in switches:
        left = goals[0][indices[k - 1, 0]]
        assert np.hypot(*(track[k - 1, 0] - left)) <= P.goal_radius
