#!/usr/bin/env python3
"""Draw a recorded episode as a PNG: obstacles and their motion, the path, the plan.

The figure is made from the .rrd alone (read back with sim.reading), so it shows the
same data the Rerun viewer does, in the style of the paper's Fig. 11-12.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# The picture is drawn off screen whatever backend the user's MPLBACKEND names (a name
# matplotlib does not know would end the import in a traceback).
os.environ.pop("MPLBACKEND", None)
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from sim.outputs import (  # noqa: E402
    OutputPathError,
    check_output_path,
    move_into_place,
    print_stdout,
    remove_temporaries,
    same_file,
    shown,
    temporary_beside,
)
from sim.reading import RecordingError, read_recording  # noqa: E402

#: Face and edge colours of the obstacles that never move and of those that do.
STATIC_COLOURS = ("0.55", "0.25")
MOVING_COLOURS = ("tab:red", "darkred")


def moving_obstacles(tracks: np.ndarray) -> np.ndarray:
    """Which obstacles move during the episode, from their recorded tracks.

    Args:
        tracks: (ticks, n, 2) the obstacles' centres tick by tick (may be empty).

    Returns:
        (n,) booleans: True for an obstacle whose centre ever changes.
    """
    if not len(tracks):
        return np.zeros(0, dtype=bool)
    return np.ptp(tracks, axis=0).max(axis=-1) > 1e-9


def draw(summary: dict, out: Path, instants: int = 4) -> None:
    """Render the episode of a recording summary to ``out``.

    Args:
        summary: what :func:`sim.reading.read_recording` returns.
        out: the PNG to write.
        instants: how many moments to draw the obstacles and the robot at.
    """
    fig = figure(summary, instants)
    fig.savefig(out)
    plt.close(fig)


def figure(summary: dict, instants: int = 4) -> plt.Figure:
    """The figure of the episode of a recording summary.

    The arena, the start and the goal; the robot's path coloured by time; every
    obstacle's track, and the obstacles and the robot together at a few instants
    (faint early, solid late, each labelled with its time), so that a path is judged
    against where the obstacles were when the robot passed, not where they ended. The
    obstacles that never move are grey, the moving ones red; the legend stands below
    the map, outside it, so that it hides nothing.

    Args:
        summary: what :func:`sim.reading.read_recording` returns.
        instants: how many moments to draw the obstacles and the robot at.

    Returns:
        The matplotlib figure (close it with ``plt.close`` when done).
    """
    fig, ax = plt.subplots(figsize=(7.2, 7.6), dpi=110, layout="constrained")
    traj = np.array(summary["trajectory"])
    t = traj[:, 0]
    tracks = np.array(summary.get("obstacle_tracks", []))
    radii = np.array(summary.get("obstacle_radii", []))
    r_robot = summary.get("robot_radius", 0.3)
    handles = []
    if "arena" in summary:
        x0, y0, x1, y1 = summary["arena"]
        handles += ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.45", lw=1.0,
                           label="arena")
    moments = np.linspace(0.0, t[-1], instants)
    shades = np.linspace(0.25, 0.9, instants)
    if len(tracks):
        tick_times = np.linspace(0.0, t[-1], len(tracks))
        moving = moving_obstacles(tracks)
        for i in np.flatnonzero(moving):
            ax.plot(tracks[:, i, 0], tracks[:, i, 1], color="0.6", lw=0.8, ls=":")
        for i in np.flatnonzero(~moving):  # drawn once, solid: it is there throughout
            ax.add_patch(Circle(tracks[0, i], radii[i], fc=STATIC_COLOURS[0],
                                ec=STATIC_COLOURS[1], gid="static obstacle"))
        for when, alpha in zip(moments, shades, strict=True):
            k = int(np.argmin(np.abs(tick_times - when)))
            for i in np.flatnonzero(moving):
                ax.add_patch(Circle(tracks[k, i], radii[i], fc=MOVING_COLOURS[0],
                                    ec=MOVING_COLOURS[1], alpha=alpha, gid="moving obstacle"))
            j = int(np.argmin(np.abs(t - when)))
            ax.add_patch(Circle(traj[j, 1:], r_robot, fc="tab:blue", ec="navy", alpha=alpha))
            ax.annotate(f"{when:.0f} s", traj[j, 1:], xytext=(6, -10),
                        textcoords="offset points", fontsize=7, color="navy")
        if (~moving).any():
            handles.append(Circle((0, 0), 0.1, fc=STATIC_COLOURS[0], ec=STATIC_COLOURS[1],
                                  label="static obstacles"))
        if moving.any():
            handles.append(Circle((0, 0), 0.1, fc=MOVING_COLOURS[0], ec=MOVING_COLOURS[1],
                                  alpha=0.6, label=f"moving obstacles at {instants} "
                                                   "instants (faint: early)"))
            handles += ax.plot([], [], color="0.6", lw=0.8, ls=":",
                               label="moving obstacles' tracks")
    handles.append(Circle((0, 0), 0.1, fc="tab:blue", ec="navy", alpha=0.6,
                          label="robot at the same instants"))
    points = traj[:, 1:].reshape(-1, 1, 2)
    segments = LineCollection(np.concatenate([points[:-1], points[1:]], axis=1),
                              cmap="viridis", norm=plt.Normalize(0.0, t[-1]), lw=2.0)
    segments.set_array(t[:-1])
    ax.add_collection(segments)
    fig.colorbar(segments, ax=ax, label="time (s)", shrink=0.8)
    handles += ax.plot([], [], color=plt.get_cmap("viridis")(0.6), lw=2.0,
                       label="robot path (MuJoCo), coloured by time")
    planned = np.array(summary.get("planned_path", []))
    if len(planned) > 1:
        handles += ax.plot(planned[1:, 0], planned[1:, 1], "o", ms=2.5, color="goldenrod",
                           label=f"waypoints chosen by {summary['planner']}")
    for ev in summary.get("collision_events", []):
        k = int(np.argmin(np.abs(t - ev["time"])))
        ax.plot(traj[k, 1], traj[k, 2], "x", color="red", ms=12, mew=2)
    if summary.get("collision_events"):
        handles += ax.plot([], [], "x", color="red", ms=9, mew=2, label="collision")
    start = summary.get("start", traj[0, 1:].tolist())
    handles += ax.plot(*start, "s", color="black", ms=7, label="start")
    if "goal" in summary:
        handles += ax.plot(*summary["goal"], "*", color="limegreen", mec="darkgreen", ms=16,
                           label="goal")
    handles += ax.plot(*traj[-1, 1:], "o", mfc="none", mec="black", ms=8,
                       label=f"end ({summary['outcome']})")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{summary['scenario']}: {summary['planner']}, seed {summary['seed']}, "
                 f"{summary['outcome']}, {summary['path_length']:.3f} m", fontsize=10)
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=7)
    return fig


def main(argv: list[str] | None = None) -> int:
    """Read the recording and write the PNG."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("png", type=Path)
    args = parser.parse_args(argv)
    try:
        out = check_output_path(args.png, "png")
        # the picture must never replace the recording it is drawn from (the same
        # path, a symlink to it, a hard link)
        if same_file(out, args.recording):
            raise OutputPathError(f"png {shown(args.png)}: is the recording "
                                  f"{shown(args.recording)}")
        summary = read_recording(args.recording)
    except (RecordingError, OutputPathError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        tmp = temporary_beside(out, ".tmp.png")
        try:
            draw(summary, tmp)
            move_into_place(tmp, out)  # with the usual permissions (the temporary's are 0600)
        finally:
            try:
                tmp.unlink()
            except OSError:
                pass
            remove_temporaries()
    except OSError as exc:  # a full disk: the earlier picture stays as it was
        print(f"error: png {shown(args.png)}: cannot write: {exc.strerror or exc}",
              file=sys.stderr)
        return 1
    return print_stdout(f"written {shown(out)}")


def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
