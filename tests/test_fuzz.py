"""Fuzzing the closed loop over random valid scenarios (hypothesis), bounded for CI.

A longer run of the same checks is `scripts/bench_stress.py` (make bench).
"""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from psomfb.objective import path_length
from sim.episode import run_episode
from world.scenario import ScenarioError, parse_scenario

OUTCOMES = {"goal", "collision", "timeout", "stuck"}

obstacle = st.fixed_dictionaries({
    "center": st.tuples(st.floats(1.0, 7.0), st.floats(1.0, 7.0)).map(list),
    "radius": st.floats(0.15, 0.9),
    "motion": st.sampled_from(["static", "linear", "circular"]),
    "speed": st.floats(0.0, 0.4),
    "heading_deg": st.floats(0.0, 360.0),
    "orbit_offset": st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)),
    "clockwise": st.booleans(),
})


def document(obstacles, seed, robot_radius):
    obs = []
    for o in obstacles:
        d = {"center": o["center"], "radius": o["radius"]}
        if o["motion"] == "linear":
            d.update(motion="linear", speed=o["speed"], heading_deg=o["heading_deg"])
        elif o["motion"] == "circular":
            oc = [o["center"][0] + o["orbit_offset"][0], o["center"][1] + o["orbit_offset"][1]]
            d.update(motion="circular", speed=o["speed"], orbit_center=oc,
                     clockwise=o["clockwise"])
        obs.append(d)
    return {"name": "fuzz", "robot": {"start": [0.5, 0.5], "goal": [7.5, 7.5],
                                      "radius": robot_radius},
            "planner": {"seed": seed}, "sim": {"time_limit": 25.0},
            "arena": {"bounds": [0.0, 0.0, 8.0, 8.0]}, "obstacles": obs}


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(obstacles=st.lists(obstacle, max_size=6), seed=st.integers(0, 2**31 - 1),
       robot_radius=st.floats(0.1, 0.4))
def test_random_scenarios_end_and_agree_with_geometry(obstacles, seed, robot_radius):
    try:
        scenario = parse_scenario(document(obstacles, seed, robot_radius), "fuzz")
    except ScenarioError:
        assume(False)
    episode = run_episode(scenario)
    s = episode.summary()
    assert s["outcome"] in OUTCOMES
    assert s["sim_time"] <= scenario.time_limit + scenario.timestep + 1e-9
    assert s["contact_mismatches"] == 0
    assert s["mujoco_warnings"] == {}
    assert (s["outcome"] == "collision") == (s["collisions"] > 0)
    traj = np.array(s["trajectory"])
    assert np.all(np.isfinite(traj))
    assert s["path_length"] == path_length(traj[:, 1:])
    if len(scenario.obstacles):
        gaps = scenario.motion.clearances(traj[:, 0], traj[:, 1:], scenario.robot_radius)
        assert abs(s["min_clearance"] - gaps.min()) < 1e-9
        # the contract's rule: a collision exactly when the geometry says so
        touching = gaps.min(axis=1) < -1e-6
        assert touching.any() == (s["outcome"] == "collision")


# ------------------------------------------ hostile values: the loader answers in one line

HOSTILE = st.one_of(
    st.integers(min_value=2**1024).flatmap(lambda n: st.sampled_from([n, -n])),  # beyond a float
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(), st.text(max_size=5),
    st.lists(st.integers(min_value=2**1024), min_size=1, max_size=4),
)


def _valid():
    return {"name": "h", "robot": {"start": [1.0, 1.0], "goal": [9.0, 9.0], "radius": 0.3},
            "sensing": {"range": 0.8}, "sim": {"time_limit": 30.0}, "dynamics": {"mass": 5.0},
            "planner": {"c1": 2.0, "seed": 1}, "arena": {"bounds": [0.0, 0.0, 10.0, 10.0]},
            "obstacles": [{"center": [5.0, 5.0], "radius": 0.3, "motion": "linear",
                           "speed": 0.1, "heading_deg": 0.0}]}


def _places(doc, prefix=""):
    """Every (container, key-or-index, dotted name) of a document, arrays' items too."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in items:
        name = f"{prefix}[{k}]" if isinstance(doc, list) else (f"{prefix}.{k}" if prefix else k)
        yield doc, k, name
        if isinstance(v, dict | list):
            yield from _places(v, name)


PLACES = len(list(_places(_valid())))


@settings(max_examples=150, deadline=None)
@given(where=st.integers(0, PLACES - 1), value=HOSTILE)
def test_a_hostile_value_anywhere_is_a_scenario_error_or_a_scenario(where, value):
    """Any value in any place of a valid document: a Scenario, or one ScenarioError line
    (never OverflowError, TypeError or another traceback)."""
    doc = _valid()
    container, k, name = list(_places(doc))[where]
    container[k] = value
    try:
        parse_scenario(doc, "hostile.toml")
    except ScenarioError as exc:
        text = str(exc)
        assert text.startswith("hostile.toml: ") and "\n" not in text and len(text) < 400
