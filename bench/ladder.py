"""The realism ladder: the same worlds under more and more of the real robot.

Each rung is a profile plus explicit keys (see :mod:`world.realism`): ``ideal``; one
factor at a time on top of it (``drive``: the realistic base's acceleration limit and
lag; ``sensors``: its ranging noise and dropout; ``latency``: its sensing and planning
latencies; ``pose``: its localisation error, the robot's position estimate off the truth
by an Ornstein-Uhlenbeck error of 2 cm and 2 s); and ``realistic``, all of them together.
"""

from __future__ import annotations

from typing import Any

from world.realism import PRESETS
from world.scenario import Scenario

_REAL = PRESETS["realistic"]
#: The realistic profile's pose error (m) and its correlation time (s).
POSE_NOISE = _REAL.pose_noise
POSE_NOISE_TIME = _REAL.pose_noise_time

#: Rung name -> (profile, explicit realism keys).
RUNGS: dict[str, tuple[str, dict[str, Any]]] = {
    "ideal": ("ideal", {}),
    "drive": ("ideal", {"max_accel": _REAL.max_accel, "lag": _REAL.lag}),
    "sensors": ("ideal", {"noise_std": _REAL.noise_std, "dropout": _REAL.dropout}),
    "latency": ("ideal", {"sensing_latency": _REAL.sensing_latency,
                          "planner_latency": _REAL.planner_latency}),
    "pose": ("ideal", {"pose_noise": POSE_NOISE, "pose_noise_time": POSE_NOISE_TIME}),
    "realistic": ("realistic", {}),
}


def on_rung(scenario: Scenario, rung: str) -> Scenario:
    """The scenario under a rung of the ladder (its own realism keys are replaced).

    Args:
        scenario: the world.
        rung: one of :data:`RUNGS`.

    Returns:
        The scenario with that rung's profile and keys.
    """
    profile, keys = RUNGS[rung]
    return scenario.with_realism(profile, keys)
