"""Reliability: bad input at the edge, traps end as "stuck", determinism, atomic outputs."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from scripts import run_dynamic
from sim.episode import make_environment, run_episode
from sim.outputs import write_json_atomic
from tests.conftest import ROOT
from tests.helpers import scenario_text, write_scenario
from tests.test_scenario import BAD
from world.generators import WorldSpec, random_world, world_scenario
from world.scenario import load_scenario

EXTRA_BAD = [
    ("binary junk", None, "not a TOML file"),
    ("unreadable", None, "cannot read"),
]


@pytest.mark.parametrize("label, text, message", BAD + EXTRA_BAD, ids=[b[0] for b in BAD + EXTRA_BAD])
def test_every_bad_scenario_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, label,
                                                                     text, message):
    path = tmp_path / "s.toml"
    if label == "binary junk":
        path.write_bytes(b"\x00\xff\xfe junk \x89PNG")
    elif label == "unreadable":
        blocker = tmp_path / "file"
        blocker.write_text("x")
        path = blocker / "s.toml"  # a path through a regular file cannot be opened
    else:
        path.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    code = run_dynamic.main(["--scenario", str(path), "--rrd", str(out / "r.rrd"),
                             "--summary", str(out / "s.json")])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {path}: ")
    assert message in lines[0]
    assert captured.out == ""
    assert list(out.iterdir()) == []


def test_nan_command_never_reaches_mujoco(dynamic_scenario):
    env, _ = make_environment(dynamic_scenario)
    env.reset()
    for command in ([np.nan, 0.1], [np.inf, -np.inf], [1e9, 1e9]):
        env.step(np.array(command))
        ctrl = env.physics.data.ctrl[:2]
        assert np.all(np.isfinite(ctrl))
        assert np.hypot(*ctrl) <= dynamic_scenario.max_speed + 1e-12


def u_trap(moving: bool) -> list[dict]:
    """A U of cylinders around the goal direction (+x), open toward the start."""
    pts = [(6.0, y) for y in np.arange(3.0, 7.01, 0.5)]
    pts += [(x, 3.0) for x in np.arange(4.0, 5.51, 0.5)] + [(x, 7.0) for x in np.arange(4.0, 5.51, 0.5)]
    obstacles = []
    for x, y in pts:
        ob = {"center": (x, y), "radius": 0.3}
        if moving:  # ODA reacts to moving obstacles; these creep at 0.1 mm/s
            ob.update(motion="linear", speed=0.0001, heading_deg=90.0)
        obstacles.append(ob)
    return obstacles


@pytest.mark.parametrize("moving", [False, True], ids=["static U (PSO-MFB trap)",
                                                        "creeping U (ODA alternates gaps)"])
def test_trap_ends_as_stuck_with_a_reason(tmp_path, moving):
    path = write_scenario(tmp_path, start=(4.5, 5.0), goal=(9.0, 5.0), obstacles=u_trap(moving),
                          time_limit=300.0, extra="[planner]\nescape_after = 0.0")
    scenario = load_scenario(path)
    s = run_episode(scenario, seed=0).summary()
    assert s["outcome"] == "stuck", s["reason"]
    assert "no progress" in s["reason"] or "no feasible waypoint" in s["reason"]
    assert s["sim_time"] < 60.0  # well before the 300 s time limit
    assert s["collisions"] == 0


@pytest.mark.parametrize("world_seed", [1, 15])
def test_stall_memory_gets_out_of_pockets_the_paper_planner_sticks_in(world_seed):
    # Random solvable worlds (8 static obstacles) where the paper's greedy planner
    # stalls in a pocket; with the stall memory (escape_after) it reaches the goal.
    world = world_scenario(random_world(WorldSpec(obstacles=8), world_seed))
    off = dataclasses.replace(world, planner=dataclasses.replace(world.planner, escape_after=0.0))
    paper = run_episode(off, seed=0).summary()
    helped = run_episode(world, seed=0).summary()
    assert paper["outcome"] == "stuck", paper["reason"]
    assert helped["outcome"] == "goal", helped["reason"]
    assert helped["collisions"] == 0


def summary_in_subprocess(tmp_path, scenario, seed, tag):
    out = tmp_path / f"{tag}.json"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_dynamic.py"),
                           "--scenario", str(scenario), "--seed", str(seed), "--no-rrd",
                           "--quiet", "--summary", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(out.read_text())


def test_deterministic_across_processes(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(scenario_text(
        start=(1.0, 1.0), goal=(6.0, 6.0), time_limit=40.0,
        obstacles=[{"center": (3.5, 3.4), "radius": 0.6},
                   {"center": (4.0, 2.0), "radius": 0.3, "motion": "linear", "speed": 0.15,
                    "heading_deg": 100.0}]))
    a = summary_in_subprocess(tmp_path, path, 11, "a")
    b = summary_in_subprocess(tmp_path, path, 11, "b")
    c = summary_in_subprocess(tmp_path, path, 12, "c")
    assert a["trajectory"] == b["trajectory"] and a["planned_path"] == b["planned_path"]
    assert a["planned_path"] != c["planned_path"]


def test_atomic_json_is_whole_or_absent(tmp_path):
    target = tmp_path / "s.json"
    write_json_atomic(target, {"a": 1})
    with pytest.raises(ValueError):
        write_json_atomic(target, {"a": math.nan})  # not valid JSON: refused
    assert json.loads(target.read_text()) == {"a": 1}  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]  # no temp file left
