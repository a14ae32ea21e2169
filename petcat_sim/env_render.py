"""``render_mode="rgb_array"`` for the training envs (walk, crouch, brain): frames of the env's
own MjModel/MjData from one of the scene's cameras, through the project's offscreen renderer
(``petcat_sim.render.FrameGrabber``, EGL or OSMesa, no display).

The grabber (and its GL context) is made on the first ``render()``, not when the env is
built: an env that is never rendered, e.g. each of the 16 envs of a training, opens no GL
context at all.
"""

from __future__ import annotations

from typing import Any

import numpy as np

RGB_ARRAY = "rgb_array"
RENDER_MODES = [RGB_ARRAY]
#: Frame size of ``render()``; within the scenes' 1280x720 offscreen buffer.
WIDTH, HEIGHT = 640, 480


def check_render_mode(render_mode: str | None) -> str | None:
    """``render_mode`` if the envs support it (None or "rgb_array"), else ValueError."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode {render_mode!r} is not supported; use None or "
                         f"{RGB_ARRAY!r}")
    return render_mode


class EnvRenderer:
    """Renders an env's MuJoCo state when its render_mode is "rgb_array"."""

    def __init__(self, render_mode: str | None, camera: str = "follow",
                 width: int = WIDTH, height: int = HEIGHT) -> None:
        self.render_mode = check_render_mode(render_mode)
        self.camera, self.width, self.height = camera, width, height
        self._grabber: Any = None

    def render(self, model: Any, data: Any) -> np.ndarray | None:
        """(height, width, 3) uint8 of ``data``, or None when render_mode is None (gymnasium's
        contract for an env made without a render mode)."""
        if self.render_mode is None:
            return None
        if self._grabber is None:
            from petcat_sim.render import FrameGrabber  # GL only for envs that render

            self._grabber = FrameGrabber(model, self.width, self.height, camera=self.camera)
        return self._grabber.grab(data)

    def close(self) -> None:
        if self._grabber is not None:
            self._grabber.close()
            self._grabber = None
