#!/usr/bin/env python3
"""Draw a recorded episode as a PNG: obstacles and their motion, the path, the plan.

The figure is made from the .rrd alone (read back with sim.reading), so it shows the
same data the Rerun viewer does, in the style of the paper's Fig. 11-12.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from sim.reading import RecordingError, read_recording  # noqa: E402


def draw(summary: dict, out: Path, robot_radius: float | None = None) -> None:
    """Render the episode of a recording summary to ``out``."""
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
    traj = np.array(summary["trajectory"])
    tracks = np.array(summary.get("obstacle_tracks", []))
    radii = np.array(summary.get("obstacle_radii", []))
    if len(tracks):
        for i, r in enumerate(radii):
            ax.plot(tracks[:, i, 0], tracks[:, i, 1], color="0.7", lw=0.8, ls=":")
            start, end = tracks[0, i], tracks[-1, i]
            ax.add_patch(Circle(start, r, fc="none", ec="0.6", ls="--", lw=0.8))
            ax.add_patch(Circle(end, r, fc="tab:red", ec="darkred", alpha=0.6))
            if robot_radius:
                ax.add_patch(Circle(end, r + robot_radius, fc="none", ec="orange", lw=0.6))
            ax.annotate(f"obs{i}", end, ha="center", va="center", fontsize=7)
    ax.plot(traj[:, 1], traj[:, 2], color="tab:blue", lw=1.6, label="robot (MuJoCo)")
    planned = np.array(summary.get("planned_path", []))
    if len(planned):
        ax.plot(planned[:, 0], planned[:, 1], "o", ms=2.5, color="goldenrod",
                label="PSO-MFB waypoints")
    for ev in summary.get("collision_events", []):
        k = int(np.argmin(np.abs(traj[:, 0] - ev["time"])))
        ax.plot(traj[k, 1], traj[k, 2], "x", color="red", ms=12, mew=2)
    ax.plot(*traj[0, 1:], "s", color="tab:blue", ms=7, label="start")
    ax.plot(*traj[-1, 1:], "*", color="green", ms=12, label="end")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{summary['scenario']} / {summary['planner']} / seed {summary['seed']}: "
                 f"{summary['outcome']}, {summary['path_length']:.3f} m")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Read the recording and write the PNG."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("png", type=Path)
    args = parser.parse_args(argv)
    try:
        summary = read_recording(args.recording)
    except RecordingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    draw(summary, args.png)
    print(f"written {args.png}")
    return 0



def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
