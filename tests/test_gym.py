"""The Gymnasium environment: registered by ``import sim``, valid, and honest."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # noqa: F401  (registers the environment)
from tests.conftest import SCENARIOS
from tests.helpers import write_scenario


def test_check_env_passes_for_the_paper_scenes():
    for name in ("paper_dynamic.toml", "paper_static.toml"):
        env = gymnasium.make("psomfb/Navigation-v0", scenario=SCENARIOS / name)
        check_env(env.unwrapped, skip_render_check=True)


def test_a_random_action_episode_ends(tmp_path):
    path = write_scenario(tmp_path, start=(1.0, 1.0), goal=(3.0, 3.0), time_limit=8.0,
                          obstacles=[{"center": (2.0, 2.0), "radius": 0.3}])
    env = gymnasium.make("psomfb/Navigation-v0", scenario=path)
    obs, info = env.reset(seed=3)
    env.action_space.seed(3)
    for _ in range(10_000):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert terminated or truncated
    assert info["outcome"] in ("goal", "collision", "stuck", "timeout")


def test_observation_holds_only_what_the_perception_mode_allows():
    dyn = SCENARIOS / "paper_dynamic.toml"  # every obstacle moves
    static = gymnasium.make("psomfb/Navigation-v0", scenario=dyn).unwrapped
    assert "prior_centers" not in static.observation_space.spaces
    full = gymnasium.make("psomfb/Navigation-v0", scenario=dyn, perception="all").unwrapped
    assert full.observation_space["prior_centers"].shape == (6, 2)


def test_speed_is_capped_and_nan_rejected():
    env = gymnasium.make("psomfb/Navigation-v0", scenario=SCENARIOS / "paper_static.toml")
    env.reset()
    for _ in range(20):
        obs, *_ = env.step(np.array([5.0, 5.0]))
    assert np.linalg.norm(obs["velocity"]) <= 0.5 + 1e-6
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))
