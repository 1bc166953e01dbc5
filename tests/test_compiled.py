"""The compiled Algorithm 1 (``psomfb.compiled``) makes the reference's choices, bit for bit.

The planners run the numba kernels; ``test_bat.py`` checks the equations on the NumPy
reference that records traces. Here both are fed the same seeded stream on random
problems (obstacles around and in the window, the goal in and out of reach, the
ablations' switches) and must return the same waypoint, the same candidates in the same
order, the same (alpha, gamma) and the same fitness. Any equation changed or dropped in
either one fails here.
"""

import dataclasses

import numpy as np
import pytest

from psomfb.bat import PlanningProblem, run_mfb
from psomfb.hybrid import mfb_only, pso_mfb
from psomfb.local_search import Obstacles
from psomfb.params import PlannerParams

ARENA = np.array([0.0, 0.0, 10.0, 10.0])


def random_problem(rng: np.random.Generator) -> PlanningProblem:
    m = int(rng.integers(0, 9))
    centers = rng.uniform(0.0, 10.0, (m, 2))
    radii = rng.uniform(0.2, 1.5, m)
    current = rng.uniform(0.0, 10.0, 2)
    outside = np.linalg.norm(centers - current, axis=1) > radii
    goal = current + rng.normal(0.0, 3.0, 2)
    return PlanningProblem.around(current, goal, Obstacles(centers[outside], radii[outside]),
                                  ARENA, 2.0)


def same_choice(a, b) -> bool:
    if (a.point is None) != (b.point is None):
        return False
    return ((a.point is None or np.array_equal(a.point, b.point))
            and np.array_equal(a.candidates, b.candidates)
            and (a.alpha, a.gamma, a.fitness, a.evaluations)
            == (b.alpha, b.gamma, b.fitness, b.evaluations))


VARIANTS = {
    "paper": PlannerParams(),
    "clamped": PlannerParams(velocity_clamp=0.3),
    "frozen": PlannerParams(freeze_pso=True),
    "nine-bats": PlannerParams(bats=9, particles=3, iterations=2, mfb_iterations=3),
    "one-pass": PlannerParams(max_repairs=1, delta=0.3, safety_distance=0.2),
}


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_pso_mfb_compiled_equals_the_reference(variant):
    params = VARIANTS[variant]
    rng = np.random.default_rng(7)
    found = 0
    for seed in range(25):
        p = random_problem(rng)
        fast = pso_mfb(p, params, np.random.default_rng(seed))
        slow = pso_mfb(p, params, np.random.default_rng(seed), reference=True)
        assert same_choice(fast, slow), f"seed {seed}"
        found += fast.point is not None
    assert found >= 20  # the comparisons are of real choices, not of empty ones


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_mfb_compiled_equals_the_reference(variant):
    params = dataclasses.replace(VARIANTS[variant], restarts=3)
    rng = np.random.default_rng(11)
    for seed in range(25):
        p = random_problem(rng)
        fast = mfb_only(p, params, np.random.default_rng(seed))
        alpha = np.full(3, params.alpha)
        gamma = np.full(3, params.gamma)
        slow = run_mfb(p, alpha, gamma, params, np.random.default_rng(seed), reference=True)
        k = int(np.argmax(slow.best_fitness))
        assert np.array_equal(fast.candidates, slow.candidates), f"seed {seed}"
        if slow.best_fitness[k] > 0:
            assert np.array_equal(fast.point, slow.best_points[k])
            assert fast.fitness == slow.best_fitness[k]
        else:
            assert fast.point is None


def test_the_compiled_choice_leaves_the_stream_where_the_reference_does():
    # a navigator draws again after each choice: both must consume the same doubles
    p = random_problem(np.random.default_rng(3))
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    pso_mfb(p, PlannerParams(), a)
    pso_mfb(p, PlannerParams(), b, reference=True)
    assert a.random() == b.random()


def test_an_enclosed_window_gives_no_waypoint_in_both():
    inside = PlanningProblem(np.array([2.0, 2.0]), np.array([10.0, 10.0]),
                             Obstacles(np.array([[5.5, 5.5]]), np.array([2.0])),
                             np.array([5.0, 5.0, 6.0, 6.0]))
    fast = pso_mfb(inside, PlannerParams(), np.random.default_rng(0))
    slow = pso_mfb(inside, PlannerParams(), np.random.default_rng(0), reference=True)
    assert fast.point is None and same_choice(fast, slow)
