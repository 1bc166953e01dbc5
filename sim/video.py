"""An episode as an MP4, rendered by MuJoCo's own renderer, headless.

Two views side by side: the ``top`` camera above the arena and the ``follow`` camera
behind the robot, with obstacles and the rangefinder rays visible. Frames are taken on
control ticks at ``fps`` frames per simulated second and encoded by ffmpeg (the
``imageio-ffmpeg`` package ships it). Rendering needs an OpenGL backend: set
``MUJOCO_GL=egl`` (Mesa works without a GPU or a display) before MuJoCo is imported;
``run_dynamic.py --video`` does so itself. Like every output, the file is written under
a temporary name beside its target and moved into place when complete.

Each frame carries overlays that exist only in the picture: they are geoms appended to
the renderer's scene after ``update_scene`` (never to the model, so the physics is the
same with or without a video) or text drawn into the RGB array:

- a clock, the simulated time (``t = 12.3 s``), in the top view's upper-left corner;
- the robot's trail, its path over the last :data:`TRAIL_SECONDS` seconds, in magenta;
- the arena's outline (the scenario's bounds) as thin white bars;
- the goal as a large bright-green disc with a post and a ball on top, visible from
  both cameras;
- no specular glare: the lights' specular part is switched off in the render scene, so
  the robot keeps its blue under the lamp above it.
"""

from __future__ import annotations

import functools
from collections import deque
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from psomfb.navigator import Navigator
from sim.episode import Episode
from sim.outputs import move_into_place, temporary_beside

#: How much of the robot's recent path the trail shows (simulated seconds).
TRAIL_SECONDS = 10.0
TRAIL_RGBA = (1.0, 0.1, 0.9, 1.0)
ARENA_RGBA = (1.0, 1.0, 1.0, 1.0)
GOAL_RGBA = (0.1, 1.0, 0.15, 1.0)
#: The goal disc's smallest radius in the picture (m): the tolerance's disc is often a
#: few pixels across in the top view of a large arena.
GOAL_MIN_RADIUS = 0.35
#: The clock's box in the top view: upper-left corner and size (pixels).
CLOCK_BOX = (6, 6, 118, 28)

_IDENTITY = np.eye(3).ravel()


def _append_geom(scene: mujoco.MjvScene, kind: int, size: np.ndarray, pos: np.ndarray,
                 rgba: tuple[float, ...]) -> mujoco.MjvGeom | None:
    """Append a visual-only geom to a render scene (nothing if the scene is full).

    Args:
        scene: the renderer's scene, after ``update_scene``.
        kind: an ``mjtGeom`` type.
        size: the geom's size (3,).
        pos: its centre (3,).
        rgba: its colour.

    Returns:
        The geom, or None when the scene has no room left.
    """
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.asarray(size, dtype=float),
                        np.asarray(pos, dtype=float), _IDENTITY,
                        np.asarray(rgba, dtype=np.float32))
    geom.emission = 0.6  # bright whatever the lighting
    geom.specular = 0.0
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1
    return geom


def draw_clock(image: np.ndarray, sim_time: float) -> np.ndarray:
    """Write the simulated time into a frame's upper-left corner.

    Args:
        image: an RGB frame (H, W, 3), uint8.
        sim_time: the simulated time (s).

    Returns:
        A copy of the frame with ``t = 12.3 s`` in white on a dark box.
    """
    picture = Image.fromarray(image)
    pen = ImageDraw.Draw(picture)
    x, y, w, h = CLOCK_BOX
    pen.rectangle([x, y, x + w, y + h], fill=(20, 20, 20))
    pen.text((x + 6, y + 3), f"t = {sim_time:.1f} s", fill=(255, 255, 255),
             font=_font())
    return np.asarray(picture)


@functools.cache
def _font() -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """The clock's font, loaded once (Pillow's built-in one, 18 px)."""
    return ImageFont.load_default(size=18)


class VideoRecorder:
    """Renders the episode on control ticks into an MP4 (a tick listener)."""

    def __init__(self, path: str | Path, episode: Episode, fps: int = 10,
                 width: int = 480, height: int = 360) -> None:
        """Open the video.

        Args:
            path: the .mp4 to write.
            episode: the episode about to run.
            fps: frames per simulated second.
            width: width of each of the two views (pixels).
            height: height of the views (pixels).
        """
        self.path = Path(path)
        self.partial = temporary_beside(self.path, ".tmp.mp4")
        physics = episode.physics
        self._model, self._data = physics.model.ptr, physics.data.ptr
        self._renderer = mujoco.Renderer(self._model, height, width)
        self._option = mujoco.MjvOption()
        self._option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = True
        self._every = max(1, round(1.0 / (fps * episode.scenario.control_period)))
        self._robot = mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_BODY, "robot")
        self._trail: deque[np.ndarray] = deque(maxlen=max(2, int(TRAIL_SECONDS * fps) + 1))
        scenario = episode.scenario
        self._bounds = np.asarray(scenario.bounds, dtype=float)
        self._goal = np.asarray(scenario.goal, dtype=float)
        self._goal_radius = max(float(scenario.goal_tolerance) + 0.05, GOAL_MIN_RADIUS)
        # imported here, not at the top: imageio takes ~0.1 s to import and only a
        # --video run needs it (this module also holds the tick Listeners every run uses)
        import imageio.v2 as imageio

        self._writer = imageio.get_writer(str(self.partial), fps=fps, codec="libx264",
                                          macro_block_size=8, quality=7)
        self.frames = 0
        self._frame()

    def _overlays(self, scene: mujoco.MjvScene) -> None:
        """Add the trail, the arena outline and the goal to the scene; drop the glare.

        Args:
            scene: the renderer's scene, just updated from the data.
        """
        for i in range(scene.nlight):
            scene.lights[i].specular[:] = 0.0
        x0, y0, x1, y1 = self._bounds
        bar, lift = 0.04, 0.012
        box = mujoco.mjtGeom.mjGEOM_BOX
        for size, pos in (([(x1 - x0) / 2 + bar, bar, lift], [(x0 + x1) / 2, y0, lift]),
                          ([(x1 - x0) / 2 + bar, bar, lift], [(x0 + x1) / 2, y1, lift]),
                          ([bar, (y1 - y0) / 2 + bar, lift], [x0, (y0 + y1) / 2, lift]),
                          ([bar, (y1 - y0) / 2 + bar, lift], [x1, (y0 + y1) / 2, lift])):
            _append_geom(scene, box, np.array(size), np.array(pos), ARENA_RGBA)
        gx, gy = self._goal
        _append_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER,
                     np.array([self._goal_radius, 0.004, 0.0]), np.array([gx, gy, 0.004]),
                     GOAL_RGBA)
        _append_geom(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.025, 0.4, 0.0]),
                     np.array([gx, gy, 0.4]), GOAL_RGBA)
        _append_geom(scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.1, 0.0, 0.0]),
                     np.array([gx, gy, 0.85]), GOAL_RGBA)
        points = list(self._trail)
        capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
        for a, b in zip(points[:-1], points[1:], strict=True):
            if np.allclose(a, b):
                continue
            geom = _append_geom(scene, capsule, np.zeros(3), np.zeros(3), TRAIL_RGBA)
            if geom is None:
                break
            mujoco.mjv_connector(geom, capsule, 0.035, a, b)

    def _frame(self) -> None:
        """Render both views with the overlays and append the frame to the video."""
        position = np.array(self._data.xpos[self._robot], dtype=float)
        position[2] = 0.015
        self._trail.append(position)
        views = []
        for camera in ("top", "follow"):
            self._renderer.update_scene(self._data, camera=camera, scene_option=self._option)
            self._overlays(self._renderer.scene)
            views.append(self._renderer.render())
        views[0] = draw_clock(views[0], float(self._data.time))
        self._writer.append_data(np.concatenate(views, axis=1))
        self.frames += 1

    def tick(self, episode: Episode, observation: dict[str, Any], navigator: Navigator,
             command: np.ndarray, step_start: int) -> None:
        """Take a frame every ``1 / fps`` simulated seconds.

        Args:
            episode: the running episode.
            observation: the observation at the end of the tick (unused).
            navigator: the navigator (unused).
            command: the command of the tick (unused).
            step_start: the tick's first physics step (unused).
        """
        if episode.ticks % self._every == 0:
            self._frame()

    def close(self) -> None:
        """Finish the file and move it into place."""
        self._writer.close()
        self._renderer.close()
        move_into_place(self.partial, self.path)

    def discard(self) -> None:
        """Drop the partial file (an earlier video at the path stays as it was)."""
        try:
            self._writer.close()
            self._renderer.close()
        finally:
            self.partial.unlink(missing_ok=True)


class Listeners:
    """Several tick listeners as one (the recording and the video)."""

    def __init__(self, *listeners: Any) -> None:
        """Keep the listeners that are not None."""
        self.listeners = [x for x in listeners if x is not None]

    def tick(self, *args: Any) -> None:
        """Pass the tick on to each listener."""
        for listener in self.listeners:
            listener.tick(*args)
