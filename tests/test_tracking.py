"""Velocity of obstacles estimated from rangefinder readings alone."""

import numpy as np
import pytest

from perception.belief import BeliefMap
from perception.tracking import TrackTable, fit_circle
from psomfb.navigator import ObstacleMap
from sim.episode import make_environment
from sim.navigation import robot_observation
from sim.tracking_report import TrackingLog
from tests.helpers import write_scenario
from world.motion import Obstacle, ObstacleMotion
from world.scenario import load_scenario


def test_circle_fit_recovers_an_arc():
    a = np.linspace(0.3, 1.2, 7)
    pts = np.array([2.0, -1.0]) + 0.45 * np.stack([np.cos(a), np.sin(a)], axis=1)
    centre, radius = fit_circle(pts)
    assert centre == pytest.approx([2.0, -1.0]) and radius == pytest.approx(0.45)


@pytest.mark.parametrize("heading, speed", [(110.0, 0.2), (200.0, 0.12)])
def test_linear_obstacle_velocity_from_rangefinders_within_ten_percent(tmp_path, heading, speed):
    # the robot stands still; a linear mover passes through its sensing range
    h = np.radians(heading)
    start = np.array([5.0, 5.0]) + np.array([1.0, 0.3]) - 8.0 * speed * np.array([np.cos(h), np.sin(h)])
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.0, 9.0),
                          obstacles=[{"center": tuple(start), "radius": 0.3, "motion": "linear",
                                      "speed": speed, "heading_deg": heading}])
    scenario = load_scenario(path)
    env, _ = make_environment(scenario)
    ts = env.reset()
    belief = BeliefMap(scenario.rays_per_sector, scenario.max_range)
    estimates = []
    for _ in range(int(16.0 / scenario.control_period)):
        belief.update(robot_observation(ts.observation))
        if len(belief.sensed.radii) == 1 and belief.sensed_fixes[0] >= 6:
            estimates.append(belief.sensed.velocities[0])
        ts = env.step(np.zeros(2))
    assert len(estimates) > 10
    truth = speed * np.array([np.cos(h), np.sin(h)])
    errors = [np.linalg.norm(v - truth) / speed for v in estimates]
    assert np.median(errors) < 0.10


def test_track_velocity_is_the_least_squares_slope_of_its_last_fixes():
    # noisy fixes of a mover, four times as many as the track table remembers
    rng = np.random.default_rng(7)
    table = TrackTable(memory=10)
    times = np.cumsum(rng.uniform(0.04, 0.06, 40))
    truth = np.array([0.3, -0.2])
    centres = []
    for t in times:
        centre = np.array([1.0, 2.0]) + truth * t + rng.normal(0.0, 0.01, 2)
        centres.append(centre)
        table.associate(float(t), np.zeros(2), centre[None], np.array([0.3]), np.zeros(1),
                        np.zeros(1, np.int64), np.ones(1, np.int64), centre[None], 6, 1.0,
                        False)
        n = len(centres)
        assert len(table) == 1 and table.views()[0].fixes == n
        for window in (2, 6, 10):
            expected = np.zeros(2)
            if n >= 2:
                k = min(n, window)
                expected = np.polyfit(times[n - k:n], np.array(centres[-k:]), 1)[0]
            assert np.allclose(table.velocity(0, window), expected, rtol=1e-9, atol=1e-12)
        assert np.array_equal(table.centres(0, min(n, 10)), np.array(centres[-10:]))
    assert np.allclose(table.velocity(0, 10), truth, atol=0.05)


def test_tracking_report_judges_every_tick_against_the_truth():
    # Two obstacles the robot was not given (a linear mover and a still one) and a given
    # one: the report times detection from first reach, measures each match's centre
    # and velocity error, ignores a phantom and the given obstacle, and waits for a
    # track's window of fixes before judging its velocity.
    motion = ObstacleMotion((Obstacle((4.0, 0.0), 0.3, "linear", 0.2, 90.0),
                             Obstacle((0.0, 4.0), 0.5), Obstacle((1.0, 1.0), 0.4)))
    log = TrackingLog(np.array([True, True, False]), motion, max_range=3.0)
    in_reach = None
    for k in range(40):
        t = 0.05 * k
        truth = motion.positions(t)
        robot = np.array([0.05 * k, 0.0])  # driving toward the mover
        if in_reach is None and np.linalg.norm(truth[0] - robot) - 0.3 <= 3.0:
            in_reach = t
        centers, velocities, fixes = [], [], []
        if t >= 1.0:  # tracked 5 cm off; from its 6th fix its velocity is 0.03 m/s off
            n = int(round((t - 1.0) / 0.05)) + 1
            centers.append(truth[0] + [0.05, 0.0])
            velocities.append([0.03, 0.2] if n >= 6 else [0.5, -0.4])
            fixes.append(n)
        centers.append([9.0, 9.0])  # a phantom, far from everything
        velocities.append([0.0, 0.0])
        fixes.append(10)
        sensed = ObstacleMap(np.array(centers), np.full(len(centers), 0.3),
                             np.ones(len(centers), bool), np.array(velocities),
                             np.zeros(len(centers)))
        log.note(t, robot, sensed, truth, np.array(fixes))
    report = log.report()
    assert 0.0 < in_reach < 1.0
    assert report["obstacles_in_range"] == 1 and report["detected"] == 1
    assert report["detection_delay_mean"] == pytest.approx(1.0 - in_reach)
    assert report["position_error_mean"] == pytest.approx(0.05)
    assert report["position_error_max"] == pytest.approx(0.05)
    assert report["velocity_error_mean"] == pytest.approx(0.03)  # only from the 6th fix
    assert log.report() == report  # judged once, the same when asked again
