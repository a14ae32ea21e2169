"""Offscreen frames of the sim (EGL or OSMesa, no display needed), e.g. for videos::

    from petcat_sim.render import FrameGrabber
    with FrameGrabber(core.model, 640, 480, camera="follow") as grab:
        rgb = grab(core.data)          # (480, 640, 3) uint8

Shadows and reflections are off: about 10 frames/s at 640x480 here instead of 2 (measured
here). The scene defines the cameras "overview" (the whole room) and "follow" (tracks
the trunk). MUJOCO_GL is read when mujoco is first imported, so this module sets it to
``egl`` when unset before importing mujoco; if mujoco was imported earlier without it, the
grabber still creates its own EGL (then OSMesa) context rather than the default GLFW one.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

CAMERAS = ("overview", "follow")


class RenderUnavailableError(RuntimeError):
    """No OpenGL backend could be created (install libegl1 libgl1-mesa-dri or libosmesa6)."""


def _make_gl_context(width: int, height: int) -> object:
    """An offscreen GL context: the MUJOCO_GL backend, else EGL, else OSMesa."""
    wanted = os.environ.get("MUJOCO_GL", "egl").lower()
    order = [wanted] + [b for b in ("egl", "osmesa") if b != wanted]
    errors = []
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            elif backend == "osmesa":
                from mujoco.osmesa import GLContext
            elif backend == "glfw":
                from mujoco.glfw import GLContext
            else:
                continue
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx
        except Exception as exc:  # each backend fails in its own way (ImportError, GLError..)
            errors.append(f"{backend}: {exc!r}")
    raise RenderUnavailableError(
        "no offscreen OpenGL backend could be created (" + "; ".join(errors) + "). Install "
        "Debian's libegl1 libgl1-mesa-dri (MUJOCO_GL=egl) or libosmesa6 (MUJOCO_GL=osmesa)."
    )


class FrameGrabber:
    """Renders ``data`` of ``model`` from a named camera into an RGB uint8 array."""

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480,
                 camera: str = "overview") -> None:
        off_w, off_h = model.vis.global_.offwidth, model.vis.global_.offheight
        if not (0 < width <= off_w and 0 < height <= off_h):
            raise ValueError(f"frame {width}x{height} must fit the model's offscreen buffer "
                             f"{off_w}x{off_h} (<visual><global offwidth/offheight>)")
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"unknown camera {camera!r}; the model has {names}")
        self.model, self.width, self.height = model, width, height
        self._gl = _make_gl_context(width, height)
        self._scene = mujoco.MjvScene(model, maxgeom=10_000)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = self.camera_id
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    def grab(self, data: mujoco.MjData) -> np.ndarray:
        """The current frame, (height, width, 3) uint8, top row first (a fresh array)."""
        if self._gl is None:
            raise RuntimeError("FrameGrabber is closed")
        self._gl.make_current()  # the context may have been current in another thread
        mujoco.mjv_updateScene(self.model, data, self._option, None, self._camera,
                               mujoco.mjtCatBit.mjCAT_ALL, self._scene)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return np.flipud(self._pixels).copy()

    __call__ = grab

    def close(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None

    def __enter__(self) -> FrameGrabber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
