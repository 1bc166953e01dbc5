"""OMPL's RRT*, BIT* and PRM* on the inflated circles, with a fixed time budget."""

from __future__ import annotations

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from psomfb.local_search import Obstacles

#: Baseline name -> OMPL planner class.
OMPL_PLANNERS = {"ompl-rrtstar": "RRTstar", "ompl-bitstar": "BITstar", "ompl-prmstar": "PRMstar"}


def make_ompl_planner(kind: str, budget: float = 0.5, seed: int = 0):
    """A path planner ``(start, goal, obstacles, bounds) -> path | None`` backed by OMPL.

    Args:
        kind: one of :data:`OMPL_PLANNERS`.
        budget: planning time (s) for each call.
        seed: OMPL's random seed (set once, so runs repeat).

    Returns:
        The planner function.
    """
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)

    def plan(start: np.ndarray, goal: np.ndarray, obstacles: Obstacles,
             bounds: np.ndarray) -> np.ndarray | None:
        space = ob.RealVectorStateSpace(2)
        box = ob.RealVectorBounds(2)
        lo = np.minimum(bounds[:2], np.minimum(start, goal))
        hi = np.maximum(bounds[2:], np.maximum(start, goal))
        for i in range(2):
            box.setLow(i, float(lo[i]))
            box.setHigh(i, float(hi[i]))
        space.setBounds(box)
        si = ob.SpaceInformation(space)
        centers, r2 = obstacles.centers, obstacles.radii ** 2

        def valid(state) -> bool:
            x, y = state[0], state[1]
            return bool(np.all((centers[:, 0] - x) ** 2 + (centers[:, 1] - y) ** 2 > r2))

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
        status = planner.solve(budget)
        if not pdef.hasExactSolution() or not status:
            return None
        path = pdef.getSolutionPath()
        return np.array([[path.getState(i)[0], path.getState(i)[1]]
                         for i in range(path.getStateCount())])

    return plan
