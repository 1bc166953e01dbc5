"""Rerun component columns made straight from NumPy arrays, and one send per flush.

Rerun's archetype helpers (``rr.Points2D.columns(...).partition(...)``) check and convert
every field in Python, about 60 us a field, and each ``send_columns`` call costs about as
much again; the recorder sends some 25 entities a flush. The functions here build the
same Arrow arrays directly (the component descriptors are read from Rerun's archetypes
once, at import) and wrap them as public ``rr.ComponentColumn`` objects; the recorder
gathers a flush's entities as :class:`rerun.chunk.Chunk` objects and hands them to
Rerun in one ``rr.send_chunks`` call. ``tests/test_recording.py`` checks that every
column here is the array Rerun's own helpers make from the same values.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pyarrow as pa

os.environ.setdefault("RERUN_ANALYTICS", "0")

import rerun as rr  # noqa: E402

#: A 2D vector component (Position2D, Vector2D): two float32 that are never null.
VEC2 = pa.list_(pa.field("item", pa.float32(), nullable=False), 2)
#: A line strip: a list of 2D points, none null.
STRIP2 = pa.list_(pa.field("item", VEC2, nullable=False))


#: The fields the recorder sends, by archetype.
FIELDS = {rr.Points2D: ("positions", "radii", "colors", "labels", "draw_order"),
          rr.Arrows2D: ("origins", "vectors", "colors"),
          rr.Scalars: ("scalars",),
          rr.LineStrips2D: ("strips", "colors", "radii", "draw_order"),
          rr.TextLog: ("text", "level"),
          rr.TextDocument: ("text", "media_type")}


def _descriptors() -> dict[str, rr.ComponentDescriptor]:
    """Every component the recorder sends, keyed ``"Archetype:field"``, as Rerun names it.

    Read from the archetypes' ``descriptor_<field>()`` class methods (about 50 us in
    all), without building a throw-away column of each archetype (about 4 ms).
    """
    found = (getattr(archetype, f"descriptor_{name}")()
             for archetype, names in FIELDS.items() for name in names)
    return {d.component: d for d in found}


DESCRIPTORS = _descriptors()


class _Batch:
    """An Arrow array as Rerun's ``ComponentBatchLike``."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array) -> None:
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


def vec2(xy: np.ndarray) -> pa.Array:
    """(N, 2) coordinates as Rerun's 2D vector components (float32).

    Args:
        xy: (N, 2) array (any float dtype).

    Returns:
        A fixed-size-list Arrow array of N items.
    """
    flat = np.ascontiguousarray(xy, dtype=np.float32).reshape(-1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat), type=VEC2)


def floats(x: np.ndarray, dtype: type = np.float64) -> pa.Array:
    """Values as float components: float32 for radii, float64 for scalars.

    Args:
        x: the values (any shape; flattened).
        dtype: ``np.float32`` or ``np.float64``, the component's type.

    Returns:
        A float Arrow array.
    """
    return pa.array(np.ascontiguousarray(x, dtype=dtype).reshape(-1))


def rgba(colors: np.ndarray) -> pa.Array:
    """(N, 4) uint8 RGBA colours as Rerun's packed ``0xRRGGBBAA`` colour components.

    Args:
        colors: (N, 4) uint8 array.

    Returns:
        A uint32 Arrow array.
    """
    c = np.asarray(colors, dtype=np.uint32)
    return pa.array((c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | c[:, 3])


def strings(values: Sequence[str]) -> pa.Array:
    """Text components.

    Args:
        values: the strings.

    Returns:
        A UTF-8 Arrow array.
    """
    return pa.array(list(values), type=pa.string())


def strips(paths: Sequence[np.ndarray]) -> pa.Array:
    """Line strips (each a (K, 2) array of points) as Rerun's line-strip components.

    Args:
        paths: the strips.

    Returns:
        A list Arrow array with one item per strip.
    """
    counts = np.fromiter((len(p) for p in paths), dtype=np.int32, count=len(paths))
    points = vec2(np.concatenate(paths)) if len(paths) else vec2(np.zeros((0, 2)))
    return pa.ListArray.from_arrays(offsets_of(counts), points, type=STRIP2)


def offsets_of(counts: np.ndarray | Sequence[int]) -> np.ndarray:
    """Row offsets (int32, with the leading 0) of rows holding ``counts`` items each.

    Args:
        counts: the number of items in each row.

    Returns:
        (len(counts) + 1,) int32 offsets.
    """
    out = np.zeros(len(counts) + 1, dtype=np.int32)
    np.cumsum(counts, out=out[1:])
    return out


def column(component: str, values: pa.Array,
           offsets: np.ndarray | None = None) -> rr.ComponentColumn:
    """One component of an entity over many rows.

    Args:
        component: the component as Rerun names it, ``"Archetype:field"``
            (``"Points2D:positions"``).
        values: every row's items, one after another (from the functions above).
        offsets: where each row's items start (:func:`offsets_of`); None for one item
            a row.

    Returns:
        The column, to go into a chunk.
    """
    if offsets is None:
        offsets = np.arange(len(values) + 1, dtype=np.int32)
    return rr.ComponentColumn(DESCRIPTORS[component], _Batch(values), offsets=offsets)


def any_values(**fields: str | int | float | list) -> list[rr.ComponentColumn]:
    """Named values of one row, as ``rr.AnyValues(**fields)`` makes them.

    Strings, ints and floats are one item each; a list is one item per element (all of
    one type).

    Args:
        **fields: the values by name.

    Returns:
        One column a field, each of one row.
    """
    out = []
    for name, value in fields.items():
        array = pa.array(value if isinstance(value, list) else [value])
        out.append(rr.ComponentColumn(rr.ComponentDescriptor(name), _Batch(array),
                                      offsets=np.array([0, len(array)], dtype=np.int32)))
    return out


def named(name: str, values: pa.Array) -> rr.ComponentColumn:
    """A named value over many rows, one a row, as ``rr.AnyValues.columns`` makes it.

    Args:
        name: the value's name (``"t"``).
        values: one item a row.

    Returns:
        The column.
    """
    return rr.ComponentColumn(rr.ComponentDescriptor(name), _Batch(values),
                              offsets=np.arange(len(values) + 1, dtype=np.int32))


def row(component: str, values: pa.Array) -> rr.ComponentColumn:
    """One component of a single row holding all of ``values`` (a static log's batch).

    Args:
        component: the component as Rerun names it (``"Points2D:radii"``).
        values: the row's items.

    Returns:
        The column of one row.
    """
    return column(component, values, np.array([0, len(values)], dtype=np.int32))
