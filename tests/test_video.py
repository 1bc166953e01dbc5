"""run_dynamic.py --video: an MP4 rendered headless by MuJoCo (EGL), with its overlays."""

import os
import subprocess
import sys

import imageio.v2 as imageio

from sim.video import CLOCK_BOX
from tests.conftest import ROOT
from tests.helpers import scenario_text


def goal_pixels(view):
    """How many pixels of a view are the goal marker's bright green."""
    r, g, b = (view[..., k].astype(int) for k in range(3))
    return int(((g > 180) & (r < 120) & (b < 120)).sum())


def trail_pixels(view):
    """How many pixels of a view are the trail's magenta."""
    r, g, b = (view[..., k].astype(int) for k in range(3))
    return int(((r > 170) & (g < 110) & (b > 150)).sum())


def outline_pixels(view):
    """How many pixels of a view, the clock's box left out, are the arena outline's white."""
    x, y, w, h = CLOCK_BOX
    white = (view.astype(int) > 215).all(axis=-1)
    white[: y + h + 2, : x + w + 2] = False
    return int(white.sum())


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
    top = [f[:, :480] for f in frames]  # the view from above
    # the clock: white text in its box, different at t = 0 and t = 2 s (frames at 10 fps)
    x, y, bw, bh = CLOCK_BOX
    clock0, clock20 = (top[k][y:y + bh, x:x + bw].astype(int) for k in (0, 20))
    assert (clock0 > 200).all(axis=-1).sum() > 30 and (clock0 < 60).all(axis=-1).mean() > 0.5
    assert abs(clock20 - clock0).max(axis=-1).astype(bool).sum() > 20
    # the goal marker is plain to see from the first frame, in both views
    assert goal_pixels(top[0]) > 60 and goal_pixels(frames[0][:, 480:]) > 60
    # the trail: none at t = 0, there once the robot has moved
    assert trail_pixels(top[0]) < 5 and trail_pixels(top[-1]) > 30
    # the arena's outline, white bars along the bounds
    assert outline_pixels(top[0]) > 300


def test_a_bad_video_path_is_bad_input(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=2.0))
    for bad in (tmp_path / "no" / "v.mp4", tmp_path / "v.avi", tmp_path):
        proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_dynamic.py"),
                               "--scenario", str(scenario), "--no-rrd", "--video", str(bad)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and proc.stderr.startswith("error: --video")
