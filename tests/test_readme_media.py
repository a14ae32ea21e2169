"""The follow camera films the robot wherever it walks; the README clip picks a lively part."""

from __future__ import annotations

import mujoco
import numpy as np

from petcat_msgs_py import robot
from petcat_sim.video import KinematicReplay
from petcat_tools.readme_media import liveliest_window


def test_the_follow_camera_moves_with_the_robot_not_the_room() -> None:
    replay = KinematicReplay()
    camera = mujoco.mj_name2id(replay.model, mujoco.mjtObj.mjOBJ_CAMERA, "follow")
    upright = np.array([1.0, 0.0, 0.0, 0.0])
    here = replay.pose(robot.HOME_POSE, np.array([0.0, 0.0, 0.3]), upright).cam_xpos[camera]
    here = here.copy()
    there = replay.pose(robot.HOME_POSE, np.array([1.5, -1.0, 0.3]), upright).cam_xpos[camera]
    # The furniture has mass: a camera tracking the whole model's centre of mass moved by
    # ~0.006 m here. This one keeps its offset from the robot.
    np.testing.assert_allclose(there - here, [1.5, -1.0, 0.0], atol=0.02)


def test_the_liveliest_window_is_where_the_trunk_travels_most() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    x = np.where(t < 12.0, 0.0, np.minimum(t - 12.0, 4.0))  # walks from 12 s to 16 s
    positions = np.stack([x, np.zeros_like(t), np.full_like(t, 0.3)], axis=1)
    start = liveliest_window(t, positions, seconds=4.0)
    assert 11.5 <= start <= 12.5
