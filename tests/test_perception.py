"""Honest perception: the planner knows only what the robot is told and senses."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from perception.belief import BeliefMap
from perception.records import BeliefSettings
from psomfb.navigator import Observation
from psomfb.sectors import ray_bearings
from sim.episode import make_environment, run_episode
from sim.kinematic import cast_rays
from sim.navigation import robot_observation
from tests.helpers import feed_rays, write_scenario
from world.scenario import load_scenario

STATIC = [{"center": (4.0, 3.5), "radius": 0.5}, {"center": (6.5, 6.0), "radius": 0.6}]
# Both start inside the bats' first window but beyond the short sensor's reach.
MOVER = {"center": (3.0, 2.8), "radius": 0.3, "motion": "linear", "speed": 0.05,
         "heading_deg": 90.0}
FAR_STATIC = {"center": (3.0, 2.8), "radius": 0.4}


def _first_in_range(summary, scenario, index):
    """First time the robot's centre is within max_range of obstacle ``index``'s surface."""
    traj = np.array(summary["trajectory"])
    logged = summary["obstacle_trajectories"].get(str(index))
    centres = (scenario.motion.track(traj[:, 0])[:, index] if logged is None
               else np.array(logged)[:, 1:])
    gap = np.linalg.norm(centres - traj[:, 1:], axis=1) - scenario.motion.radii[index]
    hit = np.flatnonzero(gap <= scenario.max_range)
    assert len(hit), "the obstacle never came within range: the test shows nothing"
    return traj[hit[0], 0]


def _prefix_equal(a, b, t):
    a, b = np.array(a["trajectory"]), np.array(b["trajectory"])
    n = int(np.sum(a[:, 0] < t))
    return n > 10 and np.array_equal(a[:n], b[:n])


def _pair(tmp_path, base, extra_obstacle, prior, planner, more="", max_range=1.2):
    # A short sensor (max_range just above r_MR + SR) leaves the obstacle unseen while it
    # is already inside the 2 m window the bats fly in: a leak would show.
    extra = f'[perception]\nprior = "{prior}"\n[sensing]\nmax_range = {max_range}\n{more}'
    a = load_scenario(write_scenario(tmp_path, "a.toml", start=(1.0, 1.0), goal=(9.0, 9.0),
                                     obstacles=base, extra=extra))
    b = load_scenario(write_scenario(tmp_path, "b.toml", start=(1.0, 1.0), goal=(9.0, 9.0),
                                     obstacles=base + [extra_obstacle], extra=extra))
    sa = run_episode(a, seed=3, planner=planner).summary()
    sb = run_episode(b, seed=3, planner=planner).summary()
    return b, sa, sb


@pytest.mark.parametrize("planner", ["pso-mfb", "pso-mfb-global"])
def test_static_prior_an_unseen_mover_changes_nothing(tmp_path, planner):
    b, without, with_mover = _pair(tmp_path, STATIC, MOVER, "static", planner)
    t_seen = _first_in_range(with_mover, b, len(STATIC))
    assert t_seen > 1.0
    assert _prefix_equal(without, with_mover, t_seen)
    # the same pair under the paper's idealisation differs long before: the test has teeth
    b, without, with_mover = _pair(tmp_path, STATIC, MOVER, "all", planner)
    assert not _prefix_equal(without, with_mover, t_seen)


# A person walking in from the far corner toward the robot's way, and the robot not sure
# where it is: neither the pedestrian nor the pose error may leak before the rays see it.
PEDESTRIAN = {"center": (8.5, 1.5), "radius": 0.3, "motion": "pedestrian", "speed": 0.5,
              "goals": [(3.0, 7.0), (8.5, 1.5)]}
ARENA = "[arena]\nbounds = [0.0, 0.0, 10.0, 10.0]\n"


@pytest.mark.parametrize("planner", ["pso-mfb", "pso-mfb-global"])
@pytest.mark.parametrize("pose", ["", "pose_noise = 0.03\n"])
def test_an_unseen_pedestrian_changes_nothing_with_or_without_pose_noise(tmp_path, planner,
                                                                         pose):
    more = pose + ARENA
    b, without, with_person = _pair(tmp_path, STATIC, PEDESTRIAN, "static", planner, more)
    t_seen = _first_in_range(with_person, b, len(STATIC))
    assert t_seen > 1.0
    assert _prefix_equal(without, with_person, t_seen)
    if pose:
        assert with_person["localisation_error_mean"] > 0.005
    # once seen, the person changes the run: a reaction before would have shown
    assert not _prefix_equal(without, with_person, t_seen + 10.0)


@pytest.mark.parametrize("planner", ["pso-mfb", "pso-mfb-global"])
def test_no_prior_a_static_obstacle_out_of_range_changes_nothing(tmp_path, planner):
    b, without, with_it = _pair(tmp_path, STATIC, FAR_STATIC, "none", planner)
    t_seen = _first_in_range(with_it, b, len(STATIC))
    assert t_seen > 1.0
    assert _prefix_equal(without, with_it, t_seen)
    b, without, with_it = _pair(tmp_path, STATIC, FAR_STATIC, "static", planner)
    assert not _prefix_equal(without, with_it, t_seen)


def test_observation_holds_only_what_a_robot_has():
    names = {f.name for f in dataclasses.fields(Observation)}
    assert names == {"time", "position", "velocity", "goal", "prior_centers", "prior_radii",
                     "prior_moving", "sector_occupied", "sector_ranges", "ray_ranges"}


def test_static_prior_gives_the_static_obstacles_only(dynamic_scenario, tmp_path):
    path = write_scenario(tmp_path, obstacles=STATIC + [MOVER])
    scenario = load_scenario(path)
    env, _ = make_environment(scenario)
    ts = env.reset()
    assert "obstacle_positions" not in ts.observation
    obs = robot_observation(ts.observation)
    assert np.array_equal(obs.prior_centers, np.array([s["center"] for s in STATIC]))
    assert not obs.prior_moving.any()
    none = load_scenario(write_scenario(tmp_path, "n.toml", obstacles=STATIC + [MOVER],
                                        extra='[perception]\nprior = "none"\n'))
    env, _ = make_environment(none)
    assert len(robot_observation(env.reset().observation).prior_radii) == 0


def test_default_bounds_come_from_what_the_robot_is_told(tmp_path):
    far = {"center": (30.0, -20.0), "radius": 0.3, "motion": "linear", "speed": 0.1,
           "heading_deg": 0.0}
    a = load_scenario(write_scenario(tmp_path, "a.toml", obstacles=STATIC))
    b = load_scenario(write_scenario(tmp_path, "b.toml", obstacles=STATIC + [far]))
    assert np.array_equal(a.known_bounds(), b.known_bounds())
    assert not np.array_equal(b.with_planner(perception="all").known_bounds(), a.known_bounds())


def test_rays_report_no_hit_beyond_max_range(tmp_path):
    for max_range in (2.0, 4.0):
        path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.0, 9.0),
                              obstacles=[{"center": (8.3, 5.0), "radius": 0.3}],
                              extra=f"[sensing]\nmax_range = {max_range}\n")
        env, _ = make_environment(load_scenario(path))
        rays = env.reset().observation["ray_ranges"]
        # the obstacle's surface is 3.0 m away, at bearing 0 (first and last sector)
        assert (rays[0, 0] == -1.0) == (max_range < 3.0)
        assert np.all((rays == -1.0) | (rays < max_range))
        geometric = cast_rays(np.array([5.0, 5.0]), np.array([[1.0, 0.0]]),
                              np.array([[8.3, 5.0]]), np.array([0.3]), max_range)
        assert (geometric[0] == -1.0) == (max_range < 3.0)


def _watch(tmp_path, mover, seconds, max_range=4.0, static=(), noise=0.0):
    """Robot standing still; the belief map fed with MuJoCo's rays each tick."""
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.0, 9.0),
                          obstacles=list(static) + [mover],
                          extra=f"[sensing]\nmax_range = {max_range}\nnoise_std = {noise}\n")
    scenario = load_scenario(path)
    env, _ = make_environment(scenario)
    belief = BeliefMap(scenario.rays_per_sector, scenario.max_range,
                       BeliefSettings(tolerance=0.03 + 3.0 * noise))
    ts = env.reset()
    rows = []
    for _ in range(int(seconds / scenario.control_period)):
        obs = robot_observation(ts.observation)
        belief.update(obs)
        truth = env.physics.obstacle_positions()[-1].copy()
        rows.append((obs.time, belief.sensed, belief.sensed_fixes, truth,
                     scenario.motion.velocities(obs.time)[-1]))
        ts = env.step(np.zeros(2))
    return scenario, rows


@pytest.mark.parametrize("mover", [
    {"center": (7.5, 2.0), "radius": 0.3, "motion": "linear", "speed": 0.2,
     "heading_deg": 110.0},
    {"center": (8.0, 5.0), "radius": 0.35, "motion": "circular", "speed": 0.2,
     "orbit_center": (6.5, 5.0)},
])
def test_tracks_follow_movers_seen_by_mujoco_rays(tmp_path, mover):
    _, rows = _watch(tmp_path, mover, 12.0)
    pos_err, vel_err = [], []
    for _, sensed, fixes, truth, velocity in rows:
        if len(sensed.radii) == 1 and fixes[0] >= 6:
            pos_err.append(np.linalg.norm(sensed.centers[0] - truth))
            vel_err.append(np.linalg.norm(sensed.velocities[0] - velocity) / mover["speed"])
    assert len(pos_err) > 100
    assert max(pos_err) < 0.05
    assert np.percentile(vel_err, 95) < 0.10


def test_a_slow_mover_seen_through_noise_stays_a_mover(tmp_path):
    # 0.07 m/s, just over moving_speed: with 1 cm ranging noise the estimate dips under
    # it now and then. Once a full window has shown it moving it stays a mover, so the
    # planners do not take it for a still obstacle where it stands.
    mover = {"center": (7.0, 4.0), "radius": 0.4, "motion": "linear", "speed": 0.07,
             "heading_deg": 90.0}
    _, rows = _watch(tmp_path, mover, 20.0, noise=0.01)
    flags, speeds = [], []
    for _, sensed, fixes, _, _ in rows:
        if len(sensed.radii) == 1 and fixes[0] >= 6:
            flags.append(bool(sensed.moving[0]))
            speeds.append(float(np.linalg.norm(sensed.velocities[0])))
    assert len(flags) > 200
    assert min(speeds) < 0.05  # the noisy estimate does dip under the threshold
    first = flags.index(True)
    assert first < 20 and all(flags[first:])


def test_a_hidden_mover_is_not_believed_until_a_ray_reaches_it(tmp_path):
    wall = {"center": (6.5, 5.0), "radius": 0.6}
    mover = {"center": (8.0, 4.7), "radius": 0.3, "motion": "linear", "speed": 0.3,
             "heading_deg": 90.0}
    scenario, rows = _watch(tmp_path, mover, 8.0, static=[wall])
    b = scenario.motion
    bearings = ray_bearings(scenario.rays_per_sector).ravel()
    dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    first_visible = None
    for t, sensed, _, truth, _ in rows:
        wall_only = cast_rays(scenario.start, dirs, b.center0[:1], b.radii[:1], 4.0)
        both = cast_rays(scenario.start, dirs, np.vstack([b.center0[:1], truth[None]]),
                         b.radii, 4.0)
        reached = bool(np.any(both != wall_only))
        believed = bool(len(sensed.radii)) and np.min(
            np.linalg.norm(sensed.centers - truth, axis=1)) < 0.5
        if first_visible is None and reached:
            first_visible = t
        if first_visible is None:
            assert not believed, t
    assert first_visible is not None and first_visible > 1.0
    assert any(len(s.radii) for t, s, *_ in rows if t > first_visible + 0.5)


def test_paper_static_scene_with_no_prior(static_scenario):
    s = run_episode(static_scenario, seed=0, perception="none").summary()
    assert s["outcome"] == "goal" and s["collisions"] == 0
    assert s["perception"] == "none" and s["tracking"]["detected"] >= 5


def test_two_tracks_with_the_same_history_stay_two():
    # two movers seen on the same ticks: tracks compare by identity (a value comparison
    # of their centre arrays used to raise)
    belief = BeliefMap(9, 3.0)
    bearings = ray_bearings(9).ravel()
    for k in range(4):
        position = np.zeros(2)
        ranges = np.full(bearings.shape, -1.0)
        for centre in (np.array([1.5, 0.0]), np.array([-1.5, 0.0])):
            rel = centre - position
            b = np.cos(bearings) * rel[0] + np.sin(bearings) * rel[1]
            c = rel @ rel - 0.3 ** 2
            disc = b ** 2 - c
            hit = (disc > 0) & (b > 0)
            ranges = np.where(hit, b - np.sqrt(np.maximum(disc, 0)), ranges)
        obs = Observation(0.05 * k, position, np.array([9.0, 9.0]), np.zeros((0, 2)),
                          np.zeros(0), np.zeros(0, bool), np.zeros(12, bool),
                          np.full(12, np.inf), ray_ranges=ranges.reshape(12, 9))
        belief.update(obs)
    assert len(belief.tracks) == 2 and all(len(tr.times) == 4 for tr in belief.tracks)


def _feed(tmp_path, obstacles, seconds, command, beliefs, extra=""):
    """Drive the robot at a constant command; feed every belief MuJoCo's rays each tick.

    Returns:
        ``[(time, [sensed map per belief], [fixes per belief], true centres)]``.
    """
    path = write_scenario(tmp_path, start=(2.0, 5.0), goal=(9.0, 9.0), obstacles=obstacles,
                          extra='[perception]\nprior = "none"\n' + extra)
    scenario = load_scenario(path)
    env, _ = make_environment(scenario)
    ts = env.reset()
    rows = []
    for _ in range(int(seconds / scenario.control_period)):
        obs = robot_observation(ts.observation)
        for b in beliefs:
            b.update(obs)
        rows.append((obs.time, [b.sensed for b in beliefs], [b.sensed_fixes for b in beliefs],
                     env.physics.obstacle_positions().copy()))
        ts = env.step(np.asarray(command, dtype=float))
    return scenario, rows


def test_a_known_radius_places_a_noisy_mover_better_than_a_free_fit(tmp_path):
    # 1 cm ranging noise on a 0.4 m mover seen from 2-3 m: a free circle fit's centre
    # slides along the line of sight with its radius; with the track's radius known the
    # centre is pinned. Both beliefs see the same rays.
    mover = {"center": (4.5, 3.0), "radius": 0.4, "motion": "linear", "speed": 0.15,
             "heading_deg": 90.0}
    free = BeliefMap(9, 4.0, BeliefSettings(tolerance=0.06, window=15))
    known = BeliefMap(9, 4.0, BeliefSettings(tolerance=0.06, window=15, noisy=True))
    _, rows = _feed(tmp_path, [mover], 20.0, (0.0, 0.0), [free, known],
                    extra="[sensing]\nnoise_std = 0.01\n")
    err = {0: [], 1: []}
    for _, sensed, fixes, truth in rows:
        for k in (0, 1):
            if len(sensed[k].radii) == 1 and fixes[k][0] >= 15:
                err[k].append(np.linalg.norm(sensed[k].centers[0] - truth[0]))
    assert len(err[0]) > 200 and len(err[1]) > 200
    assert np.median(err[1]) < 0.6 * np.median(err[0])
    assert np.median(err[1]) < 0.015


def test_delayed_rays_are_placed_where_the_robot_took_them(tmp_path):
    # 50 ms sensing latency while driving at 0.5 m/s: the rays delivered now were taken
    # 2.5 cm back. A belief told the latency places a still obstacle where it is; one
    # that takes the rays from where the robot is now sees it 2.5 cm ahead.
    obstacle = {"center": (6.0, 5.8), "radius": 0.5}
    told = BeliefMap(9, 4.0, latency=0.05)
    untold = BeliefMap(9, 4.0)
    scenario, rows = _feed(tmp_path, [obstacle], 4.0, (0.5, 0.0), [told, untold],
                           extra="[sensing]\nlatency = 0.05\n")
    err = {0: [], 1: []}
    for t, sensed, _, truth in rows:
        for k in (0, 1):
            if t > 1.0 and len(sensed[k].radii) == 1:
                err[k].append(np.linalg.norm(sensed[k].centers[0] - truth[0]))
    assert len(err[0]) > 30 and len(err[1]) > 30
    assert np.median(err[0]) < 0.005
    assert np.median(err[1]) > 0.02


def test_with_noisy_ranging_a_track_two_fixes_old_has_no_velocity(tmp_path):
    # A still obstacle just come into view through 1 cm noise: the difference of its
    # first two fits, 50 ms apart, is a velocity of noise (a phantom rushing about);
    # the noisy belief reports none until a third fix, while still calling it a
    # possible mover.
    obstacle = {"center": (4.6, 5.0), "radius": 0.4}
    noisy = BeliefMap(9, 4.0, BeliefSettings(tolerance=0.06, window=15, noisy=True))
    _, rows = _feed(tmp_path, [obstacle], 0.5, (0.0, 0.0), [noisy],
                    extra="[sensing]\nnoise_std = 0.01\n")
    young = [(sensed[0], fixes[0]) for _, sensed, fixes, _ in rows
             if len(sensed[0].radii) == 1 and fixes[0][0] == 2]
    assert young, "the obstacle was never a two-fix track: the test shows nothing"
    sensed, _ = young[0]
    assert sensed.moving[0] and np.array_equal(sensed.velocities[0], np.zeros(2))
    raw = noisy.tracks[0]
    # what the two fixes alone would have said
    two = (raw.centres[1] - raw.centres[0]) / (raw.times[1] - raw.times[0])
    assert np.linalg.norm(two) > 0.05


def test_through_noise_an_unseen_young_track_stands_where_it_was_seen():
    # Four fixes of a circle that seems to jump 5 cm a tick (a noisy fit, or a cluster
    # half another obstacle's), then no ray reaches it: the noisy belief keeps it where
    # it was last seen instead of carrying it along the jumps' slope (the phantom that
    # ran into a robot at 1 m/s); told the ranging is clean, the slope is a velocity.
    bearings = ray_bearings(9).ravel()
    beliefs = [BeliefMap(9, 3.0, BeliefSettings(tolerance=0.06, window=15, noisy=True)),
               BeliefMap(9, 3.0)]
    for k in range(14):
        centre = np.array([1.5, 0.05 * min(k, 3)])
        rel = centre
        b = np.cos(bearings) * rel[0] + np.sin(bearings) * rel[1]
        disc = b ** 2 - (rel @ rel - 0.3 ** 2)
        seen = (disc > 0) & (b > 0) & (k < 4)
        ranges = np.where(seen, b - np.sqrt(np.maximum(disc, 0)), -1.0)
        obs = Observation(0.05 * k, np.zeros(2), np.array([9.0, 9.0]), np.zeros((0, 2)),
                          np.zeros(0), np.zeros(0, bool), np.zeros(12, bool),
                          np.full(12, np.inf), ray_ranges=ranges.reshape(12, 9))
        for belief in beliefs:
            belief.update(obs)
    noisy, clean = (b.sensed for b in beliefs)
    assert len(noisy.radii) == 1 and len(clean.radii) == 1
    assert np.allclose(noisy.centers[0], [1.5, 0.15], atol=1e-6)
    assert noisy.centers[0][1] < clean.centers[0][1] - 0.3  # ten ticks of 1 m/s, unseen


def test_a_landmark_is_remembered_out_of_reach_and_dropped_when_rays_pass_through_it():
    # A still circle seen for a second becomes a landmark. Out of the rays' reach it is
    # remembered (a moving track would be forgotten after a second); once the rays run
    # free through where it was believed, it is gone.
    belief = BeliefMap(9, 3.0)
    here, away = np.zeros(2), np.array([-3.0, 0.0])
    t = 0.0
    for _ in range(20):
        feed_rays(belief, t, here, [[1.5, 0.0]])
        t += 0.05
    assert len(belief.landmarks) == 1 and len(belief.sensed.radii) == 1
    assert not belief.sensed.moving[0]
    assert np.allclose(belief.sensed.centers[0], [1.5, 0.0], atol=1e-6)
    for _ in range(60):  # 3 s looking from 4.5 m away with 3 m rays: nothing seen
        feed_rays(belief, t, away, [])
        t += 0.05
    assert len(belief.sensed.radii) == 1  # remembered
    feed_rays(belief, t, here, [])  # back within reach: the rays pass through it
    assert len(belief.landmarks) == 0 and len(belief.sensed.radii) == 0


def test_a_landmark_seen_scattered_keeps_a_margin_over_its_scatter():
    # A still circle whose fits scatter 2 cm either way: the landmark's margin covers
    # every centre it was seen at; seen without scatter, it has none.
    margins = {}
    for jitter in (0.0, 0.02):
        belief = BeliefMap(9, 3.0)
        seen = []
        for k in range(20):
            centre = np.array([1.5, jitter * (-1) ** k])
            seen.append(centre)
            feed_rays(belief, 0.05 * k, np.zeros(2), [centre])
        assert len(belief.landmarks) == 1
        m = belief.sensed
        margins[jitter] = m.margins[0]
        assert (np.linalg.norm(np.array(seen) - m.centers[0], axis=1)
                <= m.margins[0] + 1e-9).all()
    assert margins[0.0] < 1e-6 and margins[0.02] >= 0.02


def test_a_landmarks_radius_is_the_median_of_the_radii_it_was_seen_with():
    # Fits alternating between 0.30 and 0.33 m over an even number of fixes: the
    # median is the mean of the middle two (as np.median), not either one.
    belief = BeliefMap(9, 3.0)
    radii = []
    for k in range(12):
        radius = 0.30 if k % 2 else 0.33
        radii.append(radius)
        feed_rays(belief, 0.05 * k, np.zeros(2), [[1.5, 0.0]], radius)
    assert len(belief.landmarks) == 1
    assert belief.landmarks[0].radius == pytest.approx(np.median(radii), abs=1e-6)


# ------------------------------------------------------------- the belief's one tick

def test_a_still_circle_becomes_a_landmark_on_its_settle_fixes_th_sighting():
    # Exact rays on a still circle: its fits do not move, so on the tick of its
    # settle_fixes-th fix (not before) the track becomes a landmark where it stands.
    for settle in (12, 5):
        belief = BeliefMap(9, 3.0, BeliefSettings(settle_fixes=settle))
        for k in range(settle):
            assert len(belief.landmarks) == 0, (settle, k)
            feed_rays(belief, 0.05 * k, np.zeros(2), [[1.5, 0.4]], 0.3)
            if k < settle - 1:
                assert len(belief.tracks) == 1 and belief.tracks[0].fixes == k + 1
        assert len(belief.landmarks) == 1 and len(belief.tracks) == 0
        assert belief.landmarks[0].centre == pytest.approx([1.5, 0.4], abs=1e-9)
        assert belief.landmarks[0].radius == pytest.approx(0.3, abs=1e-9)
        m = belief.sensed
        assert len(m.radii) == 1 and not m.moving[0]
        assert belief.sensed_fixes.tolist() == [settle]


def test_a_movers_velocity_is_the_slope_of_its_fixes_on_exact_rays():
    # A circle moving at (0.4, -0.3) m/s seen every 50 ms: once it has a window of
    # fixes it is a mover, placed where it is now, with the true velocity.
    truth = np.array([0.4, -0.3])
    belief = BeliefMap(9, 3.0)
    for k in range(20):
        t = 0.05 * k
        centre = np.array([1.2, 0.6]) + truth * t
        feed_rays(belief, t, np.zeros(2), [centre], 0.2)
        m = belief.sensed
        assert len(m.radii) == 1
        if k >= 5:  # a full window (6 fixes)
            assert m.moving[0]
            assert m.velocities[0] == pytest.approx(truth, abs=1e-6)
            assert m.centers[0] == pytest.approx(centre, abs=1e-9)
            assert m.radii[0] == pytest.approx(0.2, abs=1e-9)
    # 0.02 m/s, under moving_speed (0.05) and over still_speed: a track, not a mover
    slow = BeliefMap(9, 3.0, BeliefSettings(settle_fixes=40))
    for k in range(10):
        feed_rays(slow, 0.05 * k, np.zeros(2), [[1.2 + 0.001 * k, 0.6]], 0.2)
    assert not slow.sensed.moving[0]
    assert slow.sensed.velocities[0] == pytest.approx([0.02, 0.0], abs=1e-6)


def test_twenty_circles_at_once_are_twenty_tracks():
    # More circles in one scan than the track table starts with room for (16): the
    # table grows and every circle is its own track, placed where it is.
    angles = np.radians(np.arange(20) * 18.0 + 5.0)
    centres = 2.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    belief = BeliefMap(27, 3.0)
    for k in range(3):
        feed_rays(belief, 0.05 * k, np.zeros(2), centres, 0.15)
    assert len(belief.tracks) == 20 and all(tr.fixes == 3 for tr in belief.tracks)
    got = belief.sensed.centers
    nearest = np.linalg.norm(got[:, None] - centres[None], axis=2).min(axis=1)
    assert nearest.max() < 1e-6


_BELIEF_RUN = """
import json, sys
import numpy as np
from perception.belief import BeliefMap
from psomfb.geometry import ray_entry
from psomfb.navigator import Observation

belief = BeliefMap(9, 3.0)
rows = []
for k in range(40):
    t = 0.05 * k
    circles = [(np.array([3.0 - 0.05 * k, 1.2]), 0.2)]
    if k < 30:
        circles.append((np.array([1.5, 0.0]), 0.3))  # a landmark, then gone
    ranges = np.full(len(belief.dirs), np.inf)
    for centre, r in circles:
        for i, (dx, dy) in enumerate(belief.dirs):
            ranges[i] = min(ranges[i], ray_entry(0.0, 0.0, dx, dy, centre[0], centre[1], r))
    ranges = np.where(ranges < 3.0, ranges, -1.0)
    belief.update(Observation(t, np.zeros(2), np.array([9.0, 9.0]), np.zeros((0, 2)),
                              np.zeros(0), np.zeros(0, bool), np.zeros(12, bool),
                              np.full(12, np.inf), ray_ranges=ranges.reshape(12, 9)))
    m = belief.sensed
    rows.append([m.centers.tolist(), m.velocities.tolist(), m.margins.tolist(),
                 m.moving.tolist(), len(belief.landmarks)])
json.dump(rows, sys.stdout)
"""


def _belief_rows(disable_jit: bool) -> list:
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable_jit else "0",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", _BELIEF_RUN], env=env, cwd=root, check=True,
                         capture_output=True, text=True, timeout=600)
    return json.loads(out.stdout)


def test_plain_python_gives_the_compiled_beliefs_maps():
    # NUMBA_DISABLE_JIT=1 runs the belief's kernels as plain Python (for a debugger): a
    # mover crossing and a still circle that settles and is then contradicted give the
    # same maps (libm's last bits aside) as the compiled tick.
    compiled, plain = _belief_rows(False), _belief_rows(True)
    assert max(row[4] for row in compiled) == 1 and compiled[-1][4] == 0
    for c, p in zip(compiled, plain, strict=True):
        assert c[3] == p[3] and c[4] == p[4]
        for a, b in zip(c[:3], p[:3], strict=True):
            assert np.allclose(np.array(a, dtype=float), np.array(b, dtype=float),
                               rtol=0.0, atol=1e-12)
