"""Rerun recordings: what is recorded reads back equal to the run's summary."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import rerun as rr

from sim import rerun_columns as rc
from sim.episode import run_loop, start_episode
from sim.reading import DIGEST_ENTITY, RecordingError, read_recording
from sim.recorder import RerunRecorder, _Rows
from tests.conftest import ROOT
from tests.helpers import write_scenario
from world.scenario import load_scenario

RERUN = os.path.join(os.path.dirname(sys.executable), "rerun")


def record(scenario, path, seed=0):
    episode = start_episode(scenario, seed)
    recorder = RerunRecorder(path, episode)
    run_loop(episode, recorder)
    summary = episode.summary()
    recorder.close(summary)
    return summary


def test_recording_reads_back_equal_to_the_summary(tmp_path, dynamic_scenario):
    path = tmp_path / "run.rrd"
    summary = record(dynamic_scenario, path, seed=2)
    back = read_recording(path)
    assert back["trajectory"] == summary["trajectory"]  # exact, float64
    for key in ("scenario", "planner", "seed", "outcome", "collisions", "path_length",
                "sim_time", "min_clearance", "planned_path", "first_collision_time"):
        assert back[key] == summary[key], key
    assert back["near_misses"] == summary["near_misses"]


def test_collision_event_has_the_right_time_and_obstacle(tmp_path):
    # obstacle 1 runs the robot down at 3 m/s; the robot cannot get out of the way
    scenario = load_scenario(write_scenario(
        tmp_path, start=(5.0, 5.0), goal=(9.0, 5.0),
        obstacles=[{"center": (1.0, 9.0), "radius": 0.3},
                   {"center": (5.0, 2.0), "radius": 0.5, "motion": "linear", "speed": 3.0,
                    "heading_deg": 90.0}]))
    path = tmp_path / "crash.rrd"
    summary = record(scenario, path)
    assert summary["outcome"] == "collision"
    back = read_recording(path)
    assert back["outcome"] == "collision"
    assert back["collision_events"] == [{"time": summary["first_collision_time"], "obstacle": 1}]
    # geometry: the robot was first closer than r_robot + r_obs at that time
    traj = np.array(summary["trajectory"])
    gap = scenario.motion.clearances(traj[:, 0], traj[:, 1:], scenario.robot_radius)[:, 1]
    first = traj[np.flatnonzero(gap < 0)[0], 0]
    assert abs(first - back["collision_events"][0]["time"]) <= scenario.timestep + 1e-12


def run_cli(*args, **kw):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / args[0]), *args[1:]],
                          capture_output=True, text=True, timeout=300, **kw)


def test_default_run_summary_agrees_with_inspect_json(tmp_path):
    rrd, summary_path = tmp_path / "d.rrd", tmp_path / "d.json"
    done = run_cli("run_dynamic.py", "--rrd", str(rrd), "--summary", str(summary_path))
    assert done.returncode == 0, done.stderr
    assert "outcome" in done.stdout and str(rrd) in done.stdout
    summary = json.loads(summary_path.read_text())
    shown = run_cli("inspect_rrd.py", str(rrd), "--json")
    assert shown.returncode == 0, shown.stderr
    back = json.loads(shown.stdout)
    for key in ("outcome", "collisions", "path_length", "trajectory", "scenario", "seed",
                "perception", "profile", "near_misses"):
        assert back[key] == summary[key], key
    assert all("min_clearance" in n for n in back["near_misses"])  # the closest approach
    text = run_cli("inspect_rrd.py", str(rrd))
    assert text.returncode == 0 and "paper-dynamic" in text.stdout and "goal" in text.stdout
    # the run's profile and perception, as psomfb-run printed them
    assert "perception     static   profile ideal" in text.stdout.splitlines()
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr


@pytest.mark.parametrize("make", [
    lambda d: d / "absent.rrd",
    lambda d: (d / "junk.rrd").write_bytes(b"not a recording at all") and d / "junk.rrd",
    lambda d: d,
])
def test_inspect_rejects_bad_paths(tmp_path, make):
    path = make(tmp_path)
    done = run_cli("inspect_rrd.py", str(path))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "Traceback" not in done.stderr
    with pytest.raises(RecordingError):
        read_recording(path)


def test_recording_holds_scene_sensors_and_decisions(tmp_path, dynamic_scenario):
    from rerun.chunk import RrdReader

    path = tmp_path / "full.rrd"
    summary = record(dynamic_scenario, path, seed=0)
    rows: dict[str, int] = {}
    values: dict[str, list] = {}
    statics: dict[str, dict] = {}
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        rows.setdefault(chunk.entity_path, 0)
        if chunk.is_static:
            for name in batch.schema.names:
                statics.setdefault(chunk.entity_path, {})[name] = batch.column(name).to_pylist()
            continue
        rows[chunk.entity_path] += chunk.num_rows
        for name in batch.schema.names:
            if name.endswith((":vectors", ":scalars", ":positions")):
                values.setdefault(f"{chunk.entity_path}|{name}", []).extend(
                    batch.column(name).to_pylist())
    ticks = summary["control_ticks"]
    for entity in ("/world/obstacles", "/world/obstacles/inflated", "/world/sensors/rays",
                   "/sensing/vs", "/sensing/vg", "/plots/mode", "/plots/planning_time",
                   "/world/robot/command", "/world/robot/velocity"):
        assert rows.get(entity) == ticks, entity
    assert rows["/world/robot"] == len(summary["trajectory"])
    rays = values["/world/sensors/rays|Arrows2D:vectors"]
    assert all(len(r) == 12 * dynamic_scenario.rays_per_sector for r in rays)
    obstacles = values["/world/obstacles|Points2D:positions"]
    assert all(len(o) == len(dynamic_scenario.obstacles) for o in obstacles)
    modes = {v for row in values["/plots/mode|Scalars:scalars"] for v in row}
    assert modes <= {0.0, 1.0, 2.0} and {1.0, 2.0} <= modes  # PSO-MFB and ODA both seen
    assert rows.get("/world/oda/gap", 0) > 0 and rows.get("/world/planner/candidates", 0) > 0
    assert {"/meta", "/meta/outcome", "/world/arena", "/world/goal", "/world/trajectory"} <= set(rows)
    # the map is shown y up: /world mirrors y, and nothing else is scaled
    scale = next(v for k, v in statics["/world"].items() if k.endswith(":scale"))
    assert np.allclose(np.ravel(scale), [1.0, -1.0, 1.0])
    # Vs and Vg have one named series per sector / gap
    names = next(v for k, v in statics["/sensing/vs"].items() if k.endswith(":names"))
    assert np.ravel(names).tolist() == [f"Vs sector {i}" for i in range(1, 13)]


def test_every_recording_of_a_process_has_the_shared_styles(tmp_path, dynamic_scenario):
    # The styles and series names common to every recording are made once a process
    # and sent to each recording: a later recording must hold them as the first does.
    from rerun.chunk import RrdReader

    from sim.recorder import STYLE_CHUNKS

    def statics(path):
        out = {}
        for chunk in RrdReader(str(path)).stream():
            if chunk.is_static:
                batch = chunk.to_record_batch()
                out.setdefault(chunk.entity_path, {}).update(
                    {n: batch.column(n).to_pylist() for n in batch.schema.names
                     if "RowId" not in n})
        return out

    shared = {c.entity_path for c in STYLE_CHUNKS}
    assert {"/world", "/sensing/vs", "/world/sensors/rays", "/world/planner/path"} <= shared
    first, second = tmp_path / "first.rrd", tmp_path / "second.rrd"
    record(dynamic_scenario, first, seed=0)
    record(dynamic_scenario, second, seed=1)
    a, b = statics(first), statics(second)
    for entity in shared:
        assert entity in a and a[entity] == b[entity], entity


def layout_of(path):
    """The blueprint a recording opens with: its views by name, and the panels' states."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    by_entity: dict[str, dict] = {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        fields = by_entity.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if ":" in name:
                value = batch.column(name).to_pylist()[-1]
                fields[name.split(":")[1]] = value[0] if isinstance(value, list) and len(
                    value) == 1 else value
    views = {}
    for entity, fields in by_entity.items():
        if "display_name" in fields:
            views[fields["display_name"]] = dict(
                kind=fields["class_identifier"],
                contents=by_entity.get(f"{entity}/ViewContents", {}).get("query"),
                legend=by_entity.get(f"{entity}/PlotLegend", {}).get("visible", True),
                y_range=by_entity.get(f"{entity}/ScalarAxis", {}).get("range"))
    panels = {e.strip("/"): f["state"] for e, f in by_entity.items() if "state" in f}
    return views, panels


def test_every_recording_opens_with_a_layout_that_reads_at_a_glance(tmp_path,
                                                                     dynamic_scenario):
    # One plot per quantity, none with a legend over it, the clearance on an axis where
    # centimetres show, the map's key and the events beside it, Rerun's side panels folded
    collapsed = rr.blueprint.PanelState.Collapsed.value
    for seed in (0, 1):
        path = tmp_path / f"seed{seed}.rrd"
        summary = record(dynamic_scenario, path, seed=seed)
        views, panels = layout_of(path)
        assert {"map (x right, y up)", "key", "events", "clearance (m)",
                "distance to goal (m)", "speed (m/s)", "mode (1 PSO-MFB, 2 ODA, 0 hold/goal)",
                "Vs (sector i at i, +0.8 occupied)", "Vg (gap i at i, +0.4 occupied)"} == set(
            views), views
        plots = {name: v for name, v in views.items() if v["kind"] == "TimeSeries"}
        assert len(plots) == 6
        assert all(isinstance(v["contents"], str) and "*" not in v["contents"]
                   for v in plots.values()), plots          # one entity each
        assert not any(v["legend"] for v in plots.values()), plots
        low, high = plots["clearance (m)"]["y_range"]
        assert low == 0.0 and 0.0 < summary["min_clearance"] < high <= 1.0
        assert views["key"]["kind"] == "TextDocument"
        assert panels == {"blueprint_panel": collapsed, "selection_panel": collapsed,
                          "time_panel": collapsed}


def map_rows(path):
    """Each entity of the map: its static fields, and its rows by tick."""
    from rerun.chunk import RrdReader

    statics, rows = {}, {}
    for chunk in RrdReader(str(path)).stream():
        if not chunk.entity_path.startswith(("/world", "/key")):
            continue
        batch = chunk.to_record_batch()
        fields = {n.split(":")[1]: batch.column(n).to_pylist() for n in batch.schema.names
                  if ":" in n}
        if chunk.is_static:
            statics.setdefault(chunk.entity_path, {}).update(
                {k: v[-1] for k, v in fields.items()})
        elif "tick" in batch.schema.names:   # (the per-step entities have sim_time only)
            by_tick = rows.setdefault(chunk.entity_path, {})
            for j, k in enumerate(batch.column("tick").to_pylist()):
                by_tick[k] = {name: v[j] for name, v in fields.items()}
    return statics, rows


def test_the_map_keeps_labels_off_the_discs_and_shows_beliefs_over_the_truth(
        tmp_path, dynamic_scenario):
    path = tmp_path / "map.rrd"
    record(dynamic_scenario, path, seed=0)
    statics, rows = map_rows(path)
    radii = dynamic_scenario.motion.radii
    # the obstacles' names are drawn below each disc, never on it
    assert "labels" not in statics["/world/obstacles"]
    labels = statics["/world/obstacles/labels"]["labels"]
    assert labels == [f"obs{i} ({o.motion})" for i, o in enumerate(dynamic_scenario.obstacles)]
    for k, shown in rows["/world/obstacles"].items():
        centres = np.array(shown["positions"])
        at = np.array(rows["/world/obstacles/labels"][k]["positions"])
        assert np.allclose(at[:, 0], centres[:, 0], atol=1e-5)
        assert np.all(centres[:, 1] - at[:, 1] > radii + 0.05)
    # start and goal named beside their markers; the goal ring clears a robot on the goal
    assert "labels" not in statics["/world/goal"] and statics["/world/labels"]["labels"] == [
        "start", "goal"]
    ring = np.array(statics["/world/goal/ring"]["strips"][0])
    reach = np.hypot(*(ring - dynamic_scenario.goal).T)
    assert np.allclose(reach, reach[0], atol=1e-5)
    assert reach[0] > dynamic_scenario.robot_radius + 0.1
    # every colour on the map is opaque (the viewer draws translucent points dark)
    packed = [c for entity in statics.values() for c in np.ravel(entity.get("colors") or [])]
    packed += [c for by_tick in rows.values() for row in by_tick.values()
               for c in np.ravel(row.get("colors") or [])]
    assert packed and all(int(c) & 0xFF == 0xFF for c in packed)
    # each belief is drawn again as a ring of dots over the obstacles, on its believed
    # circle, all the way round
    from sim.recorder import RING_DOTS

    beliefs, rings = rows["/world/belief"], rows["/world/belief/rings"]
    assert rings.keys() == beliefs.keys() and len(rings) > 100
    for k, belief in beliefs.items():
        centres, r = np.array(belief["positions"]).reshape(-1, 2), np.array(belief["radii"])
        dots = np.array(rings[k]["positions"] or []).reshape(len(r), RING_DOTS, 2)
        for centre, radius, ring in zip(centres, r, dots, strict=True):
            offset = ring - centre
            assert np.allclose(np.hypot(*offset.T), radius, atol=1e-4)
            turns = np.sort(np.arctan2(offset[:, 1], offset[:, 0]))
            assert np.diff(turns).max() < 2.5 * np.pi / RING_DOTS   # no gap in the ring
    layers = {e: f["draw_order"] for e, f in statics.items() if "draw_order" in f}
    assert layers["/world/belief/rings"] > layers["/world/obstacles"]
    assert layers["/world/goal/ring"] > layers["/world/robot"]
    assert layers["/world/sensors/rays"] == min(layers.values())


@pytest.mark.parametrize("decimate", [1, 3])
def test_the_swarms_candidates_show_only_while_it_plans(tmp_path, dynamic_scenario, decimate):
    # each tick the swarm planned shows its candidates (with --rrd-decimate N: those of
    # its last recorded tick); the first tick it did not takes them off the map (an
    # empty row), so stale dots never outlive their plan, and no other empty row is sent
    path = tmp_path / "candidates.rrd"
    episode = start_episode(dynamic_scenario, 0)
    recorder = RerunRecorder(path, episode, decimate=decimate)
    planned: dict[int, bool] = {}

    class Watch:
        def tick(self, ep, observation, navigator, command, step_start):
            d = navigator.last
            planned[ep.ticks] = bool(d is not None and d.choice is not None
                                     and len(d.choice.candidates))
            recorder.tick(ep, observation, navigator, command, step_start)

    run_loop(episode, Watch())
    recorder.close(episode.summary())
    _, rows = map_rows(path)
    shown = {k: len(row["positions"] or []) for k, row in rows["/world/planner/candidates"].items()}
    assert any(shown.values()) and not all(shown.values())
    for k in sorted(planned):   # what the map shows at each tick (the latest row so far)
        latest = max((j for j in shown if j <= k), default=None)
        on_map = latest is not None and shown[latest] > 0
        if decimate == 1:
            assert on_map == planned[k], k
        else:
            assert not on_map or planned[k], k
        if k in shown and shown[k] == 0:  # an empty row only takes dots that were there off
            before = max(j for j in shown if j < k)
            assert shown[before] > 0 and not planned[k], k


def test_plot_run_draws_a_recording_and_rejects_bad_paths(tmp_path, dynamic_scenario):
    rrd = tmp_path / "r.rrd"
    summary = record(dynamic_scenario, rrd, seed=0)
    back = read_recording(rrd)
    assert back["goal"] == list(dynamic_scenario.goal) and back["arena"] == [0, 0, 11, 11]
    assert back["start"] == [1.0, 1.0] and back["robot_radius"] == 0.3
    script = ROOT / "scripts" / "plot_run.py"
    png = tmp_path / "out.png"
    ok = subprocess.run([sys.executable, str(script), str(rrd), str(png)], capture_output=True,
                        text=True, timeout=300)
    assert ok.returncode == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for bad in (tmp_path / "missing" / "x.png", tmp_path):
        proc = subprocess.run([sys.executable, str(script), str(rrd), str(bad)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and proc.stderr.startswith("error: ")
        assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert summary["outcome"] == "goal"


def test_decimated_recording_thins_the_bulky_entities_and_keeps_the_figures(
        tmp_path, dynamic_scenario):
    # --rrd-decimate 10: the rays and the per-tick signals every 10th tick, the per-step
    # entities every 10th physics step and the last; the summary's figures of every
    # step are still read back (from the outcome written at the end).
    from rerun.chunk import RrdReader

    def rows_of(path, entity):
        return sum(chunk.num_rows for chunk in RrdReader(str(path)).stream()
                   if chunk.entity_path == entity)

    full, thin = tmp_path / "full.rrd", tmp_path / "thin.rrd"
    summary = record(dynamic_scenario, full, seed=1)
    episode = start_episode(dynamic_scenario, 1)
    recorder = RerunRecorder(thin, episode, decimate=10)
    run_loop(episode, recorder)
    recorder.close(episode.summary(trajectory=False))
    back, whole = read_recording(thin), read_recording(full)
    steps = whole["trajectory"]
    assert whole["trajectory"] == summary["trajectory"]
    kept = steps[::10] + ([steps[-1]] if (len(steps) - 1) % 10 else [])
    assert back["trajectory"] == kept and back["decimate"] == 10
    for key in ("path_length", "min_clearance", "sim_time", "outcome", "collisions"):
        assert back[key] == summary[key], key
    for entity in ("/world/sensors/rays", "/world/obstacles", "/sensing/vs"):
        assert rows_of(thin, entity) * 9 < rows_of(full, entity), entity
    assert thin.stat().st_size * 3 < full.stat().st_size


def test_a_tick_cut_short_by_a_signal_is_left_out_of_the_columns():
    # A signal can stop the run inside a tick's appends; the flush at close then sends
    # only the ticks complete in every column (Rerun warns on columns of unequal length).
    rows = _Rows()
    for k in range(3):
        rows.add(0.05 * k, k, np.array([[k, 0.0]]))
    rows.times.append(0.15)  # the fourth tick's time, then the signal
    index, items = rows.take()
    assert len(items) == 3
    assert [len(c.as_arrow_array()) for c in index] == [3, 3]
    assert rows.take() is None


def test_the_recorders_columns_are_the_arrays_rerun_itself_makes():
    # The recorder builds its Arrow columns itself (sim/rerun_columns.py); each must be,
    # type and values, what Rerun's archetype helpers make from the same NumPy values.
    rng = np.random.default_rng(5)
    counts = np.array([3, 0, 2, 4])
    xy, uv = rng.normal(size=(9, 2)), rng.normal(size=(9, 2))
    radii, scalars = rng.uniform(0.1, 1.0, 9), rng.normal(size=9)
    colors = rng.integers(0, 256, size=(9, 4), dtype=np.uint8)
    paths = [rng.normal(size=(k, 2)) for k in (4, 2, 7)]
    texts, levels = ["a", "mode pso", "é"], ["DEBUG", "WARN", "DEBUG"]
    off = rc.offsets_of(counts)

    def theirs(columns, lengths=None):
        return {c.component_descriptor().component: c.as_arrow_array()
                for c in (columns.partition(lengths) if lengths is not None else columns)}

    pairs = [
        (theirs(rr.Points2D.columns(positions=xy, radii=radii, colors=colors), counts),
         {"Points2D:positions": rc.column("Points2D:positions", rc.vec2(xy), off),
          "Points2D:radii": rc.column("Points2D:radii", rc.floats(radii, np.float32), off),
          "Points2D:colors": rc.column("Points2D:colors", rc.rgba(colors), off)}),
        (theirs(rr.Arrows2D.columns(origins=xy, vectors=uv, colors=colors)),
         {"Arrows2D:origins": rc.column("Arrows2D:origins", rc.vec2(xy)),
          "Arrows2D:vectors": rc.column("Arrows2D:vectors", rc.vec2(uv)),
          "Arrows2D:colors": rc.column("Arrows2D:colors", rc.rgba(colors))}),
        (theirs(rr.Scalars.columns(scalars=scalars), [3, 6]),
         {"Scalars:scalars": rc.column("Scalars:scalars", rc.floats(scalars),
                                       rc.offsets_of([3, 6]))}),
        (theirs(rr.LineStrips2D.columns(strips=paths)),
         {"LineStrips2D:strips": rc.column("LineStrips2D:strips", rc.strips(paths))}),
        (theirs(rr.TextLog.columns(text=texts, level=levels)),
         {"TextLog:text": rc.column("TextLog:text", rc.strings(texts)),
          "TextLog:level": rc.column("TextLog:level", rc.strings(levels))}),
        # the one-row batches of the static logs (the scene, the trajectory's style)
        (theirs(rr.Points2D.columns(positions=xy[:3], radii=radii[:3], colors=colors[:3],
                                    labels=texts, draw_order=[40.0] * 3), [3]),
         {"Points2D:positions": rc.row("Points2D:positions", rc.vec2(xy[:3])),
          "Points2D:radii": rc.row("Points2D:radii", rc.floats(radii[:3], np.float32)),
          "Points2D:colors": rc.row("Points2D:colors", rc.rgba(colors[:3])),
          "Points2D:labels": rc.row("Points2D:labels", rc.strings(texts)),
          "Points2D:draw_order": rc.row("Points2D:draw_order",
                                        rc.floats([40.0] * 3, np.float32))}),
        (theirs(rr.LineStrips2D.columns(strips=paths[:1], colors=colors[:1], radii=[0.01],
                                        draw_order=[25.0])),
         {"LineStrips2D:strips": rc.row("LineStrips2D:strips", rc.strips(paths[:1])),
          "LineStrips2D:colors": rc.row("LineStrips2D:colors", rc.rgba(colors[:1])),
          "LineStrips2D:radii": rc.row("LineStrips2D:radii", rc.floats([0.01], np.float32)),
          "LineStrips2D:draw_order": rc.row("LineStrips2D:draw_order",
                                            rc.floats([25.0], np.float32))}),
    ]
    pairs.append((theirs(rr.TextDocument.columns(text=["# a\n\n- b"],
                                                 media_type=["text/markdown"])),
                  {"TextDocument:text": rc.row("TextDocument:text", rc.strings(["# a\n\n- b"])),
                   "TextDocument:media_type": rc.row("TextDocument:media_type",
                                                     rc.strings(["text/markdown"]))}))
    for reference, ours in pairs:
        assert set(reference) == set(ours)
        for name, col in ours.items():
            assert col.component_descriptor() == rc.DESCRIPTORS[name]
            array = col.as_arrow_array()
            assert array.type == reference[name].type, name
            assert array.equals(reference[name]), name
    # named values over many rows (/robot/state's t, x, y)
    reference = theirs(rr.AnyValues.columns(t=scalars))
    ours = rc.named("t", rc.floats(scalars))
    assert ours.component_descriptor() == rr.ComponentDescriptor("t")
    assert ours.as_arrow_array().equals(reference["t"])


def test_named_values_are_the_batches_rerun_any_values_makes():
    # /meta and /meta/outcome are built by rc.any_values: each field must be, descriptor,
    # type and values, the batch rr.AnyValues makes of it (strings, ints, floats, lists).
    fields = {"format": "psomfb-rrd/3", "seed": 7, "robot_radius": 0.3,
              "obstacle_radii": [0.5, 0.25, 1.0], "obstacle_motion": ["static", "line"],
              "parameters": '{"a": 1}'}
    reference = {b.component_descriptor(): b.as_arrow_array()
                 for b in rr.AnyValues(**fields).as_component_batches()}
    ours = rc.any_values(**fields)
    assert len(ours) == len(reference) == len(fields)
    for name, col in zip(fields, ours, strict=True):
        array = col.as_arrow_array()  # the one row: all of the field's items
        expected = reference[col.component_descriptor()]
        assert col.component_descriptor().component == name
        assert array.type.value_type == expected.type, name
        assert array.to_pylist() == [expected.to_pylist()], name


def test_ray_arrows_are_the_readings_drawn_from_the_centre():
    # Each ray's arrow: its reading along its direction where it hit within the limit,
    # else the limit; red for a hit, green for a free ray (float64 products in float32).
    from sim.recorder import _RAY_FREE, _RAY_HIT, ray_arrows

    rng = np.random.default_rng(3)
    ranges = rng.uniform(0.0, 3.0, size=(5, 108))
    ranges[rng.random(ranges.shape) < 0.3] = -1.0
    ranges[0, :4] = [1.5, 0.0, 1.4999, 3.0]  # at the limit (free), at 0 (hit), under it
    angles = rng.uniform(-np.pi, np.pi, 108)
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    vectors, colors = ray_arrows(ranges, dirs, 1.5, _RAY_HIT, _RAY_FREE)
    hit = (ranges >= 0.0) & (ranges < 1.5)
    length = np.where(hit, ranges, 1.5)
    expected = (length[:, :, None] * dirs[None]).reshape(-1, 2).astype(np.float32)
    assert vectors.dtype == np.float32 and np.array_equal(vectors, expected)
    assert np.array_equal(colors, np.where(hit.ravel(), _RAY_HIT, _RAY_FREE))
    assert colors[:4].tolist() == [_RAY_FREE, _RAY_HIT, _RAY_HIT, _RAY_FREE]


def test_each_ticks_rays_start_at_the_robot_once_a_row(tmp_path, dynamic_scenario):
    # The rays' origin is logged once a tick (Rerun clamps it to the tick's arrows): it
    # must be the robot's centre at that tick, as /world/robot/velocity starts there.
    from rerun.chunk import RrdReader

    path = tmp_path / "rays.rrd"
    record(dynamic_scenario, path, seed=0)
    origins, starts = {}, {}
    for chunk in RrdReader(str(path)).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/world/sensors/rays":
            for k, o, v in zip(batch.column("tick").to_pylist(),
                               batch.column("Arrows2D:origins").to_pylist(),
                               batch.column("Arrows2D:vectors").to_pylist(), strict=True):
                assert len(o) == 1 and len(v) == 12 * dynamic_scenario.rays_per_sector
                origins[k] = o[0]
        elif chunk.entity_path == "/world/robot/velocity":
            for k, o in zip(batch.column("tick").to_pylist(),
                            batch.column("Arrows2D:origins").to_pylist(), strict=True):
                starts[k] = o[0]
    assert len(origins) > 100 and origins == starts


def test_belief_circles_read_back_as_the_planner_believed_them_each_tick(tmp_path,
                                                                      dynamic_scenario):
    # The recorder keeps each tick's belief map and draws it at the flush: what the
    # recording shows for a tick must be that tick's map, not a later one.
    from rerun.chunk import RrdReader

    path = tmp_path / "belief.rrd"
    episode = start_episode(dynamic_scenario, 0)
    recorder = RerunRecorder(path, episode, flush_ticks=200)
    believed: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    class Watch:
        def tick(self, ep, observation, navigator, command, step_start):
            m = navigator.world.sensed
            believed[ep.ticks] = (m.centers.copy(), (m.radii + m.margins).copy())
            recorder.tick(ep, observation, navigator, command, step_start)

    run_loop(episode, Watch())
    recorder.close(episode.summary())
    shown: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path != "/world/belief" or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        ticks = batch.column("tick").to_pylist()
        positions = batch.column("Points2D:positions").to_pylist()
        radii = batch.column("Points2D:radii").to_pylist()
        for k, p, r in zip(ticks, positions, radii, strict=True):
            shown[k] = (np.array(p, dtype=float).reshape(-1, 2), np.array(r, dtype=float))
    assert shown.keys() == believed.keys()
    assert sum(len(r) for _, r in believed.values()) > 100  # movers were tracked
    changed = 0
    for k, (c, r) in believed.items():
        assert np.allclose(shown[k][0], c, atol=1e-5) and np.allclose(shown[k][1], r, atol=1e-5)
        changed += k > 1 and not np.array_equal(believed[k - 1][0], c)
    assert changed > 50  # the map changes from tick to tick, so a stale map would show


def as_recorded_before_checksums(source, dest):
    """Copy a recording as the code before checksums (3b8d985 and earlier) wrote it.

    The copy has no ``checksum`` field in ``/meta`` and no ``/meta/digest``; every other
    chunk is the same.
    """
    from rerun.chunk import Chunk, RrdReader

    chunks = []
    for chunk in RrdReader(str(source)).stream():
        if chunk.entity_path == DIGEST_ENTITY:
            continue
        if chunk.entity_path == "/meta" and chunk.is_static:
            batch = chunk.to_record_batch()
            kept = [name for name in batch.schema.names if not name.endswith("checksum")]
            assert len(kept) == len(batch.schema.names) - 1
            chunks += Chunk.from_record_batch(batch.select(kept))
        else:
            chunks.append(chunk)
    rec = rr.RecordingStream("psomfb_testbed", recording_id="legacy")
    rec.save(str(dest))
    rr.send_chunks(chunks, recording=rec)
    rec.flush()
    rec.disconnect()


def test_a_recording_from_before_checksums_reads_with_one_warning(tmp_path, dynamic_scenario):
    # a recording written before recordings carried a checksum (no /meta checksum, no
    # /meta/digest) is still read, and said to be unverified; one that declares a
    # checksum and lacks it is refused (test_outputs)
    record(dynamic_scenario, tmp_path / "now.rrd")
    legacy = tmp_path / "legacy.rrd"
    as_recorded_before_checksums(tmp_path / "now.rrd", legacy)
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "inspect_rrd.py"), str(legacy),
                           "--json"], capture_output=True, text=True,
                          env=dict(os.environ, RERUN_ANALYTICS="0"))
    assert done.returncode == 0, done.stderr
    assert [line for line in done.stderr.splitlines() if line] == [
        f"warning: {legacy}: recorded before recordings carried a checksum; read unverified"]
    assert json.loads(done.stdout)["outcome"] == "goal"
    # the library says it as a warning (UnverifiedRecording), not on stderr
    with pytest.warns(UserWarning, match="unverified"):
        read_recording(legacy)


def test_plot_run_keeps_its_legend_off_the_map_and_tells_static_from_moving():
    # The legend stands outside the axes (it hides no obstacle), and the obstacles that
    # never move are drawn in another colour than the moving ones, the legend naming both.
    import importlib.util

    spec = importlib.util.spec_from_file_location("plot_run", ROOT / "scripts" / "plot_run.py")
    plot_run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(plot_run)
    t = np.linspace(0.0, 10.0, 101)
    traj = np.column_stack([t, 1.0 + 0.8 * t, 1.0 + 0.8 * t])
    ticks = np.linspace(0.0, 10.0, 21)
    static = np.tile([[2.0, 8.0]], (len(ticks), 1))
    mover = np.column_stack([0.5 + 0.9 * ticks, np.full_like(ticks, 1.5)])
    summary = {"trajectory": traj.tolist(), "obstacle_tracks": np.stack([static, mover], 1),
               "obstacle_radii": [0.4, 0.3], "robot_radius": 0.3, "arena": [0, 0, 10, 10],
               "start": [1.0, 1.0], "goal": [9.0, 9.0], "planner": "pso-mfb",
               "scenario": "mixed", "seed": 0, "outcome": "goal", "path_length": 11.3,
               "planned_path": [], "collision_events": []}
    fig = plot_run.figure(summary)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        ax = fig.axes[0]
        legend = fig.legends[0] if fig.legends else ax.get_legend()
        assert legend is not None
        assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))
        faces = {}
        for patch in ax.patches:
            if patch.get_gid() in ("static obstacle", "moving obstacle"):
                faces.setdefault(patch.get_gid(), set()).add(patch.get_facecolor()[:3])
        assert len(faces["static obstacle"]) == len(faces["moving obstacle"]) == 1
        assert faces["static obstacle"] != faces["moving obstacle"]
        labels = [text.get_text() for text in legend.get_texts()]
        assert any(label.startswith("static obstacles") for label in labels), labels
        assert any(label.startswith("moving obstacles") for label in labels), labels
    finally:
        plot_run.plt.close(fig)
