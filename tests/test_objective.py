"""The objective, eq. 1-6, and the paper's path fitness."""

import math

import numpy as np
import pytest

from psomfb.objective import (
    fitness,
    goal_bearing,
    goal_distance,
    path_fitness,
    path_length,
    turn,
)


def f2(current, candidate, goal):
    """Eq. 3 for one step, through the module's own functions."""
    current, goal = np.asarray(current, float), np.asarray(goal, float)
    return turn(current, candidate[0], candidate[1], goal_bearing(current, goal))


def test_eq1_to_6_on_a_3_4_5_triangle():
    # p = (0, 0), goal (3, 4), candidate (3, 0): f1 = 4 (eq. 1); the step heads along x,
    # the goal lies at atan(4/3) from it, so f2 = acos(3/5) (eq. 3);
    # f = 0.8 * 4 + 0.2 acos(3/5) (eq. 4, w1 + w2 = 1 as eq. 5 wants); fitness 1/(f + eps)
    p, goal = np.zeros(2), np.array([3.0, 4.0])
    assert goal_distance(3.0, 0.0, goal) == 4.0
    assert f2(p, (3.0, 0.0), goal) == pytest.approx(math.acos(0.6), abs=1e-15)
    f = 0.8 * 4.0 + 0.2 * math.acos(0.6)
    assert fitness(p, np.array([[3.0, 0.0]]), goal, 0.8, 0.2)[0] == pytest.approx(
        1.0 / (f + 0.001), rel=1e-14)
    # the goal itself: f1 = f2 = 0, the fitness is 1 / eps, the most there is
    assert fitness(p, goal[None], goal, 0.8, 0.2)[0] == pytest.approx(1000.0)


def test_heading_error_uses_atan2_across_quadrants():
    goal = (-1.0, -1.0)  # bearing -135 deg; tan^-1(y/x) would say +45
    got = [f2((0.0, 0.0), c, goal) for c in ((-1.0, -1.0), (1.0, 1.0), (-1.0, 0.0))]
    assert got == pytest.approx([0.0, np.pi, np.pi / 4])


def test_heading_error_wraps_across_the_back():
    # goal at 170 deg, candidate at -170 deg: 20 deg apart, not 340
    goal = (math.cos(math.radians(170)), math.sin(math.radians(170)))
    cand = (math.cos(math.radians(-170)), math.sin(math.radians(-170)))
    assert f2((0.0, 0.0), cand, goal) == pytest.approx(math.radians(20.0))


def test_fitness_prefers_closer_and_straighter():
    p, goal = np.zeros(2), np.array([10.0, 0.0])
    cands = np.array([[5.0, 0.0], [5.0, 1.0], [3.0, 0.0]])
    f = fitness(p, cands, goal, 0.8, 0.2)
    assert f[0] > f[1] and f[0] > f[2]
    assert f[0] == pytest.approx(1.0 / (0.8 * 5.0 + 0.001))


def test_path_fitness_as_tables_4_and_7_report_it():
    assert path_fitness(14.786) == pytest.approx(0.06763, abs=5e-6)
    assert path_fitness(14.7785) == pytest.approx(0.06766, abs=5e-6)


def test_path_length_eq2():
    assert path_length(np.array([[0, 0], [3, 4], [3, 10]])) == pytest.approx(11.0)


def test_heading_error_is_measured_from_the_current_point():
    p, goal = (3.0, 4.0), (10.0, 4.0)
    got = [f2(p, c, goal) for c in ((4.0, 5.0), (2.0, 4.0), (5.0, 4.0))]
    assert got == pytest.approx([np.pi / 4, np.pi, 0.0])
    f = fitness(np.array(p), np.array([[5.0, 4.0]]), np.array(goal), 0.8, 0.2)
    assert f[0] == pytest.approx(1.0 / (0.8 * 5.0 + 0.001))
