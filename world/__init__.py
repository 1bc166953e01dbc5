"""The scenario model: scenario files (loading, validation) and the obstacles' motion laws.

Every layer that needs a world reads it from here: the simulators, the benchmarks and
the scripts. The planners never do; they see the world only through an observation.
"""
