"""Read a recording written by :mod:`sim.recorder` back into run-summary fields."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("RERUN_ANALYTICS", "0")

#: The recording format this reader understands (written to ``/meta`` by the recorder).
FORMAT = "psomfb-testbed/1"
#: The recording's last entity: the SHA-256 of every chunk written before it
#: (:func:`chunk_digest`). Rerun 0.47 keeps no checksum of its own (`rerun rrd verify`
#: passes a file with a flipped byte in a chunk's data), so the testbed keeps one.
DIGEST_ENTITY = "/meta/digest"


class UnverifiedRecording(UserWarning):
    """A recording from before checksums (its ``/meta`` has no ``checksum``): read unverified."""

from rerun.chunk import RrdReader  # noqa: E402

from psomfb.objective import path_length  # noqa: E402


class RecordingError(ValueError):
    """A file that is missing or not a readable recording."""


def _values(table: Any, column: str) -> list[Any]:
    """Flatten a list-typed Arrow column (one value per row) to Python values."""
    out = []
    for cell in table.column(column).to_pylist():
        if cell is None:
            continue
        out.extend(cell if isinstance(cell, list) else [cell])
    return out


def chunk_digest(digest: Any, chunk: Any, batch: Any) -> None:
    """Add one chunk, as decoded from the file, to a running SHA-256.

    The entity path, whether static, the schema (with Rerun's metadata: chunk and
    component descriptors) and every column's name and Arrow buffers (data,
    offsets, validity, nested ones included) in file order: any changed byte of a chunk's
    data changes the digest, and a file read twice gives the same one.

    Args:
        digest: a ``hashlib.sha256()`` object, updated in place.
        chunk: a chunk from ``RrdReader.stream()``.
        batch: ``chunk.to_record_batch()``.
    """
    digest.update(chunk.entity_path.encode() + (b"\0S\0" if chunk.is_static else b"\0T\0"))
    schema = batch.schema  # Rerun's metadata maps come in any order: sorted here
    digest.update(repr(sorted((schema.metadata or {}).items())).encode())
    for field in schema:
        digest.update(repr((field.name, str(field.type),
                            sorted((field.metadata or {}).items()))).encode())
    for name, column in zip(batch.schema.names, batch.columns, strict=True):
        digest.update(name.encode() + b"\0")
        for buffer in column.buffers():
            if buffer is not None:
                digest.update(memoryview(buffer))


def recording_digest(path: str | Path) -> str:
    """The SHA-256 of a recording's chunks so far, in file order (the recorder's checksum).

    Args:
        path: an .rrd (also one still being written: no footer yet).

    Returns:
        The hex digest, over every chunk but the digest entity's.
    """
    digest = hashlib.sha256()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a file still being written has no footer yet
        reader = RrdReader(str(path))
    for chunk in reader.stream():
        if chunk.entity_path != DIGEST_ENTITY:
            chunk_digest(digest, chunk, chunk.to_record_batch())
    return digest.hexdigest()


def _rerun_cli() -> str | None:
    """Rerun's command-line tool: the one beside this interpreter, else on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.is_file() else shutil.which("rerun")


#: Decodes every chunk of a recording as :func:`read_recording` does (argv: the file).
_DECODE_ALL = """import sys
from rerun.chunk import RrdReader
reader = RrdReader(sys.argv[1])
for chunk in reader.stream():
    chunk.to_record_batch()
"""


def decodes_in_a_child(path: Path) -> str | None:
    """Decode every chunk of a file in a child process first.

    ``rerun rrd verify`` passes some damaged files on which Rerun's decoder then panics
    and aborts the process that reads them (a flipped byte in a chunk's Arrow data): the
    child meets the abort instead. A Python error in the child is left to the reader,
    which reports it in its own words.

    Args:
        path: the recording.

    Returns:
        None if the child decoded it (or failed with a Python error), else a one-line
        reason.
    """
    env = {**os.environ, "RUST_BACKTRACE": "0", "RUST_LOG": "off", "RERUN_ANALYTICS": "0"}
    try:
        proc = subprocess.run([sys.executable, "-c", _DECODE_ALL, str(path)],
                              capture_output=True, text=True, errors="backslashreplace",
                              env=env, timeout=600, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"the decoder could not run: {exc}"
    if proc.returncode >= 0:
        return None
    return f"Rerun's decoder aborted (signal {-proc.returncode})"


def rerun_verify(path: Path) -> str | None:
    """Run ``rerun rrd verify`` on a file, in a child process.

    Rerun's reader panics (and so aborts this process, no exception to catch) on some
    damaged chunks, e.g. a flipped bit in an Arrow type tag; the verifier meets the same
    panic in its own process. Checked before this process opens the file.

    Args:
        path: the recording.

    Returns:
        None if the file verifies (or Rerun's CLI is not installed), else a one-line
        reason.
    """
    cli = _rerun_cli()
    if cli is None:
        return None
    env = {**os.environ, "RUST_BACKTRACE": "0", "RUST_LOG": "off", "RERUN_ANALYTICS": "0"}
    try:
        proc = subprocess.run([cli, "rrd", "verify", str(path)], capture_output=True,
                              text=True, errors="backslashreplace", env=env, timeout=600,
                              stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"rerun rrd verify could not run: {exc}"
    if proc.returncode == 0:
        return None
    lines = [ln.strip() for ln in proc.stderr.splitlines() if ln.strip()
             and not ln.startswith(" ") and "backtrace" not in ln]
    return lines[0][:200] if lines else f"rerun rrd verify exited {proc.returncode}"


def one_list(static: dict[str, dict[str, list[Any]]], entity: str, key: str) -> list[Any]:
    """A static list-valued field, or []."""
    return list(static.get(entity, {}).get(key, []))


def read_recording(path: str | Path) -> dict[str, Any]:
    """Recover the run summary from a recording alone.

    Args:
        path: an .rrd written by ``run_dynamic.py``.

    Returns:
        The summary fields of CONTRACT.md section 3 that the recording holds,
        ``trajectory`` included, plus ``obstacle_tracks`` (obstacle centres at each
        control tick) and ``obstacle_radii``. ``outcome`` is ``"incomplete"`` for a
        recording whose episode was cut short before the outcome was written.

    Raises:
        RecordingError: the file is missing or cannot be read as a recording.
    """
    p = Path(path)
    shown = str(p).encode("unicode_escape").decode("ascii")
    if not p.exists():
        raise RecordingError(f"{shown}: no such file")
    if p.is_dir():
        raise RecordingError(f"{shown}: is a directory, not a recording")
    if not p.is_file():
        raise RecordingError(f"{shown}: not a regular file")
    static: dict[str, dict[str, Any]] = {}
    series: dict[str, dict[str, list[Any]]] = {}
    metas = 0
    digest = hashlib.sha256()
    stored: list[str] = []
    failed = rerun_verify(p) or decodes_in_a_child(p)
    if failed is not None:
        raise RecordingError(f"{shown}: not a readable recording (damaged: {failed})")
    try:
        with warnings.catch_warnings(record=True) as caught:  # reported in one line, below
            warnings.simplefilter("always")
            reader = RrdReader(str(p))
        if any("footer" in str(w.message) for w in caught):
            # every recording this testbed writes ends with Rerun's footer: a file without
            # one was cut short (or written by something else)
            raise RecordingError(f"{shown}: not a readable recording (no footer: cut short?)")
        # one run writes one recording store and one blueprint; `rerun rrd merge` of two
        # runs keeps two stores (or, for one recording id, one store and two blueprints)
        stores = max(len(reader.recordings()), len(reader.blueprints()))
        if stores != 1:
            raise RecordingError(f"{shown}: holds {stores} recordings; this reader takes "
                                 f"the file of one run (merged with rerun rrd merge?)")
        for chunk in reader.stream():  # one chunk at a time: memory stays small
            batch = chunk.to_record_batch()
            entity = chunk.entity_path
            if entity == DIGEST_ENTITY:
                stored.extend(_values(batch, "sha256") if "sha256" in batch.schema.names
                              else ["?"])
                continue
            chunk_digest(digest, chunk, batch)
            if chunk.is_static and entity == "/meta" and "format" in batch.schema.names:
                metas += 1
            for name in batch.schema.names:
                if name.startswith("rerun.") or name in ("log_time", "sim_time", "tick"):
                    continue
                values = _values(batch, name)
                if chunk.is_static:
                    static.setdefault(entity, {})[name] = values
                else:
                    series.setdefault(entity, {}).setdefault(name, []).extend(values)
    except RecordingError:
        raise
    except Exception as exc:  # the reader raises several kinds for a bad file
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RecordingError(f"{shown}: not a readable recording ({first})") from None
    meta = static.get("/meta")
    if meta is None or meta.get("format", [None])[0] != FORMAT:
        raise RecordingError(f"{shown}: not a recording of this testbed (no {FORMAT} /meta)")
    if metas != 1:
        raise RecordingError(f"{shown}: holds {metas} recordings, not one (files joined?)")
    if not stored and meta.get("checksum", [None])[0] is None:
        # written before recordings carried a checksum (no /meta checksum field): read,
        # but say that it could not be verified
        warnings.warn(f"{shown}: recorded before recordings carried a checksum; read "
                      f"unverified", UnverifiedRecording, stacklevel=2)
    elif len(stored) != 1:
        raise RecordingError(f"{shown}: damaged recording (no checksum: {DIGEST_ENTITY} "
                             f"missing or repeated)")
    elif stored[0] != digest.hexdigest():
        raise RecordingError(f"{shown}: damaged recording (its data do not match its "
                             f"SHA-256 checksum)")

    def one(entity: str, key: str, default: Any = None) -> Any:
        vals = static.get(entity, {}).get(key)
        return vals[0] if vals else default

    out: dict[str, Any] = {
        "schema": 1,
        "scenario": one("/meta", "scenario"),
        "planner": one("/meta", "planner"),
        "seed": one("/meta", "seed"),
    }
    state = series.get("/robot/state", {})
    t = np.array(state.get("t", []), dtype=float)
    x = np.array(state.get("x", []), dtype=float)
    y = np.array(state.get("y", []), dtype=float)
    order = np.argsort(t, kind="stable")
    traj = np.column_stack([t[order], x[order], y[order]]) if len(t) else np.zeros((0, 3))
    events = series.get("/events", {})
    kinds = events.get("kind", [])
    collisions = [{"time": float(tm), "obstacle": int(ob)}
                  for k, tm, ob in zip(kinds, events.get("time", []),
                                       events.get("obstacle", []), strict=False)
                  if k == "collision"]
    near = [{"time": float(tm), "obstacle": int(ob), "clearance": float(c)}
            for k, tm, ob, c in zip(kinds, events.get("time", []), events.get("obstacle", []),
                                    events.get("clearance", []), strict=False)
            if k == "near_miss"]
    clear = np.array(series.get("/plots/clearance", {}).get("Scalars:scalars", []), dtype=float)
    summary_json = one("/meta/outcome", "summary")
    figures = json.loads(summary_json) if summary_json else {}
    out.update({
        "outcome": one("/meta/outcome", "outcome", "incomplete"),
        "reason": figures.get("reason", "the recording ends before the episode's outcome"),
        "collisions": len(collisions),
        "first_collision_time": collisions[0]["time"] if collisions else None,
        "min_clearance": float(clear.min()) if len(clear) else None,
        "path_length": path_length(traj[:, 1:]),
        "sim_time": float(traj[-1, 0]) if len(traj) else 0.0,
        "trajectory": traj.tolist(),
        "collision_events": collisions,
        "near_misses": near,
    })
    out["reached_goal"] = out["outcome"] == "goal"
    # a near miss's closest approach is known once it is over: from the figures written
    # at the end (a recording cut short, or an older one, has the onsets only)
    ends = figures.get("near_misses")
    if isinstance(ends, list) and len(ends) == len(near):
        for event, end in zip(near, ends, strict=True):
            if (isinstance(end, dict) and "min_clearance" in end
                    and (end.get("time"), end.get("obstacle")) == (event["time"],
                                                                   event["obstacle"])):
                event["min_clearance"] = end["min_clearance"]
    radii = one_list(static, "/meta", "obstacle_radii")
    obstacle_xy = series.get("/world/obstacles", {}).get("Points2D:positions", [])
    if radii and obstacle_xy:
        out["obstacle_tracks"] = np.array(obstacle_xy, dtype=float).reshape(
            -1, len(radii), 2).tolist()
        out["obstacle_radii"] = radii
    for entity, key in (("/world/start", "start"), ("/world/goal", "goal")):
        pts = static.get(entity, {}).get("Points2D:positions")
        if pts:
            out[key] = list(map(float, pts[0]))
    arena = static.get("/world/arena", {}).get("LineStrips2D:strips")
    if arena:
        box = np.array(arena[0], dtype=float).reshape(-1, 2)
        out["arena"] = [*box.min(axis=0).tolist(), *box.max(axis=0).tolist()]
    robot_radius = one("/meta", "robot_radius")
    if robot_radius is not None:
        out["robot_radius"] = float(robot_radius)
    for key in ("planned_path", "wall_time", "planning_time", "sensing", "perception",
                "profile"):
        if key in figures:
            out[key] = figures[key]
    if "perception" not in out and one("/meta", "perception") is not None:
        out["perception"] = one("/meta", "perception")  # a recording cut short
    decimate = int(one("/meta", "decimate", 1) or 1)
    if decimate > 1:
        # the per-step entities hold every decimate-th step (and the last): the figures
        # of every step are the summary's, written at the end (a recording cut short
        # has none and keeps those of its samples)
        out["decimate"] = decimate
        for key in ("path_length", "min_clearance"):
            if key in figures:
                out[key] = figures[key]
    return out
