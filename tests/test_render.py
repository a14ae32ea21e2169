"""Offscreen frame grabs from the scene's cameras (EGL/OSMesa, no display)."""

from __future__ import annotations

import numpy as np
import pytest

from petcat_sim.physics import PhysicsCore
from petcat_sim.render import CAMERAS, FrameGrabber, RenderUnavailableError


@pytest.fixture(scope="module")
def core() -> PhysicsCore:
    return PhysicsCore()


def _grabber(core: PhysicsCore, camera: str, width: int = 320, height: int = 240):
    try:
        return FrameGrabber(core.model, width, height, camera)
    except RenderUnavailableError as exc:
        pytest.skip(f"no offscreen GL backend on this machine: {exc}")


@pytest.mark.parametrize("camera", CAMERAS)
def test_frame_is_rgb_and_not_blank(core, camera):
    with _grabber(core, camera) as grab:
        frame = grab(core.data)
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0, "a blank or single-colour frame"
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


def test_overview_sees_the_robot_move(core):
    with _grabber(core, "overview") as grab:
        core.reset(xy=(0.0, 0.0))
        first = grab(core.data).astype(int)
        core.reset(xy=(1.0, -1.0))
        moved = grab(core.data).astype(int)
        core.reset()
    assert np.abs(first - moved).mean() > 0.5, "moving the robot must change the overview"


def test_bad_size_and_camera_are_clear_errors(core):
    with pytest.raises(ValueError, match="offscreen buffer"):
        FrameGrabber(core.model, 4000, 3000)
    with pytest.raises(ValueError, match="unknown camera 'nope'"):
        FrameGrabber(core.model, 64, 48, camera="nope")
