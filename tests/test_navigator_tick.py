"""The navigator's compiled tick gives what its NumPy form gives, bit for bit.

Each control tick the navigator measures the believed map from the robot (centre
distances, each obstacle's Q), decides whether ODA engages, hands Algorithm 2 the
obstacles within Q, inflates the map into the planner's circles and turns a target
into a command. These run as numba kernels (``psomfb.compiled``); the belief map's
tick is tested on its behaviour in ``tests/test_perception.py``.
Here each is checked against the NumPy it replaced, written out below as the
reference, on random maps, so that a changed sum, comparison or order fails.
"""

import numpy as np
import pytest

from psomfb import compiled
from psomfb.navigator import Navigator, NavigatorConfig, Observation, ObstacleMap
from psomfb.oda import avoid
from psomfb.params import PlannerParams
from tests.helpers import assert_same_avoidance, avoidance_branch

RR, SR = 0.3, 0.8


def random_map(rng: np.random.Generator, p: np.ndarray) -> ObstacleMap:
    m = int(rng.integers(1, 9))
    centers = p + rng.uniform(-2.0, 2.0, (m, 2))
    return ObstacleMap(centers, rng.uniform(0.1, 0.6, m), rng.random(m) < 0.5,
                       np.zeros((m, 2)), rng.uniform(0.0, 0.2, m) * (rng.random(m) < 0.5))


def navigator(rng: np.random.Generator, **params) -> Navigator:
    config = NavigatorConfig(robot_radius=RR, sensing_range=SR, max_speed=0.5,
                             goal_tolerance=0.1, control_period=0.05)
    return Navigator(PlannerParams(**params), config, rng)


def observation(rng: np.random.Generator, p: np.ndarray) -> Observation:
    return Observation(0.0, p, rng.uniform(0.0, 10.0, 2), np.zeros((0, 2)), np.zeros(0),
                       np.zeros(0, bool), rng.random(12) < rng.uniform(0.0, 1.0),
                       np.full(12, np.inf))


@pytest.mark.parametrize("seed", range(3))
def test_distances_q_and_engagement_are_numpys(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        p = rng.uniform(0.0, 10.0, 2)
        m = random_map(rng, p)
        dist, q = compiled.reach(float(p[0]), float(p[1]), m.centers, m.radii, RR, SR)
        assert np.array_equal(dist, np.sqrt(np.add.reduce((m.centers - p) ** 2, axis=-1)))
        assert np.array_equal(q, RR + m.radii + SR)
        assert compiled.mover_within(dist, q, m.moving) == bool(np.any((dist <= q) & m.moving))


@pytest.mark.parametrize("seed", range(3))
def test_odas_inputs_and_choice_are_the_numpy_references(seed):
    # The navigator's Algorithm 2 (the obstacles within Q, the nearest of them, the
    # compiled choice) against the reference: the same selection in NumPy, then
    # ``avoid(..., reference=True)``. Every branch comes up: a gap, the fallback (no
    # free gap's move clears the body, none free included), and no obstacle within Q
    # (the nearest stands in).
    rng = np.random.default_rng(seed)
    nav = navigator(rng, oda_margin=0.05)
    branches = set()
    for _ in range(400):
        p = rng.uniform(0.0, 10.0, 2)
        nav.map = random_map(rng, p)
        obs = observation(rng, p)
        m = nav.map
        dist, q = compiled.reach(float(p[0]), float(p[1]), m.centers, m.radii, RR, SR)
        sensed = dist <= q
        if not sensed.any():
            sensed = dist == dist.min()
            branches.add("none within Q")
        nearest = int(np.where(sensed, dist, np.inf).argmin())
        ref = avoid(p, obs.goal, obs.sector_occupied, float(dist[nearest]),
                    float(m.radii[nearest]), RR, SR, m.centers[sensed], m.radii[sensed],
                    0.05, reference=True)
        assert_same_avoidance(nav._avoid(obs, dist, q), ref)
        assert avoidance_branch(ref) != "none"  # with obstacles given, a bearing is taken
        branches.add(avoidance_branch(ref))
    assert branches == {"gap", "fallback", "none within Q"}
    # two sensed at the same distance: the first is the nearest (its r_Obs gives Q)
    p = np.array([5.0, 5.0])
    nav.map = ObstacleMap.given(np.array([[6.0, 5.0], [4.0, 5.0]]), np.array([0.3, 0.5]),
                                np.array([True, True]))
    dist, q = compiled.reach(5.0, 5.0, nav.map.centers, nav.map.radii, RR, SR)
    assert nav._avoid(observation(rng, p), dist, q).q == RR + 0.3 + SR


@pytest.mark.parametrize("seed", range(3))
def test_planning_circles_are_the_map_inflated_with_the_stall_points(seed):
    rng = np.random.default_rng(seed)
    nav = navigator(rng, margin=0.07, escape_radius=0.4)
    inside = 0
    for _ in range(200):
        p = rng.uniform(0.0, 10.0, 2)
        nav.map = m = random_map(rng, p)
        nav.virtual = [p + rng.uniform(-1.0, 1.0, 2) for _ in range(int(rng.integers(0, 3)))]
        obs = observation(rng, p)
        for virtual in (True, False):
            got = nav._planning_obstacles(obs, virtual)
            centers = m.centers
            radii = (m.radii + m.margins) + (RR + 0.07)
            if virtual and nav.virtual:
                centers = np.vstack([centers, np.array(nav.virtual)])
                radii = np.concatenate([radii, np.full(len(nav.virtual), 0.4)])
            dist = np.sqrt(np.add.reduce((centers - p) ** 2, axis=-1))
            radii = np.where(dist <= radii, np.maximum(dist - 1e-6, 0.0), radii)
            assert np.array_equal(got.centers, centers) and np.array_equal(got.radii, radii)
            inside += int(np.count_nonzero(dist <= got.radii + 1e-6))
    assert inside  # the robot stood in some circles: the shrinking was exercised


def test_the_command_toward_a_target_is_numpys():
    rng = np.random.default_rng(7)
    nav = navigator(rng)
    for _ in range(2000):
        p = rng.uniform(0.0, 10.0, 2)
        target = p + rng.normal(0.0, 10.0 ** rng.uniform(-3, 0.5), 2)
        delta = target - p
        dist = float(np.hypot(delta[0], delta[1]))
        speed = min(0.5, dist / 0.05)
        cmd = nav._velocity_to(p, target)
        assert (cmd.vx, cmd.vy) == (float(delta[0] / dist * speed),
                                    float(delta[1] / dist * speed))
    assert nav._velocity_to(p, p.copy()).as_array().tolist() == [0.0, 0.0]
