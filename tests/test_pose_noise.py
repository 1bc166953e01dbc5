"""A robot that is not sure where it is, and noise no planner can rebuild."""

import dataclasses
import math

import numpy as np
import pytest

from sim.episode import make_environment, run_episode
from sim.task import NOISE_STREAM, noise_generators
from world.scenario import load_scenario, parse_scenario

RING = [{"center": [5.0 + 1.2 * math.cos(a), 5.0 + 1.2 * math.sin(a)], "radius": 0.3}
        for a in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)]


def _still(sensing, time_limit, obstacles=(), sim=None, seed=3, world_seed=None):
    sim = {"time_limit": time_limit, **(sim or {})}
    if world_seed is not None:
        sim["world_seed"] = world_seed
    doc = {"name": "still", "robot": {"start": [5.0, 5.0], "goal": [100.0, 5.0], "radius": 0.3},
           "sensing": sensing, "sim": sim, "planner": {"seed": seed},
           "obstacles": list(obstacles)}
    return parse_scenario(doc, "still")


def _errors(scenario):
    """(ticks, 2) the planner's position minus the truth, tick by tick.

    The robot creeps toward its far goal at 1 cm/s (fast enough not to be stuck).
    """
    env, task = make_environment(scenario)
    ts = env.reset()
    out = [ts.observation["position"] - env.physics.robot_position()]
    while not ts.last():
        ts = env.step(np.array([0.01, 0.0]))
        out.append(ts.observation["position"] - env.physics.robot_position())
    return np.array(out), task


def test_the_pose_error_has_its_standard_deviation_and_correlation_time():
    # 2000 s at 10 Hz: a thousand correlation times of 2 s, 20,000 ticks
    scenario = _still({"pose_noise": 0.05, "pose_noise_time": 2.0}, 2000.0,
                      sim={"timestep": 0.01, "control_period": 0.1})
    err, task = _errors(scenario)
    assert len(err) > 19_000
    std = err.std(axis=0)
    assert std == pytest.approx([0.05, 0.05], rel=0.1)
    # an Ornstein-Uhlenbeck process sampled every 0.1 s: lag-1 correlation exp(-0.1 / 2)
    lag1 = np.mean([np.corrcoef(err[:-1, i], err[1:, i])[0, 1] for i in range(2)])
    assert -0.1 / math.log(lag1) == pytest.approx(2.0, rel=0.1)
    # the two axes are independent
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 0.1
    # the summary's mean error: a Rayleigh's mean, sigma sqrt(pi / 2)
    log = task.log
    assert log.estimate_error_sum / log.estimate_ticks == pytest.approx(
        0.05 * math.sqrt(math.pi / 2.0), rel=0.1)
    assert log.estimate_error_max == pytest.approx(np.linalg.norm(err, axis=1).max())


def test_without_pose_noise_the_planner_gets_the_truth():
    err, task = _errors(_still({}, 2.0))
    assert not err.any() and task.log.estimate_error_max == 0.0


def _first_noise(scenario):
    """The first tick's ranging noise: each hit ray's reading minus the exact one."""
    env, _ = make_environment(scenario)
    ts = env.reset()
    seen = ts.observation["ray_ranges"]
    exact = env.physics.ray_ranges()
    hit = (exact > 0) & (seen > 0)
    assert hit.sum() > 20  # the ring fills many rays: the comparison has teeth
    return seen - exact, hit


def _would_be(generator, scenario):
    """The first tick's noise a generator would give, drawn as the sensors draw it."""
    shape = (12, scenario.rays_per_sector)
    return generator.normal(0.0, scenario.realism.noise_std, shape)


def test_no_planner_input_reproduces_the_sensor_noise():
    scenario = _still({"noise_std": 0.05}, 1.0, RING, seed=3)
    noise, hit = _first_noise(scenario)

    def matches(generator):
        return np.allclose(_would_be(generator, scenario)[hit], noise[hit], atol=1e-9)

    # the stream the sensors do draw from: the test can tell a match
    assert matches(noise_generators(scenario.world_digest(), scenario.seed)[0])
    # what a planner has: its seed, and default_rng(seed) (the navigator's generator);
    # what it could build from the seed with this module's own constant
    tries = [np.random.default_rng(scenario.seed),
             np.random.default_rng(np.random.default_rng(scenario.seed)
                                   .bit_generator.seed_seq.spawn(1)[0])]
    for n in range(1, 5):
        tries += [np.random.default_rng(child)
                  for child in np.random.SeedSequence(scenario.seed).spawn(n)]
    tries += [np.random.default_rng(scenario.seed + k) for k in (-1, 1, 2)]
    for world_seed in (0, 1):
        tries += [np.random.default_rng(child) for child in np.random.SeedSequence(
            [world_seed, scenario.seed], spawn_key=(NOISE_STREAM,)).spawn(2)]
        tries += [np.random.default_rng(child) for child in np.random.SeedSequence(
            world_seed, spawn_key=(NOISE_STREAM, scenario.seed)).spawn(2)]
    assert not any(matches(g) for g in tries)
    # the same world and seed under another name: another noise (the key is the world)
    renamed = dataclasses.replace(scenario, name="renamed")
    assert not matches(noise_generators(renamed.world_digest(), scenario.seed)[0])
    # another world seed, another noise, same planner seed
    other, _ = _first_noise(_still({"noise_std": 0.05}, 1.0, RING, seed=3, world_seed=1))
    assert not np.allclose(other[hit], noise[hit])


def test_no_planner_input_reproduces_the_pose_error():
    scenario = _still({"pose_noise": 0.02}, 1.0, seed=5)
    err, _ = _errors(scenario)

    def first(generator):
        return generator.normal(0.0, 0.02, 2)

    assert np.allclose(first(noise_generators(scenario.world_digest(), 5)[1]), err[0],
                       atol=1e-12)
    tries = [np.random.default_rng(5)] + [np.random.default_rng(c) for n in range(1, 5)
                                          for c in np.random.SeedSequence(5).spawn(n)]
    assert not any(np.allclose(first(g), err[0], atol=1e-9) for g in tries)


@pytest.mark.parametrize("planner", ["pso-mfb", "pso-mfb-global", "tangent-graph"])
def test_planners_reach_the_goal_from_an_estimated_pose(planner):
    scenario = load_scenario("models/scenarios/paper_static.toml").with_realism(
        "ideal", {"pose_noise": 0.02, "pose_noise_time": 2.0})  # the realistic profile's
    summary = run_episode(scenario, planner=planner).summary(trajectory=False)
    assert summary["outcome"] == "goal"
    assert 0.01 < summary["localisation_error_mean"] < 0.05
    assert summary["localisation_error_max"] >= summary["localisation_error_mean"]
