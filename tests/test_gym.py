"""The Gymnasium environment: registered by ``import sim``, valid, and honest."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # (registers the environment)
import sim.gym_env
from sim.episode import make_environment
from tests.conftest import SCENARIOS
from tests.helpers import write_scenario
from world.scenario import load_scenario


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


def _run_to_end(env, action):
    """Step ``env`` with one action until the episode ends; returns the last step."""
    for _ in range(10_000):
        out = env.step(action)
        if out[2] or out[3]:
            return out
    raise AssertionError("the episode did not end")


def test_the_raw_class_refuses_a_step_before_the_first_reset():
    env = sim.gym_env.NavigationEnv(SCENARIOS / "paper_static.toml")
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset"):
        env.step(np.array([0.1, 0.0]))
    obs, _ = env.reset()  # and after the refusal the environment works as usual
    assert obs["time"][0] == 0.0
    assert env.step(np.array([0.1, 0.0]))[0]["time"][0] > 0.0


@pytest.mark.parametrize("wrapped", [False, True])
def test_a_step_after_truncated_raises_until_reset(tmp_path, wrapped):
    path = write_scenario(tmp_path, start=(1.0, 1.0), goal=(9.0, 9.0), time_limit=1.0)
    env = (gymnasium.make("psomfb/Navigation-v0", scenario=path) if wrapped
           else sim.gym_env.NavigationEnv(path))
    env.reset(seed=1)
    obs, _, terminated, truncated, info = _run_to_end(env, np.array([0.0, 0.0]))
    assert truncated and not terminated and info["outcome"] == "timeout"
    assert obs["time"][0] == pytest.approx(1.0)
    for _ in range(2):  # it keeps refusing: the episode is not silently restarted
        with pytest.raises(gymnasium.error.ResetNeeded):
            env.step(np.array([0.0, 0.0]))
    obs, _ = env.reset(seed=1)
    assert obs["time"][0] == 0.0
    obs, *_ = env.step(np.array([0.0, 0.0]))
    assert 0.0 < obs["time"][0] < 1.0


def test_a_step_after_terminated_raises_until_reset(tmp_path):
    path = write_scenario(tmp_path, start=(1.0, 1.0), goal=(1.6, 1.0), time_limit=30.0)
    env = sim.gym_env.NavigationEnv(path)
    env.reset()
    obs, reward, terminated, truncated, info = _run_to_end(env, np.array([0.5, 0.0]))
    assert terminated and not truncated and info["outcome"] == "goal" and reward == 1.0
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.array([0.5, 0.0]))
    obs, _ = env.reset()
    assert obs["position"] == pytest.approx([1.0, 1.0], abs=1e-6)


def test_a_bad_action_does_not_end_the_episode():
    env = sim.gym_env.NavigationEnv(SCENARIOS / "paper_static.toml")
    env.reset()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf, 0.0]))
    obs, _, terminated, truncated, _ = env.step(np.array([0.1, 0.0]))
    assert not (terminated or truncated) and obs["time"][0] > 0.0


def test_the_dm_env_side_keeps_dm_env_s_convention(tmp_path):
    """dm_env documents that a step after the LAST step starts a new episode (the
    returned TimeStep is FIRST); the dm_control environment keeps that."""
    path = write_scenario(tmp_path, start=(1.0, 1.0), goal=(9.0, 9.0), time_limit=1.0)
    env, task = make_environment(load_scenario(path))
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([0.3, 0.0]))
    assert task.outcome is None and ts.observation["time"] == pytest.approx(1.0)
    ts = env.step(np.array([0.3, 0.0]))
    assert ts.first() and ts.observation["time"] == 0.0
    assert ts.observation["position"] == pytest.approx([1.0, 1.0], abs=1e-6)


def test_an_unknown_perception_or_profile_is_refused():
    for kw in ({"perception": "bogus"}, {"profile": "rough"}):
        with pytest.raises(ValueError, match="unknown"):
            gymnasium.make("psomfb/Navigation-v0", scenario=SCENARIOS / "paper_static.toml", **kw)
