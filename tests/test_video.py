"""run_dynamic.py --video: an MP4 rendered headless by MuJoCo (EGL)."""

import os
import subprocess
import sys

import imageio.v2 as imageio

from tests.conftest import ROOT
from tests.helpers import scenario_text


def test_a_short_episode_becomes_a_watchable_mp4(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.2, 1.0), time_limit=4.0,
                                      obstacles=[{"center": (1.6, 1.8), "radius": 0.3}]))
    video = tmp_path / "run.mp4"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_dynamic.py"),
                           "--scenario", str(scenario), "--no-rrd", "--video", str(video),
                           "--quiet"], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    reader = imageio.get_reader(str(video))
    frames = [reader.get_data(i) for i in range(reader.count_frames())]
    assert len(frames) >= 20
    h, w, _ = frames[0].shape
    assert w == 2 * 480 and h == 360
    # the scene is drawn (not a blank frame) and the robot moves between frames
    assert frames[0].std() > 10 and abs(frames[-1].astype(float) - frames[0]).mean() > 0.5
    assert not list(tmp_path.glob(".run.mp4.*"))


def test_a_bad_video_path_is_bad_input(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=2.0))
    for bad in (tmp_path / "no" / "v.mp4", tmp_path / "v.avi", tmp_path):
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_dynamic.py"),
                               "--scenario", str(scenario), "--no-rrd", "--video", str(bad)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and proc.stderr.startswith("error: --video")
