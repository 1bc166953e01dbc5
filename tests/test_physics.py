"""Headless collision checks: MuJoCo contacts against the contract's geometric rule."""

import mujoco
import numpy as np
import pytest

from sim.episode import make_environment, run_episode
from tests.helpers import write_scenario
from world.scenario import load_scenario


def drive(scenario, command, seconds):
    """Step the environment with a constant command; return the task."""
    env, task = make_environment(scenario)
    ts = env.reset()
    steps = int(round(seconds / scenario.control_period))
    for _ in range(steps):
        ts = env.step(np.asarray(command, dtype=float))
        if ts.last():
            break
    return task


def first_geometric_contact(task, scenario):
    """First logged time at which |p_robot - p_obs| < r_robot + r_obs (CONTRACT 1)."""
    times = np.array(task.log.times)
    gap = scenario.motion.clearances(times, np.array(task.log.positions), scenario.robot_radius)
    hit = np.flatnonzero((gap < 0).any(axis=1))
    return times[hit[0]] if len(hit) else None


def test_driving_into_a_static_cylinder_is_a_collision_when_geometry_says(tmp_path):
    path = write_scenario(tmp_path, start=(1.0, 5.0), goal=(9.0, 5.0),
                          obstacles=[{"center": (4.0, 5.0), "radius": 0.5}])
    scenario = load_scenario(path)
    task = drive(scenario, [0.5, 0.0], 10.0)
    assert task.outcome == "collision"
    predicted = first_geometric_contact(task, scenario)
    assert predicted is not None
    assert abs(task.first_collision_time - predicted) <= scenario.timestep + 1e-12
    # straight-line sanity: 2.2 m of free travel at ~0.5 m/s after a short spin-up
    assert 4.3 < task.first_collision_time < 4.7
    assert task.log.contact_onsets[0][1] == 0
    assert task.log.mismatches == []


def test_passing_five_millimetres_from_a_cylinder_is_not(tmp_path):
    # robot centre line y = 5; cylinder surface 5 mm beyond the robot's rim
    path = write_scenario(tmp_path, start=(1.0, 5.0), goal=(9.0, 5.0),
                          obstacles=[{"center": (4.0, 5.0 + 0.3 + 0.5 + 0.005), "radius": 0.5}])
    scenario = load_scenario(path)
    task = drive(scenario, [0.5, 0.0], 12.0)
    assert task.outcome is None or task.outcome == "goal"
    assert task.log.contact_onsets == []
    assert task.log.min_clearance == pytest.approx(0.005, abs=1e-6)
    assert task.log.mismatches == []


def test_moving_obstacle_crossing_the_path_is_caught(tmp_path):
    # the robot stands still at (5, 5); an obstacle comes up from below at 0.4 m/s
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.0, 9.0),
                          obstacles=[{"center": (5.0, 2.0), "radius": 0.3, "motion": "linear",
                                      "speed": 0.4, "heading_deg": 90.0}])
    scenario = load_scenario(path)
    task = drive(scenario, [0.0, 0.0], 10.0)
    assert task.outcome == "collision"
    # contact when 3 - 0.4 t = 0.6  ->  t = 6.0 s
    assert task.first_collision_time == pytest.approx(6.0, abs=scenario.timestep + 1e-9)
    predicted = first_geometric_contact(task, scenario)
    assert abs(task.first_collision_time - predicted) <= scenario.timestep + 1e-12
    assert task.log.mismatches == []


def test_paper_scenes_collision_free_and_contacts_agree(static_scenario, dynamic_scenario):
    lengths, clearances = [], []
    for seed in range(10):
        ep = run_episode(dynamic_scenario, seed=seed)
        s = ep.summary()
        assert s["outcome"] == "goal", (seed, s["reason"])
        assert s["collisions"] == 0 and s["min_clearance"] > 0
        assert s["contact_mismatches"] == 0
        assert s["mujoco_warnings"] == {}
        lengths.append(s["path_length"])
        clearances.append(s["min_clearance"])
    print("\npaper dynamic scene in MuJoCo (paper: 13.6696 m): lengths",
          [round(x, 3) for x in lengths], "min clearances", [round(c, 3) for c in clearances])
    s = run_episode(static_scenario, seed=0).summary()
    assert s["outcome"] == "goal" and s["collisions"] == 0 and s["contact_mismatches"] == 0
    print("paper static scene in MuJoCo:", round(s["path_length"], 4), "m")


def test_same_seed_same_trajectory_bit_for_bit(dynamic_scenario):
    a = run_episode(dynamic_scenario, seed=4).trajectory()
    b = run_episode(dynamic_scenario, seed=4).trajectory()
    c = run_episode(dynamic_scenario.with_planner(seed=5)).trajectory()
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_dm_env_interface(dynamic_scenario):
    env, _ = make_environment(dynamic_scenario)
    spec = env.action_spec()
    assert spec.shape == (2,) and np.all(spec.maximum == dynamic_scenario.max_speed)
    ts = env.reset()
    assert ts.first()
    assert set(ts.observation) == {"time", "position", "velocity", "goal", "ray_ranges",
                                   "sector_occupied", "sector_ranges", "prior_centers",
                                   "prior_radii", "prior_moving"}
    env_all, _ = make_environment(dynamic_scenario.with_planner(perception="all"))
    assert "obstacle_positions" in env_all.reset().observation
    assert ts.observation["ray_ranges"].shape == (12, dynamic_scenario.rays_per_sector)
    ts = env.step(np.array([np.nan, 10.0]))  # non-finite -> 0, speed capped
    assert np.all(np.isfinite(ts.observation["position"]))
    assert np.linalg.norm(ts.observation["velocity"]) <= dynamic_scenario.max_speed + 1e-6


def test_the_compiled_scene_holds_the_scenario_values_exactly(tmp_path):
    # numbers with every digit in use: the MJCF text must carry them all
    start, radius, r_obs = (1.1234567890123457, 2.718281828459045), 0.3141592653589793, 0.41421356
    path = write_scenario(tmp_path, start=start, goal=(9.0, 9.0), radius=radius,
                          obstacles=[{"center": (5.123456789012345, 4.0), "radius": r_obs}],
                          extra="timestep = 0.0033333333333333335\n[dynamics]\n"
                                "mass = 4.321987654321\nmax_accel = 1.2345678901\n"
                                "lag = 0.0777777777777\n")
    scenario = load_scenario(path)
    env, _ = make_environment(scenario)
    model, physics = env.physics.model, env.physics
    assert model.opt.timestep == scenario.timestep
    assert physics.robot_radius == radius and physics.obstacle_radii[0] == r_obs
    robot = model.name2id("robot", "body")
    assert tuple(model.body_pos[robot][:2]) == start
    assert model.body_mass[robot] == scenario.realism.mass
    kv = scenario.realism.mass / scenario.realism.lag
    force = scenario.realism.mass * scenario.realism.max_accel
    for name in ("vx", "vy"):
        a = model.name2id(name, "actuator")
        assert model.actuator_gainprm[a, 0] == kv and model.actuator_biasprm[a, 2] == -kv
        assert tuple(model.actuator_forcerange[a]) == (-force, force)
    assert np.all(model.sensor_cutoff == scenario.max_range)
    assert model.nsensor == 12 * scenario.rays_per_sector


def started(scenario, rolled):
    """A reset environment and its physics; ``rolled`` False: every step one at a time."""
    env, task = make_environment(scenario)
    env.reset()
    task.roll_out = rolled
    return env, env.physics


@pytest.mark.parametrize("rolled", [True, False])
def test_a_step_that_makes_mujoco_warn_raises_dm_controls_physics_error(dynamic_scenario,
                                                                       rolled):
    # A step in which MuJoCo raises a warning (here a NaN position, which it resets) is
    # an invalid physics state: dm_control's PhysicsError, naming the warning, through the
    # rolled-out ticks and the steps taken one at a time alike; a clean step raises
    # nothing.
    from dm_control.rl.control import PhysicsError

    _, physics = started(dynamic_scenario, rolled)
    physics.step(10)
    physics.data.qpos[0] = np.nan
    with pytest.raises(PhysicsError, match="mjWARN_BADQPOS"):
        physics.step(10)
    physics.step(10)  # the counters stand where they were: nothing new, nothing raised
    if not rolled:
        with physics.suppress_physics_errors():  # dm_control's switch: logged, not raised
            physics.data.qpos[0] = np.nan
            physics.step(10)


@pytest.mark.parametrize("rolled", [True, False])
def test_rays_after_a_control_period_are_mujocos_own_for_the_state_it_left(dynamic_scenario,
                                                                           rolled):
    # The steps between two readings cast no rays; the rays read after them are the
    # ones MuJoCo's full forward pass gives for the state the last step left.
    env, physics = started(dynamic_scenario, rolled)
    model, data = physics.model.ptr, physics.data.ptr
    probe = mujoco.MjData(model)
    for _ in range(6):
        before = data.sensordata.copy()
        env.step(np.array([0.3, 0.2]))
        mujoco.mj_copyData(probe, model, data)
        mujoco.mj_forward(model, probe)
        assert np.array_equal(data.sensordata, probe.sensordata)
        assert not np.array_equal(data.sensordata, before)  # the movers moved


def test_dm_controls_named_views_read_the_model_and_the_data(dynamic_scenario):
    env, _ = make_environment(dynamic_scenario)
    env.reset()
    env.step(np.array([0.3, 0.2]))
    for physics in (env.physics, env.physics.copy()):
        named = physics.named
        x = physics.model.jnt_qposadr[physics.model.name2id("slide_x", "joint")]
        assert named.data.qpos["slide_x"] == physics.data.qpos[x] != 0.0
        assert named.model.geom_size["body"][0] == dynamic_scenario.robot_radius
        assert np.array_equal(named.data.xpos["robot"][:2], physics.robot_position())
