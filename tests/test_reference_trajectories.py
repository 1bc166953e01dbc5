"""The paper's two scenes: the same seed gives the same run; outcomes and lengths hold.

``tests/data/reference_trajectories.json`` holds, for each scene x planner x seed under
the paper's idealisation (``perception = "all"``, ``profile = "ideal"``), the outcome
and ``length_to_goal`` (the executed path plus what is left to the goal) as they were
when the file was written. A run must end the same way and within 5 mm of that length:
what a reader of the paper's figures would notice, not the last bit of a trajectory.
"""

import json

import numpy as np
import pytest

from sim.episode import run_episode
from tests.conftest import ROOT

REFERENCE = json.loads((ROOT / "tests" / "data" / "reference_trajectories.json").read_text())
#: How far a run's length_to_goal may be from the reference (m).
LENGTH_TOLERANCE = 0.005
#: The straight line from the start (1, 1) to the goal (10, 10): no path is shorter.
STRAIGHT = float(np.hypot(9.0, 9.0))


def _scenario(scene, static_scenario, dynamic_scenario):
    return static_scenario if scene == "paper_static" else dynamic_scenario


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_outcome_and_length_hold(key, static_scenario, dynamic_scenario):
    scene, planner, seed = key.split("/")
    scenario = _scenario(scene, static_scenario, dynamic_scenario)
    summary = run_episode(scenario, seed=int(seed), planner=planner,
                          perception="all").summary(trajectory=False)
    assert summary["outcome"] == REFERENCE[key]["outcome"] == "goal"
    assert summary["collisions"] == 0 and summary["min_clearance"] > 0.0
    assert STRAIGHT - 1e-9 <= summary["length_to_goal"] < 1.2 * STRAIGHT
    assert summary["length_to_goal"] == pytest.approx(REFERENCE[key]["length_to_goal"],
                                                      abs=LENGTH_TOLERANCE)


@pytest.mark.parametrize("scene, planner", [("paper_dynamic", "pso-mfb"),
                                            ("paper_static", "mfb")])
def test_the_same_seed_gives_the_same_run_bit_for_bit(scene, planner, static_scenario,
                                                      dynamic_scenario):
    # CONTRACT.md section 2: same seed, same trajectory, bit for bit; another seed
    # draws another swarm (and so another path).
    scenario = _scenario(scene, static_scenario, dynamic_scenario)
    runs = [run_episode(scenario, seed=seed, planner=planner) for seed in (4, 4, 5)]
    a, b, c = (np.ascontiguousarray(run.trajectory()) for run in runs)
    assert a.tobytes() == b.tobytes()
    assert runs[0].summary(trajectory=False)["planned_path"] == \
        runs[1].summary(trajectory=False)["planned_path"]
    assert a.shape != c.shape or a.tobytes() != c.tobytes()
