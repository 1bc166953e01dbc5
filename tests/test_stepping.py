"""The episode monitor (sim.monitor) on hand-worked cases, and the stepping paths.

A control tick's steps are rolled out at once (``mujoco.rollout``) where nothing can
happen and scanned by the monitor; near the obstacles they are taken one at a time with
MuJoCo's contacts. Both paths must give the same run: the monitor is one function, and
MuJoCo is deterministic.
"""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from sim import monitor
from sim.episode import (
    STALL_SECONDS,
    make_environment,
    run_episode,
    run_loop,
    start_episode,
)
from sim.navigation import hand_truth, robot_observation
from tests.helpers import write_scenario
from world.scenario import load_scenario

# ---------------------------------------------------------------- the monitor by hand


def _rule(radii_sum, goal=(100.0, 100.0), swept=True, end_on_contact=True, reach=None):
    offset = np.asarray(radii_sum, dtype=float)
    return monitor.MonitorRule(
        offset=offset, reach=offset if reach is None else np.asarray(reach, dtype=float),
        goal=np.asarray(goal, dtype=float),
        goal_tolerance=0.05, progress_eps=0.05, stuck_window=20.0, near_miss=0.05,
        tolerance=1e-6, end_on_contact=end_on_contact, swept=swept,
        columns=np.array([0, 1, 2]), origin=np.zeros(2))


def _check(rule, state, rows, centres, touching=None):
    """Check samples given as ``[t, x, y]`` rows and (n, M, 2) centres."""
    rows = np.asarray(rows, dtype=float)
    centres = np.asarray(centres, dtype=float)
    n, m = centres.shape[:2]
    samples = monitor.Snapshots(
        states=rows, centres=centres,
        touching=np.zeros((n, m), dtype=bool) if touching is None else np.asarray(touching),
        depth=np.zeros(n))
    out = np.zeros((n, 4))
    return monitor.check_samples(rule, state, samples, out, 0, -math.inf), out


def test_an_obstacle_jumping_over_the_robot_within_one_step_is_a_collision():
    # The robot stands at the origin; a 0.1 m obstacle (radii sum 0.4) is 1 m to its
    # left at t = 0 and 1 m to its right at t = 0.1: 2 m/s * 0.1 s... at 20 m/s. At both
    # samples it is 1 - 0.4 = 0.6 m clear, but its centre crosses the robot's at half
    # the step: the distance falls to 0, and to the radii sum 0.4 at s = (1 - 0.4) / 2
    # = 0.3 of the step, t = 0.03.
    rule = _rule([0.4])
    state = monitor.new_state(1, 16)
    done, out = _check(rule, state, [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]],
                       [[[-1.0, 0.0]], [[1.0, 0.0]]])
    scalars = state.scalars[0]
    assert done == 2 and list(out[:, 3]) == [0.6, 0.6]
    assert scalars["outcome"] == monitor.COLLISION
    assert scalars["how"] == monitor.PASSED_THROUGH and scalars["hit"] == 0
    assert scalars["first_collision"] == pytest.approx(0.03)
    assert scalars["swept_min"] == pytest.approx(-0.4)  # the centres met: 0 - 0.4
    kinds = [int(k) for k in state.events[:scalars["n_events"], 0]]
    assert kinds == [monitor.SWEPT]
    # without the continuous rule the same two samples are clear
    state = monitor.new_state(1, 16)
    _check(_rule([0.4], swept=False), state, [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]],
           [[[-1.0, 0.0]], [[1.0, 0.0]]])
    assert state.scalars[0]["outcome"] == monitor.RUNNING


def test_a_straight_pass_at_a_known_clearance_gives_that_swept_minimum():
    # The robot drives along y = 0 from x = -1 to x = 1 in one step; a still obstacle
    # stands at (0, 0.7), radii sum 0.5: 0.7 - 0.5 = 0.2 m at the closest, mid-step,
    # while the samples are sqrt(1 + 0.49) - 0.5 = 0.7207 m clear.
    rule = _rule([0.5])
    state = monitor.new_state(1, 16)
    done, out = _check(rule, state, [[0.0, -1.0, 0.0], [0.1, 1.0, 0.0]],
                       [[[0.0, 0.7]], [[0.0, 0.7]]])
    scalars = state.scalars[0]
    end = math.sqrt(1.0 + 0.49) - 0.5
    assert done == 2 and out[1, 3] == pytest.approx(end)
    assert scalars["min_clearance"] == pytest.approx(end)
    assert scalars["swept_min"] == pytest.approx(0.2)
    assert scalars["outcome"] == monitor.RUNNING
    # a pass 3 cm off opens one near miss (clearance 0.03 < 0.05) and closes it
    state = monitor.new_state(1, 16)
    rows = [[0.1 * k, -1.0 + 0.2 * k, 0.0] for k in range(11)]
    _check(rule, state, rows, [[[0.0, 0.53]]] * 11)
    scalars = state.scalars[0]
    events = state.events[:scalars["n_events"]]
    assert [int(e[0]) for e in events] == [monitor.NEAR_MISS, monitor.NEAR_MISS_END]
    assert events[0][1] == 0.5 and events[0][3] == pytest.approx(0.03)  # at x = 0
    assert events[1][1] == pytest.approx(0.6) and events[1][3] == pytest.approx(0.03)  # x = 0.2


def test_a_near_miss_gives_its_onset_and_its_closest_approach():
    # The robot stands at the origin; an obstacle (radii sum 0.5) comes in and goes out:
    # clearances 0.1, 0.045 (the onset, under 5 cm), 0.02, 0.01 (the closest), 0.03, 0.1
    # (over: the approach ends), then a second approach still open at the end (0.04, 0.035).
    rule = _rule([0.5])
    gaps = [0.1, 0.045, 0.02, 0.01, 0.03, 0.1, 0.04, 0.035]
    rows = [[0.1 * k, 0.0, 0.0] for k in range(len(gaps))]
    state = monitor.new_state(1, 32)
    _check(rule, state, rows, [[[0.0, 0.5 + g]] for g in gaps])
    scalars = state.scalars[0]
    events = state.events[:scalars["n_events"]].tolist()
    assert [int(e[0]) for e in events] == [monitor.NEAR_MISS, monitor.NEAR_MISS_END,
                                           monitor.NEAR_MISS]
    assert events[0][1:] == [0.1, 0.0, pytest.approx(0.045)]  # the onset's clearance
    assert events[1][1:] == [pytest.approx(0.5), 0.0, pytest.approx(0.01)]  # the closest
    assert events[2][3] == pytest.approx(0.04)
    assert state.was_close[0] and state.approach_low[0] == pytest.approx(0.035)  # still open


def test_the_summary_near_misses_hold_the_closest_approach_and_the_steps_count(
        dynamic_scenario):
    s = run_episode(dynamic_scenario, seed=0).summary()
    near = s["near_misses"]
    assert near and all(n["min_clearance"] <= n["clearance"] < 0.05 for n in near)
    assert any(n["min_clearance"] < n["clearance"] for n in near)  # not the onset's value
    # the episode's closest approach is one of them (it is under 5 cm)
    assert s["min_clearance"] < 0.05 and min(n["min_clearance"] for n in near) == s["min_clearance"]
    # physics_steps counts the samples: the steps taken and the state at t = 0
    steps_taken = round(s["sim_time"] / dynamic_scenario.timestep)
    assert s["physics_steps"] == steps_taken + 1 == len(s["trajectory"])


def test_a_contact_that_flickers_is_one_onset_and_a_new_touch_after_clearing_is_another():
    # The robot stands at x = 0; an obstacle (radii sum 0.5) touches it, backs off 1 mm
    # (the solver's flicker), touches again: one onset. Then it backs off 1 cm (clear by
    # more than CONTACT_REARM) and touches again: a second onset.
    rule = _rule([0.5], end_on_contact=False)
    state = monitor.new_state(1, 64)
    gaps = [0.02, 0.0, 0.001, 0.0, 0.001, 0.0, 0.01, 0.0, 0.02]
    rows = [[0.1 * k, 0.0, 0.0] for k in range(len(gaps))]
    centres = [[[0.5 + g, 0.0]] for g in gaps]
    touching = [[g <= 0.0] for g in gaps]
    done, _ = _check(rule, state, rows, centres, touching)
    scalars = state.scalars[0]
    kinds = [int(k) for k in state.events[:scalars["n_events"], 0]]
    assert done == len(gaps)
    assert kinds.count(monitor.CONTACT) == 2
    assert monitor.CONTACT_REARM == 0.005
    onsets = [e[1] for e in state.events[:scalars["n_events"]] if int(e[0]) == monitor.CONTACT]
    assert onsets == pytest.approx([0.1, 0.7])


def test_the_goal_the_stuck_rule_and_a_touch_end_the_samples_where_they_happen():
    # goal: the centre within 0.05 m of it, at the third sample (checked, then stop)
    rule = _rule([0.5], goal=(1.0, 0.0))
    state = monitor.new_state(1, 16)
    rows = [[0.0, 0.0, 0.0], [0.1, 0.5, 0.0], [0.2, 0.96, 0.0], [0.3, 1.0, 0.0]]
    done, _ = _check(rule, state, rows, [[[0.0, 5.0]]] * 4)
    assert done == 3 and state.scalars[0]["outcome"] == monitor.GOAL
    # stuck: closest 1.0 m at t = 0, never 5 cm closer: stuck once 20 s have passed
    state = monitor.new_state(1, 16)
    rows = [[t, 0.0, 0.0] for t in (0.0, 10.0, 20.0, 20.5)]
    done, _ = _check(rule, state, rows, [[[0.0, 5.0]]] * 4)
    assert done == 4 and state.scalars[0]["outcome"] == monitor.STUCK
    # a contact the detector reports ends the episode at that sample (and is an onset);
    # with on_contact = "continue" it is counted and the samples go on
    for end, want in ((True, 2), (False, 3)):
        state = monitor.new_state(1, 16)
        rows = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]
        touching = [[False], [True], [True]]
        done, _ = _check(_rule([0.5], end_on_contact=end), state, rows,
                         [[[0.0, 0.55]], [[0.0, 0.4999]], [[0.0, 0.4999]]], touching)
        scalars = state.scalars[0]
        assert done == want and scalars["first_collision"] == 0.1
        assert scalars["contact_time"] == pytest.approx(0.1 * (want - 1))
        contacts = [e for e in state.events[:scalars["n_events"]] if e[0] == monitor.CONTACT]
        assert len(contacts) == 1 and contacts[0][1] == 0.1


# ---------------------------------------------------------------- the stepping paths


def _log_fields(log):
    return {"times": np.array(log.times), "positions": np.array(log.positions),
            "clearances": np.array(log.clearances), "min": log.min_clearance,
            "swept": log.swept_min_clearance, "onsets": log.contact_onsets,
            "near": log.near_misses, "swept_onsets": log.swept_onsets,
            "mismatches": log.mismatches, "steps": log.physics_steps,
            "contact_time": log.contact_time, "depth": log.max_penetration,
            "force": log.peak_contact_force}


def _drive(scenario, command, roll_out=True, with_physics=False):
    env, task = make_environment(scenario)
    task.roll_out = roll_out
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


def test_a_planned_dynamic_episode_is_the_same_rolled_out_or_step_by_step(dynamic_scenario):
    scenario = dynamic_scenario.with_planner(profile="realistic")
    fast = start_episode(scenario, seed=1)
    plain = start_episode(scenario, seed=1)
    plain.task.roll_out = False
    run_loop(fast)
    run_loop(plain)
    assert fast.outcome == plain.outcome
    assert fast.task.log.physics_steps > 2000  # a long episode, whatever its end
    _same(_log_fields(fast.task.log), _log_fields(plain.task.log))
    # the equality means something: most steps were rolled out
    assert fast.task.log.rolled_steps > 0.8 * fast.task.log.physics_steps
    assert plain.task.log.rolled_steps == 0


@pytest.mark.parametrize("rule", ["end", "continue"])
def test_contacts_near_misses_and_tunnelling_are_the_same_on_both_paths(tmp_path, rule):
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
        fast = _drive(scenario, command)
        plain = _drive(scenario, command, roll_out=False)
        assert fast.outcome == plain.outcome and fast.reason == plain.reason
        assert fast.log.contact_onsets, command
        if command[1] < 0.0:  # the bullet passes through between two steps
            assert fast.log.swept_onsets
        _same(_log_fields(fast.log), _log_fields(plain.log))
        assert fast.log.rolled_steps > 0
        # a contact ends the episode, or is counted and the episode goes on
        assert (fast.outcome == "collision") == (rule == "end")


def test_a_run_far_from_everything_rolls_out_every_tick(tmp_path):
    # Nothing ever comes near (a cylinder 3 m off, a bullet passing 2 m away): every
    # tick is rolled out, MuJoCo's contact detection off for its steps (its broad phase
    # runs once a tick, for the state the tick leaves), and the least clearances are
    # kept as the step-by-step path keeps them.
    obstacles = [{"center": (8.0, 5.0), "radius": 0.5},
                 {"center": (-1995.5, 3.9), "radius": 0.05, "motion": "linear",
                  "speed": 200.0, "heading_deg": 0.0}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5),
                          obstacles=obstacles, time_limit=12.0)
    scenario = load_scenario(path)
    fast, fast_physics = _drive(scenario, [0.0, 0.1], with_physics=True)
    plain, plain_physics = _drive(scenario, [0.0, 0.1], roll_out=False, with_physics=True)
    assert fast.outcome is None and plain.outcome is None  # ran to the time limit
    assert fast.log.rolled_steps == fast.log.physics_steps - 1  # all but t = 0
    broad = mujoco.mjtTimer.mjTIMER_COL_BROAD
    ticks = round(12.0 / scenario.control_period)
    assert fast_physics.data.timer[broad].number <= ticks + 5
    assert plain_physics.data.timer[broad].number >= plain.log.physics_steps
    assert fast_physics.model.opt.disableflags == plain_physics.model.opt.disableflags == 0
    assert np.isfinite(fast.log.min_clearance) and np.isfinite(fast.log.swept_min_clearance)
    _same(_log_fields(fast.log), _log_fields(plain.log))


def test_near_misses_are_noted_in_the_rolled_out_ticks_as_step_by_step(tmp_path):
    # The robot drives past a still cylinder 3 cm off, then meets a mover coming the
    # other way in the next lane, 2 cm off: two approaches open and close, no contact,
    # never within the 1 cm of contact distance: every tick is rolled out.
    obstacles = [{"center": (6.5, 5.0 + 0.3 + 0.3 + 0.03), "radius": 0.3},
                 {"center": (9.9, 5.0 - 0.3 - 0.2 - 0.02), "radius": 0.2,
                  "motion": "linear", "speed": 0.25, "heading_deg": 180.0}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5),
                          obstacles=obstacles, time_limit=14.0)
    scenario = load_scenario(path)
    fast = _drive(scenario, [0.25, 0.0])
    plain = _drive(scenario, [0.25, 0.0], roll_out=False)
    assert [i for _, i, _ in fast.log.near_misses] == [0, 1]
    assert all(0.0 <= c < fast.near_miss for _, _, c in fast.log.near_misses)
    assert not fast.log.contact_onsets and fast.log.min_clearance < 0.04
    assert fast.log.rolled_steps == fast.log.physics_steps - 1 and fast.log.times[0] == 0.0
    _same(_log_fields(fast.log), _log_fields(plain.log))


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


# ---------------------------------------------------------------- the kinematic backend


def test_the_kinematic_backend_ends_on_the_tick_samples_by_the_same_monitor(tmp_path):
    # Driven at 0.5 m/s straight at a still cylinder 1.01 m ahead (radii sum 0.6), the
    # robot's centre is 5 + 0.5 k dt after k ticks: the first tick with it under 0.6 m
    # of the cylinder's centre (0.5 k dt > 0.41 m) ends the episode; a bullet crossing
    # the robot's lane between two ticks does not (the samples alone are checked).
    from sim.kinematic import KinematicEnvironment

    obstacles = [{"center": (6.01, 5.0), "radius": 0.3},
                 # crosses y = 5 at x = 5.2, t = 0.4125 s: through the robot, between
                 # the ticks at 0.40 and 0.45 s (dt = 0.05 s), 2.5 and 7.5 m away at them
                 {"center": (5.2, 5.0 - 200.0 * 0.4125), "radius": 0.05, "motion": "linear",
                  "speed": 200.0, "heading_deg": 90.0}]
    path = write_scenario(tmp_path, start=(5.0, 5.0), goal=(9.5, 9.5), obstacles=obstacles)
    scenario = load_scenario(path)
    dt = scenario.control_period
    assert dt == 0.05
    env = KinematicEnvironment(scenario)
    env.reset_robot()
    last, ticks = False, 0
    while not last:
        _, last = env.step_robot(np.array([0.5, 0.0]))
        ticks += 1
    want = math.floor(0.41 / (0.5 * dt)) + 1  # the first k with 0.5 k dt > 0.41
    assert env.ending() == ("collision", "") and ticks == want == env.steps_taken()
    assert len(env.rows) == want + 1 and env.rows[-1][1] == pytest.approx(5.0 + 0.5 * want * dt)
    assert env.state.scalars[0]["hit"] == 0
    # the goal: reached at the first tick within 5 cm of it
    path = write_scenario(tmp_path, "g.toml", start=(5.0, 5.0), goal=(5.5, 5.0))
    env = KinematicEnvironment(load_scenario(path))
    env.reset_robot()
    ticks, last = 0, False
    while not last:
        _, last = env.step_robot(np.array([0.5, 0.0]))
        ticks += 1
    assert env.ending()[0] == "goal" and env.rows[-1][1] >= 5.45 and ticks == round(0.9 / dt)
