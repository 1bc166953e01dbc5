"""PSO-MFB: the hybrid Particle Swarm Optimisation / Modified Frequency Bat path planner.

NumPy and numba. Nothing here imports MuJoCo or the simulator: the planner sees the world
through an :class:`~psomfb.navigator.Observation` and answers with a
:class:`~psomfb.navigator.Command`.
"""

from psomfb.navigator import Command, Navigator, Observation
from psomfb.params import PAPER_PLANNERS, PlannerParams

__all__ = ["Command", "Navigator", "Observation", "PAPER_PLANNERS", "PlannerParams"]
