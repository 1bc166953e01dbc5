"""Physics that decides: drive, sensor noise, latencies, contacts, continuous collisions."""

import numpy as np
import pytest

from psomfb.sectors import ray_bearings
from sim.episode import make_environment, run_episode
from sim.kinematic import cast_rays
from tests.helpers import write_scenario
from world.scenario import ScenarioError, load_scenario

RING = [{"center": (5.0 + 1.5 * np.cos(a), 5.0 + 1.5 * np.sin(a)), "radius": 0.4}
        for a in np.radians(np.arange(0, 360, 45))]


def _env(tmp_path, extra="", obstacles=(), start=(5.0, 5.0), name="s.toml", **kw):
    path = write_scenario(tmp_path, name, start=start, goal=(9.5, 9.5),
                          obstacles=list(obstacles), extra=extra, **kw)
    scenario = load_scenario(path)
    env, task = make_environment(scenario)
    return scenario, env, task


def _velocity_series(tmp_path, command, extra):
    path = write_scenario(tmp_path, "drive.toml", start=(1.0, 1.0), goal=(9.0, 9.0),
                          extra=extra, time_limit=3.0)
    text = path.read_text().replace('name = "t"', 'name = "t"\nprofile = "realistic"')
    path.write_text(text)
    scenario = load_scenario(path)
    env, task = make_environment(scenario)
    env.reset()
    for _ in range(40):
        env.step(np.array([command, 0.0]))
    t = np.array(task.log.times)
    x = np.array(task.log.positions)[:, 0]
    v = np.diff(x) / np.diff(t)
    return scenario, t[1:], v


def test_realistic_drive_accelerates_at_max_accel(tmp_path):
    # planner latency 0 here, so the step starts at t = 0
    scenario, t, v = _velocity_series(tmp_path, 0.5, "[planner]\nlatency = 0.0\n")
    assert scenario.realism.max_accel == 1.0
    early = (t > 0.02) & (t < 0.3)
    accel = np.polyfit(t[early], v[early], 1)[0]
    assert accel == pytest.approx(scenario.realism.max_accel, rel=0.05)


def test_realistic_drive_rises_with_its_lag(tmp_path):
    # a step small enough not to hit the force limit: a first-order lag
    scenario, t, v = _velocity_series(tmp_path, 0.05, "[planner]\nlatency = 0.0\n")
    final = v[-1]
    t63 = t[np.argmax(v >= 0.632 * final)]
    expected = scenario.realism.lag + scenario.timestep
    assert t63 == pytest.approx(expected, rel=0.10)
    assert final == pytest.approx(0.05, rel=0.02)


def test_ideal_and_realistic_drives_differ_as_the_model_says(tmp_path):
    _, _, v_real = _velocity_series(tmp_path, 0.5, "[planner]\nlatency = 0.0\n")
    _, _, v_ideal = _velocity_series(tmp_path, 0.5, "[dynamics]\nmax_accel = 8.0\nlag = 0.05\n"
                                                    "[planner]\nlatency = 0.0\n")
    # after 0.1 s the ideal servo is nearly there, the realistic base at a fifth
    assert v_ideal[19] > 0.4 and v_real[19] < 0.15


def _ring_and_truth(tmp_path, extra):
    """The robot inside the ring of cylinders, and its rays' exact readings (-1: none)."""
    scenario, env, _ = _env(tmp_path, extra, RING)
    b = ray_bearings(scenario.rays_per_sector).ravel()
    dirs = np.stack([np.cos(b), np.sin(b)], axis=1)
    truth = cast_rays(scenario.start, dirs, scenario.motion.center0, scenario.motion.radii,
                      scenario.max_range)
    return env, truth


def test_noise_and_dropout_are_as_set(tmp_path):
    env, truth = _ring_and_truth(tmp_path, "[sensing]\nnoise_std = 0.02\ndropout = 0.1\n")
    ts = env.reset()
    errors, lost, hits = [], 0, 0
    for _ in range(60):
        rays = ts.observation["ray_ranges"].ravel()
        seen = truth >= 0
        hits += int(seen.sum())
        lost += int((rays[seen] < 0).sum())
        ok = seen & (rays >= 0)
        errors.append(rays[ok] - truth[ok])
        ts = env.step(np.zeros(2))
    errors = np.concatenate(errors)
    assert len(errors) > 3000
    assert np.std(errors) == pytest.approx(0.02, rel=0.10)
    assert abs(np.mean(errors)) < 0.002
    assert lost / hits == pytest.approx(0.1, rel=0.10)


def test_noisy_readings_are_still_readings(tmp_path):
    # Noise of 0.5 m on hits 1.1 m off with a 2 m cutoff: a ray that meets nothing still
    # reads -1 (noise never makes a hit); a hit pushed past the cutoff reads -1; one
    # pushed below zero reads 0. Every reading is -1 or in [0, cutoff).
    env, truth = _ring_and_truth(tmp_path, "[sensing]\nnoise_std = 0.5\nmax_range = 2.0\n")
    seen = truth >= 0
    assert seen.any() and (~seen).any()
    ts = env.reset()
    readings = []
    for _ in range(40):
        readings.append(ts.observation["ray_ranges"].ravel())
        ts = env.step(np.zeros(2))
    r = np.array(readings)
    assert (r[:, ~seen] == -1.0).all()
    assert ((r == -1.0) | ((r >= 0.0) & (r < 2.0))).all()
    assert (r[:, seen] == 0.0).any() and (r[:, seen] == -1.0).any()  # both cuts happened


def test_same_seed_same_noise_other_seed_other_noise(tmp_path, dynamic_scenario):
    real = dynamic_scenario.with_planner(profile="realistic")
    a = run_episode(real, seed=1, perception="all").trajectory()
    b = run_episode(real, seed=1, perception="all").trajectory()
    assert np.array_equal(a, b)
    scenario, env, _ = _env(tmp_path, "[sensing]\nnoise_std = 0.02\n", RING)
    first = env.reset().observation["ray_ranges"]
    again = env.reset().observation["ray_ranges"]
    assert np.array_equal(first, again)  # reset replays the seed's stream
    other = make_environment(scenario.with_planner(seed=9))[0].reset().observation["ray_ranges"]
    assert not np.array_equal(first, other)


MOVER = [{"center": (6.5, 3.0), "radius": 0.3, "motion": "linear", "speed": 0.3,
          "heading_deg": 90.0}]


@pytest.mark.parametrize("k", [1, 3])
def test_sensing_latency_shifts_the_readings_by_k_ticks(tmp_path, k):
    _, env0, _ = _env(tmp_path, obstacles=MOVER, name="a.toml")
    _, envk, _ = _env(tmp_path, f"[sensing]\nlatency = {0.05 * k}\n", MOVER, name="b.toml")
    r0 = [env0.reset().observation["ray_ranges"]]
    rk = [envk.reset().observation["ray_ranges"]]
    for _ in range(30):
        r0.append(env0.step(np.zeros(2)).observation["ray_ranges"])
        rk.append(envk.step(np.zeros(2)).observation["ray_ranges"])
    assert not np.array_equal(r0[10], r0[10 - k])  # the mover changes the readings
    for n in range(k, 31):
        assert np.array_equal(rk[n], r0[n - k])


@pytest.mark.parametrize("k", [1, 2])
def test_planner_latency_delays_the_command_by_k_ticks(tmp_path, k):
    _, env, _ = _env(tmp_path, f"[planner]\nlatency = {0.05 * k}\n")
    env.reset()
    commands = [np.array([0.01 * n, -0.01 * n]) for n in range(1, 12)]
    applied = []
    for c in commands:
        env.step(c)
        applied.append(env.physics.data.ctrl[:2].copy())
    for n in range(len(commands)):
        expected = commands[n - k] if n >= k else np.zeros(2)
        assert np.array_equal(applied[n], expected)


def test_a_fast_thin_obstacle_cannot_jump_over_the_robot(tmp_path):
    bullet = [{"center": (-95.5, 5.0), "radius": 0.05, "motion": "linear", "speed": 100.0,
               "heading_deg": 0.0}]
    scenario, env, task = _env(tmp_path, "timestep = 0.01\n", bullet, time_limit=3.0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(2))
    # at the steps the bullet stands 0.5 m before and 0.5 m after the robot's centre,
    # never touching it at a step; the continuous rule sees it pass through, entering
    # the radii sum (0.35 m) when x = 4.65, at t = (95.5 + 4.65) / 100
    assert task.outcome == "collision"
    assert task.first_collision_time == pytest.approx(1.0015, abs=1e-6)
    assert task.log.swept_min_clearance < -0.3
    assert task.log.swept_onsets and task.log.min_clearance > 0.0


def test_swept_rule_matches_a_dense_check(tmp_path):
    # a circular mover grazing the robot: the continuous minimum agrees with the
    # motion laws sampled 200 times finer, within the sagitta bound
    orbit = [{"center": (6.0, 5.0), "radius": 0.3, "motion": "circular", "speed": 0.6,
              "orbit_center": (6.0, 6.0)}]
    scenario, env, task = _env(tmp_path, 'on_contact = "continue"\n', orbit, time_limit=6.0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(2))
    t = np.linspace(0.0, task.log.times[-1], 200 * len(task.log.times))
    pos = np.array(task.log.positions)
    robot = np.column_stack([np.interp(t, task.log.times, pos[:, 0]),
                             np.interp(t, task.log.times, pos[:, 1])])
    dense = scenario.motion.clearances(t, robot, scenario.robot_radius).min()
    assert task.log.swept_min_clearance <= dense + 1e-9
    assert task.log.swept_min_clearance >= dense - 1e-4


def test_side_swipe_plays_out_with_continue(tmp_path):
    swipe = [{"center": (2.5, 5.45), "radius": 0.3, "motion": "linear", "speed": 0.3,
              "heading_deg": 0.0}]
    for rule in ("continue", "end"):
        scenario, env, task = _env(tmp_path, f'on_contact = "{rule}"\n', swipe,
                                   name=f"{rule}.toml", time_limit=12.0)
        ts = env.reset()
        while not ts.last():
            ts = env.step(np.zeros(2))
        first = task.log.contact_onsets[0][0]
        assert first == pytest.approx((5.0 - np.sqrt(0.6 ** 2 - 0.45 ** 2) - 2.5) / 0.3, abs=0.01)
        if rule == "end":
            assert task.outcome == "collision" and task.log.times[-1] == first
            assert task.log.peak_contact_force == 0.0  # ended before the solver acted
        else:
            assert task.outcome != "collision" and task.log.times[-1] > first + 4.0
            # the solver damps the contact on the relative velocity: the robot is pushed
            # aside within a fifth of a second, the obstacle passing at 0.3 m/s
            assert task.log.contact_time > 0.1
            assert task.log.max_penetration > 0.0 and task.log.peak_contact_force > 1.0
            # what the solver applied against the drive's 40 N limit, not stale memory
            assert task.log.peak_contact_force < 1e3
            shoved = np.array(task.log.positions[-1]) - scenario.start
            assert np.linalg.norm(shoved) > 0.05  # the obstacle pushed the robot away
            # one swipe is one contact and one near miss (at their onsets, not every step
            # they last), and the first collision is that contact's onset
            assert len(task.log.contact_onsets) == 1 and len(task.log.near_misses) == 1
            assert task.log.near_misses[0][0] < first and task.log.near_misses[0][2] >= 0.0
            assert task.first_collision_time == first


def test_continue_counts_every_onset_and_never_ends_on_collision(tmp_path):
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(5.0, 9.0),
                          obstacles=[{"center": (2.0, 5.2), "radius": 0.3, "motion": "linear",
                                      "speed": 0.5, "heading_deg": 0.0}],
                          extra='on_contact = "continue"\n', time_limit=15.0)
    s = run_episode(load_scenario(path), planner="oda-only").summary()
    assert s["outcome"] in ("goal", "timeout", "stuck")
    assert s["collisions"] == len(s["collision_events"])


@pytest.mark.parametrize("extra, key", [
    ("[sensing]\nlatency = 0.07\n", "sensing.latency"),
    ("[planner]\nlatency = 0.03\n", "planner.latency"),
    ('on_contact = "bounce"\n', "sim.on_contact"),
    ("[dynamics]\nlag = 0.001\n", "dynamics.lag"),
    ("[dynamics]\nmax_accel = -1.0\n", "dynamics.max_accel"),
    ("[sensing]\ndropout = 1.5\n", "sensing.dropout"),
])
def test_bad_realism_keys_are_rejected(tmp_path, extra, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(write_scenario(tmp_path, extra=extra))


def test_explicit_keys_override_the_profile(tmp_path):
    path = write_scenario(tmp_path, extra="[dynamics]\nlag = 0.2\n")
    path.write_text(path.read_text().replace('name = "t"', 'name = "t"\nprofile = "realistic"'))
    r = load_scenario(path).realism
    assert r.lag == 0.2 and r.max_accel == 1.0 and r.noise_std == 0.01
    assert load_scenario(path).with_planner(profile="ideal").realism.lag == 0.2


def test_a_contact_mujoco_reports_where_the_geometry_is_clear_is_a_mismatch(tmp_path,
                                                                           monkeypatch):
    # The contact counters and the geometric rule are checked against each other on
    # every step taken one at a time (all of them here; rolled-out ticks run only while
    # the geometry keeps everything far): a contact MuJoCo reported with the robot 3 m
    # from the cylinder is counted (as would be an overlap MuJoCo missed), and it still
    # ends the episode.
    _, env, task = _env(tmp_path, "", [{"center": (8.0, 5.0), "radius": 0.5}],
                        time_limit=2.0)
    task.roll_out = False
    env.reset()
    env.step(np.zeros(2))
    assert task.log.mismatches == []
    physics = env.physics
    monkeypatch.setattr(type(physics), "robot_obstacle_contacts",
                        lambda self: np.array([0]))
    monkeypatch.setattr(type(physics), "robot_contact_depth", lambda self: 0.0)
    env.step(np.zeros(2))
    assert task.log.mismatches and task.log.mismatches[0][1:] == (True, False)
    assert task.outcome == "collision"
