"""The Gymnasium environments: registered by ``import sim``, valid, and honest."""

import json
import os
import subprocess
import sys
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim  # (registers the environments)
import sim.gym_env
from sim.episode import make_environment
from tests.conftest import ROOT, SCENARIOS
from tests.helpers import write_scenario
from world.scenario import load_scenario

IDS = ("psomfb/Navigation-v0", "psomfb/Navigation-Random-v0", "psomfb/Navigation-Crowd-v0")


def _world(env):
    """What makes a world: the robot's start and goal, every obstacle (frozen dataclasses)."""
    s = env.unwrapped.scenario
    return tuple(s.start), tuple(s.goal), s.obstacles


def test_make_with_no_arguments_is_the_paper_dynamic_scene():
    env = gymnasium.make("psomfb/Navigation-v0")
    paper = load_scenario(SCENARIOS / "paper_dynamic.toml")
    assert env.unwrapped.scenario.name == "paper-dynamic"
    assert env.unwrapped.scenario.obstacles == paper.obstacles
    obs, _ = env.reset(seed=0)
    assert obs["position"] == pytest.approx([1.0, 1.0]) and obs["goal"] == pytest.approx([10.0, 10.0])


@pytest.mark.parametrize("gym_id, kwargs", [
    *((i, {}) for i in IDS),
    ("psomfb/Navigation-v0", {"scenario": SCENARIOS / "paper_static.toml"}),
    ("psomfb/Navigation-v0", {"perception": "all"}),
    ("psomfb/Navigation-Random-v0", {"perception": "all"}),
    ("psomfb/Navigation-Crowd-v0", {"profile": "realistic"}),
    ("psomfb/Navigation-v0", {"profile": "realistic"}),
])
def test_check_env_passes_with_no_warning(gym_id, kwargs):
    # Rendering is checked in a process with OpenGL (test_rgb_array_frames_...): here
    # MuJoCo's GL is disabled, as in every other test.
    env = gymnasium.make(gym_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. "A Box observation space maximum value is infinity"
        check_env(env.unwrapped, skip_render_check=True)
    for box in env.observation_space.spaces.values():
        if isinstance(box, gymnasium.spaces.Box):
            assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))


def test_the_observation_is_clipped_into_its_bounds():
    env = sim.gym_env.NavigationEnv()
    space = env.observation_space
    s = env.scenario
    # the documented bounds: the arena grown by the robot's reach, the time limit and a
    # control period, the ranges up to max_range
    reach = s.max_speed * s.time_limit + sim.gym_env.POSITION_SLACK
    assert space["position"].low == pytest.approx(s.bounds[:2] - reach)
    assert space["position"].high == pytest.approx(s.bounds[2:] + reach)
    assert space["time"].high[0] == pytest.approx(s.time_limit + s.control_period)
    assert space["sector_ranges"].high == pytest.approx(np.full(12, s.max_range))
    wild = {"time": np.array(1e9), "position": np.array([1e9, -np.inf]),
            "velocity": np.array([np.nan, 50.0]), "goal": np.array([10.0, 10.0]),
            "ray_ranges": np.full((12, s.rays_per_sector), 99.0),
            "sector_ranges": np.full(12, np.inf), "sector_occupied": np.zeros(12, bool)}
    obs = sim.gym_env.clip_observation(wild, space)
    assert space.contains(obs)
    assert obs["sector_ranges"] == pytest.approx(np.full(12, s.max_range))


def test_driving_away_for_the_whole_time_limit_stays_in_the_space(tmp_path):
    path = write_scenario(tmp_path, start=(1.0, 1.0), goal=(3.0, 3.0), time_limit=6.0,
                          extra="[arena]\nbounds = [0.0, 0.0, 4.0, 4.0]")
    env = sim.gym_env.NavigationEnv(path)
    obs, _ = env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, _ = env.step(np.array([-0.5, 0.0]))
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert truncated and obs["position"][0] == pytest.approx(1.0 - 0.5 * 6.0, abs=0.1)
    assert obs["position"][0] > env.observation_space["position"].low[0]  # not clipped


def test_an_unknown_render_mode_is_refused():
    with pytest.warns(UserWarning, match="render_mode"):  # Gymnasium's own warning first
        with pytest.raises(ValueError, match="render_mode"):
            gymnasium.make("psomfb/Navigation-v0", render_mode="bogus")
    with pytest.raises(ValueError, match="render_mode"):
        sim.gym_env.NavigationEnv(render_mode="human")
    with pytest.raises(ValueError, match="camera"):
        sim.gym_env.NavigationEnv(camera="side")
    assert gymnasium.make("psomfb/Navigation-v0").render_mode is None


@pytest.mark.skipif(hasattr(mujoco, "GLContext"), reason="an OpenGL backend is on")
def test_rgb_array_without_opengl_says_how_to_get_it():
    with pytest.raises(RuntimeError, match="MUJOCO_GL=egl"):
        gymnasium.make("psomfb/Navigation-v0", render_mode="rgb_array")


RENDER_SCRIPT = """
import json, warnings
import numpy as np
import gymnasium
import sim
from gymnasium.utils.env_checker import check_env
IDS = ("psomfb/Navigation-v0", "psomfb/Navigation-Random-v0", "psomfb/Navigation-Crowd-v0")
out = {}
env = gymnasium.make("psomfb/Navigation-v0", render_mode="rgb_array")
out["modes"] = env.metadata["render_modes"]
out["fps"] = env.metadata["render_fps"]
env.reset(seed=0)
first = env.render()
for _ in range(40):
    env.step(np.array([0.5, 0.5]))
moved = env.render()
out["shape"], out["dtype"] = list(first.shape), str(first.dtype)
out["std"] = float(first.std())
out["change"] = float(np.abs(moved.astype(float) - first).mean())
out["still"] = float(np.abs(env.render().astype(float) - moved).mean())
env.close()
env.close()
small = gymnasium.make("psomfb/Navigation-Crowd-v0", render_mode="rgb_array", width=160,
                       height=120)
small.reset(seed=1)
out["small"] = list(small.render().shape)
small.reset(seed=2)  # a new world, a new model: the renderer follows
out["small_after_reset"] = list(small.render().shape)
small.close()
for gym_id in IDS:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gymnasium.make(gym_id, render_mode="rgb_array").unwrapped)
out["check_env"] = True
print(json.dumps(out))
"""


def test_rgb_array_frames_show_the_scene_and_change_as_the_robot_moves():
    # MuJoCo picks its OpenGL backend when imported: this process has none (MUJOCO_GL=
    # disable), so the frames are rendered in one with EGL (Mesa, headless).
    proc = subprocess.run([sys.executable, "-c", RENDER_SCRIPT], cwd=ROOT, capture_output=True,
                          text=True, timeout=600,
                          env={**os.environ, "MUJOCO_GL": "egl", "RERUN_ANALYTICS": "0"})
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["modes"] == ["rgb_array"] and out["fps"] == pytest.approx(20.0)  # 1 / 0.05 s
    assert out["shape"] == [480, 480, 3] and out["dtype"] == "uint8"
    assert out["std"] > 10.0  # a scene, not a blank frame
    assert out["change"] > 0.5 and out["still"] == 0.0  # the robot moved; nothing else did
    assert out["small"] == [120, 160, 3] and out["small_after_reset"] == [120, 160, 3]
    assert out["check_env"]


def _contact_scenario(tmp_path, extra=""):
    # The robot drives +x at 0.5 m/s into a cylinder: centres 1 m apart, radii sum 0.6 m.
    return write_scenario(tmp_path, start=(1.0, 1.0), goal=(1.0, 3.0), time_limit=10.0,
                          obstacles=[{"center": (2.0, 1.0), "radius": 0.3}], extra=extra)


def test_cost_is_one_on_the_contact_step_and_zero_before(tmp_path):
    env = gymnasium.make("psomfb/Navigation-v0", scenario=_contact_scenario(tmp_path))
    obs, info = env.reset(seed=0)
    assert info["cost"] == 0.0 and info["min_clearance"] == pytest.approx(0.4)
    costs, gaps = [], []
    while True:
        obs, _, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
        costs.append(info["cost"])
        gaps.append(info["min_clearance"])
        if terminated or truncated:
            break
        # the step's own clearance: where the robot stands now (it closes in)
        assert info["min_clearance"] == pytest.approx(
            np.hypot(*(obs["position"] - [2.0, 1.0])) - 0.6, abs=1e-9)
    assert terminated and info["outcome"] == "collision"
    assert costs[-1] == 1.0 and set(costs[:-1]) == {0.0} and len(costs) > 10
    assert gaps == sorted(gaps, reverse=True) and gaps[-1] <= 1e-3
    # the episode's own minimum (the run summary's) is left as it was
    assert env.unwrapped._task.log.min_clearance == pytest.approx(min(gaps))


def test_the_cost_rule_is_safety_gymnasium_s():
    # a contact MuJoCo reports, a dip below the radii sum between two physics steps that
    # it missed (tunnelling): each costs 1; touching-close but clear costs nothing
    assert sim.gym_env.step_cost(True, 0.02) == 1.0
    assert sim.gym_env.step_cost(False, -1e-4) == 1.0
    assert sim.gym_env.step_cost(False, 0.0) == 0.0 and sim.gym_env.step_cost(False, 3.0) == 0.0


def test_cost_stays_one_while_the_contact_lasts_and_drops_when_clear(tmp_path):
    path = _contact_scenario(tmp_path, extra='on_contact = "continue"')
    env = sim.gym_env.NavigationEnv(path)
    env.reset(seed=0)
    pushing = [env.step(np.array([0.5, 0.0]))[4] for _ in range(40)]
    assert all(not i["outcome"] for i in pushing)  # the contact plays out: no end
    costs = [i["cost"] for i in pushing]
    first = costs.index(1.0)
    assert set(costs[:first]) == {0.0} and set(costs[first:]) == {1.0}
    assert [i["contact"] for i in pushing] == [c == 1.0 for c in costs]  # MuJoCo's contact
    assert pushing[-1]["swept_min_clearance"] <= pushing[-1]["min_clearance"] < 1e-3
    for _ in range(20):  # back off
        info = env.step(np.array([-0.5, 0.0]))[4]
    assert info["cost"] == 0.0 and info["min_clearance"] > 0.1


@pytest.mark.parametrize("gym_id", IDS[1:])
def test_the_variants_draw_a_world_from_the_seed(gym_id):
    env = gymnasium.make(gym_id)
    space = env.observation_space
    env.reset(seed=11)
    a = _world(env)
    env.reset(seed=11)
    assert _world(env) == a  # same seed, same world
    env.reset(seed=12)
    b = _world(env)
    assert b != a and b[2] != a[2]  # another seed, other obstacles
    # without a seed, the environment's own generator goes on: the same after the same seed
    env.reset(seed=11)
    obs, _ = env.reset()
    c = _world(env)
    assert c not in (a, b)
    other = gymnasium.make(gym_id)
    other.reset(seed=11)
    other.reset()
    assert _world(other) == c
    # every world fits the one observation space
    assert env.observation_space == space and space.contains(obs)
    obs, *_ = env.step(env.action_space.sample())
    assert space.contains(obs)


def test_the_paper_scene_s_seed_is_the_noise_s():
    # the realistic profile's pose error shows in the first observed position
    env = gymnasium.make("psomfb/Navigation-v0", profile="realistic")
    first = [env.reset(seed=s)[0]["position"] for s in (5, 5, 6)]
    assert np.array_equal(first[0], first[1]) and not np.array_equal(first[0], first[2])
    env.reset(seed=5)
    after = [env.reset()[0]["position"] for _ in range(2)]  # np_random goes on
    env.reset(seed=5)
    assert np.array_equal(env.reset()[0]["position"], after[0])
    assert not np.array_equal(after[0], after[1]) and not np.array_equal(after[0], first[0])
    assert env.unwrapped.scenario.obstacles == load_scenario(
        SCENARIOS / "paper_dynamic.toml").obstacles  # the world itself never changes


def test_the_random_variant_has_moving_and_static_cylinders():
    env = gymnasium.make("psomfb/Navigation-Random-v0")
    for seed in range(3):
        env.reset(seed=seed)
        motions = [o.motion for o in env.unwrapped.scenario.obstacles]
        assert motions.count("static") == 4 and set(motions) == {"static", "bounce", "circular"}
        assert env.observation_space["prior_centers"].shape == (4, 2)  # the static map


def test_the_crowd_variant_is_pedestrians_and_they_walk():
    env = gymnasium.make("psomfb/Navigation-Crowd-v0")
    env.reset(seed=4)
    scenario = env.unwrapped.scenario
    assert len(scenario.obstacles) == 10
    assert {o.motion for o in scenario.obstacles} == {"pedestrian"}
    start = env.unwrapped._env.physics.obstacle_positions().copy()
    for _ in range(10):
        *_, terminated, truncated, info = env.step(np.zeros(2))
        if terminated or truncated:
            break
    moved = np.hypot(*(env.unwrapped._env.physics.obstacle_positions() - start).T)
    assert moved.max() > 0.1  # they walk (preferred speed 1 m/s)
    assert "prior_centers" not in env.observation_space.spaces  # nothing static to know


def test_a_step_after_a_variant_s_episode_ended_raises():
    env = gymnasium.make("psomfb/Navigation-Crowd-v0", time_limit=0.5)
    env.reset(seed=0)
    for _ in range(100):
        *_, terminated, truncated, _ = env.step(np.zeros(2))
        if terminated or truncated:
            break
    assert terminated or truncated
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset"):
        env.step(np.zeros(2))


def test_make_vec_runs_a_few_steps():
    envs = gymnasium.make_vec("psomfb/Navigation-v0", num_envs=2, vectorization_mode="sync")
    obs, info = envs.reset(seed=0)
    assert obs["position"].shape == (2, 2) and list(info["cost"]) == [0.0, 0.0]
    for _ in range(10):
        obs, reward, terminated, truncated, info = envs.step(np.array([[0.5, 0.0], [0.0, 0.5]]))
    assert obs["position"][0, 0] > 1.1 and obs["position"][1, 1] > 1.1
    assert obs["time"].shape == (2, 1) and list(info["cost"]) == [0.0, 0.0]
    assert envs.single_observation_space.contains({k: v[0] for k, v in obs.items()})
    envs.close()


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
