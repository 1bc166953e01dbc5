"""The motion laws of CONTRACT.md section 9 (waypoints, bounce, random-walk, pedestrian).

Every expected number is worked by hand from the law in docs/scenario.md.
"""

import math

import numpy as np
import pytest

from world.motion import WALK_CACHE, WALK_CHUNK, Obstacle, ObstacleMotion

SQUARE = ((2.0, 0.0), (2.0, 2.0), (0.0, 2.0))  # with center (0, 0): a 2 m square, 8 m round


def patrol(mode, speed=0.5, waypoints=SQUARE):
    return ObstacleMotion((Obstacle((0.0, 0.0), 0.2, "waypoints", speed, waypoints=waypoints,
                                    mode=mode),))


def at(motion, t, i=0):
    return motion.positions(t)[i], motion.velocities(t)[i]


# ----------------------------------------------------------------------------- waypoints

# speed 0.5: arc length s = t / 2. (t, position, velocity)
LOOP = [(0.0, (0, 0), (0.5, 0)), (2.0, (1, 0), (0.5, 0)),
        (4.0, (2, 0), (0, 0.5)),            # the first corner: the next segment's velocity
        (6.0, (2, 1), (0, 0.5)), (10.0, (1, 2), (-0.5, 0)), (14.0, (0, 1), (0, -0.5)),
        (16.0, (0, 0), (0.5, 0)),           # s = 8: round, back at center, again
        (19.0, (1.5, 0), (0.5, 0)), (16.0 * 3 + 12.0, (0, 2), (0, -0.5))]
# P0 .. P3 is 6 m, then back: period 12 m = 24 s
PINGPONG = [(2.0, (1, 0), (0.5, 0)), (10.0, (1, 2), (-0.5, 0)),
            (14.0, (1, 2), (0.5, 0)),       # s = 7: 1 m back from P3 = (0, 2) toward P2
            (18.0, (2, 1), (0, -0.5)),      # s = 9: 1 m down from P2 = (2, 2)
            (22.0, (1, 0), (-0.5, 0)),      # s = 11: 1 m from P1 = (2, 0) toward P0
            (24.0, (0, 0), (0.5, 0)), (26.0, (1, 0), (0.5, 0))]
ONCE = [(2.0, (1, 0), (0.5, 0)), (10.0, (1, 2), (-0.5, 0)),
        (12.0, (0, 2), (0, 0)),             # s = 6: arrived at P3, still
        (13.0, (0, 2), (0, 0)), (1000.0, (0, 2), (0, 0))]


@pytest.mark.parametrize("mode, table", [("loop", LOOP), ("pingpong", PINGPONG), ("once", ONCE)])
def test_a_square_patrol_is_where_its_arc_length_puts_it(mode, table):
    motion = patrol(mode)
    for t, p, v in table:
        pos, vel = at(motion, t)
        assert pos == pytest.approx(p, abs=1e-12), (mode, t)
        assert vel == pytest.approx(v, abs=1e-12), (mode, t)
    times = np.array([t for t, _, _ in table])
    assert motion.track(times)[:, 0] == pytest.approx(np.array([p for _, p, _ in table]),
                                                      abs=1e-12)
    assert motion.velocities_at(times)[:, 0] == pytest.approx(
        np.array([v for _, _, v in table], dtype=float), abs=1e-12)


def test_a_patrol_runs_at_its_speed_on_its_segments():
    motion = patrol("loop", speed=0.7)
    times = np.linspace(0.0, 40.0, 4001)
    vel = motion.velocities_at(times)[:, 0]
    assert np.hypot(vel[:, 0], vel[:, 1]) == pytest.approx(0.7)
    pos = motion.track(times)[:, 0]
    # on the square's sides: x or y is 0 or 2, the other within [0, 2]
    on_side = np.isclose(pos, 0.0, atol=1e-9) | np.isclose(pos, 2.0, atol=1e-9)
    assert on_side.any(axis=1).all()
    assert (pos >= -1e-9).all() and (pos <= 2.0 + 1e-9).all()


def test_repeated_points_and_a_path_of_length_zero_do_not_divide_by_zero():
    twice = patrol("loop", speed=1.0, waypoints=((2.0, 0.0), (2.0, 0.0), (2.0, 2.0)))
    with np.errstate(all="raise"):
        pos, vel = at(twice, 3.0)  # 2 m to (2, 0), 0 m on the repeat, 1 m up
        assert pos == pytest.approx((2.0, 1.0)) and vel == pytest.approx((0.0, 1.0))
        pos, vel = at(twice, 2.0)  # at the doubled corner: already on the way up
        assert pos == pytest.approx((2.0, 0.0)) and vel == pytest.approx((0.0, 1.0))
        for mode in ("loop", "pingpong", "once"):
            still = patrol(mode, speed=1.0, waypoints=((0.0, 0.0),))
            pos, vel = at(still, 5.0)
            assert pos.tolist() == [0.0, 0.0] and vel.tolist() == [0.0, 0.0]


def test_one_waypoint_in_a_loop_goes_there_and_back():
    motion = patrol("loop", speed=1.0, waypoints=((3.0, 4.0),))  # 5 m each way
    pos, vel = at(motion, 7.5)  # 2.5 m back from (3, 4)
    assert pos == pytest.approx((1.5, 2.0)) and vel == pytest.approx((-0.6, -0.8))


# ----------------------------------------------------------------------------- bounce

ARENA = np.array([0.0, 0.0, 10.0, 6.0])
HEADING = math.degrees(math.atan2(0.8, 0.6))  # velocity (0.6, 0.8), speed 1


def bouncer(**kw):
    return ObstacleMotion((Obstacle((5.0, 3.0), 0.5, "bounce", 1.0, HEADING),), ARENA, **kw)


def test_a_bounce_reflects_off_two_walls_where_its_circle_touches_them():
    # the centre stays in [0.5, 9.5] x [0.5, 5.5]; from (5, 3) at (0.6, 0.8) it reaches
    # y = 5.5 at t = 2.5 / 0.8 = 3.125, x = 9.5 at t = 4.5 / 0.6 = 7.5 and y = 0.5 again
    # 5 / 0.8 = 6.25 s after the first reflection: t = 9.375
    motion = bouncer()
    cases = [(1.0, (5.6, 3.8), (0.6, 0.8)),
             (3.2, (6.92, 5.5 - 0.8 * 0.075), (0.6, -0.8)),  # just after the first
             (5.0, (8.0, 5.5 - 0.8 * 1.875), (0.6, -0.8)),
             (8.0, (9.5 - 0.6 * 0.5, 5.5 - 0.8 * 4.875), (-0.6, -0.8)),
             (10.0, (9.5 - 0.6 * 2.5, 0.5 + 0.8 * 0.625), (-0.6, 0.8))]
    for t, p, v in cases:
        pos, vel = at(motion, t)
        assert pos == pytest.approx(p, abs=1e-12), t
        assert vel == pytest.approx(v, abs=1e-12), t
    assert motion.positions(3.125)[0] == pytest.approx((6.875, 5.5), abs=1e-12)  # touching
    # the gap to the top wall closes to 0 at the reflection and opens again
    times = np.array([3.0, 3.125, 3.25])
    gap = ARENA[3] - (motion.track(times)[:, 0, 1] + 0.5)
    assert gap == pytest.approx([0.1, 0.0, 0.1], abs=1e-12)


def test_at_the_instant_it_touches_a_wall_a_bounce_is_already_going_back():
    # straight up from (5, 3): u_y = 3 + t reaches hi = 5.5 at t = 2.5 exactly (w = L)
    motion = ObstacleMotion((Obstacle((5.0, 3.0), 0.5, "bounce", 1.0, 90.0),), ARENA)
    assert motion.positions(2.5)[0][1] == 5.5
    assert motion.velocities(2.5)[0][1] == -1.0 and motion.velocities(2.0)[0][1] == 1.0
    assert motion.velocities(0.0)[0][1] == 1.0


def test_a_bounce_stays_in_the_arena_at_its_speed():
    motion = bouncer()
    times = np.linspace(0.0, 500.0, 20001)
    pos = motion.track(times)[:, 0]
    assert (pos >= [0.5, 0.5]).all() and (pos <= [9.5, 5.5]).all()
    vel = motion.velocities_at(times)[:, 0]
    assert np.hypot(vel[:, 0], vel[:, 1]) == pytest.approx(1.0)
    # the velocity is the derivative of the position away from the walls
    dt = 1e-6
    mid = motion.track(times[:-1] + 0.5 * dt)[:, 0] - motion.track(times[:-1] - 0.5 * dt)[:, 0]
    inside = ((pos[:-1] > 0.51) & (pos[:-1] < [9.49, 5.49])).all(axis=1)
    assert (mid[inside] / dt) == pytest.approx(vel[:-1][inside], abs=1e-6)


def test_bounce_and_walk_need_bounds_the_old_laws_do_not():
    with pytest.raises(ValueError, match="need bounds"):
        ObstacleMotion((Obstacle((5.0, 3.0), 0.5, "bounce", 1.0, 0.0),))
    with pytest.raises(ValueError, match="need bounds"):
        ObstacleMotion((Obstacle((5.0, 3.0), 0.5, "random-walk", 1.0, 0.0, turn_std_deg=5.0),))
    old = ObstacleMotion((Obstacle((2.0, 0.0), 0.3, "linear", 0.1, 90.0),))
    assert old.positions(10.0)[0] == pytest.approx((2.0, 1.0))


# ----------------------------------------------------------------------------- random walk

BOX = np.array([0.0, 0.0, 8.0, 8.0])
DT = 0.005


def walkers(seed=0, turn=40.0, bounds=BOX, speed=1.2):
    """Index 0 static, index 1 a walker (its stream is spawn key (0x57A1C, 1))."""
    return ObstacleMotion((Obstacle((1.0, 1.0), 0.3),
                           Obstacle((4.0, 4.0), 0.4, "random-walk", speed, 20.0,
                                    turn_std_deg=turn)), bounds, seed, DT)


def reference_walk(seed, steps, turn=40.0, speed=1.2, index=1):
    """The law step by step in plain Python: (theta_k, u_k) for k = 0 .. steps."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0x57A1C, index)))
    z = rng.standard_normal(steps)
    sigma = math.radians(turn) * math.sqrt(DT)
    theta, u = [math.radians(20.0)], [np.array([4.0, 4.0])]
    for k in range(steps):
        u.append(u[-1] + speed * DT * np.array([math.cos(theta[-1]), math.sin(theta[-1])]))
        theta.append(theta[-1] + sigma * z[k])
    return np.array(theta), np.array(u)


def fold_by_hand(u, lo, hi):
    span = hi - lo
    w = (u - lo) % (2 * span)
    return lo + (w if w <= span else 2 * span - w), (1.0 if w < span else -1.0)


def test_a_random_walk_is_its_law_step_by_step():
    seed, steps = 11, 9000  # past the first chunk of steps
    assert steps > WALK_CHUNK
    theta, u = reference_walk(seed, steps)
    motion = walkers(seed)
    lo, hi = 0.4, 7.6  # the box shrunk by the radius
    for k, frac in ((0, 0.0), (1, 0.0), (137, 0.5), (4095, 0.25), (4096, 0.0), (8999, 0.75)):
        t = (k + frac) * DT
        free = u[k] + frac * (u[k + 1] - u[k])
        expected = [fold_by_hand(c, lo, hi) for c in free]
        pos, vel = at(motion, t, 1)
        assert pos == pytest.approx([e[0] for e in expected], abs=1e-9), k
        heading = 1.2 * np.array([math.cos(theta[k]), math.sin(theta[k])])
        signs = np.array([e[1] for e in expected])
        assert vel == pytest.approx(signs * heading, abs=1e-12), k
    assert motion.positions(3.0)[0].tolist() == [1.0, 1.0]  # the static one untouched


def test_same_world_seed_same_walk_another_seed_another():
    times = np.arange(0, 4000) * DT
    a = walkers(3).track(times)[:, 1]
    b = walkers(3).track(times)[:, 1]
    c = walkers(4).track(times)[:, 1]
    assert np.array_equal(a, b)
    assert np.abs(a - c).max() > 0.1


def test_a_walk_does_not_depend_on_the_order_or_batching_of_the_times_asked():
    assert WALK_CACHE < 6  # older chunks are regenerated when asked again
    times = np.arange(0, 6 * WALK_CHUNK + 10) * DT
    times = np.concatenate([times, times[:-1] + 0.3 * DT])  # between steps too
    whole = walkers(5).track(times)
    whole_v = walkers(5).velocities_at(times)
    motion = walkers(5)
    order = np.random.default_rng(0).permutation(len(times))
    pieces = np.empty_like(whole)
    pieces_v = np.empty_like(whole)
    for chunk in np.array_split(order, 37):  # random batches, in a random order
        pieces[chunk] = motion.track(times[chunk])
        pieces_v[chunk] = motion.velocities_at(times[chunk])
    assert np.array_equal(whole, pieces) and np.array_equal(whole_v, pieces_v)
    late_first = walkers(5)
    late_first.positions(times[-1])  # the farthest time first, then one at a time
    one = np.array([late_first.positions(t) for t in times[:500]])
    assert np.array_equal(one, whole[:500])


def test_a_walk_that_never_turns_is_the_bounce_law():
    times = np.linspace(0.0, 60.0, 601)
    walk = walkers(9, turn=0.0).track(times)[:, 1]
    bounce = ObstacleMotion((Obstacle((1.0, 1.0), 0.3),
                             Obstacle((4.0, 4.0), 0.4, "bounce", 1.2, 20.0)), BOX).track(times)
    assert walk == pytest.approx(bounce[:, 1], abs=1e-9)


def test_a_walk_stays_in_the_box_and_its_heading_diffuses_at_its_rate():
    motion = walkers(2, turn=40.0)
    times = np.arange(0, 40000) * DT  # 200 s
    pos = motion.track(times)[:, 1]
    assert (pos >= 0.4).all() and (pos <= 7.6).all()
    assert pos[:, 0].max() - pos[:, 0].min() > 5.0  # it goes about the box
    # far from any wall (a box of 2e4 m) the velocity's direction is theta_k itself
    free = walkers(2, turn=40.0, bounds=np.array([-1e4, -1e4, 1e4, 1e4]))
    vel = free.velocities_at(times)[:, 1]
    turns = np.diff(np.unwrap(np.arctan2(vel[:, 1], vel[:, 0])))
    sigma = math.radians(40.0) * math.sqrt(DT)  # 0.0494 rad a step
    assert turns.std() == pytest.approx(sigma, rel=0.1)
    assert abs(turns.mean()) < 0.05 * sigma


# ----------------------------------------------------------------------------- pedestrians


def test_a_pedestrian_stands_at_its_centre_for_the_laws_the_physics_moves_it():
    motion = ObstacleMotion((Obstacle((1.0, 1.0), 0.3, "pedestrian", 1.3,
                                      goals=((5.0, 5.0),), mass=60.0),
                             Obstacle((3.0, 0.0), 0.3, "linear", 0.5, 90.0)), BOX)
    assert motion.positions(12.0)[0].tolist() == [1.0, 1.0]
    assert motion.velocities(12.0)[0].tolist() == [0.0, 0.0]
    assert motion.track(np.array([0.0, 5.0]))[:, 0].tolist() == [[1.0, 1.0], [1.0, 1.0]]
    assert motion.positions(12.0)[1] == pytest.approx((3.0, 6.0))
    gaps = motion.clearances(np.array([2.0]), np.array([[1.0, 3.0]]), 0.2)
    assert gaps[0] == pytest.approx([2.0 - 0.3 - 0.2, math.hypot(2.0, 2.0) - 0.3 - 0.2])


def test_which_obstacles_are_moving_kinematic_or_a_closed_form():
    obstacles = (Obstacle((1.0, 1.0), 0.3),
                 Obstacle((2.0, 1.0), 0.3, "linear", 0.1, 0.0),
                 Obstacle((3.0, 1.0), 0.3, "circular", 0.1, 0.0, (3.0, 2.0)),
                 Obstacle((4.0, 1.0), 0.3, "waypoints", 0.2, waypoints=((4.0, 3.0),)),
                 Obstacle((5.0, 1.0), 0.3, "waypoints", 0.0, waypoints=((4.0, 3.0),)),
                 Obstacle((6.0, 1.0), 0.3, "bounce", 0.2, 45.0),
                 Obstacle((7.0, 2.0), 0.3, "random-walk", 0.2, 0.0, turn_std_deg=30.0),
                 Obstacle((7.0, 5.0), 0.3, "pedestrian", 1.0, goals=((1.0, 5.0),)))
    m = ObstacleMotion(obstacles, BOX)
    assert m.moving.tolist() == [False, True, True, True, False, True, True, True]
    assert m.kinematic.tolist() == [False, True, True, True, False, True, True, False]
    assert m.closed_form.tolist() == [True, True, True, True, True, True, False, False]
    assert m.pedestrian.tolist() == [False] * 7 + [True]
    # the old laws beside the new ones: eq. 7-8 and 9-10 worked by hand
    p = m.positions(5.0)
    assert p[1] == pytest.approx((2.5, 1.0))
    assert p[2] == pytest.approx((3.0 + math.sin(0.5), 2.0 - math.cos(0.5)))
    assert p[3] == pytest.approx((4.0, 2.0)) and p[4].tolist() == [5.0, 1.0]
    # bounce: (6, 1) + 0.2 * 5 (cos 45, sin 45) = (6.7071, 1.7071), inside [0.3, 7.7]
    assert p[5] == pytest.approx((6.0 + math.sqrt(0.5), 1.0 + math.sqrt(0.5)))
    assert m.velocities(5.0)[2] == pytest.approx((0.1 * math.cos(0.5), 0.1 * math.sin(0.5)))


def test_many_times_at_once_are_each_time_alone_to_the_bit():
    # the simulator places the movers a window of steps at a time (track) and must get
    # the very floats of placing them one step at a time (positions, velocities)
    obstacles = (Obstacle((4.0, 1.0), 0.3, "waypoints", 0.7, waypoints=((4.0, 3.0), (6.0, 3.0)),
                          mode="pingpong"),
                 Obstacle((6.0, 1.0), 0.3, "bounce", 0.9, 45.0),
                 Obstacle((7.0, 2.0), 0.3, "random-walk", 0.8, 10.0, turn_std_deg=60.0),
                 Obstacle((2.0, 6.0), 0.3, "circular", 0.2, 0.0, (2.0, 5.0)))
    m = ObstacleMotion(obstacles, BOX, 1, DT)
    steps = 5000 + np.arange(300)
    many, many_v = m.track(steps * DT), m.velocities_at(steps * DT)
    for k, row, row_v in zip(steps, many, many_v, strict=True):
        assert np.array_equal(row, m.positions(k * DT))
        assert np.array_equal(row_v, m.velocities(k * DT))


