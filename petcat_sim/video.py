"""Videos of a run, rebuilt from the robot's published state (no access to the sim needed).

``KinematicReplay`` poses the project's model from a joint sample, a base pose and the ball
position (mj_kinematics, no dynamics), so the same code films the sim, a recorded MCAP or a
real robot's /joint_states + /odom. ``Mp4Writer`` encodes RGB frames with PyAV (H.264).
"""

from __future__ import annotations

import pathlib

import mujoco
import numpy as np

from petcat_msgs_py import robot
from petcat_sim import scene as scene_mod


class KinematicReplay:
    """An MjModel/MjData pair posed from published state."""

    def __init__(self, scene: str = "living_room") -> None:
        self.model = scene_mod.load_model(scene)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.joint(n).qposadr[0] for n in robot.JOINT_NAMES])
        self._base = m.joint("base").qposadr[0]
        try:
            self._ball = m.joint("ball").qposadr[0]
        except KeyError:
            self._ball = None

    def pose(
        self,
        joints: np.ndarray,
        base_position: np.ndarray,
        base_orientation_wxyz: np.ndarray,
        ball: np.ndarray | None = None,
    ) -> mujoco.MjData:
        d = self.data
        d.qpos[self._qadr] = joints
        d.qpos[self._base:self._base + 3] = base_position
        d.qpos[self._base + 3:self._base + 7] = base_orientation_wxyz
        if ball is not None and self._ball is not None:
            d.qpos[self._ball:self._ball + 3] = ball
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)  # subtree centres of mass: what trackcom follows
        mujoco.mj_camlight(self.model, d)  # tracking cameras follow the trunk
        return d


class Mp4Writer:
    """H.264 MP4 from (height, width, 3) uint8 frames at a fixed frame rate."""

    def __init__(self, path: pathlib.Path, width: int, height: int, fps: int = 20) -> None:
        import av  # the "record" extra

        self.path = pathlib.Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._container = av.open(str(self.path), mode="w")
        self._stream = self._container.add_stream("libx264", rate=fps)
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = "yuv420p"
        self._av = av
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()

    @property
    def duration(self) -> float:
        return self.frames / self.fps
