"""Small scenario files for tests, and clean rays for a belief map."""

from pathlib import Path

import numpy as np

from psomfb.navigator import Observation
from sim.kinematic import cast_rays


def scenario_text(name="t", start=(1.0, 1.0), goal=(9.0, 9.0), radius=0.3, obstacles=(),
                  time_limit=30.0, extra=""):
    lines = [f'name = "{name}"', "[robot]", f"start = [{start[0]}, {start[1]}]",
             f"goal = [{goal[0]}, {goal[1]}]", f"radius = {radius}", "[sim]",
             f"time_limit = {time_limit}", extra]
    for ob in obstacles:
        lines.append("[[obstacles]]")
        for key, value in ob.items():
            if isinstance(value, str):
                value = f'"{value}"'
            elif isinstance(value, bool):
                value = str(value).lower()
            elif isinstance(value, tuple | list) and value and isinstance(value[0], tuple | list):
                value = "[" + ", ".join("[" + ", ".join(str(float(v)) for v in point) + "]"
                                        for point in value) + "]"  # waypoints, goals
            elif isinstance(value, tuple | list):
                value = "[" + ", ".join(str(float(v)) for v in value) + "]"
            lines.append(f"{key} = {value}")
    return "\n".join(lines) + "\n"


def write_scenario(tmp_path: Path, filename="s.toml", **kw) -> Path:
    path = tmp_path / filename
    path.write_text(scenario_text(**kw))
    return path


def feed_rays(belief, t, position, centres, radius=0.3, noise=None):
    """Feed a belief map one tick of rays from ``position`` onto circles at ``centres``.

    ``radius`` is one radius for every circle or one per circle. The rays are exact, or
    with ``noise`` ``(rng, std)`` every hit is off by a normal draw.
    """
    centres = np.asarray(centres, float).reshape(-1, 2)
    radii = np.broadcast_to(np.asarray(radius, float), (len(centres),))
    ranges = cast_rays(np.asarray(position, float), belief.dirs, centres, radii,
                       belief.max_range)
    if noise is not None:
        rng, std = noise
        ranges = np.where(ranges > 0, ranges + rng.normal(0.0, std, ranges.shape), ranges)
    belief.update(Observation(t, np.asarray(position, float), np.array([9.0, 9.0]),
                              np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool),
                              np.zeros(12, bool), np.full(12, np.inf),
                              ray_ranges=ranges.reshape(12, -1)))


def point_segment_distance(point, start, end):
    """Distance from points to segments, broadcast over the leading axes (plain NumPy)."""
    p, a, b = (np.asarray(x, float) for x in (point, start, end))
    u = b - a
    uu = np.sum(u * u, axis=-1)
    s = np.clip(np.sum((p - a) * u, axis=-1) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * u), axis=-1)


def path_min_clearance(path, centers, radii):
    """Smallest distance from a polyline to any circle's boundary (negative inside); inf
    with no circles."""
    path = np.asarray(path, float)
    if len(centers) == 0:
        return float("inf")
    if len(path) == 1:
        return float(np.min(np.linalg.norm(path[0] - centers, axis=1) - radii))
    d = point_segment_distance(np.asarray(centers)[None], path[:-1, None], path[1:, None])
    return float(np.min(d - np.asarray(radii)[None]))
