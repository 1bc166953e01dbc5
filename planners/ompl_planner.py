"""OMPL's RRT*, BIT* and PRM* on the inflated circles, with a fixed iteration budget.

Each plan is reproducible: OMPL's random seeds are reset from the episode's seed and
the plan's index before the planner is built, and the planner stops after a number of
iterations, never on the clock. A wall-clock budget is an explicit option only
(``[planner] budget`` > 0), and then runs differ from run to run.

A motion (the straight segment between two states) is checked the way OMPL's default
``DiscreteMotionValidator`` checks it: its end state, then the states at ``j / n`` of
the way for ``j = 1 .. n - 1``, ``n`` the state space's ``validSegmentCount``, each
against every inflated circle. :class:`CircleMotionValidator` does those checks in one
compiled call a motion instead of one Python call a state (some 10^5 a plan); the
answers are the same, so the planners make the same choices.
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from planners.global_path import PathPlanner
from psomfb.geometry import segments_clear
from psomfb.local_search import Obstacles


@numba.njit(cache=True)
def _clear_of(x: float, y: float, cx: np.ndarray, cy: np.ndarray, r2: np.ndarray) -> bool:
    """Whether the point is outside every circle (the state validity test)."""
    for i in range(len(cx)):
        dx, dy = cx[i] - x, cy[i] - y
        if not dx * dx + dy * dy > r2[i]:  # inside or on the inflated circle
            return False
    return True


@numba.njit(cache=True)
def motion_clear(x1: float, y1: float, x2: float, y2: float, segment: float, factor: int,
                 cx: np.ndarray, cy: np.ndarray, r2: np.ndarray) -> bool:
    """OMPL's discrete motion check of the segment (x1, y1) -> (x2, y2) on the circles.

    The same states as ``DiscreteMotionValidator::checkMotion`` on a 2D real vector
    space, computed with the same arithmetic: ``n = factor * ceil(distance / segment)``
    and ``from + (to - from) * (j / n)``. The start is taken as valid, as OMPL takes it.

    Args:
        x1: the motion's start x.
        y1: its start y.
        x2: its end x.
        y2: its end y.
        segment: the space's longest valid segment length.
        factor: the space's valid segment count factor.
        cx: (M,) the circles' centre x.
        cy: (M,) their centre y.
        r2: (M,) their squared (inflated) radii.

    Returns:
        True if the end state and every intermediate state are clear of every circle.
    """
    if not _clear_of(x2, y2, cx, cy, r2):
        return False
    dx, dy = x1 - x2, y1 - y2
    n = factor * int(math.ceil(math.sqrt(dx * dx + dy * dy) / segment))
    for j in range(1, n):
        t = float(j) / float(n)
        if not _clear_of(x1 + (x2 - x1) * t, y1 + (y2 - y1) * t, cx, cy, r2):
            return False
    return True


class CircleMotionValidator(ob.MotionValidator):
    """OMPL's discrete motion checks against inflated circles, one compiled call a motion.

    Set on a space information whose state space is set up (its segment length read
    here); OMPL then calls :meth:`checkMotion` for every motion it checks.
    """

    def __init__(self, si: ob.SpaceInformation, cx: np.ndarray, cy: np.ndarray,
                 r2: np.ndarray) -> None:
        """Read the space's segment rule and keep the circles.

        Args:
            si: the space information (2D real vector space, set up).
            cx, cy, r2: the circles' centres and squared radii, C-contiguous float64.
        """
        super().__init__(si)
        space = si.getStateSpace()
        self._segment = float(space.getLongestValidSegmentLength())
        self._factor = int(space.getValidSegmentCountFactor())
        self._cx, self._cy, self._r2 = cx, cy, r2

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 (OMPL's name)
        """Whether the motion s1 -> s2 is valid (OMPL's discrete check).

        Args:
            s1, s2: its start and end states.

        Returns:
            True if valid.
        """
        return motion_clear(s1[0], s1[1], s2[0], s2[1], self._segment, self._factor,
                            self._cx, self._cy, self._r2)


def _query_roadmap(planner: og.PRMstar, si: ob.SpaceInformation, start: np.ndarray,
                   goal: np.ndarray, obstacles: Obstacles, neighbours: int = 15
                   ) -> np.ndarray | None:
    """Shortest path through PRM*'s roadmap, start and goal joined to visible neighbours."""
    data = ob.PlannerData(si)
    planner.getPlannerData(data)
    n = data.numVertices()
    if n == 0:
        return None
    pts = np.array([[data.getVertex(i).getState()[0], data.getVertex(i).getState()[1]]
                    for i in range(n)])
    nodes = np.vstack([pts, start, goal])  # start = n, goal = n + 1
    adjacency: dict[int, list[int]] = {i: list(data.getEdges(i)) for i in range(n)}
    adjacency[n], adjacency[n + 1] = [], []
    for end in (n, n + 1):
        d = np.linalg.norm(pts - nodes[end], axis=1)
        near = np.argsort(d)[:neighbours]
        clear = segments_clear(nodes[end], pts[near], obstacles.centers, obstacles.radii)
        for j in near[clear]:
            adjacency[end].append(int(j))
            adjacency.setdefault(int(j), []).append(end)
    if segments_clear(start, goal[None], obstacles.centers, obstacles.radii)[0]:
        adjacency[n].append(n + 1)
    dist = {n: 0.0}
    prev: dict[int, int] = {}
    heap = [(0.0, n)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == n + 1:
            break
        if d > dist.get(u, np.inf):
            continue
        near = adjacency.get(u, [])
        lengths = np.linalg.norm(nodes[u] - nodes[near], axis=1).tolist() if near else []
        for v, length in zip(near, lengths, strict=True):
            nd = d + length
            if nd < dist.get(v, np.inf):
                dist[v], prev[v] = nd, u
                heapq.heappush(heap, (nd, v))
    if n + 1 not in dist:
        return None
    order = [n + 1]
    while order[-1] != n:
        order.append(prev[order[-1]])
    return nodes[order[::-1]]


def make_ompl_planner(planner_class: str, iterations: int = 2000, seed: int = 0,
                      budget: float = 0.0) -> PathPlanner:
    """A path planner ``(start, goal, obstacles, bounds) -> path | None`` backed by OMPL.

    Args:
        planner_class: the OMPL planner class, ``"RRTstar"``, ``"BITstar"`` or
            ``"PRMstar"`` (:data:`planners.registry.OMPL_PLANNERS` maps the names).
        iterations: planner iterations for each call (the deterministic budget; PRM*
            grows its roadmap for a third of them).
        seed: the episode's OMPL seed.
        budget: optional wall-clock limit (s) per call as well; 0: none (reproducible).

    Returns:
        The planner function.
    """
    ou.setLogLevel(ou.LOG_NONE)
    calls = [0]

    def plan(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
             bounds: np.ndarray) -> np.ndarray | None:
        """One OMPL plan from ``start`` to ``goal`` clear of the circles.

        Args:
            start: (2,) the robot's position.
            goal: (2,) the goal.
            obstacles: inflated obstacles.
            bounds: (4,) the arena, widened to hold start and goal.

        Returns:
            (K, 2) the path's points, or None when the planner finds none.
        """
        # OMPL seeds every random generator it creates from one global seed generator:
        # resetting it here makes this plan depend on (seed, plan index) alone.
        calls[0] += 1
        ou.RNG.setSeed((int(seed) * 7919 + calls[0]) % (2**31 - 1) + 1)
        space = ob.RealVectorStateSpace(2)
        box = ob.RealVectorBounds(2)
        lo = np.minimum(bounds[:2], np.minimum(start, goal))
        hi = np.maximum(bounds[2:], np.maximum(start, goal))
        for i in range(2):
            box.setLow(i, float(lo[i]))
            box.setHigh(i, float(hi[i]))
        space.setBounds(box)
        si = ob.SpaceInformation(space)
        cx = np.ascontiguousarray(obstacles.centers[:, 0], dtype=float)
        cy = np.ascontiguousarray(obstacles.centers[:, 1], dtype=float)
        r2 = np.ascontiguousarray(obstacles.radii, dtype=float) ** 2

        def valid(state) -> bool:
            """OMPL's state validity: the state lies outside every inflated circle.

            Args:
                state: an OMPL state (or any (2,) point).

            Returns:
                True if clear.
            """
            return _clear_of(state[0], state[1], cx, cy, r2)

        if not valid(goal):
            # No path ends inside an obstacle. BIT* would wait for a valid goal sample
            # (10 ms sleeps, checking its termination condition between them) through
            # its whole budget, and every planner would return no path.
            return None
        si.setStateValidityChecker(valid)
        si.setStateValidityCheckingResolution(0.002)
        si.setup()  # the space's segment length, which the motion validator reads
        si.setMotionValidator(CircleMotionValidator(si, cx, cy, r2))
        pdef = ob.ProblemDefinition(si)
        s, g = space.allocState(), space.allocState()
        s[0], s[1] = float(start[0]), float(start[1])
        g[0], g[1] = float(goal[0]), float(goal[1])
        pdef.setStartAndGoalStates(s, g)
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        planner = getattr(og, planner_class)(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        count = [0]
        # A PRM* iteration adds and connects a milestone, several times an RRT* one.
        limit = iterations // 3 if planner_class == "PRMstar" else iterations

        def stop() -> bool:
            """OMPL's termination condition: True once ``limit`` calls have passed.

            Returns:
                Whether the planner must stop.
            """
            count[0] += 1
            return count[0] > limit

        ptc = ob.PlannerTerminationCondition(stop)
        if budget > 0.0:
            ptc = ob.plannerOrTerminationCondition(ptc, ob.timedPlannerTerminationCondition(budget))
        if planner_class == "PRMstar":
            # PRM*'s solve() runs its roadmap in a second thread that cannot call back
            # into Python: grow the roadmap in this thread, then query it here.
            planner.growRoadmapPtc(ptc)
            return _query_roadmap(planner, si, start, goal, obstacles)
        status = planner.solve(ptc)
        if not pdef.hasExactSolution() or not status:
            return None
        path = pdef.getSolutionPath()
        return np.array([[path.getState(i)[0], path.getState(i)[1]]
                         for i in range(path.getStateCount())])

    return plan
