"""Velocity of obstacles estimated from rangefinder readings alone."""

import numpy as np
import pytest

from perception.belief import BeliefMap
from perception.records import BeliefSettings, Fits
from perception.tracking import TrackTable, associate, fit_circle_span, ring_velocity
from psomfb.navigator import ObstacleMap
from sim.episode import make_environment
from sim.navigation import robot_observation
from sim.tracking_report import TrackingLog
from tests.helpers import feed_rays, write_scenario
from world.motion import Obstacle, ObstacleMotion
from world.scenario import load_scenario


def test_circle_fit_recovers_an_arc():
    a = np.linspace(0.3, 1.2, 7)
    pts = np.array([2.0, -1.0]) + 0.45 * np.stack([np.cos(a), np.sin(a)], axis=1)
    cx, cy, radius = fit_circle_span(pts, 0, len(pts))
    assert (cx, cy) == pytest.approx((2.0, -1.0)) and radius == pytest.approx(0.45)
    # collinear points: a line, not a circle
    line = np.stack([np.linspace(0.0, 1.0, 5), np.linspace(1.0, 3.0, 5)], axis=1)
    assert fit_circle_span(line, 0, 5) == (np.inf, np.inf, np.inf)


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
    settings = BeliefSettings(window=6, reach=1.0).typed()

    def velocity(window):  # the first track's least-squares slope over `window` fixes
        a = table.arrays
        return ring_velocity(a.ts, a.xs, a.ys, a.fixes, int(a.order[0]), window)

    times = np.cumsum(rng.uniform(0.04, 0.06, 40))
    truth = np.array([0.3, -0.2])
    centres = []
    for t in times:
        centre = np.array([1.0, 2.0]) + truth * t + rng.normal(0.0, 0.01, 2)
        centres.append(centre)
        fit = Fits(centre[None], np.array([0.3]), np.zeros(1), np.zeros(1, np.int64),
                   np.ones(1, np.int64), centre[None])
        table.room(1)
        associate(float(t), np.zeros(2), fit, settings, table.arrays)
        n = len(centres)
        assert len(table) == 1 and table.views()[0].fixes == n
        for window in (2, 6, 10):
            expected = np.zeros(2)
            if n >= 2:
                k = min(n, window)
                expected = np.polyfit(times[n - k:n], np.array(centres[-k:]), 1)[0]
            assert np.allclose(velocity(window), expected, rtol=1e-9, atol=1e-12)
        assert np.array_equal(table.centres(0, min(n, 10)), np.array(centres[-10:]))
    assert np.allclose(velocity(10), truth, atol=0.05)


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


# ------------------------------------------------------------------ tracks, clean rays

def test_a_mover_that_stopped_while_hidden_is_still_its_own_track():
    # 1 m/s, last seen at 0.45 s, hidden 0.8 s, seen again where it stopped: 0.8 m short
    # of where it was predicted, within the reach of how far it may have gone. One
    # track, its history kept (not a new obstacle beside a phantom).
    belief = BeliefMap(9, 3.0)
    for k in range(10):
        feed_rays(belief, 0.05 * k, np.zeros(2), [[1.0 + 0.05 * k, 0.5]], 0.2)
    for k in range(10, 26):
        feed_rays(belief, 0.05 * k, np.zeros(2), [])
    feed_rays(belief, 1.3, np.zeros(2), [[1.45, 0.5]], 0.2)
    assert len(belief.tracks) == 1 and len(belief.tracks[0].times) == 11


def test_a_moving_track_is_forgotten_after_forget_seconds_unseen():
    for forget, hidden, kept in ((1.0, 0.9, True), (1.0, 1.1, False), (0.5, 0.45, True),
                                 (0.5, 0.55, False)):
        belief = BeliefMap(9, 3.0, BeliefSettings(forget=forget))
        for k in range(10):  # 1 m/s, last seen at 0.45 s
            feed_rays(belief, 0.05 * k, np.zeros(2), [[1.0 + 0.05 * k, 0.5]], 0.2)
        for k in range(1, round(hidden / 0.05) + 1):
            feed_rays(belief, 0.45 + 0.05 * k, np.zeros(2), [])
        assert (len(belief.sensed.radii) == 1) == kept, (forget, hidden)


def test_an_unseen_tracks_margin_grows_with_its_velocitys_uncertainty_up_to_half_a_metre():
    # Seen twice (velocity unknown: 0.5 m/s allowed) and then not for 1.5 s (forgotten
    # only after 2 s): the margin grows with the time unseen, and stops at 0.5 m.
    belief = BeliefMap(9, 3.0, BeliefSettings(forget=2.0))
    for k in range(2):
        feed_rays(belief, 0.05 * k, np.zeros(2), [[1.5, 0.5]], 0.2)
    margins = []
    for k in range(30):
        feed_rays(belief, 0.05 * (k + 2), np.zeros(2), [])
        margins.append(float(belief.sensed.margins[0]))
    assert all(b > a for a, b in zip(margins[:15], margins[1:16], strict=True))
    assert margins[0] < 0.1 and max(margins) == 0.5


def test_a_rough_fit_widens_the_tracks_margin():
    # The same mover seen through 1 cm of ranging noise: its fits' residuals widen the
    # margin over the clean one's, seen the same ticks.
    rng = np.random.default_rng(0)
    clean, rough = BeliefMap(9, 3.0), BeliefMap(9, 3.0, BeliefSettings(tolerance=0.06))
    for k in range(8):
        centre = np.array([[1.5 + 0.02 * k, 0.5]])
        feed_rays(clean, 0.05 * k, np.zeros(2), centre, 0.3)
        feed_rays(rough, 0.05 * k, np.zeros(2), centre, 0.3, noise=(rng, 0.01))
    assert len(clean.sensed.radii) == 1 and len(rough.sensed.radii) == 1
    assert rough.sensed.margins[0] > clean.sensed.margins[0] + 0.005


def _track_at(belief, point):
    """The track whose first fix is at ``point``."""
    return next(tr for tr in belief.tracks if np.allclose(tr.centres[0], point, atol=1e-6))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_fit_joins_the_track_predicted_nearest_after_an_occlusion(side):
    # A mover at 1 m/s hidden for half a second reappears 0.55 m from where it was last
    # seen and 0.45 m from a still circle, within that one's reach of 0.5 m (beside its
    # way on either side, so that either fit comes first in the scan). It joins its own
    # track, predicted along its velocity to exactly there, not the nearer still one.
    belief = BeliefMap(27, 3.0, BeliefSettings(reach=0.5, gap=0.1, settle_fixes=40))  # fine rays
    still = np.array([2.0, 0.6 + side * 0.45])
    for k in range(10):
        feed_rays(belief, 0.05 * k, np.zeros(2), [[1.0 + 0.05 * k, 0.6], still], 0.15)
    for k in range(10, 20):
        feed_rays(belief, 0.05 * k, np.zeros(2), [still], 0.15)
    back = np.array([2.0, 0.6])
    feed_rays(belief, 1.0, np.zeros(2), [back, still], 0.15)
    assert len(belief.tracks) == 2
    assert np.allclose(_track_at(belief, still).centres, still, atol=1e-6)
    assert np.allclose(_track_at(belief, [1.0, 0.6]).centres[-1], back, atol=1e-6)


def test_a_track_takes_one_fit_a_tick():
    # A circle appearing within reach of a tracked one the same tick as its fix: a new
    # track, not a second fix of the old one.
    belief = BeliefMap(9, 3.0, BeliefSettings(reach=1.0))
    upper, lower = [2.0, 0.8], [2.0, 0.0]
    for k in range(6):
        feed_rays(belief, 0.05 * k, np.zeros(2), [upper], 0.2)
    feed_rays(belief, 0.3, np.zeros(2), [lower, upper], 0.2)
    assert sorted(len(tr.times) for tr in belief.tracks) == [1, 7]
