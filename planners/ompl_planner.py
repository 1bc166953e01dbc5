"""OMPL's RRT*, BIT* and PRM* on the inflated circles, with a fixed iteration budget.

Each plan is reproducible: OMPL's random seeds are reset from the episode's seed and
the plan's index before the planner is built, and the planner stops after a number of
iterations, never on the clock. A wall-clock budget is an explicit option only
(``[planner] budget`` > 0), and then runs differ from run to run.
"""

from __future__ import annotations

import heapq

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from planners.global_path import PathPlanner
from psomfb.geometry import segments_clear
from psomfb.local_search import Obstacles

#: Baseline name -> OMPL planner class.
OMPL_PLANNERS = {"ompl-rrtstar": "RRTstar", "ompl-bitstar": "BITstar", "ompl-prmstar": "PRMstar"}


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
        for v in adjacency.get(u, []):
            nd = d + float(np.linalg.norm(nodes[u] - nodes[v]))
            if nd < dist.get(v, np.inf):
                dist[v], prev[v] = nd, u
                heapq.heappush(heap, (nd, v))
    if n + 1 not in dist:
        return None
    order = [n + 1]
    while order[-1] != n:
        order.append(prev[order[-1]])
    return nodes[order[::-1]]


def make_ompl_planner(kind: str, iterations: int = 2000, seed: int = 0, budget: float = 0.0
                      ) -> PathPlanner:
    """A path planner ``(start, goal, obstacles, bounds) -> path | None`` backed by OMPL.

    Args:
        kind: one of :data:`OMPL_PLANNERS`.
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
        # Plain floats: OMPL calls this some 10^4 times a plan, with one state each,
        # where NumPy's cost per call is many times the arithmetic.
        circles = list(zip(obstacles.centers[:, 0].tolist(), obstacles.centers[:, 1].tolist(),
                           (obstacles.radii ** 2).tolist(), strict=True))

        def valid(state) -> bool:
            x, y = state[0], state[1]
            for cx, cy, r2 in circles:
                dx, dy = cx - x, cy - y
                if not dx * dx + dy * dy > r2:  # inside or on the inflated circle
                    return False
            return True

        if not valid(goal):
            # No path ends inside an obstacle. BIT* would wait for a valid goal sample
            # (10 ms sleeps, checking its termination condition between them) through
            # its whole budget, and every planner would return no path.
            return None
        si.setStateValidityChecker(valid)
        si.setStateValidityCheckingResolution(0.002)
        si.setup()
        pdef = ob.ProblemDefinition(si)
        s, g = space.allocState(), space.allocState()
        s[0], s[1] = float(start[0]), float(start[1])
        g[0], g[1] = float(goal[0]), float(goal[1])
        pdef.setStartAndGoalStates(s, g)
        pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
        planner = getattr(og, OMPL_PLANNERS[kind])(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        count = [0]
        # A PRM* iteration adds and connects a milestone, several times an RRT* one.
        limit = iterations // 3 if kind == "ompl-prmstar" else iterations

        def stop() -> bool:
            count[0] += 1
            return count[0] > limit

        ptc = ob.PlannerTerminationCondition(stop)
        if budget > 0.0:
            ptc = ob.plannerOrTerminationCondition(ptc, ob.timedPlannerTerminationCondition(budget))
        if kind == "ompl-prmstar":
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
