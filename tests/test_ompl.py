"""The OMPL baselines' motion checks: the compiled validator answers as OMPL's own does."""

import numpy as np
from ompl import base as ob

from planners.ompl_planner import CircleMotionValidator, motion_clear
from psomfb.geometry import segments_clear


def _space_information(lo: float, hi: float, circles: np.ndarray) -> ob.SpaceInformation:
    """A set-up 2D space on [lo, hi]^2 whose states are valid outside the circles."""
    space = ob.RealVectorStateSpace(2)
    box = ob.RealVectorBounds(2)
    for i in range(2):
        box.setLow(i, lo)
        box.setHigh(i, hi)
    space.setBounds(box)
    si = ob.SpaceInformation(space)
    centers, r2 = circles[:, :2], circles[:, 2] ** 2

    def valid(state) -> bool:
        d = centers - np.array([state[0], state[1]])
        return bool(((d ** 2).sum(axis=1) > r2).all())

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(0.002)
    si.setup()
    return si


def test_motion_checks_equal_ompls_discrete_validator():
    """Segment by segment, the compiled validator gives OMPL's DiscreteMotionValidator's answer.

    Among the segments are ones that cut a circle only between OMPL's samples (the
    discrete check passes them, an exact one would not), ones that end inside a circle,
    and ones whose samples fall inside: a validator that checked more or fewer states,
    skipped the end state, or checked the segment exactly would fail here.
    """
    rng = np.random.default_rng(7)
    circles = np.column_stack([rng.uniform(1, 14, (30, 2)), rng.uniform(0.2, 1.0, 30)])
    si = _space_information(0.0, 15.0, circles)
    ours = CircleMotionValidator(si, circles[:, 0].copy(), circles[:, 1].copy(),
                                 circles[:, 2] ** 2)
    space = si.getStateSpace()
    a, b = space.allocState(), space.allocState()
    starts = rng.uniform(0, 15, (3000, 2))
    ends = starts + rng.normal(size=(3000, 2)) * rng.uniform(0.05, 3.0, (3000, 1))
    ends = np.clip(ends, 0.0, 15.0)
    theirs, mine = [], []
    for p, q in zip(starts, ends, strict=True):
        a[0], a[1], b[0], b[1] = (float(v) for v in (*p, *q))
        theirs.append(si.checkMotion(a, b))  # OMPL's default: DiscreteMotionValidator
        mine.append(ours.checkMotion(a, b))
    theirs, mine = np.array(theirs), np.array(mine)
    exact = segments_clear(starts, ends, circles[:, :2], circles[:, 2])
    end_inside = ~segments_clear(ends, ends, circles[:, :2], circles[:, 2])
    assert (theirs & ~exact).sum() >= 5  # grazing cuts that only the samples miss
    assert (~theirs & end_inside).sum() >= 50 and (~theirs & ~end_inside).sum() >= 50
    assert np.array_equal(mine, theirs)


def test_segment_count_is_ompls():
    """Every one of the space's validSegmentCount samples is checked, and only those.

    A point obstacle on the j-th of n samples is hit for every j; with the next count up
    or down no sample falls on it.
    """
    si = _space_information(0.0, 15.0, np.array([[20.0, 20.0, 0.1]]))
    space = si.getStateSpace()
    segment = space.getLongestValidSegmentLength()
    a, b = space.allocState(), space.allocState()
    a[0], a[1], b[0], b[1] = 1.0, 2.0, 1.0 + 7.3 * segment, 2.0
    n = space.validSegmentCount(a, b)
    assert n == 8

    def clear(x: float, seg: float) -> bool:  # a point obstacle at (x, 2)
        return motion_clear(1.0, 2.0, b[0], 2.0, seg, 1, np.array([x]), np.array([2.0]),
                            np.array([1e-12]))

    on_samples = [1.0 + (b[0] - 1.0) * (j / n) for j in range(1, n + 1)]
    assert not any(clear(x, segment) for x in on_samples)
    assert clear(on_samples[2], segment * 8 / 7) and clear(on_samples[2], segment * 8 / 9)


def test_touching_a_circle_is_a_collision():
    """A motion ending on a circle's rim is invalid, as the planners' state test has it."""
    one = (np.array([0.0]), np.array([0.0]), np.array([1.0]))
    assert not motion_clear(3.0, 0.0, 1.0, 0.0, 0.01, 1, *one)
    assert motion_clear(3.0, 0.0, 1.0 + 1e-9, 0.0, 0.01, 1, *one)
