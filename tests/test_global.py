"""pso-mfb-global: whole paths at the exact optimum, followed to the millimetre, timed
against movers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.worlds import suite_spec
from planners.global_path import GlobalPlanner, Movers, mover_clearance, plan_global
from planners.path_follower import (
    NEAR_PART,
    PATH_MARGIN,
    TTC_HORIZON,
    MotionAwareNavigator,
    PathNavigator,
    _closes_in,
    _route_checks,
    _widen,
)
from planners.tangent_graph import TangentGraph, shortest_path
from psomfb.local_search import Obstacles, clear_from
from psomfb.navigator import NavigatorConfig, Observation, ObstacleMap
from psomfb.objective import path_length
from psomfb.params import PlannerParams
from sim.episode import run_episode
from tests.helpers import path_min_clearance, write_scenario
from world.generators import random_world, world_scenario
from world.scenario import load_scenario

EXACT = 14.5249
#: Arcs are drawn as 2-degree chords: a chord is shorter than its arc by this factor
#: and dips inside the circle by at most r (1 - cos 1 deg).
CHORD = np.sin(np.radians(1.0)) / np.radians(1.0)
DIP = 1.0 - np.cos(np.radians(1.0))


def _planner(seed=0):
    return GlobalPlanner(PlannerParams(), np.random.default_rng(seed), 0.5)


def test_paper_static_plan_is_the_exact_optimum(static_scenario):
    s = static_scenario
    obstacles = Obstacles(s.motion.center0, s.motion.radii + s.robot_radius)
    plan = _planner()(s.start, s.goal, obstacles, s.bounds)
    exact = shortest_path(s.start, s.goal, obstacles.centers, obstacles.radii).length
    assert round(exact, 4) == EXACT
    assert exact * CHORD - 1e-9 <= plan.length <= exact + 1e-9
    assert path_min_clearance(plan.points, obstacles.centers, obstacles.radii) \
        >= -DIP * obstacles.radii.max()
    assert plan.points[0].tolist() == s.start.tolist()
    assert plan.points[-1].tolist() == s.goal.tolist()


@pytest.mark.parametrize("k", range(20))
def test_cluttered_world_plan_is_feasible_and_within_one_percent(k):
    world = world_scenario(random_world(suite_spec("cluttered", k), 2000 + k))
    inflated = world.motion.radii + world.robot_radius + 0.02 + PATH_MARGIN
    obstacles = Obstacles(world.motion.center0, inflated)
    plan = _planner(k)(world.start, world.goal, obstacles, world.bounds)
    exact = shortest_path(world.start, world.goal, obstacles.centers, obstacles.radii)
    assert plan is not None and exact is not None
    assert path_min_clearance(plan.points, obstacles.centers, obstacles.radii) \
        >= -DIP * inflated.max()
    assert exact.length * CHORD - 1e-9 <= plan.length <= exact.length * 1.01


def test_routes_are_distinct_feasible_and_shortest_first():
    # Two circles stacked across the way: the shortest passes between them; keeping off
    # the lower circle gives another route.
    c = np.array([[5.0, 4.5], [5.0, 7.0]])
    r = np.array([1.0, 1.0])
    routes = TangentGraph([1.0, 5.0], [9.0, 5.0], c, r).routes(6)
    lengths = [x.length for x in routes]
    assert len(routes) >= 2 and lengths == sorted(lengths)
    assert len(set(np.round(lengths, 6))) == len(lengths)
    assert lengths[0] == pytest.approx(shortest_path([1.0, 5.0], [9.0, 5.0], c, r).length)
    assert 0 not in routes[1].circles
    for x in routes:
        assert path_min_clearance(x.points, c, r) >= -DIP * 1.0
        assert x.length == pytest.approx(path_length(x.points), rel=1e-3)


circles = st.lists(st.tuples(st.floats(1.5, 8.5), st.floats(1.5, 8.5), st.floats(0.2, 1.2)),
                   min_size=1, max_size=7)


@settings(max_examples=60, deadline=None)
@given(circles)
def test_never_returns_an_infeasible_path(circles):
    c = np.array([(x, y) for x, y, _ in circles])
    r = np.array([rad for _, _, rad in circles])
    start, goal = np.array([0.3, 0.3]), np.array([9.7, 9.7])
    plan = plan_global(start, goal, Obstacles(c, r))
    exact = shortest_path(start, goal, c, r)
    assert (plan is None) == (exact is None)
    if plan is None:
        return
    assert path_min_clearance(plan.points, c, r) >= -DIP * r.max()
    assert exact.length * CHORD - 1e-9 <= plan.length <= exact.length + 1e-6


def test_a_mover_crossing_the_way_is_not_met():
    # A mover crosses the straight way: the chosen route and wait pass clear of it.
    movers = Movers(np.array([[3.0, 3.0]]), np.array([0.8]), np.array([[0.0, 0.5]]))
    plan = plan_global(np.array([1.0, 5.0]), np.array([9.0, 5.0]), Obstacles(
        np.zeros((0, 2)), np.zeros(0)), movers, 0.5)
    assert plan.clearance >= 0.0
    # crossing at full speed now would meet it; the chosen (route, wait) does not
    straight = np.array([[1.0, 5.0], [9.0, 5.0]])
    assert mover_clearance(straight, movers, 0.5, np.zeros(1))[0] < 0.0
    assert mover_clearance(plan.points, movers, 0.5, np.array([plan.wait]))[0] >= 0.0


def test_giving_way_in_a_corridor_is_a_wait_not_a_detour():
    # A 1 m gap between two walls, a mover crossing it just as the robot would: waiting
    # 2 s and going straight through arrives first (round a wall is metres longer).
    walls = Obstacles(np.array([[5.0, 8.5], [5.0, 1.5]]), np.array([3.0, 3.0]))
    movers = Movers(np.array([[5.0, 3.5]]), np.array([0.5]), np.array([[0.0, 0.375]]))
    start, goal = np.array([3.0, 5.0]), np.array([9.0, 5.0])
    straight = np.array([start, goal])
    assert mover_clearance(straight, movers, 0.5, np.zeros(1))[0] < 0.0
    plan = plan_global(start, goal, walls, movers, 0.5)
    assert plan.wait > 0.0 and plan.clearance >= 0.0
    assert plan.length == pytest.approx(6.0)  # through the gap
    # without the waits the best it can do costs more time
    go_now = plan_global(start, goal, walls, movers, 0.5, waits=(0.0,))
    assert go_now.length / 0.5 > plan.wait + plan.length / 0.5


def test_a_slow_mover_ahead_is_passed_round_where_it_stands():
    # Moving away at 0.05 m/s, 1.4 m ahead: no wait lets the robot follow it, and the
    # static map (empty) has only the straight way; the class round the mover where it
    # stands now passes it.
    movers = Movers(np.array([[3.0, 5.0]]), np.array([0.6]), np.array([[0.05, 0.0]]))
    start, goal = np.array([1.0, 5.0]), np.array([9.0, 5.0])
    straight = np.array([start, goal])
    assert (mover_clearance(straight, movers, 0.5, np.array([0.0, 0.5, 1.0, 2.0, 4.0]))
            < 0.0).all()
    plan = plan_global(start, goal, Obstacles(np.zeros((0, 2)), np.zeros(0)), movers, 0.5)
    assert plan.clearance >= 0.0 and plan.wait == 0.0
    # round the circle where the mover stands now, not behind it
    assert path_min_clearance(plan.points, movers.centers, movers.radii) >= -DIP * 0.6


def test_the_route_being_followed_is_kept_unless_another_is_a_second_sooner():
    # One circle just above the way: the shortest route passes below it. A route over
    # it 0.31 m longer (0.62 s at 0.5 m/s) is kept; one 0.62 m longer (1.24 s) is not.
    circle = Obstacles(np.array([[5.0, 5.1]]), np.array([1.0]))
    start, goal = np.array([1.0, 5.0]), np.array([9.0, 5.0])
    shortest = plan_global(start, goal, circle)
    for height, kept in ((6.25, True), (6.6, False)):
        over = np.array([start, [3.9, height], [6.1, height], goal])
        assert path_min_clearance(over, circle.centers, circle.radii) > 0.0
        plan = plan_global(start, goal, circle, keep=over)
        assert np.array_equal(plan.points, over) == kept
        if not kept:
            assert np.array_equal(plan.points, shortest.points)


def test_follower_executes_the_plan_within_half_a_permille(static_scenario):
    episode = run_episode(static_scenario, seed=0, planner="pso-mfb-global")
    s = episode.summary()
    assert s["outcome"] == "goal" and s["collisions"] == 0 and s["min_clearance"] > 0
    plan = np.vstack([static_scenario.start, *episode.navigator.planned_path])
    assert abs(s["length_to_goal"] / path_length(plan) - 1.0) <= 5e-4


def test_a_mover_overtaking_from_behind_is_avoided(tmp_path):
    # A mover 40 % faster than the robot comes up behind it on its own line.
    mover = [{"center": (0.9, 5.0), "radius": 0.3, "motion": "linear", "speed": 0.7,
              "heading_deg": 0.0}]
    scenario = load_scenario(write_scenario(
        tmp_path, start=(2.0, 5.0), goal=(9.0, 5.0), obstacles=mover,
        extra="[arena]\nbounds = [0.0, 0.0, 10.0, 10.0]\n"))
    s = run_episode(scenario, seed=0, planner="pso-mfb-global").summary()
    assert s["outcome"] == "goal" and s["collisions"] == 0
    # a follower that does not predict the mover is caught: the test has teeth
    caught = run_episode(scenario, seed=0, planner="tangent-graph").summary()
    assert caught["outcome"] == "collision"


def test_follower_replans_when_a_partial_path_is_used_up():

    calls = []

    def partial(start, goal, obstacles, bounds):
        calls.append(start.copy())
        half = start + 0.5 * (goal - start)
        return np.vstack([start, half]) if len(calls) == 1 else np.vstack([start, goal])

    config = NavigatorConfig(0.3, 0.8, 0.5, 0.05, 0.05, np.array([0.0, 0.0, 10.0, 10.0]))
    nav = PathNavigator(PlannerParams(), config, np.random.default_rng(0), partial)
    p, goal = np.array([1.0, 1.0]), np.array([4.0, 1.0])
    nav.reset(p)
    for k in range(400):
        obs = Observation(k * 0.05, p.copy(), goal, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, bool), np.zeros(12, bool), np.full(12, np.inf))
        cmd = nav.act(obs)
        if nav.last.mode == "goal":
            break
        p = p + cmd.as_array() * 0.05
    assert nav.last.mode == "goal" and len(calls) == 2


def test_a_stalled_route_follower_hands_over_to_the_papers_navigator():
    # routes that only ever dither sideways (as among circling movers) make no progress;
    # after STALL_AFTER seconds the paper's navigator drives for LOCAL_FOR seconds
    from planners.global_path import GlobalPlan
    from planners.path_follower import LOCAL_FOR, STALL_AFTER, MotionAwareNavigator

    class Dithering(GlobalPlanner):
        calls = 0

        def __call__(self, start, goal, obstacles, bounds, movers=None, keep=None,
                     velocity=None):
            self.calls += 1
            side = 0.3 if self.calls % 2 else -0.3
            return GlobalPlan(np.vstack([start, start + [0.0, side]]), 0.3, 1)

    config = NavigatorConfig(0.3, 0.8, 0.5, 0.05, 0.05, np.array([0.0, 0.0, 10.0, 10.0]))
    planner = Dithering(PlannerParams(), np.random.default_rng(0), 0.5)
    nav = MotionAwareNavigator(PlannerParams(), config, np.random.default_rng(0), planner)
    p, goal = np.array([1.0, 5.0]), np.array([6.0, 5.0])
    nav.reset(p)
    local_ticks, arrived = [], None
    for k in range(2000):
        t = k * 0.05
        obs = Observation(t, p.copy(), goal, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, bool), np.zeros(12, bool), np.full(12, np.inf))
        cmd = nav.act(obs)
        if nav.last.mode == "goal":
            arrived = t
            break
        if t < nav.local_until - 1e-9:  # the paper's navigator is driving
            local_ticks.append(t)
            assert np.array_equal(nav.last.waypoint, goal)  # the goal in plain sight
        p = p + cmd.as_array() * 0.05
    assert arrived is not None and nav.handovers >= 2 and planner.calls > 10
    assert min(local_ticks) >= STALL_AFTER - 1e-9
    # the paper's navigator drove only in its windows, and the routes resumed between
    assert len(local_ticks) <= nav.handovers * round(LOCAL_FOR / 0.05) + 1


class _Known:
    """A world model that knows its still obstacles and its movers' motion exactly."""

    def __init__(self, still, still_radii, movers, mover_radii, velocities):
        self.still, self.still_radii = np.asarray(still, float), np.asarray(still_radii, float)
        self.movers, self.mover_radii = np.asarray(movers, float), np.asarray(mover_radii,
                                                                              float)
        self.velocities = np.asarray(velocities, float)

    def reset(self):
        pass

    def update(self, obs):
        k, m = len(self.still_radii), len(self.mover_radii)
        return ObstacleMap(np.vstack([self.still, self.movers + obs.time * self.velocities]),
                           np.concatenate([self.still_radii, self.mover_radii]),
                           np.arange(k + m) >= k,
                           np.vstack([np.zeros((k, 2)), self.velocities]), np.zeros(k + m))


def _drive_kinematically(nav, p, goal, ticks, period=0.05):
    """Run the navigator on a robot that moves exactly as commanded; its decisions."""
    decisions = []
    nav.reset(p)
    world, config = nav.world, nav.config
    sent = np.zeros(2)
    for k in range(ticks):
        # the sectors that see a mover within the sensing range (a stand-in for the rays)
        at = world.movers + k * period * world.velocities - p
        seen = (np.linalg.norm(at, axis=1) - world.mover_radii
                <= config.robot_radius + config.sensing_range)
        occupied = np.zeros(12, bool)
        occupied[(np.degrees(np.arctan2(at[seen, 1], at[seen, 0])) % 360.0 // 30.0)
                 .astype(int)] = True
        obs = Observation(k * period, p.copy(), goal, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, bool), occupied, np.full(12, np.inf),
                          velocity=sent)
        sent = nav.act(obs).as_array()
        decisions.append((obs.time, nav.last.mode, sent, p.copy()))
        if nav.last.mode == "goal":
            break
        p = p + sent * period
    return decisions


def _motion_aware(world):
    config = NavigatorConfig(0.3, 0.8, 0.5, 0.05, 0.05, np.array([0.0, 0.0, 10.0, 10.0]))
    return MotionAwareNavigator(PlannerParams(), config, np.random.default_rng(0),
                                GlobalPlanner(PlannerParams(), np.random.default_rng(0), 0.5),
                                world=world)


def test_the_follower_holds_through_the_wait_its_plan_chose():
    # The corridor of the wait test, with physical radii: the plan waits for the mover
    # to cross the gap, and the robot stands still until then, re-deciding nothing.
    world = _Known([[5.0, 8.5], [5.0, 1.5]], [2.65, 2.65], [[5.0, 3.5]], [0.15], [[0.0, 0.375]])
    nav = _motion_aware(world)
    decisions = _drive_kinematically(nav, np.array([3.0, 5.0]), np.array([9.0, 5.0]), 600)
    holds = [t for t, mode, _, _ in decisions if mode == "hold"]
    assert holds and holds[0] == 0.0
    first_move = next(t for t, mode, _, _ in decisions if mode != "hold")
    assert first_move >= 1.0  # held for the wait (not re-planned away on the next tick)
    assert all(np.array_equal(c, [0.0, 0.0]) for t, m, c, _ in decisions if t < first_move)
    assert decisions[-1][1] == "goal"
    # and it never came within the mover's circle on its way
    for t, _, _, q in decisions:
        mover = world.movers[0] + t * world.velocities[0]
        assert np.linalg.norm(q - mover) > world.mover_radii[0] + nav.config.robot_radius


def test_avoidance_engages_for_a_mover_closing_in_and_takes_a_clear_goal():
    # A mover coming head on engages ODA (time to contact, not distance); one moving
    # away at the same distance does not. Within a step of the goal, ODA goes for the
    # goal itself when the way there stays clear of the mover's predicted motion.
    p, goal = np.array([5.0, 5.0]), np.array([9.0, 5.0])
    for vx, engaged in ((-0.5, True), (0.5, False)):
        nav = _motion_aware(_Known(np.zeros((0, 2)), [], [[6.2, 5.0]], [0.3], [[vx, 0.0]]))
        mode = _drive_kinematically(nav, p, goal, 1)[0][1]
        assert (mode == "oda") == engaged, (vx, mode)
    near_goal = np.array([8.75, 5.0])
    nav = _motion_aware(_Known(np.zeros((0, 2)), [], [[8.9, 6.3]], [0.3], [[0.0, -0.6]]))
    _drive_kinematically(nav, near_goal, goal, 1)
    assert nav.last.mode == "oda" and np.array_equal(nav.last.target, goal)


def test_in_a_squeeze_avoidance_takes_only_the_first_part_of_a_step():
    # Eight movers closing in from all round: no full ODA step stays clear of them, so
    # the robot takes the first part of the step with the most clearance (and
    # re-decides next tick) rather than a whole step into a later collision.
    p, goal = np.array([5.0, 5.0]), np.array([9.0, 5.0])
    a = np.radians(np.arange(8) * 45.0 + 10.0)
    unit = np.stack([np.cos(a), np.sin(a)], axis=1)
    nav = _motion_aware(_Known(np.zeros((0, 2)), [], p + 1.35 * unit, [0.3] * 8,
                               -0.5 * unit))
    _drive_kinematically(nav, p, goal, 1)
    assert nav.last.mode == "oda"
    step = nav.last.avoidance.step
    assert np.linalg.norm(nav.last.target - p) == pytest.approx(NEAR_PART * step)


def test_the_shield_takes_no_velocity_from_an_obstacle_the_map_calls_still():
    # A track the map calls still (too few fixes to show it moving) with a noisy
    # velocity estimate pointing at the robot: the shield brakes for it where it stands
    # and lets a command away from it pass; judged as a mover rushing in at 1 m/s, no
    # command would be clear and the robot would be turned.
    from planners.path_follower import MotionAwareNavigator
    from psomfb.navigator import ObstacleMap

    class OneTrack:
        def __init__(self, moving):
            self.moving = moving

        def reset(self):
            pass

        def update(self, obs):
            return ObstacleMap(np.array([[5.0, 6.0]]), np.array([0.4]),
                               np.array([self.moving]), np.array([[0.0, -1.0]]),
                               np.zeros(1))

    config = NavigatorConfig(0.3, 0.8, 0.5, 0.05, 0.05, np.array([0.0, 0.0, 10.0, 10.0]),
                             max_accel=1.0, lag=0.1, latency=0.05)
    p, goal = np.array([5.0, 5.0]), np.array([9.0, 5.0])
    sent = {}
    for moving in (False, True):
        nav = MotionAwareNavigator(PlannerParams(), config, np.random.default_rng(0),
                                   GlobalPlanner(PlannerParams(), np.random.default_rng(0),
                                                 0.5, 1.0), world=OneTrack(moving))
        nav.reset(p)
        obs = Observation(0.0, p.copy(), goal, np.zeros((0, 2)), np.zeros(0),
                          np.zeros(0, bool), np.zeros(12, bool), np.full(12, np.inf),
                          velocity=np.zeros(2))
        sent[moving] = nav.act(obs).as_array()
    assert np.allclose(sent[False], [0.5, 0.0])  # straight to the goal, unshielded
    assert not np.allclose(sent[True], [0.5, 0.0])  # a believed mover does turn it


def test_avoidance_engages_by_the_closest_approach_within_the_horizon():
    # ODA engages when a mover's closest approach at the present relative velocity,
    # within TTC_HORIZON s, comes inside its need: against the same minimum found on a
    # fine grid of times, on random movers and robots (near-boundary cases left out).
    rng = np.random.default_rng(4)
    grid = np.linspace(0.0, TTC_HORIZON, 30001)
    answers = []
    for _ in range(400):
        n = int(rng.integers(1, 5))
        centers = rng.uniform(-3.0, 3.0, (n, 2))
        velocities = rng.uniform(-1.0, 1.0, (n, 2))
        need = rng.uniform(0.3, 1.2, n)
        moving = rng.random(n) < 0.7
        own = rng.uniform(-0.5, 0.5, 2)
        rel = velocities - own
        path = centers[None] + grid[:, None, None] * rel[None]  # robot at the origin
        gap = (np.linalg.norm(path, axis=-1) - need[None]).min(axis=0)
        gap = np.where(moving, gap, np.inf)
        if np.abs(gap).min() < 1e-3:
            continue
        got = _closes_in(centers, need, moving, velocities, 0.0, 0.0, own[0], own[1],
                         TTC_HORIZON)
        assert got == bool((gap < 0.0).any())
        answers.append(got)
    assert 50 < sum(answers) < len(answers) - 50
    # head on from 1 m at 0.5 m/s: 0.25 m apart at the horizon; moving away: never
    centers, need, moving = np.array([[1.0, 0.0]]), np.array([0.6]), np.array([True])
    toward, away = np.array([[-0.5, 0.0]]), np.array([[0.5, 0.0]])
    assert _closes_in(centers, need, moving, toward, 0.0, 0.0, 0.0, 0.0, TTC_HORIZON)
    assert not _closes_in(centers, need, moving, away, 0.0, 0.0, 0.0, 0.0, TTC_HORIZON)
    assert not _closes_in(centers, need, moving, toward, 0.0, 0.0, 0.0, 0.0, 0.5)
    assert not _closes_in(centers, need, np.array([False]), toward, 0.0, 0.0, 0.0, 0.0,
                          TTC_HORIZON)


def test_route_checks_are_the_widening_and_the_route_tests_they_compile():
    """The compiled per-tick checks equal _widen, clear_from and mover_clearance.

    Random maps (movers and still circles, the robot inside some widened ones) and
    routes of 0 to 3 points, waits included: the widened radii bit for bit, and both
    verdicts, each of which comes out both ways over the cases.
    """
    rng = np.random.default_rng(3)
    verdicts = set()
    for _ in range(400):
        m = int(rng.integers(1, 8))
        centers = rng.uniform(0.0, 6.0, (m, 2))
        radii = rng.uniform(0.2, 0.8, m)
        moving = rng.random(m) < 0.5
        vel = np.where(moving[:, None], rng.normal(0.0, 0.3, (m, 2)), 0.0)
        p = rng.uniform(0.0, 6.0, 2)
        route = rng.uniform(0.0, 6.0, (int(rng.integers(0, 4)), 2))
        ahead = np.vstack([p, route])
        wait = float(rng.choice([0.0, rng.uniform(0.0, 3.0)]))
        wide, blocked, threatened = _route_checks(p[0], p[1], centers, radii, moving, vel,
                                                  ahead, wait, 0.5)
        dist = np.linalg.norm(centers - p, axis=1)  # the circles widened, cut at the robot
        widened = np.where(dist <= radii + PATH_MARGIN, np.maximum(dist - 1e-6, 0.0),
                           radii + PATH_MARGIN)
        assert np.array_equal(wide, widened)
        assert np.array_equal(_widen(Obstacles(centers, radii), p).radii, widened)
        if len(route) == 0:
            assert not blocked and not threatened
            continue
        still = Obstacles(centers[~moving], radii[~moving])
        assert blocked == (not clear_from(p, still, ahead[1:2])[0])
        movers = Movers(centers[moving], widened[moving], vel[moving])
        assert threatened == (moving.any()
                              and mover_clearance(ahead, movers, 0.5, np.array([wait]))[0] < 0)
        verdicts.add((blocked, threatened))
    assert verdicts == {(False, False), (False, True), (True, False), (True, True)}
