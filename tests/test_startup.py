"""A plain run imports only what it needs (start-up time is part of a run's cost).

Rerun (with pyarrow and pandas), imageio, OMPL and matplotlib each take a noticeable
share of a whole ``psomfb-run`` process; a run without a recording, a video, an OMPL
planner or a plot must not pay for them. These tests run an episode in a fresh process
and fail if someone re-adds an eager import of any of them.
"""

import json
import subprocess
import sys

from tests.conftest import ROOT
from tests.helpers import scenario_text

#: Packages a plain --no-rrd run must leave unimported.
HEAVY = ("rerun", "pyarrow", "pandas", "imageio", "ompl", "matplotlib")

PROGRAM = """
import json, sys
sys.path.insert(0, {root!r})
from scripts import run_dynamic
code = run_dynamic.main(["--scenario", {scenario!r}, "--no-rrd", "--quiet"])
from sim.episode import run_episode
from world.scenario import load_scenario
episode = run_episode(load_scenario({scenario!r}))
print(json.dumps({{"code": code, "outcome": episode.summary()["outcome"],
                  "modules": sorted({{m.split(".")[0] for m in sys.modules}})}}))
"""


def loaded_after_run(tmp_path) -> dict:
    scenario = tmp_path / "short.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0))
    program = PROGRAM.format(root=str(ROOT), scenario=str(scenario))
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path,
                          env={"PATH": "/usr/bin:/bin", "MUJOCO_GL": "disable",
                               "RERUN_ANALYTICS": "0"})
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_plain_run_imports_no_recording_video_ompl_or_plot_package(tmp_path):
    result = loaded_after_run(tmp_path)
    assert result["code"] == 0
    assert result["outcome"] == "goal"
    assert "mujoco" in result["modules"]  # the episode did run in MuJoCo
    assert [m for m in HEAVY if m in result["modules"]] == []

