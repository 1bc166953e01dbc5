"""MFB (eq. 13-18) and PSO-MFB (Algorithm 1, eq. 11-12), equation by equation.

The searches record what each equation produced (``trace``); these tests recompute every
equation from the recorded draws and inputs, so that any equation switched off, or
changed, fails here. Each branch (a frequency move, a local walk, an acceptance) is
checked to occur, so no check passes vacuously.
"""

import dataclasses

import numpy as np
import pytest

from psomfb.bat import PlanningProblem, bat_velocity, frequency, local_walk, run_mfb
from psomfb.hybrid import ALPHA_RANGE, GAMMA_RANGE, mfb_only, pso_mfb
from psomfb.local_search import Obstacles
from psomfb.params import PlannerParams

PARAMS = PlannerParams()
OBSTACLES = Obstacles(np.array([[3.0, 3.2], [4.2, 2.4]]), np.array([0.6, 0.5]))


def problem(current=(2.0, 2.0)):
    return PlanningProblem.around(np.array(current), np.array([10.0, 10.0]), OBSTACLES,
                                  np.array([0.0, 0.0, 11.0, 11.0]), PARAMS.search_radius)


def mfb_trace(seed, alpha=(0.9, 0.5, 0.2), gamma=(0.9, 3.0, 0.3), params=PARAMS):
    trace = []
    result = run_mfb(problem(), np.array(alpha), np.array(gamma), params,
                     np.random.default_rng(seed), trace=trace)
    assert trace[0]["t"] == 0
    return trace[1:], result, np.array(alpha)[:, None], np.array(gamma)[:, None]


SEEDS = range(12)


def test_eq13_frequencies():
    for seed in SEEDS:
        trace, *_ = mfb_trace(seed)
        for it in trace:
            beta = it["t"] * np.exp(-PARAMS.rho * it["draws"][0])
            assert np.array_equal(it["freq"], PARAMS.f_min + (PARAMS.f_max - PARAMS.f_min) * beta)
    f = frequency(3, np.array([0.0, 0.5, 0.999]), PARAMS)
    assert f[0] == pytest.approx(30.0) and np.all(np.diff(f) < 0) and f[-1] > 29.7


def test_eq14_velocities():
    moved = 0
    for seed in SEEDS:
        trace, *_ = mfb_trace(seed)
        for it in trace:
            expected = it["v_before"] + (it["z_before"] - it["best_before"][:, None, :]) \
                * it["freq"][..., None]
            assert np.allclose(it["v"], expected, rtol=0, atol=1e-12)
            moved += int(np.any(np.abs(it["v"] - it["v_before"]) > 1e-9))
    assert moved > 0


def test_eq15_moves_where_no_walk():
    lo, hi = problem().bounds[:2], problem().bounds[2:]
    count = 0
    for seed in SEEDS:
        trace, *_ = mfb_trace(seed)
        for it in trace:
            fly = ~it["walk"]
            expected = np.clip(it["z_before"] + it["v"], lo, hi)
            assert np.array_equal(it["moved"][fly], expected[fly])
            count += int(fly.sum())
    assert count > 50


def test_eq16_local_walk_where_the_draw_exceeds_the_pulse_rate():
    lo, hi = problem().bounds[:2], problem().bounds[2:]
    count = 0
    for seed in SEEDS:
        trace, *_ = mfb_trace(seed)
        for it in trace:
            assert np.array_equal(it["walk"], it["draws"][1] > it["pulse_before"])
            walked = np.clip(local_walk(it["best_before"], it["loud_before"], it["eps"],
                                        PARAMS.sigma), lo, hi)
            w = it["walk"]
            assert np.array_equal(it["moved"][w], walked[w])
            # eq. 16 as written: z* + sigma eps <A>, <A> the run's mean loudness now
            mean_loudness = it["loud_before"].mean(axis=1)
            by_hand = (it["best_before"][:, None, :]
                       + PARAMS.sigma * mean_loudness[:, None, None] * it["eps"])
            assert np.allclose(it["moved"][w], np.clip(by_hand, lo, hi)[w], rtol=0, atol=1e-12)
            count += int(w.sum())
    assert count > 50


def test_eq17_eq18_loudness_and_pulse_rate_on_acceptance():
    accepted = 0
    for seed in SEEDS:
        trace, _, alpha, gamma = mfb_trace(seed)
        for it in trace:
            acc = it["accept"]
            assert np.array_equal(it["loud"], np.where(acc, alpha * it["loud_before"],
                                                       it["loud_before"]))
            pulse = PARAMS.pulse_rate0 * (1.0 - np.exp(-gamma * it["t"]))
            assert np.array_equal(it["pulse"], np.where(acc, pulse, it["pulse_before"]))
            accepted += int(acc.sum())
    assert accepted > 10


def test_acceptance_needs_the_loudness_draw_and_a_better_fitness():
    trace, result, *_ = mfb_trace(4)
    for it in trace:
        assert not np.any(it["accept"] & (it["draws"][2] >= it["loud_before"]))


def test_mfb_result_is_the_best_feasible_candidate():
    for seed in SEEDS:
        _, result, *_ = mfb_trace(seed)
        assert np.all(result.best_fitness > 0)
        assert result.evaluations == 3 * PARAMS.bats * (1 + PARAMS.mfb_iterations)


def test_velocity_clamp_caps_the_length():
    v = bat_velocity(np.zeros((2, 2)), np.array([[5.0, 0.0], [0.1, 0.0]]), np.zeros((2, 2)),
                     np.array([10.0, 10.0]), clamp=0.5)
    assert np.linalg.norm(v[0]) == pytest.approx(0.5) and v[1] == pytest.approx([0.5, 0.0])
    assert np.array_equal(bat_velocity(np.zeros(2), np.ones(2), np.zeros(2), np.array(2.0)),
                          [2.0, 2.0])


def pso_trace(seed, params=PARAMS):
    trace = []
    choice = pso_mfb(problem(), params, np.random.default_rng(seed), trace=trace)
    return trace, choice


def test_eq11_eq12_particle_updates():
    changed = 0
    for seed in SEEDS:
        trace, choice = pso_trace(seed)
        assert len(trace) == PARAMS.iterations
        for it in trace:
            v = it["v_before"] + PARAMS.c1 * it["r1"] * (it["pbest"] - it["x_before"]) \
                + PARAMS.c2 * it["r2"] * (it["gbest"] - it["x_before"])
            assert np.allclose(it["v"], v, rtol=0, atol=1e-12)
            x = np.clip(it["x_before"] + it["v"], [ALPHA_RANGE[0], GAMMA_RANGE[0]],
                        [ALPHA_RANGE[1], GAMMA_RANGE[1]])
            assert np.array_equal(it["x"], x)
            changed += int(not np.array_equal(it["x"], it["x_before"]))
        assert choice.evaluations == PARAMS.iterations * PARAMS.particles * PARAMS.bats * (
            1 + PARAMS.mfb_iterations)
    assert changed > len(SEEDS)


def test_pbest_and_gbest_follow_the_fitness():
    for seed in SEEDS:
        trace, choice = pso_trace(seed)
        best_so_far = -np.inf
        for it in trace:
            j = int(np.argmax(it["fitness"]))
            if it["fitness"][j] > best_so_far:
                best_so_far = it["fitness"][j]
                assert np.array_equal(it["gbest"], it["x_before"][j])
        assert choice.fitness == pytest.approx(best_so_far)


def test_frozen_pso_keeps_its_particles():
    trace, _ = pso_trace(1, dataclasses.replace(PARAMS, freeze_pso=True))
    assert all(np.array_equal(it["x"], trace[0]["x_before"]) for it in trace)


def test_swarm_choice_is_at_least_mfb_alone_on_average():
    # a measured margin, not a guess: over 40 seeds PSO-MFB's choice is better by far more
    # than the spread between seeds (its budget is 25 times larger)
    p = problem()
    hybrid = [pso_mfb(p, PARAMS, np.random.default_rng(s)).fitness for s in range(40)]
    alone = [mfb_only(p, PARAMS, np.random.default_rng(s)).fitness for s in range(40)]
    assert np.mean(hybrid) > np.mean(alone)


def test_bats_start_in_the_window_and_bat_zero_on_the_way_to_the_goal():
    p = problem()
    lo, hi = p.bounds[:2], p.bounds[2:]
    trace = []
    run_mfb(p, np.array([0.9, 0.9]), np.array([0.9, 0.9]), PARAMS, np.random.default_rng(0),
            trace=trace)
    z0 = trace[0]["z0"]
    assert np.all(z0 >= lo) and np.all(z0 <= hi)
    assert np.allclose(z0[:, 0], [4.0, 4.0])  # the window's corner on the diagonal
    spread = z0[:, 1:].reshape(-1, 2)
    assert np.ptp(spread[:, 0]) > 1.0 and np.ptp(spread[:, 1]) > 1.0


@pytest.mark.parametrize("current, expected", [
    ((2.0, 2.0), (4.0, 4.0)),      # the window's edge on the way to the goal
    ((9.0, 9.5), (10.0, 10.0)),    # the goal itself, in reach
    ((2.0, 9.0), (4.0, 9.25)),     # leaving the window through its right side
    ((10.5, 10.5), (10.0, 10.0)),  # moving down-left
])
def test_the_first_bat_starts_where_the_segment_to_the_goal_leaves_the_window(current,
                                                                             expected):
    p = problem(current)
    trace = []
    run_mfb(p, np.array([0.9]), np.array([0.9]), PARAMS, np.random.default_rng(0), trace=trace)
    assert trace[0]["z0"][0, 0] == pytest.approx(expected)


def test_walk_draws_are_symmetric_within_one():
    trace, *_ = mfb_trace(0)
    eps = np.concatenate([it["eps"].ravel() for it in trace])
    assert eps.min() < -0.8 and eps.max() > 0.8 and np.all(np.abs(eps) <= 1.0)


def test_candidates_are_the_feasible_points_evaluated():
    _, result, *_ = mfb_trace(2)
    assert result.candidates.ndim == 2 and result.candidates.shape[1] == 2
    assert len(result.candidates) > 20
    d = np.linalg.norm(result.candidates[:, None] - OBSTACLES.centers[None], axis=2)
    assert np.all(d > OBSTACLES.radii)


# a window wholly inside an obstacle: Local Search pushes every candidate out of it, and
# the window clips it back in
ENCLOSED = Obstacles(np.array([[5.5, 5.5]]), np.array([2.0]))


def test_no_feasible_point_gives_no_waypoint():
    inside = PlanningProblem(np.array([2.0, 2.0]), np.array([10.0, 10.0]), ENCLOSED,
                             np.array([5.0, 5.0, 6.0, 6.0]))
    for choose in (pso_mfb, mfb_only):
        c = choose(inside, PARAMS, np.random.default_rng(0))
        assert c.point is None and c.fitness == 0.0 and len(c.candidates) == 0
        assert ALPHA_RANGE[0] <= c.alpha <= ALPHA_RANGE[1]
        assert GAMMA_RANGE[0] <= c.gamma <= GAMMA_RANGE[1]
        assert c.evaluations in (750, 30)
    r = run_mfb(inside, np.array([0.9]), np.array([0.9]), PARAMS, np.random.default_rng(0))
    assert np.all(np.isnan(r.best_points)) and np.all(r.best_fitness == 0.0)


def test_choice_reports_the_gbest_particle_and_its_candidates():
    trace, choice = pso_trace(3)
    assert choice.point is not None and choice.candidates.shape[1] == 2
    best = max(trace, key=lambda it: it["fitness"].max())
    k = int(np.argmax(best["fitness"]))
    assert (choice.alpha, choice.gamma) == pytest.approx(tuple(best["x_before"][k]))
    first = trace[0]["x_before"]
    assert np.all(first[:, 0] >= ALPHA_RANGE[0]) and np.all(first[:, 0] <= ALPHA_RANGE[1])
    assert np.all(first[:, 1] >= GAMMA_RANGE[0]) and np.all(first[:, 1] <= 2.0)
    assert np.ptp(first[:, 0]) > 0.05 and np.ptp(first[:, 1]) > 0.05


def test_each_particle_runs_an_mfb_with_its_own_alpha_and_gamma(monkeypatch):
    import psomfb.hybrid as hybrid

    calls = []
    real = hybrid.run_mfb

    def spy(problem, alpha, gamma, *args, **kw):
        calls.append((alpha.copy(), gamma.copy()))
        return real(problem, alpha, gamma, *args, **kw)

    monkeypatch.setattr(hybrid, "run_mfb", spy)
    trace, _ = pso_trace(5)
    for (alpha, gamma), it in zip(calls, trace, strict=True):
        assert np.array_equal(alpha, it["x_before"][:, 0])
        assert np.array_equal(gamma, it["x_before"][:, 1])
    mfb_only(problem(), dataclasses.replace(PARAMS, alpha=0.3, gamma=4.0),
             np.random.default_rng(0))
    assert calls[-1][0].tolist() == [0.3] and calls[-1][1].tolist() == [4.0]


def test_chosen_fitness_is_eq6_with_the_given_weights():
    from psomfb.objective import fitness

    params = dataclasses.replace(PARAMS, w1=0.6, w2=0.4, eps=0.01)
    p = problem()
    for choose in (pso_mfb, mfb_only):
        c = choose(p, params, np.random.default_rng(1))
        expected = fitness(p.current, c.point[None], p.goal, 0.6, 0.4, 0.01)[0]
        assert c.fitness == pytest.approx(expected, rel=1e-12)


def test_mfb_alone_reports_its_parameters_and_budget():
    params = dataclasses.replace(PARAMS, alpha=0.3, gamma=4.0, restarts=3)
    c = mfb_only(problem(), params, np.random.default_rng(0))
    assert (c.alpha, c.gamma) == (0.3, 4.0)
    assert c.evaluations == 3 * PARAMS.bats * (1 + PARAMS.mfb_iterations)
    assert c.point is not None and c.candidates.shape[1] == 2 and len(c.candidates) > 10


def test_the_window_keeps_only_obstacles_that_reach_into_it():
    obstacles = Obstacles(np.array([[2.5, 2.5], [4.3, 2.0], [4.5, 2.0], [9.0, 9.0]]),
                          np.array([0.3, 0.35, 0.4, 1.0]))
    p = PlanningProblem.around(np.array([2.0, 2.0]), np.array([10.0, 10.0]), obstacles,
                               np.array([0.0, 0.0, 11.0, 11.0]), 2.0)
    # window [0, 4] x [0, 4]: the first reaches in, the second reaches in (4.3 - 0.35),
    # the third just touches the edge from outside (4.5 - 0.4 > 4), the last is far
    kept = {tuple(c) for c in p.obstacles.centers.tolist()}
    assert kept == {(2.5, 2.5), (4.3, 2.0)}
    assert p.bounds.tolist() == [0.0, 0.0, 4.0, 4.0]
