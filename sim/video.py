"""An episode as an MP4, rendered by MuJoCo's own renderer, headless.

Two views side by side: the ``top`` camera above the arena and the ``follow`` camera
behind the robot, with obstacles and the rangefinder rays visible. Frames are taken on
control ticks at ``fps`` frames per simulated second and encoded by ffmpeg (the
``imageio-ffmpeg`` package ships it). Rendering needs an OpenGL backend: set
``MUJOCO_GL=egl`` (Mesa works without a GPU or a display) before MuJoCo is imported;
``run_dynamic.py --video`` does so itself. Like every output, the file is written under
a temporary name beside its target and moved into place when complete.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from psomfb.navigator import Navigator
from sim.episode import Episode
from sim.outputs import move_into_place, temporary_beside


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
        # imported here, not at the top: imageio takes ~0.1 s to import and only a
        # --video run needs it (this module also holds the tick Listeners every run uses)
        import imageio.v2 as imageio

        self._writer = imageio.get_writer(str(self.partial), fps=fps, codec="libx264",
                                          macro_block_size=8, quality=7)
        self.frames = 0
        self._frame()

    def _frame(self) -> None:
        views = []
        for camera in ("top", "follow"):
            self._renderer.update_scene(self._data, camera=camera, scene_option=self._option)
            views.append(self._renderer.render())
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
