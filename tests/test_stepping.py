"""The compiled stepping (sim.stepping) records exactly what the Python monitor would."""

import dataclasses

import mujoco
import numpy as np
import pytest

from sim import stepping
from sim.episode import STALL_SECONDS, make_environment, run_episode, start_episode
from sim.navigation import hand_truth, robot_observation
from sim.physics import option_flags_view
from tests.helpers import write_scenario
from world.scenario import load_scenario

pytestmark = pytest.mark.skipif(stepping.ENTRY_POINTS is None,
                                reason="libmujoco not found beside the bindings")


def _log_fields(log):
    return {"times": np.array(log.times), "positions": np.array(log.positions),
            "clearances": np.array(log.clearances), "min": log.min_clearance,
            "swept": log.swept_min_clearance, "onsets": log.contact_onsets,
            "near": log.near_misses, "swept_onsets": log.swept_onsets,
            "mismatches": log.mismatches, "steps": log.physics_steps,
            "contact_time": log.contact_time, "depth": log.max_penetration,
            "force": log.peak_contact_force}


def _drive(scenario, command, with_physics=False):
    env, task = make_environment(scenario)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.asarray(command, dtype=float))
    return (task, env.physics) if with_physics else task


def _same(a, b):
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert np.array_equal(a[key], b[key]), key
        else:
            assert a[key] == b[key], key


def test_a_planned_dynamic_episode_is_the_same_step_for_step(dynamic_scenario, monkeypatch):
    scenario = dynamic_scenario.with_planner(profile="realistic")
    fast = run_episode(scenario, seed=1)
    monkeypatch.setattr(stepping, "ENTRY_POINTS", None)
    plain = run_episode(scenario, seed=1)
    assert fast.outcome == plain.outcome == "goal"
    _same(_log_fields(fast.task.log), _log_fields(plain.task.log))
    # the equality means something: most steps went through the compiled loop
    assert fast.task.log.compiled_steps > 0.8 * fast.task.log.physics_steps
    assert plain.task.log.compiled_steps == 0


@pytest.mark.parametrize("rule", ["end", "continue"])
def test_contacts_near_misses_and_tunnelling_are_left_to_the_monitor(tmp_path, monkeypatch,
                                                                    rule):
    # a side swipe (contact and near misses), a bullet through the robot between two
    # steps (the continuous rule), a static cylinder driven into
    obstacles = [{"center": (2.5, 5.45), "radius": 0.3, "motion": "linear", "speed": 0.3,
                  "heading_deg": 0.0},
                 {"center": (-1995.5, 3.0), "radius": 0.05, "motion": "linear", "speed": 200.0,
                  "heading_deg": 0.0},
                 {"center": (8.0, 5.0), "radius": 0.5}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5),
                          obstacles=obstacles, extra=f'on_contact = "{rule}"\n',
                          time_limit=24.0)
    scenario = load_scenario(path)
    for command in ([0.0, 0.0], [0.0, -0.2], [0.25, 0.0]):
        monkeypatch.undo()
        fast = _drive(scenario, command)
        monkeypatch.setattr(stepping, "ENTRY_POINTS", None)
        plain = _drive(scenario, command)
        assert fast.outcome == plain.outcome and fast.reason == plain.reason
        assert fast.log.contact_onsets, command
        if command[1] < 0.0:  # the bullet passes through between two steps
            assert fast.log.swept_onsets
        _same(_log_fields(fast.log), _log_fields(plain.log))
        assert fast.log.compiled_steps > 0


def test_a_run_far_from_everything_records_its_least_clearances_too(tmp_path, monkeypatch):
    # Nothing ever comes near (a cylinder 3 m off, a bullet passing 2 m away): every
    # step goes through the compiled loop, which must then keep the episode's least
    # clearance and least swept clearance itself, as the monitor would.
    obstacles = [{"center": (8.0, 5.0), "radius": 0.5},
                 {"center": (-1995.5, 3.9), "radius": 0.05, "motion": "linear",
                  "speed": 200.0, "heading_deg": 0.0}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5),
                          obstacles=obstacles, time_limit=12.0)
    scenario = load_scenario(path)
    fast, fast_physics = _drive(scenario, [0.0, 0.1], with_physics=True)
    monkeypatch.setattr(stepping, "ENTRY_POINTS", None)
    plain, plain_physics = _drive(scenario, [0.0, 0.1], with_physics=True)
    assert fast.outcome is None and plain.outcome is None  # ran to the time limit
    assert fast.log.compiled_steps > 0.9 * fast.log.physics_steps
    # Far from everything MuJoCo's contact detection was skipped (its broad phase ran
    # on the reset's steps only), and the flags are MuJoCo's own again after the steps.
    broad = mujoco.mjtTimer.mjTIMER_COL_BROAD
    assert fast_physics.data.timer[broad].number < 5
    assert plain_physics.data.timer[broad].number >= plain.log.physics_steps
    assert fast_physics.model.opt.disableflags == plain_physics.model.opt.disableflags
    assert np.isfinite(fast.log.min_clearance) and np.isfinite(fast.log.swept_min_clearance)
    _same(_log_fields(fast.log), _log_fields(plain.log))


def test_near_misses_are_noted_by_the_compiled_loop_as_the_monitor_notes_them(tmp_path,
                                                                              monkeypatch):
    # The robot drives past a still cylinder 3 cm off, then meets a mover coming the
    # other way in the next lane, 2 cm off: two approaches open and close, no contact.
    # The compiled loop must note them itself (no step left to the monitor) and as the
    # monitor would, step for step.
    obstacles = [{"center": (6.5, 5.0 + 0.3 + 0.3 + 0.03), "radius": 0.3},
                 {"center": (9.9, 5.0 - 0.3 - 0.2 - 0.02), "radius": 0.2,
                  "motion": "linear", "speed": 0.25, "heading_deg": 180.0}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5),
                          obstacles=obstacles, time_limit=14.0)
    scenario = load_scenario(path)
    fast = _drive(scenario, [0.25, 0.0])
    monkeypatch.setattr(stepping, "ENTRY_POINTS", None)
    plain = _drive(scenario, [0.25, 0.0])
    assert [i for _, i, _ in fast.log.near_misses] == [0, 1]
    assert all(0.0 <= c < fast.near_miss for _, _, c in fast.log.near_misses)
    assert not fast.log.contact_onsets and fast.log.min_clearance < 0.04
    # none left to the monitor but the reset's record at t = 0
    assert fast.log.compiled_steps == fast.log.physics_steps - 1 and fast.log.times[0] == 0.0
    _same(_log_fields(fast.log), _log_fields(plain.log))


def test_the_option_flags_view_is_the_models_disableflags():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint type='slide'/><geom size='0.1'/></body>"
        "</worldbody></mujoco>")
    view = option_flags_view(model)
    assert view is not None and view[0] == model.opt.disableflags
    view[0] = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    assert model.opt.disableflags == int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    model.opt.disableflags = int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    assert view[0] == int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)


class _Watching:
    """A listener that keeps the observation dicts it is given."""

    def __init__(self):
        self.observations = []

    def tick(self, episode, observation, navigator, command, step_start):
        self.observations.append(observation)


def _through_dm_env(scenario, seed, planner, perception):
    """The episode loop written on dm_env's own step and observation dict."""
    episode = start_episode(scenario, seed, planner, perception=perception)
    env, nav = episode.env, episode.navigator
    stall = int(round(STALL_SECONDS / episode.scenario.control_period))
    observations = []
    ts = env.reset()
    while True:
        obs = robot_observation(ts.observation)
        truth = episode.physics.obstacle_positions()
        hand_truth(nav, episode.scenario, truth)
        command = nav.act(obs).as_array()
        if episode.tracking is not None:
            episode.tracking.note(obs.time, obs.position, nav.world.sensed, truth,
                                  nav.world.sensed_fixes)
        if nav.failed_plans >= stall:
            episode.outcome = "stuck"
            break
        ts = env.step(command)
        observations.append(ts.observation)
        episode.ticks += 1
        if ts.last():
            episode.outcome = episode.task.outcome or "timeout"
            break
    return episode, observations


@pytest.mark.parametrize("planner, profile, perception, time_limit", [
    ("pso-mfb", "ideal", None, None), ("pso-mfb", "realistic", "none", None),
    ("pso-mfb-global", "realistic", None, None), ("mfb", "ideal", "all", None),
    ("pso-mfb", "realistic", None, 4.0)])
def test_the_loops_own_step_is_dm_envs_step(dynamic_scenario, planner, profile, perception,
                                            time_limit):
    # The loop steps with ``step_robot`` (the robot's Observation straight from the
    # task, and dm_env's dict of the same readings for a listener). Written on dm_env's
    # step and dict instead, it is the same run to the bit: the same sensor draws, the
    # same commands and records, the same dicts, and the environment ends the episode
    # the same way.
    scenario = dynamic_scenario.with_planner(profile=profile)
    if time_limit is not None:  # the environment's step limit ends it
        scenario = dataclasses.replace(scenario, time_limit=time_limit)
    watching = _Watching()
    fast = run_episode(scenario, seed=2, planner=planner, perception=perception,
                       listener=watching)
    slow, observations = _through_dm_env(scenario, 2, planner, perception)
    assert fast.outcome == slow.outcome and fast.ticks == slow.ticks > 0
    assert time_limit is None or fast.outcome == "timeout"
    a, b = fast.summary(), slow.summary()
    for summary in (a, b):
        for key in ("wall_time", "planning_time", "real_time_factor", "reason"):
            del summary[key]
    assert a == b
    assert len(watching.observations) == len(observations)
    spec = fast.env.observation_spec()
    for got, want in zip(watching.observations, observations, strict=True):
        assert list(got) == list(want) == list(spec)
        assert all(np.array_equal(got[k], want[k]) for k in want)
        for key, array_spec in spec.items():
            array_spec.validate(got[key])  # dm_env's spec: shape and dtype
    assert fast.env._step_count == slow.env._step_count
    if fast.outcome != "stuck":  # the environment saw the end, and resets next
        assert fast.env.step(np.zeros(2)).first() and slow.env.step(np.zeros(2)).first()
