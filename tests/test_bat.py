"""MFB (eq. 13-18) and PSO-MFB (Algorithm 1, eq. 11-12), equation by equation.

The searches record what each equation produced when a trace is asked for; these tests
take one bat's (or one particle's) inputs from the trace and redo its update by hand,
with plain float arithmetic, so that any equation switched off or changed fails here.
Each branch (a frequency move, a local walk, an acceptance) is checked to occur.
"""

import dataclasses
import math

import numpy as np
import pytest

from psomfb.bat import PlanningProblem, frequency, mfb_settings, run_mfb
from psomfb.hybrid import ALPHA_RANGE, GAMMA_RANGE, mfb_only, pso_mfb
from psomfb.local_search import Obstacles
from psomfb.params import PlannerParams

PARAMS = PlannerParams()
OBSTACLES = Obstacles(np.array([[3.0, 3.2], [4.2, 2.4]]), np.array([0.6, 0.5]))
NONE = Obstacles(np.zeros((0, 2)), np.zeros(0))


def problem(current=(2.0, 2.0), obstacles=OBSTACLES, goal=(10.0, 10.0)):
    return PlanningProblem.around(np.array(current), np.array(goal), obstacles,
                                  np.array([0.0, 0.0, 11.0, 11.0]), PARAMS.search_radius)


def mfb_trace(seed, alpha=(0.9, 0.5, 0.2), gamma=(0.9, 3.0, 0.3), params=PARAMS,
              obstacles=OBSTACLES, goal=(10.0, 10.0)):
    trace = []
    result = run_mfb(problem(obstacles=obstacles, goal=goal), np.array(alpha),
                     np.array(gamma), params, np.random.default_rng(seed), trace=trace)
    assert trace[0]["t"] == 0 and len(trace) == params.mfb_iterations + 1
    return trace[1:], result


def clip(v, lo, hi):
    return min(max(v, lo), hi)


def hand_fitness(point, w1=0.8, w2=0.2, eps=0.001, current=(2.0, 2.0), goal=(10.0, 10.0)):
    """Eq. 1-6 written out: 1 / (w1 |wp - GP| + w2 |theta_step - theta_goal| + eps)."""
    f1 = math.dist(point, goal)
    turn = (math.atan2(point[1] - current[1], point[0] - current[0])
            - math.atan2(goal[1] - current[1], goal[0] - current[0]))
    f2 = abs((turn + math.pi) % (2.0 * math.pi) - math.pi)
    return 1.0 / (w1 * f1 + w2 * f2 + eps)


def test_eq13_frequency_by_hand():
    s = mfb_settings(PARAMS)  # f in [0, 10], rho = 0.01
    assert frequency(3, 0.5, s) == pytest.approx(0.0 + 10.0 * 3 * math.exp(-0.01 * 0.5),
                                                 rel=1e-15)
    assert frequency(1, 0.0, s) == 10.0
    # beta = t exp(-rho r) grows with t: low frequencies early, higher later
    assert frequency(5, 0.3, s) > frequency(2, 0.3, s)


def test_eq14_to_16_one_bat_update_by_hand():
    # No obstacle, so Local Search leaves every candidate as it is; the window is
    # [0, 4] x [0, 4] around (2, 2); the goal (10, 6) puts the best points off the diagonal.
    walks = flights = off_diagonal = 0
    for seed in range(6):
        trace, _ = mfb_trace(seed, obstacles=NONE, goal=(10.0, 6.0))
        for it in trace:
            t = it["t"]
            for p in range(3):
                mean_a = sum(float(a) for a in it["loud_before"][p]) / PARAMS.bats
                for b in range(PARAMS.bats):
                    zx, zy = (float(c) for c in it["z_before"][p, b])
                    bx, by = (float(c) for c in it["best_before"][p])
                    vx, vy = (float(c) for c in it["v_before"][p, b])
                    f = 0.0 + 10.0 * (t * math.exp(-0.01 * float(it["r"][p, b])))  # eq. 13
                    assert it["freq"][p, b] == f
                    vx, vy = vx + (zx - bx) * f, vy + (zy - by) * f  # eq. 14
                    assert tuple(it["v"][p, b]) == (vx, vy)
                    if it["walk_draw"][p, b] > it["pulse_before"][p, b]:  # eq. 16
                        ex, ey = (float(c) for c in it["eps"][p, b])
                        x, y = bx + 0.3 * mean_a * ex, by + 0.3 * mean_a * ey
                        walks += 1
                        assert it["walk"][p, b]
                    else:  # eq. 15
                        x, y = zx + vx, zy + vy
                        flights += 1
                        assert not it["walk"][p, b]
                    assert tuple(it["moved"][p, b]) == (clip(x, 0.0, 4.0), clip(y, 0.0, 4.0))
                    off_diagonal += bx != by
    assert walks > 20 and flights > 20 and off_diagonal > 20


def test_eq17_eq18_loudness_and_pulse_rate_on_acceptance_by_hand():
    alpha, gamma = (0.9, 0.5, 0.2), (0.9, 3.0, 0.3)
    accepted = kept = 0
    for seed in range(6):
        trace, _ = mfb_trace(seed, alpha, gamma)
        for it in trace:
            for p in range(3):
                for b in range(PARAMS.bats):
                    a0, r0 = float(it["loud_before"][p, b]), float(it["pulse_before"][p, b])
                    if it["accept"][p, b]:
                        # a better point is taken only where the draw is below A_i
                        assert it["accept_draw"][p, b] < a0
                        assert it["loud"][p, b] == alpha[p] * a0  # eq. 17
                        assert it["pulse"][p, b] == 0.5 * (1.0 - math.exp(-gamma[p] * it["t"]))
                        accepted += 1
                    else:
                        assert (it["loud"][p, b], it["pulse"][p, b]) == (a0, r0)
                        kept += 1
    assert accepted > 10 and kept > 10


def test_z_star_is_the_best_point_each_run_has_evaluated():
    # No obstacle: every candidate is feasible as moved, so z* at each iteration's start
    # (and the run's result) is the fittest of the starting points and the moves so far
    for seed in range(4):
        trace = []
        result = run_mfb(problem(obstacles=NONE, goal=(10.0, 6.0)), np.array([0.9, 0.5]),
                         np.array([0.9, 3.0]), PARAMS, np.random.default_rng(seed),
                         trace=trace)
        for p in range(2):
            seen = [tuple(z) for z in trace[0]["z0"][p]]
            for it in trace[1:]:
                best = max(seen, key=lambda z: hand_fitness(z, goal=(10.0, 6.0)))
                assert tuple(it["best_before"][p]) == best
                seen += [tuple(z) for z in it["moved"][p]]
            best = max(seen, key=lambda z: hand_fitness(z, goal=(10.0, 6.0)))
            assert tuple(result.best_points[p]) == best


def test_velocity_clamp_caps_eq14s_velocity():
    params = dataclasses.replace(PARAMS, velocity_clamp=0.1)  # 0.1 search radii: 0.2 m
    trace, _ = mfb_trace(0, params=params)
    lengths = np.concatenate([np.linalg.norm(it["v"], axis=-1).ravel() for it in trace])
    assert lengths.max() <= 0.2 + 1e-12 and np.isclose(lengths.max(), 0.2)
    unclamped, _ = mfb_trace(0)
    assert max(np.linalg.norm(it["v"], axis=-1).max() for it in unclamped) > 1.0


def test_mfb_result_is_the_best_feasible_candidate():
    for seed in range(6):
        _, result = mfb_trace(seed)
        assert np.all(result.best_fitness > 0)
        assert result.evaluations == 3 * PARAMS.bats * (1 + PARAMS.mfb_iterations)
        for point, fit in zip(result.best_points, result.best_fitness, strict=True):
            assert any(np.array_equal(point, c) for c in result.candidates)
            assert fit == pytest.approx(hand_fitness(point), rel=1e-12)


def pso_trace(seed, params=PARAMS):
    trace = []
    choice = pso_mfb(problem(), params, np.random.default_rng(seed), trace=trace)
    assert len(trace) == params.iterations
    return trace, choice


def test_eq11_eq12_one_particle_step_by_hand():
    moved = 0
    for seed in range(6):
        trace, _ = pso_trace(seed)
        for it in trace:
            for p in range(PARAMS.particles):
                r1, r2 = float(it["r1"][p]), float(it["r2"][p])
                for d, (lo, hi) in enumerate((ALPHA_RANGE, GAMMA_RANGE)):
                    x, v = float(it["x_before"][p, d]), float(it["v_before"][p, d])
                    pbest, gbest = float(it["pbest"][p, d]), float(it["gbest"][d])
                    v = v + 2.0 * r1 * (pbest - x) + 2.0 * r2 * (gbest - x)  # eq. 11
                    assert it["v"][p, d] == v
                    assert it["x"][p, d] == clip(x + v, lo, hi)  # eq. 12
                    moved += it["x"][p, d] != x
    assert moved > 50


def test_each_iteration_starts_where_eq12_left_the_particles():
    trace, _ = pso_trace(2)
    for before, after in zip(trace[:-1], trace[1:], strict=True):
        assert np.array_equal(after["x_before"], before["x"])
        assert np.array_equal(after["v_before"], before["v"])


def test_pbest_and_gbest_follow_the_fitness():
    for seed in range(6):
        trace, choice = pso_trace(seed)
        for k, it in enumerate(trace):  # pbest: each particle's fittest position so far
            for p in range(PARAMS.particles):
                j = max(range(k + 1), key=lambda i: trace[i]["fitness"][p])
                assert np.array_equal(it["pbest"][p], trace[j]["x_before"][p])
        best_so_far = -np.inf
        for it in trace:
            j = int(np.argmax(it["fitness"]))
            if it["fitness"][j] > best_so_far:
                best_so_far = it["fitness"][j]
                assert np.array_equal(it["gbest"], it["x_before"][j])
        assert choice.fitness == best_so_far
        assert choice.evaluations == 5 * 5 * 5 * (1 + 5)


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
    trace = []
    run_mfb(p, np.array([0.9, 0.9]), np.array([0.9, 0.9]), PARAMS, np.random.default_rng(0),
            trace=trace)
    z0 = trace[0]["z0"]
    assert np.all(z0 >= 0.0) and np.all(z0 <= 4.0)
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
    trace = []
    run_mfb(problem(current), np.array([0.9]), np.array([0.9]), PARAMS,
            np.random.default_rng(0), trace=trace)
    assert trace[0]["z0"][0, 0] == pytest.approx(expected)


def test_walk_draws_are_symmetric_within_one():
    trace, _ = mfb_trace(0)
    eps = np.concatenate([it["eps"].ravel() for it in trace])
    assert eps.min() < -0.8 and eps.max() > 0.8 and np.all(np.abs(eps) <= 1.0)


def test_candidates_are_the_feasible_points_evaluated():
    _, result = mfb_trace(2)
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
    assert (choice.alpha, choice.gamma) == tuple(best["x_before"][k])
    first = trace[0]["x_before"]
    assert np.all(first[:, 0] >= ALPHA_RANGE[0]) and np.all(first[:, 0] <= ALPHA_RANGE[1])
    assert np.all(first[:, 1] >= GAMMA_RANGE[0]) and np.all(first[:, 1] <= 2.0)
    assert np.ptp(first[:, 0]) > 0.05 and np.ptp(first[:, 1]) > 0.05


def test_chosen_fitness_is_eq6_with_the_given_weights():
    params = dataclasses.replace(PARAMS, w1=0.6, w2=0.4, eps=0.01)
    for choose in (pso_mfb, mfb_only):
        c = choose(problem(), params, np.random.default_rng(1))
        assert c.fitness == pytest.approx(hand_fitness(c.point, 0.6, 0.4, 0.01), rel=1e-12)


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


def test_mfb_acceptance_takes_a_better_move_where_the_draw_is_below_the_loudness():
    # No obstacle, so every point is feasible as it is and its fitness is eq. 1-6 by hand;
    # a bat moves to its new point exactly where the draw is below its loudness and the
    # new point is fitter than where it stands, and stays put otherwise.
    goal = (10.0, 6.0)
    accepted = loud_but_worse = quiet = 0
    for seed in range(4):
        trace, _ = mfb_trace(seed, obstacles=NONE, goal=goal)
        for it, after in zip(trace[:-1], trace[1:], strict=True):
            for p in range(3):
                for b in range(PARAMS.bats):
                    z0, moved = tuple(it["z_before"][p, b]), tuple(it["moved"][p, b])
                    f0, f1 = hand_fitness(z0, goal=goal), hand_fitness(moved, goal=goal)
                    if abs(f1 - f0) <= 1e-12 * f0:
                        continue  # a tie up to rounding: the hand sum may order it either way
                    loud = it["accept_draw"][p, b] < it["loud_before"][p, b]
                    expected = bool(loud and f1 > f0)
                    assert bool(it["accept"][p, b]) == expected
                    assert tuple(after["z_before"][p, b]) == (moved if expected else z0)
                    accepted += expected
                    loud_but_worse += loud and not expected
                    quiet += not loud
    assert accepted > 10 and loud_but_worse > 10 and quiet > 10
