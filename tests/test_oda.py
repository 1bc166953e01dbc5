"""Obstacle detection and avoidance: eq. 27-29, the gap vector, Algorithm 2 (Table 1)."""

import numpy as np
import pytest

from psomfb.geometry import segments_clear
from psomfb.oda import avoid, gap_vector, sector_vector_geometric

ROBOT = np.array([3.0, 3.0])
GOAL = np.array([10.0, 10.0])
OBS = np.array([[3.71, 3.41], [2.31, 2.75], [2.34, 2.76]])  # obs1, obs3, obs4
PAPER_VS = np.array([1, 1, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0], dtype=bool)


@pytest.fixture
def alg2():
    """Algorithm 2 as the navigator runs it."""
    return avoid


def test_gap_vector_matches_paper_example_including_wrap():
    vg = gap_vector(PAPER_VS)
    assert vg.astype(int).tolist() == [1, 1, 0, 0, 0, 1, 1, 1, 1, 0, 0, 1]
    # gap 12 joins sector 12 and sector 1: only sector 1 occupied -> gap 12 occupied
    only_first = np.zeros(12, bool)
    only_first[0] = True
    assert gap_vector(only_first)[11]
    assert not gap_vector(only_first)[10]


def test_table1_free_gaps_positions_and_choice(alg2):
    d = np.linalg.norm(OBS - ROBOT, axis=1)
    assert d.round(2).tolist() == [0.82, 0.73, 0.7]
    result = alg2(ROBOT, GOAL, PAPER_VS, d_sh=0.7, obstacle_radius=0.3,
                   robot_radius=0.3, sensing_range=0.8)
    assert result.q == pytest.approx(1.4)
    assert result.step == pytest.approx(0.7)  # d_sh == Q/2: line 13, not 1.5 d_sh
    assert result.free_gaps.tolist() == [3, 4, 5, 10, 11]
    angles = (result.free_gaps * 30).tolist()
    assert angles == [90, 120, 150, 300, 330]
    expected = {3: (3.0, 3.7, 9.4175), 4: (2.65, 3.6, 9.7459), 5: (2.39, 3.35, 10.1062),
                10: (3.35, 2.39, 10.1062)}
    for mu, pos, dist in zip(result.free_gaps, result.positions, result.distances, strict=True):
        if mu in expected:
            x, y, dg = expected[mu]
            assert pos == pytest.approx([x, y], abs=0.01)
            assert dist == pytest.approx(dg, abs=0.01)
    # Gap 11 (330 deg): 3 + 0.7 (cos 330, sin 330) = (3.606, 2.65). The paper prints
    # (3.6, 2.75) and 9.6707, a typo in y: 0.7 sin(330 deg) = -0.35, not -0.25.
    pos11 = result.positions[result.free_gaps.tolist().index(11)]
    assert pos11 == pytest.approx([3.606, 2.65], abs=0.001)
    assert result.chosen == 3
    assert result.target == pytest.approx([3.0, 3.7])
    assert np.min(result.distances) == pytest.approx(9.4175, abs=1e-4)


def test_step_is_one_and_a_half_d_sh_when_close(alg2):
    result = alg2(ROBOT, GOAL, PAPER_VS, d_sh=0.5, obstacle_radius=0.3,
                   robot_radius=0.3, sensing_range=0.8)
    assert result.step == pytest.approx(0.75)
    assert result.target == pytest.approx([3.0, 3.75])


def test_geometric_sensors_on_table1_scene(alg2):
    # eq. 27-29 by hand: obs1 at bearing 30.0 deg, d = 0.82, asin(0.3/0.82) = 21.5 deg
    # -> [8.5, 51.5] deg: S1, S2. obs3/obs4 at ~200 deg, d ~ 0.70-0.73, half-width
    # ~24-25 deg -> [175, 225]: S6, S7, S8. (Fig. 9's S7-S9 for them cannot be had from
    # these coordinates; see README.) The choice is the same gap 3 either way.
    vs, ranges = sector_vector_geometric(ROBOT, OBS, np.full(3, 0.3), 0.3, 0.8)
    assert np.flatnonzero(vs).tolist() == [0, 1, 5, 6, 7]
    assert ranges[0] == pytest.approx(np.hypot(0.71, 0.41) - 0.3)
    result = alg2(ROBOT, GOAL, vs, 0.7, 0.3, 0.3, 0.8)
    assert result.chosen == 3


@pytest.mark.parametrize("bearing_deg, sectors", [
    (0.0, [11, 0]),      # straddles 0 deg: sectors 12 and 1
    (45.0, [0, 1, 2]),   # 45 +- 26.4 deg
    (15.0, [0, 1, 11]),
])
def test_geometric_sector_membership(bearing_deg, sectors):
    a = np.radians(bearing_deg)
    centre = np.array([[np.cos(a), np.sin(a)]]) * 0.67  # asin(0.3/0.67) = 26.6 deg
    vs, _ = sector_vector_geometric(np.zeros(2), centre, np.array([0.3]), 0.3, 0.8)
    assert sorted(np.flatnonzero(vs).tolist()) == sorted(sectors)


def test_obstacle_beyond_q_is_not_sensed():
    centre = np.array([[1.41, 0.0]])  # Q = 0.3 + 0.3 + 0.8 = 1.4
    vs, ranges = sector_vector_geometric(np.zeros(2), centre, np.array([0.3]), 0.3, 0.8)
    assert not vs.any() and np.isinf(ranges).all()
    vs, _ = sector_vector_geometric(np.zeros(2), centre - [0.02, 0], np.array([0.3]), 0.3, 0.8)
    assert vs.any()


def test_body_check_rejects_a_free_gap_that_grazes_an_obstacle(alg2):
    # Obstacle at bearing 87 deg, d = 0.82: span [65, 109] -> S3, S4 occupied, so gap 1
    # (30 deg) is free for a point. A 0.3 m robot moving 0.82 m at 30 deg passes
    # 0.687 m from the centre: 0.087 m of clearance, less than a 0.1 m margin.
    centre = np.array([[0.82 * np.cos(np.radians(87)), 0.82 * np.sin(np.radians(87))]])
    vs, _ = sector_vector_geometric(np.zeros(2), centre, np.array([0.3]), 0.3, 0.8)
    goal = np.array([10.0, 5.0])
    plain = alg2(np.zeros(2), goal, vs, 0.82, 0.3, 0.3, 0.8)
    assert plain.chosen == 1
    checked = alg2(np.zeros(2), goal, vs, 0.82, 0.3, 0.3, 0.8, centre, np.array([0.3]), 0.1)
    assert checked.chosen != 1
    seg_end = checked.target
    assert segments_clear(np.zeros(2), seg_end[None], centre, np.array([0.7]))[0]


def test_q_boundary_does_not_depend_on_the_order_of_q_terms(alg2):
    # Table 1 sits exactly on d_sh = Q/2; 0.8 + 0.3 + 0.3 rounds above 1.4 in floating
    # point where 0.3 + 0.3 + 0.8 does not: line 13 (step = d_sh) either way.
    for r_mr, r_obs, sr in ((0.3, 0.3, 0.8), (0.8, 0.3, 0.3), (0.3, 0.8, 0.3)):
        result = alg2(np.zeros(2), np.array([7.0, 7.0]), np.zeros(12, bool), 0.7, r_obs,
                       r_mr, sr)
        assert result.step == 0.7


def test_fallback_inside_the_margin_backs_straight_away(alg2):
    # every bearing is blocked (the robot is already within r_MR + margin of the
    # obstacle): the move must head away from it, not sideways
    centre = np.array([[0.5, 0.3]])
    vs = np.ones(12, bool)
    vs[[0, 6]] = False  # gaps 12/1 and 6/7 look free to the paper's point robot
    result = alg2(np.zeros(2), np.array([10.0, 0.0]), vs, 0.58, 0.3, 0.3, 0.8, centre,
                   np.array([0.3]), 0.05)
    away = -centre[0] / np.linalg.norm(centre[0])
    move = result.target / np.linalg.norm(result.target)
    assert move @ away > np.cos(np.radians(31.0))


def _check_gaps(result, vs, goal, position, step):
    vg = gap_vector(vs)
    assert np.array_equal(result.vg, vg)
    free = np.flatnonzero(~vg) + 1
    assert np.array_equal(result.free_gaps, free)
    psi = np.radians(30.0 * free)
    expected = position + step * np.stack([np.cos(psi), np.sin(psi)], axis=1)
    assert np.allclose(result.positions, expected)
    assert np.allclose(result.distances, np.linalg.norm(expected - goal, axis=1))


def test_every_branch_reports_its_gaps_step_and_q(alg2):
    p, goal = np.zeros(2), np.array([10.0, 0.0])
    # all sectors occupied: no gap, nothing chosen
    full = alg2(p, goal, np.ones(12, bool), 0.5, 0.3, 0.3, 0.8)
    assert full.chosen is None and full.target is None and len(full.free_gaps) == 0
    assert not full.fallback
    assert full.step == pytest.approx(0.75) and full.q == pytest.approx(1.4)
    # the body-check fallback: free gaps exist, none keeps the body clear
    vs = np.ones(12, bool)
    vs[[0, 6]] = False
    centre = np.array([[0.5, 0.3]])
    back = alg2(p, goal, vs, 0.58, 0.3, 0.3, 0.8, centre, np.array([0.3]), 0.05)
    _check_gaps(back, vs, goal, p, back.step)
    assert back.step == pytest.approx(0.87) and back.q == pytest.approx(1.4) and back.fallback
    k = back.chosen - 1
    assert np.allclose(back.target, 0.87 * np.array([np.cos((k + 1) * np.pi / 6),
                                                     np.sin((k + 1) * np.pi / 6)]))
    # the normal branch
    vs = np.zeros(12, bool)
    vs[[1, 2]] = True
    plain = alg2(p, goal, vs, 1.0, 0.3, 0.3, 0.8)
    _check_gaps(plain, vs, goal, p, 1.0)
    assert plain.chosen == 12 and np.allclose(plain.target, [1.0, 0.0]) and not plain.fallback


def test_no_obstacle_gives_an_empty_boolean_vs():
    vs, ranges = sector_vector_geometric(np.zeros(2), np.zeros((0, 2)), np.zeros(0), 0.3, 0.8)
    assert vs.dtype == bool and not vs.any() and np.all(np.isinf(ranges))
    far = sector_vector_geometric(np.zeros(2), np.array([[5.0, 0.0]]), np.array([0.3]), 0.3, 0.8)
    assert far[0].dtype == bool and not far[0].any()


@pytest.mark.parametrize("seed", range(4))
def test_every_choice_is_a_free_gap_nearest_the_goal_whose_move_is_clear(seed):
    # Random robots among random sensed obstacles, the paper's point robot and the body
    # check, every Vs from empty to full: a chosen free gap is the nearest to the goal of
    # those whose move keeps the body clear; the fallback comes only when none does, and
    # then takes the bearing with the most clearance.
    rng = np.random.default_rng(seed)
    branches = set()
    for _ in range(300):
        k = int(rng.integers(1, 6))
        centers = rng.uniform(-1.5, 1.5, (k, 2))
        radii = rng.uniform(0.1, 0.5, k)
        vs = rng.random(12) < rng.uniform(0.0, 1.0)
        goal = rng.uniform(-10, 10, 2)
        d_sh = float(rng.uniform(0.2, 1.5))
        body = rng.random() < 0.8
        extra = {"sensed_centers": centers, "sensed_radii": radii, "margin": 0.05} if body else {}
        a = avoid(np.zeros(2), goal, vs, d_sh, 0.3, 0.3, 0.8, **extra)
        _check_gaps(a, vs, goal, np.zeros(2), a.step)
        inflated = radii + 0.3 + 0.05
        usable = (segments_clear(np.zeros(2), a.positions, centers, inflated) if body
                  else np.ones(len(a.free_gaps), bool))
        if usable.any():
            branches.add("gap")
            assert not a.fallback
            k = int(np.argmin(np.where(usable, a.distances, np.inf)))
            assert a.chosen == a.free_gaps[k]
        elif body:
            branches.add("fallback")
            assert a.fallback
            psi = np.radians(30.0 * np.arange(1, 13))
            ends = a.step * np.stack([np.cos(psi), np.sin(psi)], axis=1)
            gaps = [min(_segment_gap(c, ends[mu]) - r for c, r in zip(centers, inflated, strict=True))
                    for mu in range(12)]
            assert gaps[a.chosen - 1] >= max(gaps) - 1e-8
            assert a.target == pytest.approx(ends[a.chosen - 1], abs=1e-12)
        else:
            branches.add("none")
            assert a.chosen is None and a.target is None and not a.fallback
    assert branches == {"gap", "none", "fallback"}


def _segment_gap(c, end):
    """Distance from c to the segment 0 -> end, by projection."""
    s = min(max(float(c @ end) / float(end @ end), 0.0), 1.0)
    return float(np.linalg.norm(c - s * end))
