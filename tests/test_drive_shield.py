"""The drive shield: the robot's model of its own drive against MuJoCo, and what it keeps off."""

import numpy as np
import pytest

from planners.drive_shield import Drive, candidates, rollout, shield
from planners.global_path import Movers, plan_global
from psomfb.local_search import Obstacles
from sim.episode import make_environment
from tests.helpers import write_scenario
from world.scenario import load_scenario

WALL = {"center": (5.0, 5.0), "radius": 0.5}


def _env(tmp_path, profile, obstacles=()):
    # The drive's model against MuJoCo's drive: the robot told where it truly is (the
    # realistic profile's pose error would blur what is measured here).
    path = write_scenario(tmp_path, f"{profile}.toml", start=(2.0, 5.0), goal=(9.0, 9.0),
                          obstacles=list(obstacles), time_limit=20.0,
                          extra="[sensing]\npose_noise = 0.0\n")
    path.write_text(path.read_text().replace('name = "t"',
                                             f'name = "t"\nprofile = "{profile}"'))
    scenario = load_scenario(path)
    env, task = make_environment(scenario)
    return scenario, env, task


def _drive(scenario):
    r = scenario.realism
    return Drive(r.max_accel, r.lag, r.planner_latency, scenario.control_period,
                 scenario.max_speed)


@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_the_rollout_stops_where_mujoco_stops(tmp_path, profile):
    # Full speed along x, then a stop: the rollout from the tick of the stop command
    # predicts where MuJoCo's drive (mass, servo, force limit, latency) comes to rest.
    scenario, env, _ = _env(tmp_path, profile)
    ts = env.reset()
    for _ in range(30):
        ts = env.step(np.array([0.5, 0.0]))
    p0 = np.asarray(ts.observation["position"], dtype=float).copy()
    v0 = np.asarray(ts.observation["velocity"], dtype=float).copy()
    predicted = p0 + rollout(_drive(scenario), v0, np.array([0.5, 0.0]),
                             np.zeros((1, 2)))[0, -1]
    for _ in range(40):
        ts = env.step(np.zeros(2))
    rest = np.asarray(ts.observation["position"], dtype=float)
    travel = rest[0] - p0[0]
    assert travel > (0.1 if profile == "realistic" else 0.02)  # there is a stop to predict
    assert np.linalg.norm(predicted - rest) < 0.1 * travel


def _approach(tmp_path, profile, shielded, reverse_at=0.15):
    """Drive at the wall, turning back ``reverse_at`` m from it.

    Returns:
        ``(hit, least gap, gap where the shield first changed the command)``.
    """
    scenario, env, task = _env(tmp_path, profile, [WALL])
    drive = _drive(scenario)
    ts = env.reset()
    sent = np.zeros(2)
    least, first = np.inf, None
    centre, reach = np.array(WALL["center"]), WALL["radius"] + scenario.robot_radius
    for _ in range(200):
        p = np.asarray(ts.observation["position"], dtype=float)
        gap = float(np.linalg.norm(p - centre)) - reach
        least = min(least, gap)
        wanted = np.array([0.5, 0.0]) if gap > reverse_at else np.array([-0.5, 0.0])
        command = (shield(drive, p, np.asarray(ts.observation["velocity"], dtype=float),
                          sent, wanted, centre[None], np.array([reach]))
                   if shielded else wanted)
        if first is None and not np.array_equal(command, wanted):
            first = gap
        sent = command
        ts = env.step(command)
        if ts.last():
            break
    return task.outcome == "collision", least, first


def test_a_late_reversal_under_the_realistic_drive_hits_and_the_shield_prevents_it(tmp_path):
    hit, _, _ = _approach(tmp_path, "realistic", shielded=False)
    assert hit  # the lag and the acceleration limit carry the robot into the wall
    hit, least, first = _approach(tmp_path, "realistic", shielded=True)
    assert not hit and least >= 0.0 and first is not None


def test_the_shield_brakes_as_late_as_the_drive_allows(tmp_path):
    # Never turning back: the shield alone stops the robot. The agile drive is let on
    # to a few cm; the realistic base (0.15 m to stop from 0.5 m/s) is held back earlier.
    agile = _approach(tmp_path, "ideal", shielded=True, reverse_at=-1.0)
    sluggish = _approach(tmp_path, "realistic", shielded=True, reverse_at=-1.0)
    for hit, least, _ in (agile, sluggish):
        assert not hit and least >= 0.0
    assert agile[2] < 0.08 < 0.15 < sluggish[2]


def test_the_shield_passes_a_clear_command_and_turns_from_a_mover():
    drive = Drive(1.0, 0.1, 0.05, 0.05, 0.5)
    p, v = np.array([5.0, 5.0]), np.array([0.5, 0.0])
    far = shield(drive, p, v, v, v, np.array([[9.0, 9.0]]), np.array([0.8]))
    assert np.array_equal(far, v)
    # 0.3 m ahead: a still obstacle the robot can brake for, a mover coming head on that
    # it cannot keep going towards
    ahead = np.array([[5.9, 5.0]])
    assert np.array_equal(shield(drive, p, v, v, v, ahead, np.array([0.6])), v)
    out = shield(drive, p, v, v, v, ahead, np.array([0.6]), np.array([[-0.3, 0.0]]))
    assert not np.array_equal(out, v)
    # 0.1 m further off, some commands are safe: it changes the wanted one as little as
    # it must. What it sends, it would pass as wanted; every candidate nearer to the
    # wanted command it would not.
    mover = (ahead + [0.1, 0.0], np.array([0.6]), np.array([[-0.3, 0.0]]))
    out = shield(drive, p, v, v, v, *mover)
    assert not np.array_equal(out, v)
    assert np.array_equal(shield(drive, p, v, v, out, *mover), out)
    nearer = [c for c in candidates(v, 0.5)
              if np.linalg.norm(c - v) < np.linalg.norm(out - v) - 1e-12]
    assert nearer and all(not np.array_equal(shield(drive, p, v, v, c, *mover), c)
                          for c in nearer)


def test_turning_onto_a_route_costs_time_under_a_lagging_drive():
    # Two routes round a wall of two circles, the left one 11 cm shorter; the robot
    # moves right at full speed.
    start, goal = np.array([5.0, 3.0]), np.array([5.0, 8.0])
    obstacles = Obstacles(np.array([[4.35, 5.5], [5.75, 5.5]]), np.array([0.75, 0.75]))
    v = np.array([0.5, 0.0])
    instant = plan_global(start, goal, obstacles, Movers.none(), velocity=v, accel=np.inf)
    lagging = plan_global(start, goal, obstacles, Movers.none(), velocity=v, accel=0.5)
    assert instant.points[1, 0] < 5.0  # the shorter left route
    assert lagging.points[1, 0] > 5.0  # the one it is already heading for


def test_being_within_one_obstacles_margin_does_not_excuse_nearing_another():
    # Braking after the wanted command would carry the robot 3 cm into the obstacle
    # ahead; beside it the belief has a circle the robot already stands 5 cm inside
    # (a margin, a phantom). The shield turns away all the same.
    drive = Drive(1.0, 0.1, 0.05, 0.05, 0.5)
    p, v = np.array([5.0, 5.0]), np.array([0.5, 0.0])
    ahead, beside = np.array([5.75, 5.0]), np.array([5.0, 4.4])
    braking = p + rollout(drive, v, v, v[None])[0]
    assert (np.linalg.norm(braking - ahead, axis=1) - 0.6).min() < -0.02
    alone = shield(drive, p, v, v, v, ahead[None], np.array([0.6]))
    both = shield(drive, p, v, v, v, np.array([ahead, beside]), np.array([0.6, 0.65]))
    assert not np.array_equal(alone, v) and np.array_equal(both, alone)
