"""Movers the contact solver feels, people who push and react, laws kept in MuJoCo."""

import dataclasses
import json

import numpy as np
import pytest

from sim.episode import make_environment, run_episode
from sim.outputs import write_json_atomic
from sim.task import Track
from world.motion import ObstacleMotion
from world.scenario import parse_scenario

ARENA = {"bounds": [0.0, 0.0, 12.0, 10.0]}


def _world(obstacles, start=(5.0, 5.0), goal=(5.0, 9.5), time_limit=3.0, robot=None,
           extra=None):
    doc = {"name": "w", "robot": {"start": list(start), "goal": list(goal), "radius": 0.3,
                                  **(robot or {})},
           "sim": {"on_contact": "continue", "time_limit": time_limit},
           "arena": dict(ARENA), "obstacles": obstacles}
    doc.update(extra or {})
    return parse_scenario(doc, "w")


def _hold_still(scenario, command=(0.0, 0.0)):
    """Step the environment under a fixed command; the task, robot and obstacle rows."""
    env, task = make_environment(scenario)
    ts = env.reset()
    robot, obstacles = [env.physics.robot_position()], [env.physics.obstacle_positions()]
    while not ts.last():
        ts = env.step(np.asarray(command, dtype=float))
        robot.append(env.physics.robot_position())
        obstacles.append(env.physics.obstacle_positions())
    return task, np.array(robot), np.array(obstacles)


def _ram(speed):
    """A 0.3 m cylinder driven at ``speed`` straight through a robot standing at (5, 5)."""
    return _world([{"center": [3.0, 5.0], "radius": 0.3, "motion": "linear",
                    "speed": speed, "heading_deg": 0.0}])


def test_a_cylinder_pushing_at_2_m_s_keeps_the_robot_within_25_mm():
    task, robot, _ = _hold_still(_ram(2.0))
    log = task.log
    assert log.contact_time > 1.0  # it pushes the robot along, in contact
    assert 0.0 < log.max_penetration <= 0.025
    # the robot goes with it: 2 m/s for the 2 s after contact, braking as it may
    assert robot[-1, 0] - robot[0, 0] > 3.0


def test_at_20_m_s_the_robot_is_shoved_not_passed_through():
    scenario = _ram(20.0)
    task, robot, obstacles = _hold_still(scenario)
    log = task.log
    assert task.outcome != "collision"  # on_contact = "continue"
    # the obstacle never gets past the robot: its centre stays behind the robot's
    assert np.all(obstacles[:, 0, 0] < robot[:, 0])
    assert log.swept_min_clearance >= -0.15
    # momentum: the 5 kg robot is brought from rest to the obstacle's 20 m/s within
    # about one physics step, F ~ m v / h = 5 * 20 / 0.005 = 20 kN
    estimate = scenario.realism.mass * 20.0 / scenario.timestep
    assert log.peak_contact_force < 50e3
    # measured 26 kN: the stiff contact overshoots (the robot leaves at about 23.6 m/s)
    assert estimate < log.peak_contact_force < 1.5 * estimate


def test_a_kinematic_mover_keeps_its_law_whatever_it_hits():
    scenario = _ram(2.0)
    task, robot, obstacles = _hold_still(scenario)
    times = np.array(task.log.times)[::10][:len(obstacles)]
    law = scenario.motion.track(times)[:, 0]
    assert np.abs(obstacles[:len(times), 0] - law).max() < 1e-12


def test_a_robot_pushing_a_pedestrian_moves_it():
    # A person standing at its only goal (the driving term only damps it). The robot's
    # repulsion alone would keep it ahead of a slow robot; a heavy, fast one (200 kg,
    # 1.6 kN of drive, 4 m/s) catches it and shoves it away: a contact with a body.
    person = {"center": [8.0, 5.0], "radius": 0.3, "motion": "pedestrian", "speed": 0.5,
              "goals": [[8.0, 5.0]], "mass": 60.0}
    heavy = {"dynamics": {"mass": 200.0}}
    fast = {"max_speed": 4.0}
    _, _, still = _hold_still(_world([person], extra=heavy, robot=fast, time_limit=3.0))
    assert np.abs(still[:, 0] - [8.0, 5.0]).max() < 0.01  # alone, it stays
    task, robot, pushed = _hold_still(_world([person], extra=heavy, robot=fast,
                                             time_limit=3.0), command=(4.0, 0.0))
    assert task.log.contact_time > 0.0 and task.log.peak_contact_force > 100.0
    assert len(task.log.contact_onsets) >= 1
    assert pushed[-1, 0, 0] - 8.0 > 1.0  # shoved ahead of the robot
    assert np.all(np.linalg.norm(pushed[:, 0] - robot, axis=1) > 0.6 - 0.03)


def test_a_kinematic_mover_shoves_a_pedestrian_out_of_its_way():
    # Pedestrians are not repelled by movers (only by the robot, one another, static
    # obstacles and walls): what moves this one is the contact alone.
    obstacles = [{"center": [2.0, 2.0], "radius": 0.3, "motion": "linear", "speed": 1.0,
                  "heading_deg": 0.0},
                 {"center": [4.0, 2.0], "radius": 0.3, "motion": "pedestrian", "speed": 0.5,
                  "goals": [[4.0, 2.0]]}]
    _, _, rows = _hold_still(_world(obstacles, time_limit=4.0))
    gap = np.linalg.norm(rows[:, 1] - rows[:, 0], axis=1) - 0.6
    assert rows[-1, 1, 0] > 5.0  # carried ahead
    assert gap.min() > -0.02  # and never run through


def _crossing(extra_static=()):
    people = [
        {"center": [6.0, 1.0], "radius": 0.3, "motion": "pedestrian", "speed": 1.0,
         "goals": [[6.0, 9.0], [6.0, 1.0]]},
        {"center": [8.0, 9.0], "radius": 0.3, "motion": "pedestrian", "speed": 1.2,
         "goals": [[8.0, 1.0], [8.0, 9.0]]},
        {"center": [11.0, 8.0], "radius": 0.3, "motion": "pedestrian", "speed": 0.8,
         "goals": [[1.0, 2.0], [11.0, 8.0]]},
    ]
    return _world(people + list(extra_static), start=(1.0, 5.0), goal=(11.0, 5.0),
                  time_limit=40.0, extra={"sim": {"time_limit": 40.0}})


def test_pedestrians_react_to_the_robot():
    scenario = _crossing()
    paths = {}
    for planner in ("pso-mfb", "oda-only"):
        episode = run_episode(scenario, planner=planner)
        summary = episode.summary()
        paths[planner] = summary["obstacle_trajectories"]
        assert set(paths[planner]) == {"0", "1", "2"}
        assert summary["pedestrian_min_clearance"] > 0.0
        assert summary["contact_time"] == 0.0  # no one was shoved: they stepped aside
    # the same world, two planners: the people walked differently around the robot
    # (nothing else differs: the walkers are deterministic)
    apart = 0.0
    for key in ("0", "1", "2"):
        a, b = (np.array(paths[p][key]) for p in ("pso-mfb", "oda-only"))
        n = min(len(a), len(b))
        apart = max(apart, np.abs(a[:n, 1:] - b[:n, 1:]).max())
    assert apart > 0.02


def test_pedestrians_never_enter_a_static_obstacle():
    pillar = {"center": [6.0, 5.0], "radius": 0.6}  # in the way of the first walker
    scenario = _crossing([pillar])
    summary = run_episode(scenario, planner="oda-only").summary()
    for key, rows in summary["obstacle_trajectories"].items():
        rows = np.array(rows)
        gap = np.linalg.norm(rows[:, 1:] - pillar["center"], axis=1) - 0.6 - 0.3
        assert gap.min() > 0.0, key
        inside = (rows[:, 1] > 0.3) & (rows[:, 1] < 11.7) & (rows[:, 2] > 0.3) & (rows[:, 2] < 9.7)
        assert inside.all(), key  # and stay off the walls
    walker = np.array(summary["obstacle_trajectories"]["0"])
    assert walker[:, 2].max() > 8.0  # it got past the pillar toward its goal


def test_the_free_laws_are_logged_every_step_and_kept_in_mujoco():
    walk = {"center": [3.0, 3.0], "radius": 0.3, "motion": "random-walk", "speed": 0.5,
            "heading_deg": 30.0, "turn_std_deg": 40.0}
    patrol = {"center": [9.0, 2.0], "radius": 0.3, "motion": "waypoints", "speed": 0.7,
              "waypoints": [[9.0, 8.0], [11.0, 8.0]], "mode": "pingpong"}
    bounce = {"center": [2.0, 8.0], "radius": 0.3, "motion": "bounce", "speed": 1.5,
              "heading_deg": 60.0}
    scenario = _world([walk, patrol, bounce], start=(6.0, 5.0), goal=(6.0, 6.0),
                      time_limit=8.0)
    env, task = make_environment(scenario)
    ts = env.reset()
    seen = []
    while not ts.last():
        ts = env.step(np.zeros(2))
        seen.append((env.physics.now(), env.physics.obstacle_positions()))
    motion = ObstacleMotion(scenario.obstacles, scenario.bounds, scenario.world_seed,
                            scenario.timestep)
    for t, centres in seen:
        k = round(t / scenario.timestep)
        assert np.abs(centres - motion.positions(k * scenario.timestep)).max() < 1e-9
    summary = run_episode(scenario, planner="oda-only").summary()
    rows = np.array(summary["obstacle_trajectories"]["0"])
    assert list(summary["obstacle_trajectories"]) == ["0"]  # the walk only: no closed form
    assert len(rows) == len(summary["trajectory"])
    assert np.abs(rows[:, 1:] - motion.track(rows[:, 0])[:, 0]).max() < 1e-9


def test_the_logged_obstacles_spill_and_stream_as_the_lists_they_stand_for(monkeypatch,
                                                                          tmp_path):
    # A long episode's logged obstacles are spilled to disk as the robot's samples are,
    # and the summary written block by block is the text of the summary in memory.
    monkeypatch.setattr(Track, "KEEP", 64)
    scenario = _crossing()
    episode = run_episode(dataclasses.replace(scenario, time_limit=6.0), planner="oda-only")
    free = episode.task.log.free_track
    assert free.spilled > 0 and len(free) == episode.task.log.physics_steps
    for every in (1, 7):
        path = tmp_path / f"s{every}.json"
        write_json_atomic(path, episode.summary(trajectory="stream", every=every))
        whole = episode.summary(every=every)
        assert path.read_text() == json.dumps(whole, indent=1) + "\n"
        rows = np.array(whole["obstacle_trajectories"]["1"])
        assert np.array_equal(rows[:, 0], np.array(whole["trajectory"])[:, 0])
    assert len(json.loads(path.read_text())["obstacle_trajectories"]["0"]) == len(
        episode.trajectory(every=7))


def test_the_paper_scenes_movers_are_bodies_with_their_laws_velocities():
    scenario = _ram(0.7)
    env, _ = make_environment(scenario)
    env.reset()
    env.step(np.zeros(2))
    assert env.physics.obstacle_velocities()[0] == pytest.approx([0.7, 0.0])
    assert env.physics.model.nmocap == 0
