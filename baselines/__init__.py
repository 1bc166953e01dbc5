"""Baseline planners for the benchmarks, run by the same navigator loop and robot.

- ``oda-only``: straight to the goal, with the paper's ODA (Algorithm 2) reacting to
  every sensed obstacle: what the swarm adds.
- ``tangent-graph``: the exact shortest path among the inflated circles (the oracle),
  followed waypoint by waypoint and re-planned when a moving obstacle blocks it.
- ``ompl-rrtstar``, ``ompl-bitstar``, ``ompl-prmstar``: OMPL's planners on the same
  inflated circles with a fixed time budget, followed the same way.

The global ones react to moving obstacles with the same ODA as PSO-MFB.
"""
