"""Velocity of obstacles estimated from rangefinder readings alone."""

import numpy as np
import pytest

from perception.belief import BeliefMap
from perception.tracking import TrackTable, fit_circle
from sim.episode import make_environment
from sim.navigation import robot_observation
from tests.helpers import write_scenario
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
