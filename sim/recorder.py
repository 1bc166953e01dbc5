"""Rerun recordings of episodes: one .rrd a run, streamed as it happens.

Entity paths (timelines ``sim_time`` and ``tick``):

- ``/world/arena``, ``/world/start``, ``/world/goal``, ``/world/goal/ring``: the scene
  (static); ``/world/labels``: "start" and "goal", below their markers; ``/key``: what
  the map's colours are (Markdown).
- ``/world/obstacles``: every obstacle, true radius, at each control tick;
  ``/world/obstacles/inflated``: the same circles inflated by the robot radius;
  ``/world/obstacles/labels``: their names, below each disc.
- ``/world/belief`` (and ``/rings``, ``/velocity``): what the planner believed beyond its
  prior map, as discs, as rings over the obstacles, and velocity arrows.
- ``/world/robot``: the robot's footprint (its radius) at every physics step;
  ``/world/robot/velocity`` and ``/world/robot/command`` arrows per tick;
  ``/world/trajectory``: the whole executed path, written at the end (thinned to at
  most :data:`TRAJECTORY_POINTS` points).
- ``/world/sensors/rays``: the twelve sectors' rays as arrows from the robot's centre
  (green: free to the range limit, red: hit within range); one origin a tick, which
  Rerun repeats for every arrow of the row.
- ``/world/planner/waypoint``, ``/world/planner/path`` (the waypoints chosen so far: each
  row holds the points new since the last row, from the last point sent, and the map
  view shows every row up to the cursor),
  ``/world/planner/candidates`` (the swarm's feasible candidates at each tick it
  planned; an empty row the first tick it does not),
  ``/world/oda/gap`` (the gap Algorithm 2 chose).
- ``/sensing/vs``: Vs as twelve series, sector i drawn at height i, raised by 0.8
  while occupied; ``/sensing/vg``: Vg the same way (gap mu at height mu, raised by 0.4
  while occupied).
- ``/plots/clearance`` (every physics step), ``/plots/distance_to_goal``,
  ``/plots/speed``, ``/plots/planning_time``, ``/plots/mode`` (1 PSO-MFB, 2 ODA,
  0 hold/goal).
- ``/events``: collisions and near misses (text log with ``time``, ``obstacle``,
  ``clearance``); ``/events/mode``: mode changes.
- ``/robot/state``: ``t``, ``x``, ``y`` in float64 at every physics step (the exact
  trajectory of the summary).
- ``/meta``: scenario, planner, seed, parameters (static); ``/meta/outcome``: the
  summary figures, written when the episode ends (or is cut short).

With ``decimate`` N > 1 the per-step entities (``/world/robot``, ``/robot/state``,
``/plots/clearance``) keep every N-th physics step and the last one, and the per-tick
signals (obstacles, arrows, Vs, Vg, distance, speed, beliefs) every N-th tick, as the
rays and candidates; decisions (mode, planning time, waypoint, gap, path) and events
stay whole. ``/meta`` names N (``decimate``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numba
import numpy as np
import pyarrow as pa

os.environ.setdefault("RERUN_ANALYTICS", "0")

import rerun as rr  # noqa: E402
import rerun.blueprint as rrb  # noqa: E402
from rerun.chunk import Chunk  # noqa: E402

from psomfb.navigator import Navigator, ObstacleMap  # noqa: E402
from psomfb.oda import gap_vector  # noqa: E402
from psomfb.sectors import ray_bearings  # noqa: E402
from sim.episode import Episode  # noqa: E402
from sim.outputs import (  # noqa: E402
    TEMPORARIES,
    RecordingWriteError,
    move_into_place,
    temporary_beside,
)
from sim.reading import DIGEST_ENTITY, FORMAT, recording_digest, rerun_verify  # noqa: E402
from sim.rerun_columns import (  # noqa: E402
    any_values,
    column,
    floats,
    named,
    offsets_of,
    rgba,
    row,
    strings,
    strips,
    vec2,
)

APP_ID = "psomfb_testbed"
MODE_CODE = {"pso": 1.0, "oda": 2.0, "hold": 0.0, "goal": 0.0}
PERCEPTION_NOTE = {
    "all": "the paper's idealisation: the planner is given every obstacle's true position",
    "static": "the planner is given the static obstacles; moving ones only through its rays",
    "none": "the planner is given nothing; every obstacle only through its rays",
}
#: The planned path's entity: each row holds only the points new since the row before.
PATH_ENTITY = "/world/planner/path"
#: The map shows every row of the planned path up to the time cursor (the whole path so
#: far), not only the latest row.
PATH_HISTORY = rrb.VisibleTimeRange("sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                    end=rrb.TimeRangeBoundary.cursor_relative())
#: At most this many points in the static ``/world/trajectory`` line (a longer episode's
#: line is thinned to every k-th physics step and the last; ``/robot/state`` stays whole).
TRAJECTORY_POINTS = 50_000
#: Seconds the end of a run waits for Rerun to write what it was sent; a writer that
#: stopped (a file-size limit) would otherwise hang the run for ever.
FLUSH_TIMEOUT = 60.0


#: The map's key (a Markdown document beside the event log).
KEY_ENTITY = "/key"
#: The clearance plot's fixed y range (m): closer calls are what it is for.
CLEARANCE_AXIS = 0.5
KEY = """\
- discs: obstacles, grey still, orange moving; pale: inflated by the robot's radius
- cyan dotted rings: what the planner believes it sensed (circle + margin, velocity arrow)
- blue: the robot and its path (arrow: velocity; yellow arrow: command)
- yellow: the waypoints chosen; purple dots: the swarm's candidates when it plans
- rays: red hit, pale green free; black arrow: the ODA gap; green ring: the goal
"""


def blueprint() -> rrb.Blueprint:
    """The layout the recording opens with: map, key and events; one plot per quantity.

    The map (y up) has its key and the event log below it, one plot per quantity beside
    it, and Rerun's side panels are folded away.

    Rerun's 2D views grow y downward; ``/world`` carries a static transform that mirrors
    y (:data:`Y_UP`), and the map view looks at it from the root, so the arena appears as
    in the paper's figures, start at the bottom left. The data keep their coordinates.
    The clearance has its own plot on a fixed 0 to 0.5 m axis (a few centimetres must
    show); the plots of one series, and Vs and Vg (whose series are told apart by their
    height, as their titles say), carry no legend. The blueprint, selection and time
    panels open collapsed (the time panel as its play bar): the views get the window.

    Returns:
        The blueprint.
    """
    quiet = rrb.PlotLegend(visible=False)
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/", contents="/world/**", name="map (x right, y up)",
                                  overrides={PATH_ENTITY: PATH_HISTORY}),
                rrb.Horizontal(
                    rrb.TextDocumentView(origin=KEY_ENTITY, name="key"),
                    rrb.TextLogView(origin="/events", name="events", columns=rrb.TextLogColumns(
                        text_log_columns=["LogLevel", "Body"])),
                    column_shares=[1, 1]),
                row_shares=[4, 1.5]),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots", name="clearance (m)",
                                   contents=["/plots/clearance"], plot_legend=quiet,
                                   axis_y=rrb.ScalarAxis(range=(0.0, CLEARANCE_AXIS))),
                rrb.TimeSeriesView(origin="/plots", name="distance to goal (m)",
                                   contents=["/plots/distance_to_goal"], plot_legend=quiet),
                rrb.TimeSeriesView(origin="/plots", name="speed (m/s)",
                                   contents=["/plots/speed"], plot_legend=quiet),
                rrb.TimeSeriesView(origin="/plots", name="mode (1 PSO-MFB, 2 ODA, 0 hold/goal)",
                                   contents=["/plots/mode"], plot_legend=quiet,
                                   axis_y=rrb.ScalarAxis(range=(-0.2, 2.2))),
                rrb.TimeSeriesView(origin="/sensing", name="Vs (sector i at i, +0.8 occupied)",
                                   contents=["/sensing/vs"], plot_legend=quiet),
                rrb.TimeSeriesView(origin="/sensing", name="Vg (gap i at i, +0.4 occupied)",
                                   contents=["/sensing/vg"], plot_legend=quiet),
                row_shares=[2, 1.5, 1.5, 1.5, 2, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=False,
    )



#: Belief circles' fill colours (under the obstacles): still, moving. Their outlines are
#: cyan dotted rings over everything but the markers, so a belief matching the truth shows.
#: Every colour on the map is opaque: Rerun's viewer draws translucent points dark.
_BELIEF_COLORS = np.array([[205, 222, 255, 255], [228, 210, 255, 255]], dtype=np.uint8)
#: Points on the goal's ring (a closed line strip).
RING_SEGMENTS = 48
_RING = np.stack([np.cos(np.linspace(0.0, 2.0 * np.pi, RING_SEGMENTS + 1)),
                  np.sin(np.linspace(0.0, 2.0 * np.pi, RING_SEGMENTS + 1))], axis=1)
#: Dots on each belief's ring. Dots, not a line strip: Rerun's ``rrd verify`` (run on
#: every recording at close) takes about 0.15 s longer on the paper scene's strips, and
#: the dotted ring tells a belief from the solid truth at a glance.
RING_DOTS = 24
_DOTS = np.stack([np.cos(np.arange(RING_DOTS) * 2.0 * np.pi / RING_DOTS),
                  np.sin(np.arange(RING_DOTS) * 2.0 * np.pi / RING_DOTS)], axis=1)
#: Where a label is drawn: this far below the bottom of what it names (m). Rerun draws a
#: point's label over the point, so the labels are points of their own.
LABEL_GAP = 0.12
#: The goal ring's clearance (m) around a robot standing on the goal (the ring is
#: drawn at the robot's radius plus this, or at the goal tolerance if larger).
GOAL_RING = 0.15
#: The static transform of ``/world``: y mirrored, so the map view shows y up.
Y_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])
#: Draw order of the map's layers (higher on top): rays under everything.
LAYERS = {"rays": 5.0, "inflated": 10.0, "belief": 15.0, "obstacles": 20.0, "paths": 25.0,
          "robot": 30.0, "belief_rings": 35.0, "markers": 40.0, "goal": 45.0, "labels": 50.0}
#: Rays' colours, packed as Rerun stores them: hit within range, free to the range limit.
_RAY_HIT, _RAY_FREE = rgba(np.array([[240, 110, 110, 255], [205, 235, 212, 255]],
                                    dtype=np.uint8)).to_numpy()


def static_chunk(entity: str, archetype: Any) -> Chunk:
    """What ``rec.log(entity, archetype, static=True)`` sends, as a chunk to send later.

    Args:
        entity: the entity path.
        archetype: the archetype (or anything with ``as_component_batches``).

    Returns:
        A static chunk of one row.
    """
    return Chunk.from_columns(entity, [], [b.partition([len(b.as_arrow_array())])
                                           for b in archetype.as_component_batches()])


@numba.njit(cache=True)
def ray_arrows(ranges: np.ndarray, dirs: np.ndarray, limit: float, hit_color: np.uint32,
               free_color: np.uint32) -> tuple[np.ndarray, np.ndarray]:
    """Each ray as a vector from the robot's centre to its hit (or the range limit).

    The float64 products rounded to float32, as the recording stores them.

    Args:
        ranges: (T, R) readings of T ticks (-1: no hit).
        dirs: (R, 2) the rays' unit directions.
        limit: a reading under this is a hit (r_MR + SR).
        hit_color, free_color: the packed colours of a hit and of a free ray.

    Returns:
        ``(vectors (T * R, 2) float32, packed colours (T * R,) uint32)``.
    """
    t, r = ranges.shape
    vectors = np.empty((t * r, 2), dtype=np.float32)
    colors = np.empty(t * r, dtype=np.uint32)
    for i in range(t):
        for j in range(r):
            k = i * r + j
            reading = ranges[i, j]
            hit = 0.0 <= reading < limit
            length = reading if hit else limit
            vectors[k, 0] = length * dirs[j, 0]
            vectors[k, 1] = length * dirs[j, 1]
            colors[k] = hit_color if hit else free_color
    return vectors, colors


def _event(t: float, text: str, level: str, **fields: str | int | float) -> Chunk:
    """One ``/events`` row at ``sim_time`` t: its text line and its named values."""
    return Chunk.from_columns("/events", [rr.TimeColumn("sim_time", duration=[t])], [
        row("TextLog:text", strings([text])), row("TextLog:level", strings([level])),
        *any_values(**fields)])


def _static(entity: str, components: dict[str, pa.Array]) -> Chunk:
    """A static chunk of one row from ``{"Archetype:field": values}``."""
    return Chunk.from_columns(entity, [], [row(c, v) for c, v in components.items()])


def _colors(colors: list[list[int]]) -> pa.Array:
    """RGB or RGBA colours (RGB opaque) as packed colour components."""
    c = np.array([list(x) + [255] * (4 - len(x)) for x in colors], dtype=np.uint8)
    return rgba(c)


def _order(layer: str) -> pa.Array:
    """The draw order of a layer of :data:`LAYERS`."""
    return floats([LAYERS[layer]], np.float32)


def _labels(at: np.ndarray, texts: list[str], colors: list[list[int]]) -> dict[str, pa.Array]:
    """Text on the map: points of no size at ``at`` whose labels are ``texts``."""
    return {"Points2D:positions": vec2(at), "Points2D:radii": floats(np.zeros(len(at)),
                                                                       np.float32),
            "Points2D:colors": _colors(colors), "Points2D:labels": strings(texts),
            "Points2D:draw_order": _order("labels")}


def _marker(at: np.ndarray, radius: float, color: list[int]) -> dict[str, pa.Array]:
    """A point: the start or the goal (labelled by ``/world/labels``)."""
    return {"Points2D:positions": vec2(np.reshape(at, (1, 2))),
            "Points2D:radii": floats([radius], np.float32), "Points2D:colors": _colors([color]),
            "Points2D:draw_order": _order("markers")}


def _style_chunks() -> list[Chunk]:
    """The static logs that are the same in every recording: styles and series names."""
    return [
        static_chunk("/world", Y_UP),
        static_chunk("/world/robot/velocity", rr.Arrows2D.from_fields(
            colors=[[90, 150, 255]], draw_order=LAYERS["robot"])),
        static_chunk("/world/robot/command", rr.Arrows2D.from_fields(
            colors=[[250, 200, 0]], draw_order=LAYERS["robot"])),
        static_chunk("/world/sensors/rays", rr.Arrows2D.from_fields(
            radii=0.003, draw_order=LAYERS["rays"])),
        static_chunk("/world/belief", rr.Points2D.from_fields(draw_order=LAYERS["belief"])),
        static_chunk("/world/belief/rings", rr.Points2D.from_fields(
            # a negative radius is in screen points: the same dots at any zoom
            colors=[[0, 190, 220]], radii=-2.2, draw_order=LAYERS["belief_rings"])),
        static_chunk("/world/belief/velocity", rr.Arrows2D.from_fields(
            colors=[[0, 150, 180]], draw_order=LAYERS["belief_rings"])),
        static_chunk("/world/robot/estimate", rr.Points2D.from_fields(
            radii=0.035, colors=[[90, 90, 90]], draw_order=LAYERS["markers"])),
        static_chunk("/world/oda/gap", rr.Arrows2D.from_fields(
            colors=[[30, 30, 30]], draw_order=LAYERS["robot"])),
        static_chunk("/world/planner/path", rr.LineStrips2D.from_fields(
            colors=[[250, 200, 0]], radii=0.015, draw_order=LAYERS["paths"])),
        static_chunk("/world/planner/candidates", rr.Points2D.from_fields(
            radii=0.02, colors=[[190, 150, 255]], draw_order=LAYERS["paths"])),
        static_chunk("/world/planner/waypoint", rr.Points2D.from_fields(
            radii=[0.06], colors=[[250, 200, 0]], draw_order=LAYERS["markers"])),
        static_chunk("/sensing/vs", rr.SeriesLines(
            names=[f"Vs sector {i}" for i in range(1, 13)])),
        static_chunk("/sensing/vg", rr.SeriesLines(
            names=[f"Vg gap {i}" for i in range(1, 13)])),
    ]


#: Made once: Rerun sends a chunk to any number of recordings.
STYLE_CHUNKS = _style_chunks()


class _Rows:
    """Per-tick items of one entity that has no row every tick, sent at each flush."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.ticks: list[int] = []
        self.items: list[Any] = []

    def add(self, t: float, tick: int, item: Any) -> None:
        self.times.append(t)
        self.ticks.append(tick)
        self.items.append(item)

    def take(self) -> tuple[list[Any], list[Any]] | None:
        """The buffered rows as ``(index columns, items)``, and empty the buffer."""
        # A signal can stop the run inside add(): only ticks complete in every list go.
        n = min(len(self.times), len(self.ticks), len(self.items))
        taken = None
        if n:
            taken = ([rr.TimeColumn("sim_time", duration=np.array(self.times[:n])),
                      rr.TimeColumn("tick", sequence=np.array(self.ticks[:n]))],
                     self.items[:n])
        self.times, self.ticks, self.items = [], [], []
        return taken


class _Ticks:
    """The values every control tick has, in preallocated rows (one write each a tick).

    A tick counts once :meth:`commit` has run: a signal inside a tick's writes leaves it
    out. Rays are kept as raw readings, on decimated ticks only, and turned into arrows
    at the flush; the belief maps as they are (a map is never changed once made), turned
    into circles at the flush.
    """

    def __init__(self, capacity: int, obstacles: int, readings: int, rays: int) -> None:
        """Empty rows: ``capacity`` ticks, the rays of ``rays`` ticks of ``readings`` each."""
        self.n = 0
        self.rays_n = 0
        self.times = np.empty(capacity)
        self.ticks = np.empty(capacity, dtype=np.int64)
        self.position = np.empty((capacity, 2))
        self.estimate = np.empty((capacity, 2))
        self.velocity = np.empty((capacity, 2))
        self.command = np.empty((capacity, 2))
        self.obstacles = np.empty((capacity, obstacles, 2))
        self.vs = np.empty((capacity, 12), dtype=bool)
        self.decided = np.zeros(capacity, dtype=bool)
        self.mode = np.zeros(capacity)
        self.planning_time = np.zeros(capacity)
        self.target = np.full((capacity, 2), np.nan)
        self.gap = np.full((capacity, 2), np.nan)
        self.ray_times = np.empty(rays)
        self.ray_ticks = np.empty(rays, dtype=np.int64)
        self.ray_origins = np.empty((rays, 2))
        self.ray_ranges = np.empty((rays, readings))
        self.beliefs: list[ObstacleMap] = []

    def commit(self, with_rays: bool) -> None:
        if with_rays:
            self.rays_n += 1
        self.n += 1

    def clear(self) -> None:
        """Empty the rows (the target and gap rows to NaN: a tick without one writes none)."""
        self.target[:self.n] = np.nan
        self.gap[:self.n] = np.nan
        self.n = 0
        self.beliefs = []


class RerunRecorder:
    """Streams an episode to an .rrd file.

    Control-tick data is batched and sent every ``flush_ticks`` ticks (the physics
    steps, read from the task's samples, and the rays), the small per-tick signals every
    ``signal_flushes`` sends, every entity's rows as one chunk and all of them in one
    ``rr.send_chunks`` call (columns made by :mod:`sim.rerun_columns`, not per ray or
    per tick); events go out at once. Nothing is held per tick beyond the sends'
    buffers: memory does not grow with the episode (but for Rerun's footer manifest,
    a few KiB a chunk).
    Whatever was sent is in a valid file at every moment, and :meth:`close` sends the
    rest, also after a fault.
    """

    def __init__(self, path: str | Path, episode: Episode, flush_ticks: int = 500,
                 decimate: int = 1, signal_flushes: int = 4) -> None:
        """Open the recording and log the scene and metadata.

        Args:
            path: the .rrd file to write.
            episode: the episode about to run.
            flush_ticks: control ticks between sends (500 ticks, 25 s of an episode at
                the default control period: Rerun encodes and writes each send on its
                own thread, and on two cores more, smaller sends slow the loop).
            signal_flushes: the per-tick signals (some 20 small entities: arrows, Vs,
                Vg, plots, beliefs, obstacles) are sent every this many sends only, the
                bulky entities (per-step, rays, candidates) at every send. Rerun's file
                footer holds a manifest entry of a few KiB for every chunk written, in
                memory until the file is closed (and serialised then): fewer, larger
                chunks of the small entities keep it small, their buffers stay small.
            decimate: record the rays, the swarm's candidates and the per-tick signals
                every this many ticks, and the per-step entities every this many physics
                steps (and the last), only (the decisions and the events are always
                whole): long episodes stay small.
        """
        self.decimate = max(1, int(decimate))
        self.path = Path(path)
        # Written beside the target under a temporary name, moved into place on close:
        # a reader never sees half a file, and a killed run leaves the earlier one.
        self.partial = temporary_beside(self.path)
        self.episode = episode
        self.flush_ticks = flush_ticks
        self.signal_ticks = flush_ticks * max(1, int(signal_flushes))
        self._since_flush = 0  # ticks since the last send
        s = episode.scenario
        self.rec = rr.RecordingStream(APP_ID, recording_id=f"{s.name}-{episode.planner}-"
                                                           f"{episode.seed}")
        self.rec.save(str(self.partial), default_blueprint=blueprint())
        self._events_done = 0
        self._near_done = 0
        self._last_mode: str | None = None
        self._steps_sent = 0
        self._modes, self._paths, self._candidates = _Rows(), _Rows(), _Rows()
        self._planned: list[np.ndarray] = []  # the navigator's planned path (it only grows)
        self._path_noted = self._path_sent = 0  # its points in rows, and sent, so far
        b = ray_bearings(s.rays_per_sector).ravel()
        self._ray_dirs = np.stack([np.cos(b), np.sin(b)], axis=1)
        self._sector_rows = np.arange(1.0, 13.0)
        self._label_drop = s.motion.radii + LABEL_GAP  # obstacle centre to its label
        self._candidates_shown = False
        self._obstacles = len(s.obstacles)
        self._ticks = _Ticks(self.signal_ticks, self._obstacles, 12 * s.rays_per_sector,
                             rays=flush_ticks)
        self._log_scene()

    # ------------------------------------------------------------------ scene

    def _log_scene(self) -> None:
        ep, s = self.episode, self.episode.scenario
        lo, hi = s.bounds[:2], s.bounds[2:]
        box = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]],
                        [lo[0], lo[1]]])
        goal_ring = max(s.goal_tolerance, s.robot_radius + GOAL_RING)
        chunks = [
            _static("/world/arena", {"LineStrips2D:strips": strips([box]),
                                     "LineStrips2D:colors": _colors([[150, 150, 150]]),
                                     "LineStrips2D:draw_order": _order("paths")}),
            _static("/world/start", _marker(s.start, 0.08, [90, 150, 255])),
            _static("/world/goal", _marker(s.goal, max(s.goal_tolerance, 0.08),
                                           [60, 220, 90])),
            _static("/world/goal/ring", {
                "LineStrips2D:strips": strips([s.goal + goal_ring * _RING]),
                "LineStrips2D:colors": _colors([[30, 170, 60]]),
                "LineStrips2D:radii": floats([0.025], np.float32),
                "LineStrips2D:draw_order": _order("goal")}),
            _static("/world/labels", _labels(
                np.array([s.start - [0.0, 0.08 + LABEL_GAP],
                          s.goal - [0.0, goal_ring + LABEL_GAP]]),
                ["start", "goal"], [[40, 90, 200], [20, 130, 45]])),
            _static(KEY_ENTITY, {"TextDocument:text": strings([KEY]),
                                 "TextDocument:media_type": strings(["text/markdown"])}),
            _static("/world/robot", {"Points2D:radii": floats([s.robot_radius], np.float32),
                                     "Points2D:colors": _colors([[90, 150, 255]]),
                                     "Points2D:draw_order": _order("robot")}),
        ]
        m = len(s.obstacles)
        if m:
            labels = [f"obs{i} ({o.motion})" for i, o in enumerate(s.obstacles)]
            colors = [[240, 140, 60] if mv else [150, 165, 190] for mv in s.motion.moving]
            chunks.append(_static("/world/obstacles", {
                "Points2D:radii": floats(s.motion.radii, np.float32),
                "Points2D:colors": _colors(colors),
                "Points2D:draw_order": _order("obstacles")}))
            text = [[190, 90, 20] if mv else [80, 90, 110] for mv in s.motion.moving]
            chunks.append(_static("/world/obstacles/labels", {
                "Points2D:radii": floats(np.zeros(m), np.float32),
                "Points2D:colors": _colors(text), "Points2D:labels": strings(labels),
                "Points2D:draw_order": _order("labels")}))
            chunks.append(_static("/world/obstacles/inflated", {
                "Points2D:radii": floats(s.motion.radii + s.robot_radius, np.float32),
                "Points2D:colors": _colors([[252, 236, 205]] * m),
                "Points2D:draw_order": _order("inflated")}))
        params = dict(s.planner.__dict__)
        chunks.append(Chunk.from_columns("/meta", [], any_values(
            format=FORMAT, checksum="sha256", scenario=s.name, description=s.description,
            planner=ep.planner,
            seed=ep.seed,
            sensing=ep.task.sensing, perception=s.perception,
            perception_note=PERCEPTION_NOTE[s.perception], robot_radius=s.robot_radius,
            sensing_range=s.sensing_range, max_speed=s.max_speed, timestep=s.timestep,
            control_period=s.control_period, time_limit=s.time_limit, decimate=self.decimate,
            parameters=json.dumps(params),
            # a file name's bytes that are not UTF-8 as \x escapes (Arrow strings are UTF-8)
            source=os.fsencode(s.source).decode("utf-8", "backslashreplace"),
            obstacle_radii=s.motion.radii.tolist(),
            obstacle_motion=[o.motion for o in s.obstacles],
        )))
        rr.send_chunks(STYLE_CHUNKS + chunks, recording=self.rec)

    # ------------------------------------------------------------------ ticks

    def tick(self, episode: Episode, observation: dict[str, Any], navigator: Navigator,
             command: np.ndarray, step_start: int) -> None:
        """Buffer one control tick: the decision made and what the sensors saw.

        Args:
            episode: the running episode.
            observation: the observation at the end of the tick.
            navigator: the navigator (its last decision).
            command: the velocity command applied during the tick.
            step_start: index of the tick's first physics step in the task log.
        """
        t = float(observation["time"])
        k = episode.ticks
        rows, i = self._ticks, self._ticks.n
        rows.times[i] = t
        rows.ticks[i] = k
        p = rows.position[i]
        p[:] = episode.physics.robot_position()  # the truth: the rays start here
        rows.estimate[i] = observation["position"]  # where the robot believes it is
        rows.velocity[i] = observation["velocity"]
        rows.command[i] = command
        if self._obstacles:
            rows.obstacles[i] = episode.physics.obstacle_positions()
        rows.vs[i] = observation["sector_occupied"]
        with_rays = k % self.decimate == 0
        if with_rays:
            j = rows.rays_n
            rows.ray_times[j] = t
            rows.ray_ticks[j] = k
            rows.ray_origins[j] = p
            rows.ray_ranges[j] = observation["ray_ranges"].ravel()
        self._decision(navigator, p, t, k, i, with_rays)
        sensed = getattr(navigator.world, "sensed", None)
        if sensed is not None:  # what the planner believed beyond its prior map
            rows.beliefs.append(sensed)
        rows.commit(with_rays)
        log = episode.task.log
        if (len(log.contact_onsets) != self._events_done
                or len(log.near_misses) != self._near_done):
            self._log_events(episode)
        self._since_flush += 1
        if self._since_flush >= self.flush_ticks or rows.n >= self.signal_ticks:
            self.flush(signals=rows.n >= self.signal_ticks)

    def _belief_chunks(self, index: list[Any], maps: list[ObstacleMap]) -> list[Chunk]:
        """What the planner believed beyond its prior map: circles with their margins."""
        offsets = offsets_of([len(m.radii) for m in maps])
        centers = vec2(np.concatenate([m.centers for m in maps]))
        moving = np.concatenate([m.moving for m in maps]).astype(np.intp)
        radii = np.concatenate([m.radii for m in maps]) + np.concatenate(
            [m.margins for m in maps])
        velocities = np.concatenate([m.velocities for m in maps])
        # a ring of dots per belief: (beliefs, dots, 2), a row's dots one after another
        ring = (np.concatenate([m.centers for m in maps])[:, None, :]
                + radii[:, None, None] * _DOTS[None, :, :])
        return [
            Chunk.from_columns("/world/belief/rings", index, [
                column("Points2D:positions", vec2(ring.reshape(-1, 2)), offsets * RING_DOTS)]),
            Chunk.from_columns("/world/belief", index, [
                column("Points2D:positions", centers, offsets),
                column("Points2D:radii", floats(radii, np.float32), offsets),
                column("Points2D:colors", rgba(_BELIEF_COLORS[moving]), offsets)]),
            Chunk.from_columns("/world/belief/velocity", index, [
                column("Arrows2D:origins", centers, offsets),
                column("Arrows2D:vectors", vec2(velocities), offsets)])]

    def _decision(self, nav: Navigator, p: np.ndarray, t: float, k: int, i: int,
                  with_rays: bool) -> None:
        rows = self._ticks
        d = nav.last
        rows.decided[i] = d is not None
        if d is None:
            return
        if d.mode != self._last_mode:
            self._modes.add(t, k, f"t = {t:.2f} s: mode {d.mode}")
            self._last_mode = d.mode
        rows.mode[i] = MODE_CODE.get(d.mode, 0.0)
        rows.planning_time[i] = d.planning_time
        planned = False
        if d.target is not None:
            rows.target[i] = d.target
        if d.choice is not None:
            # The planned path only grows during an episode: a tick's path is the first
            # so many points of it, cut out at the flush.
            self._planned = nav.planned_path
            if len(nav.planned_path) > self._path_noted:  # a row only when it grew
                self._path_noted = len(nav.planned_path)
                self._paths.add(t, k, self._path_noted)
            planned = len(d.choice.candidates) > 0
            if planned and with_rays:
                self._candidates.add(t, k, d.choice.candidates)
        if self._candidates_shown and not planned:
            # the swarm did not plan this tick: an empty row takes its dots off the map
            self._candidates.add(t, k, np.zeros((0, 2)))
        # dots are on the map only once a row of them was recorded (every decimate-th tick)
        self._candidates_shown = planned and (with_rays or self._candidates_shown)
        if d.avoidance is not None and d.avoidance.target is not None:
            rows.gap[i] = d.avoidance.target - p

    def _steps_kept(self, start: int, end: int, last: bool) -> np.ndarray:
        """Which of physics steps ``start .. end - 1`` are sent (as rows from ``start``).

        Multiples of ``decimate``, and step ``end - 1`` when ``last``.
        """
        n = self.decimate
        keep = np.arange(start + (-start) % n, end, n)
        if last and end > start and (end - 1) % n:
            keep = np.append(keep, end - 1)
        return keep - start

    def flush(self, last: bool = False, signals: bool = True) -> None:
        """Send the buffered ticks and physics steps (one ``send_chunks`` call).

        Args:
            last: the episode's last flush (the last physics step is sent whatever the
                decimation).
            signals: send the per-tick signals too (else they stay buffered until a
                later send: see ``signal_flushes``).
        """
        self._since_flush = 0
        log = self.episode.task.log
        chunks = []
        start = self._steps_sent
        end = len(log.track)
        if end > start:
            rows = log.track.read(start, end)
            if self.decimate > 1:
                rows = rows[self._steps_kept(start, end, last)]
            times = np.array(rows[:, 0])
            pos = np.array(rows[:, 1:3])
            index = [rr.TimeColumn("sim_time", duration=times)]
            chunks.append(Chunk.from_columns("/world/robot", index, [
                column("Points2D:positions", vec2(pos))]))
            chunks.append(Chunk.from_columns("/robot/state", index, [
                named("t", pa.array(times)), named("x", pa.array(pos[:, 0])),
                named("y", pa.array(pos[:, 1]))]))
            clear = np.array(rows[:, 3])
            if len(clear) and np.isfinite(clear).all():
                chunks.append(Chunk.from_columns("/plots/clearance", index, [
                    column("Scalars:scalars", floats(clear))]))
            self._steps_sent = end
        chunks += self._ray_chunks()
        if signals:
            chunks += self._tick_chunks()
        taken = self._modes.take()
        if taken is not None:
            index, texts = taken
            chunks.append(Chunk.from_columns("/events/mode", index, [
                column("TextLog:text", strings(texts)),
                column("TextLog:level", strings(["DEBUG"] * len(texts)))]))
        taken = self._paths.take()
        if taken is not None:
            index, lengths = taken
            # each row: the points new since the row before, from the last one sent (the
            # strips join up); the map view shows every row up to its cursor
            lo = max(self._path_sent - 1, 0)
            points = np.array(self._planned[lo:max(lengths)])
            parts = []
            for n in lengths:
                parts.append(points[max(self._path_sent - 1, 0) - lo:n - lo])
                self._path_sent = n
            chunks.append(Chunk.from_columns(PATH_ENTITY, index, [
                column("LineStrips2D:strips", strips(parts))]))
        taken = self._candidates.take()
        if taken is not None:
            index, points = taken
            chunks.append(Chunk.from_columns("/world/planner/candidates", index, [
                column("Points2D:positions", vec2(np.concatenate(points)),
                       offsets_of([len(c) for c in points]))]))
        if chunks:
            rr.send_chunks(chunks, recording=self.rec)

    def _ray_chunks(self) -> list[Chunk]:
        """The buffered rays of :class:`_Ticks` as a chunk of arrows; empties them."""
        rows, m = self._ticks, self._ticks.rays_n
        if not m:
            return []
        vectors, colors = ray_arrows(rows.ray_ranges[:m], self._ray_dirs,
                                     self.episode.task.detect_limit, _RAY_HIT, _RAY_FREE)
        each = offsets_of(np.full(m, rows.ray_ranges.shape[1]))
        rows.rays_n = 0
        # One origin a tick: Rerun clamps a shorter batch to the vectors', so every ray
        # of the tick starts at the robot's centre.
        return [Chunk.from_columns("/world/sensors/rays", [
            rr.TimeColumn("sim_time", duration=rows.ray_times[:m].copy()),
            rr.TimeColumn("tick", sequence=rows.ray_ticks[:m].copy())], [
            column("Arrows2D:origins", vec2(rows.ray_origins[:m])),
            column("Arrows2D:vectors", vec2(vectors), each),
            column("Arrows2D:colors", pa.array(colors), each)])]

    def _tick_chunks(self) -> list[Chunk]:
        """The rows of :class:`_Ticks` (the per-tick signals) as chunks; empties them."""
        rows, n = self._ticks, self._ticks.n
        if n == 0:
            return []
        index = [rr.TimeColumn("sim_time", duration=rows.times[:n].copy()),
                 rr.TimeColumn("tick", sequence=rows.ticks[:n].copy())]
        p = rows.position[:n]
        chunks = []

        def put(entity: str, columns: list[Any], keep: np.ndarray | None = None) -> None:
            idx = index if keep is None else [
                rr.TimeColumn("sim_time", duration=rows.times[:n][keep]),
                rr.TimeColumn("tick", sequence=rows.ticks[:n][keep])]
            chunks.append(Chunk.from_columns(entity, idx, columns))

        # the per-tick signals: every tick, or every decimate-th
        sig = None if self.decimate == 1 else rows.ticks[:n] % self.decimate == 0
        k = n if sig is None else int(sig.sum())
        ps = p if sig is None else p[sig]
        v = rows.velocity[:n] if sig is None else rows.velocity[:n][sig]
        origins = vec2(ps)
        if self._obstacles and k:
            centers = vec2((rows.obstacles[:n] if sig is None else rows.obstacles[:n][sig])
                           .reshape(-1, 2))
            every = offsets_of(np.full(k, self._obstacles))
            put("/world/obstacles", [column("Points2D:positions", centers, every)], sig)
            put("/world/obstacles/inflated", [column("Points2D:positions", centers, every)],
                sig)
            below = (rows.obstacles[:n] if sig is None else rows.obstacles[:n][sig]).copy()
            below[:, :, 1] -= self._label_drop
            put("/world/obstacles/labels", [column("Points2D:positions",
                                                   vec2(below.reshape(-1, 2)), every)], sig)
        if k and self.episode.scenario.realism.pose_noise > 0.0:
            estimate = rows.estimate[:n] if sig is None else rows.estimate[:n][sig]
            put("/world/robot/estimate", [column("Points2D:positions", vec2(estimate))], sig)
        if k:
            command = rows.command[:n] if sig is None else rows.command[:n][sig]
            put("/world/robot/velocity", [column("Arrows2D:origins", origins),
                                          column("Arrows2D:vectors", vec2(v))], sig)
            put("/world/robot/command", [column("Arrows2D:origins", origins),
                                         column("Arrows2D:vectors", vec2(command))], sig)
            vs = rows.vs[:n] if sig is None else rows.vs[:n][sig]
            twelve = offsets_of(np.full(k, 12))
            put("/sensing/vs", [column("Scalars:scalars",
                                       floats(self._sector_rows + 0.8 * vs), twelve)], sig)
            put("/sensing/vg", [column("Scalars:scalars", floats(
                self._sector_rows + 0.4 * gap_vector(vs)), twelve)], sig)
            goal = self.episode.scenario.goal
            put("/plots/distance_to_goal", [column("Scalars:scalars", floats(
                np.hypot(goal[0] - ps[:, 0], goal[1] - ps[:, 1])))], sig)
            put("/plots/speed", [column("Scalars:scalars",
                                        floats(np.hypot(v[:, 0], v[:, 1])))], sig)
        decided = rows.decided[:n]
        if decided.any():
            put("/plots/mode", [column("Scalars:scalars", floats(rows.mode[:n][decided]))],
                decided)
            put("/plots/planning_time", [column("Scalars:scalars", floats(
                rows.planning_time[:n][decided]))], decided)
        keep = ~np.isnan(rows.target[:n, 0])
        if keep.any():
            put("/world/planner/waypoint", [column("Points2D:positions",
                                                   vec2(rows.target[:n][keep]))], keep)
        keep = ~np.isnan(rows.gap[:n, 0])
        if keep.any():
            put("/world/oda/gap", [column("Arrows2D:origins", vec2(p[keep])),
                                   column("Arrows2D:vectors", vec2(rows.gap[:n][keep]))], keep)
        if rows.beliefs:  # one map a tick (a signal may have cut the last tick short)
            maps = rows.beliefs[:n]
            if sig is None:
                chunks += self._belief_chunks(index, maps)
            elif k and len(maps) == n:
                chunks += self._belief_chunks(
                    [rr.TimeColumn("sim_time", duration=rows.times[:n][sig]),
                     rr.TimeColumn("tick", sequence=rows.ticks[:n][sig])],
                    [b for b, s in zip(maps, sig, strict=True) if s])
        rows.clear()
        return chunks

    def _log_events(self, episode: Episode) -> None:
        """Send the collisions and near misses logged since the last call, if any."""
        rec, log = self.rec, episode.task.log
        chunks = [_event(t, f"collision with obs{i} at t = {t:.3f} s", "ERROR",
                         kind="collision", time=t, obstacle=i, clearance=0.0)
                  for t, i in log.contact_onsets[self._events_done:]]
        self._events_done = len(log.contact_onsets)
        chunks += [_event(t, f"near miss: {c * 1000:.1f} mm from obs{i} at t = {t:.3f} s",
                          "WARN", kind="near_miss", time=t, obstacle=i, clearance=c)
                   for t, i, c in log.near_misses[self._near_done:]]
        self._near_done = len(log.near_misses)
        if chunks:
            rr.send_chunks(chunks, recording=rec)  # at once: a viewer sees them as they happen

    # ------------------------------------------------------------------ end

    def close(self, summary: dict[str, Any] | None, fault: str = "") -> None:
        """Write the outcome (or what is known of it) and flush the file.

        Args:
            summary: the run summary, or None if the episode did not finish.
            fault: what cut the episode short, if anything.
        """
        rec = self.rec
        self._log_events(self.episode)
        self.flush(last=True)
        chunks = []
        track = self.episode.task.log.track
        n = min(self._steps_sent, len(track))  # the steps of /robot/state
        stride = max(1, -(-n // TRAJECTORY_POINTS))
        blocks = [b[:, 1:3] for b in self.episode.trajectory_blocks(stride)] if n else []
        path = np.concatenate(blocks) if blocks else np.zeros((0, 2))
        if len(path) > 1:
            chunks.append(_static("/world/trajectory", {
                "LineStrips2D:strips": strips([path]),
                "LineStrips2D:colors": _colors([[90, 150, 255]]),
                "LineStrips2D:radii": floats([0.01], np.float32),
                "LineStrips2D:draw_order": _order("paths")}))
        if summary is None:
            summary = self.episode.summary(trajectory=False)
            summary["outcome"] = "incomplete"
            summary["reason"] = fault or "the episode did not finish"
        figures = {k: v for k, v in summary.items() if k != "trajectory"}
        chunks.append(Chunk.from_columns("/meta/outcome", [], any_values(
            summary=json.dumps(figures), outcome=summary["outcome"])))
        text = "\n".join(f"- **{k}**: {v}" for k, v in figures.items()
                         if k not in ("planned_path", "collision_events", "near_misses"))
        chunks.append(_static("/meta/report", {
            "TextDocument:text": strings([f"# {summary['scenario']}\n\n{text}"]),
            "TextDocument:media_type": strings([str(rr.MediaType.MARKDOWN)])}))
        rr.send_chunks(chunks, recording=rec)
        try:
            rec.flush(timeout_sec=FLUSH_TIMEOUT)
            # the last entity: the SHA-256 of every chunk on disk before it, read back from
            # the file (sim.reading checks it: Rerun keeps no checksum of a chunk's data)
            digest = recording_digest(self.partial)
            rr.send_chunks([Chunk.from_columns(DIGEST_ENTITY, [], any_values(
                sha256=digest))], recording=rec)
            rec.flush(timeout_sec=FLUSH_TIMEOUT)
        except (RuntimeError, ValueError, OSError) as exc:  # the write (or read-back) failed
            raise RecordingWriteError(f"the recording could not be written ({exc})") from None
        rec.disconnect()
        # Rerun's file writer drops its write errors (a disk that fills up mid-run leaves a
        # file cut short, without its footer): the file is checked whole before it replaces
        # the earlier one
        failed = rerun_verify(self.partial)
        if failed is not None:
            raise RecordingWriteError(f"the recording could not be written ({failed})")
        move_into_place(self.partial, self.path)

    def discard(self) -> None:
        """Drop the partial file (the earlier file at the path stays as it was)."""
        try:
            self.rec.disconnect()
        except RuntimeError:
            pass  # the writer had already failed
        finally:
            try:
                self.partial.unlink()
            except OSError:  # gone, or its folder replaced by a file
                pass
            TEMPORARIES.discard(self.partial)
