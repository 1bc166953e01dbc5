"""The objective, eq. 1-6, and the paper's path fitness."""

import numpy as np
import pytest

from psomfb.objective import fitness, heading_error, path_fitness, path_length


def test_heading_error_uses_atan2_across_quadrants():
    p = np.zeros(2)
    goal = np.array([-1.0, -1.0])  # bearing -135 deg; tan^-1(y/x) would say +45
    cands = np.array([[-1.0, -1.0], [1.0, 1.0], [-1.0, 0.0]])
    assert heading_error(p, cands, goal) == pytest.approx([0.0, np.pi, np.pi / 4])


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
    p, goal = np.array([3.0, 4.0]), np.array([10.0, 4.0])
    cands = np.array([[4.0, 5.0], [2.0, 4.0], [5.0, 4.0]])
    assert heading_error(p, cands, goal) == pytest.approx([np.pi / 4, np.pi, 0.0])
    f = fitness(p, cands[2:], goal, 0.8, 0.2)
    assert f[0] == pytest.approx(1.0 / (0.8 * 5.0 + 0.001))
