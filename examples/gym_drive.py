"""A navigator, the testbed's or a plug-in, as the policy of the Gymnasium environment.

The Gymnasium environments take no planner: the agent is the planner. This module
drives one with any navigator a planner name builds (docs/custom_planner.md)::

    python -m examples.gym_drive examples.straight_line:StraightLine

:func:`observation` turns the environment's observation (finite bounds: ``time`` a
1-vector, ``sector_ranges`` at ``max_range`` where nothing is sensed, no prior map
where there is none) back into the :class:`~psomfb.navigator.Observation` a
navigator's ``act`` takes.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium
import numpy as np

import sim  # noqa: F401  (registers the psomfb/ ids)
from psomfb.navigator import Navigator, Observation
from sim.navigation import navigator_for


def observation(obs: dict[str, Any], max_range: float) -> Observation:
    """The robot's observation from the Gymnasium environment's.

    Args:
        obs: the environment's observation dict.
        max_range: the scenario's rangefinder cutoff (``scenario.max_range``).

    Returns:
        The :class:`~psomfb.navigator.Observation` (``inf`` where a sector senses
        nothing, an empty prior map where the environment gives none).
    """
    ranges = np.asarray(obs["sector_ranges"], dtype=float)
    none = np.zeros((0, 2))
    return Observation(
        time=float(np.asarray(obs["time"]).reshape(-1)[0]),
        position=np.asarray(obs["position"], dtype=float),
        goal=np.asarray(obs["goal"], dtype=float),
        prior_centers=np.asarray(obs.get("prior_centers", none), dtype=float).reshape(-1, 2),
        prior_radii=np.asarray(obs.get("prior_radii", np.zeros(0)), dtype=float),
        prior_moving=np.asarray(obs.get("prior_moving", np.zeros(0)), dtype=bool),
        sector_occupied=np.asarray(obs["sector_occupied"], dtype=bool),
        sector_ranges=np.where(ranges >= max_range, np.inf, ranges),
        ray_ranges=np.asarray(obs["ray_ranges"], dtype=float),
        velocity=np.asarray(obs["velocity"], dtype=float),
    )


def drive(env: gymnasium.Env, planner: str, seed: int = 0,
          max_steps: int | None = None) -> dict[str, Any]:
    """One episode of ``env`` with the navigator ``planner`` names as the policy.

    Args:
        env: a ``psomfb/`` environment (``gymnasium.make``'s, wrappers and all).
        planner: a registry name or a plug-in's ``module:Class``.
        seed: the reset's seed and the navigator's generator's.
        max_steps: stop after this many steps (None: at the episode's end).

    Returns:
        The last step's ``info`` (``outcome`` None if stopped by ``max_steps``).
    """
    obs, info = env.reset(seed=seed)
    scenario = env.unwrapped.scenario.with_planner(planner)
    navigator: Navigator = navigator_for(scenario, np.random.default_rng(seed))
    steps = 0
    terminated = truncated = False
    while not (terminated or truncated) and (max_steps is None or steps < max_steps):
        command = navigator.act(observation(obs, scenario.max_range))
        obs, _, terminated, truncated, info = env.step(command.as_array())
        steps += 1
    return info


if __name__ == "__main__":
    name = sys.argv[1] if len(sys.argv) > 1 else "examples.straight_line:StraightLine"
    print(drive(gymnasium.make("psomfb/Navigation-v0"), name))
