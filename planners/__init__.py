"""Planners beyond the paper, the baselines, and the one registry of planner names.

- ``pso-mfb-global`` (:mod:`planners.global_path`, :mod:`planners.path_follower`): whole
  paths from the paper's parts, followed with a motion-aware ODA.
- ``oda-only``: straight to the goal, the paper's ODA reacting to every sensed obstacle.
- ``tangent-graph`` (:mod:`planners.tangent_graph`): the exact shortest path among the
  inflated circles, followed and re-planned when blocked.
- ``ompl-rrtstar``, ``ompl-bitstar``, ``ompl-prmstar`` (:mod:`planners.ompl_planner`).

:mod:`planners.registry` maps every name, the paper's two included, to a navigator.
Nothing below this package imports it.
"""

import psomfb.kernel_cache  # noqa: F401  (first: the kernel cache is set up before numba)
