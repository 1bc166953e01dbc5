"""PSO-MFB: the hybrid Particle Swarm Optimisation / Modified Frequency Bat path planner.

NumPy and numba. Nothing here imports MuJoCo or the simulator: the planner sees the world
through an :class:`~psomfb.navigator.Observation` and answers with a
:class:`~psomfb.navigator.Command`.
"""

# First, before numba is imported: where the kernels are cached, damaged entries removed.
from psomfb import kernel_cache

kernel_cache.prepare()

from psomfb.navigator import Command, Navigator, Observation  # noqa: E402
from psomfb.params import PAPER_PLANNERS, PlannerParams  # noqa: E402

__all__ = ["Command", "Navigator", "Observation", "PAPER_PLANNERS", "PlannerParams"]
