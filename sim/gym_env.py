"""A Gymnasium environment over the same MuJoCo loop: ``psomfb/Navigation-v0``.

``import sim`` registers it; ``gymnasium.make("psomfb/Navigation-v0", scenario=PATH)``
builds it. The action is the planar velocity command (vx, vy) in m/s: a vector longer
than the scenario's ``max_speed`` is scaled down to it (the box of the action space is
the disc's bounding square), and a non-finite action is an error. The observation holds
only what the perception mode lets the robot know (see ``[perception] prior``): its own
position, velocity and clock, the goal, the rangefinder readings (-1: no hit), the
sectors' nearest ranges (``max_range`` where nothing is sensed) and Vs, and the prior
map when there is one. Reward: 1 on the step the goal is reached, 0 otherwise.
``terminated`` on goal, collision or stuck; ``truncated`` at the time limit.
A step before the first ``reset`` or after ``terminated``/``truncated`` raises
``gymnasium.error.ResetNeeded`` (the dm_env below would silently start a new episode).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from sim.episode import make_environment
from world.scenario import Scenario, load_scenario


class NavigationEnv(gym.Env):
    """The navigation task as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: str | Path | Scenario, perception: str | None = None,
                 profile: str | None = None) -> None:
        """Build the environment.

        Args:
            scenario: a scenario file or a loaded scenario.
            perception: overrides ``[perception] prior``.
            profile: overrides ``profile``.
        """
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.scenario = base.with_planner(perception=perception, profile=profile)
        self._env, self._task = make_environment(self.scenario)
        s = self.scenario
        n = s.rays_per_sector
        k = int(s.prior_obstacles().sum())
        big = 1e4 + 100.0
        fields: dict[str, spaces.Space] = {
            "time": spaces.Box(0.0, np.inf, (1,), np.float64),
            "position": spaces.Box(-big, big, (2,), np.float64),
            "velocity": spaces.Box(-1e3, 1e3, (2,), np.float64),
            "goal": spaces.Box(-big, big, (2,), np.float64),
            "ray_ranges": spaces.Box(-1.0, s.max_range, (12, n), np.float64),
            "sector_ranges": spaces.Box(0.0, s.max_range, (12,), np.float64),
            "sector_occupied": spaces.MultiBinary(12),
        }
        if k:
            fields["prior_centers"] = spaces.Box(-big, big, (k, 2), np.float64)
            fields["prior_radii"] = spaces.Box(0.0, 100.0, (k,), np.float64)
        self.observation_space = spaces.Dict(fields)
        self.action_space = spaces.Box(-s.max_speed, s.max_speed, (2,), np.float64)
        #: Whether an episode is running (reset done, not yet terminated/truncated).
        self._running = False

    def _observation(self, obs: dict[str, Any]) -> dict[str, np.ndarray]:
        out = {
            "time": np.array([float(obs["time"])]),
            "position": np.array(obs["position"], dtype=np.float64),
            "velocity": np.array(obs["velocity"], dtype=np.float64),
            "goal": np.array(obs["goal"], dtype=np.float64),
            "ray_ranges": np.array(obs["ray_ranges"], dtype=np.float64),
            "sector_ranges": np.minimum(np.array(obs["sector_ranges"], dtype=np.float64),
                                        self.scenario.max_range),
            "sector_occupied": np.array(obs["sector_occupied"], dtype=np.int8),
        }
        if "prior_centers" in self.observation_space.spaces:
            out["prior_centers"] = np.array(obs["prior_centers"], dtype=np.float64)
            out["prior_radii"] = np.array(obs["prior_radii"], dtype=np.float64)
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode; ``seed`` reseeds the sensors' noise (the scenario's seed else).

        Args:
            seed: the episode's seed.
            options: unused.

        Returns:
            ``(observation, info)``.
        """
        super().reset(seed=seed)
        if seed is not None and seed != self.scenario.seed:
            self.scenario = self.scenario.with_planner(seed=seed)
            self._env, self._task = make_environment(self.scenario)
        ts = self._env.reset()
        self._running = True
        return self._observation(ts.observation), {"outcome": None}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        """Apply the velocity command for one control period.

        Args:
            action: (vx, vy) in m/s; scaled down to ``max_speed``.

        Returns:
            ``(observation, reward, terminated, truncated, info)``; ``info["outcome"]``
            is the episode's outcome once it has one.

        Raises:
            ResetNeeded: no episode is running (``reset`` not called yet, or the last
                step returned ``terminated`` or ``truncated``).
            ValueError: the action is not two finite numbers.
        """
        if not self._running:
            raise ResetNeeded("step() called with no episode running: call reset() first"
                              " (before the first step and after terminated or truncated)")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be two finite numbers (vx, vy), got {action!r}")
        ts = self._env.step(a)
        outcome = self._task.outcome
        terminated = outcome is not None
        truncated = ts.last() and not terminated
        self._running = not (terminated or truncated)
        info = {"outcome": outcome or ("timeout" if truncated else None),
                "reason": self._task.reason}
        return self._observation(ts.observation), float(ts.reward or 0.0), terminated, \
            truncated, info
