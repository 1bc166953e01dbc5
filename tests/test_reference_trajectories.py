"""The paper's two scenes give the reference trajectories, bit for bit.

``tests/data/reference_trajectories.json`` holds the SHA-256 of the float64 ``[t, x, y]``
trajectory of each episode under the paper's idealisation (``perception = "all"``,
``profile = "ideal"``). The hashes were recorded before the packages were reorganised
and held through it and through the perception and physics work; the dynamic scene's
``pso-mfb`` and ``mfb`` rows were recorded again when ODA's fallback learnt to back
straight away from an obstacle it is already too close to (it used to take the first
of many tied bearings), and the ``pso-mfb-global`` rows when that planner became the
tangent graph's routes timed against the movers. Any other change of behaviour shows
here.
"""

import hashlib
import json

import numpy as np
import pytest

from sim.episode import run_episode
from tests.conftest import ROOT

REFERENCE = json.loads((ROOT / "tests" / "data" / "reference_trajectories.json").read_text())


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_trajectory_is_bit_identical(key, static_scenario, dynamic_scenario):
    scene, planner, seed = key.split("/")
    scenario = static_scenario if scene == "paper_static" else dynamic_scenario
    episode = run_episode(scenario, seed=int(seed), planner=planner, perception="all")
    traj = np.ascontiguousarray(episode.trajectory())
    assert episode.outcome == REFERENCE[key]["outcome"]
    assert len(traj) == REFERENCE[key]["steps"]
    assert hashlib.sha256(traj.tobytes()).hexdigest() == REFERENCE[key]["sha256"]
