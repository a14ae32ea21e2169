"""What the live web view shows, as plain Python (no rclpy, no viser): the runner under
``bringup/web_view.py``'s node.

- ``RobotScene``: the project's own MJCF (``petcat_sim.scene``) posed from published state by
  MuJoCo's forward kinematics (``petcat_sim.video.KinematicReplay``: qpos from /odom and
  /joint_states, ``mj_kinematics``), read back as one world pose per drawable geom.
- ``MoodHistory``: the mood dims over the last ``window`` seconds.
- ``ModeTimeline``: the recent modes with how long each lasted.

Times are whatever clock the caller passes (the node passes wall seconds: it is a live view).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import mujoco
import numpy as np

from petcat_msgs_py import MOOD_LABELS
from petcat_sim.video import KinematicReplay

#: MuJoCo geom types the page can draw, by MuJoCo's enum value.
GEOM_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}
#: Geom groups MuJoCo's own viewer shows by default (0-2); group 3 holds the trunk's
#: collision cylinders, which the cat's coat covers and the viewer hides too.
VISIBLE_GROUPS = (0, 1, 2)


@dataclass(frozen=True)
class GeomShape:
    """A drawable geom: MuJoCo's type and size, its colour, and whether it ever moves."""

    index: int  # MuJoCo geom id
    name: str  # unique, usable as a scene-tree path component
    kind: str  # a value of GEOM_KINDS
    size: tuple[float, float, float]  # MuJoCo geom_size (half sizes, radius, half length)
    rgba: tuple[float, float, float, float]
    static: bool  # welded to the world: drawn once

    @property
    def rgb255(self) -> tuple[int, int, int]:
        return tuple(int(round(255 * max(0.0, min(1.0, c)))) for c in self.rgba[:3])


class RobotScene:
    """The living room and the cat, posed by MuJoCo forward kinematics."""

    def __init__(self, scene: str = "living_room") -> None:
        self.replay = KinematicReplay(scene)
        self.model = self.replay.model
        m = self.model
        shapes = []
        for g in range(m.ngeom):
            kind = GEOM_KINDS.get(int(m.geom_type[g]))
            if kind is None or int(m.geom_group[g]) not in VISIBLE_GROUPS:
                continue
            if float(m.geom_rgba[g][3]) <= 0.0:
                continue
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            body = int(m.geom_bodyid[g])
            shapes.append(GeomShape(
                index=g, name=f"{name}_{g}", kind=kind,
                size=tuple(float(s) for s in m.geom_size[g]),
                rgba=tuple(float(c) for c in m.geom_rgba[g]),
                # weldid 0: the body is rigidly attached to the world (no joint on the way).
                static=int(m.body_weldid[body]) == 0))
        self.shapes: tuple[GeomShape, ...] = tuple(shapes)
        self.static = tuple(s for s in self.shapes if s.static)
        self.moving = tuple(s for s in self.shapes if not s.static)
        self._moving_ids = np.array([s.index for s in self.moving], dtype=int)
        mujoco.mj_kinematics(m, self.replay.data)  # the model's initial pose until state comes

    def pose(self, joints: np.ndarray, base_position: np.ndarray,
             base_orientation_wxyz: np.ndarray, ball: np.ndarray | None = None) -> None:
        """Pose the model from one published state (joint positions in JOINT_NAMES order,
        the /odom base pose, the ball position if known)."""
        self.replay.pose(joints, base_position, base_orientation_wxyz, ball)

    def world_poses(self, shapes: tuple[GeomShape, ...] | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """(positions (n, 3), unit quaternions wxyz (n, 4)) of ``shapes`` (default: the
        moving ones) in the current pose, from MuJoCo's geom_xpos / geom_xmat."""
        d = self.replay.data
        ids = (self._moving_ids if shapes is None
               else np.array([s.index for s in shapes], dtype=int))
        positions = np.array(d.geom_xpos[ids], dtype=float).reshape(-1, 3)
        quats = np.empty((len(ids), 4))
        for row, g in enumerate(ids):
            mujoco.mju_mat2Quat(quats[row], d.geom_xmat[g])
        return positions, quats


class MoodHistory:
    """The mood vectors of the last ``window`` seconds, for a plot of seconds-ago vs value."""

    def __init__(self, window: float = 60.0) -> None:
        self.window = window
        self._samples: collections.deque[tuple[float, np.ndarray]] = collections.deque()

    def add(self, t: float, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.shape != (len(MOOD_LABELS),):
            raise ValueError(f"mood has {values.size} values, expected {len(MOOD_LABELS)}")
        if self._samples and t < self._samples[-1][0]:
            self._samples.clear()  # the clock went back: the old samples no longer line up
        self._samples.append((float(t), values.copy()))
        self._trim(t)

    def _trim(self, now: float) -> None:
        while self._samples and self._samples[0][0] < now - self.window:
            self._samples.popleft()

    def __len__(self) -> int:
        return len(self._samples)

    @property
    def latest(self) -> np.ndarray | None:
        return self._samples[-1][1] if self._samples else None

    def series(self, now: float) -> tuple[np.ndarray, ...]:
        """(seconds before ``now``, as values <= 0; then one array per mood dim), oldest
        first: the data tuple of a uPlot chart."""
        self._trim(now)
        if not self._samples:
            return (np.zeros(0),) + tuple(np.zeros(0) for _ in MOOD_LABELS)
        t = np.array([s[0] for s in self._samples]) - now
        v = np.array([s[1] for s in self._samples])
        return (t,) + tuple(v[:, i].copy() for i in range(v.shape[1]))


@dataclass
class ModeSpan:
    mode: str
    start: float
    end: float | None = None  # None: the current mode

    def duration(self, now: float) -> float:
        return max(0.0, (self.end if self.end is not None else now) - self.start)


class ModeTimeline:
    """The last ``keep`` modes, each with when it began and how long it lasted."""

    def __init__(self, keep: int = 12) -> None:
        self.spans: collections.deque[ModeSpan] = collections.deque(maxlen=keep)
        self.changes = 0

    @property
    def current(self) -> str | None:
        return self.spans[-1].mode if self.spans else None

    def on_mode(self, t: float, mode: str) -> None:
        """A mode heard at ``t``; a repeat of the current mode (a latched re-send) is no
        change."""
        if mode == self.current:
            return
        if self.spans:
            self.spans[-1].end = max(t, self.spans[-1].start)
        self.spans.append(ModeSpan(mode, t))
        self.changes += 1

    def markdown(self, now: float) -> str:
        """Newest first: ``| mode | for |`` rows, the current one marked."""
        if not self.spans:
            return "*no /petcat/mode heard yet*"
        rows = ["| mode | for |", "|---|---|"]
        for span in reversed(self.spans):
            here = " (now)" if span.end is None else ""
            rows.append(f"| {span.mode}{here} | {span.duration(now):.1f} s |")
        return "\n".join(rows)
