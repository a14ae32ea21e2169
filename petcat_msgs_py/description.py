"""The robot description (URDF) and its forward kinematics, without ROS or MuJoCo.

The URDF is generated from the same Go1 facts as the simulator's MJCF
(``python scripts/write_urdf.py``, a test keeps the committed file in sync) and ships with the
contract, so a real Go1 driver publishes the same description and TF tree as the sim. This
module does what robot_state_publisher does: a transform per URDF joint from joint
positions, plus ``odom -> base_link`` from odometry.
"""

from __future__ import annotations

import importlib.resources
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from petcat_msgs_py.types import quat_to_matrix

URDF_RESOURCE = ("petcat_msgs_py", "urdf/petcat_go1.urdf")
ROBOT_DESCRIPTION = "/robot_description"
TF = "/tf"
TF_STATIC = "/tf_static"


def urdf_text() -> str:
    """The committed URDF of the petcat Go1 (package data)."""
    package, name = URDF_RESOURCE
    return importlib.resources.files(package).joinpath(name).read_text()


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) as a rotation matrix."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_to_rpy(rot: np.ndarray) -> np.ndarray:
    """Inverse of ``rpy_to_matrix`` (pitch in [-pi/2, pi/2])."""
    pitch = np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0))
    if abs(np.cos(pitch)) < 1e-9:  # gimbal lock: put all of the yaw into roll
        return np.array([np.arctan2(-rot[1, 2], rot[1, 1]), pitch, 0.0])
    return np.array([np.arctan2(rot[2, 1], rot[2, 2]), pitch, np.arctan2(rot[1, 0], rot[0, 0])])


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """Rotation matrix as a unit quaternion (w, x, y, z), w >= 0."""
    m = rot
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis / np.linalg.norm(axis)
    c, s = np.cos(angle), np.sin(angle)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str  # "revolute" or "fixed"
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class Transform:
    """One TF edge: the pose of ``child`` in ``parent``."""

    parent: str
    child: str
    translation: np.ndarray
    quat_wxyz: np.ndarray


@dataclass(frozen=True)
class RobotDescription:
    name: str
    root: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]

    @property
    def moving_joints(self) -> tuple[UrdfJoint, ...]:
        return tuple(j for j in self.joints if j.kind != "fixed")

    @property
    def fixed_joints(self) -> tuple[UrdfJoint, ...]:
        return tuple(j for j in self.joints if j.kind == "fixed")


def _vector(element: ET.Element | None, attribute: str, default: str) -> np.ndarray:
    text = element.get(attribute, default) if element is not None else default
    return np.array([float(v) for v in text.split()])


def parse_urdf(text: str) -> RobotDescription:
    """The link tree of a URDF; only revolute, continuous and fixed joints are supported."""
    root = ET.fromstring(text)
    links = tuple(link.get("name") for link in root.findall("link"))
    joints = []
    for joint in root.findall("joint"):
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "fixed"):
            raise ValueError(f"joint {joint.get('name')}: type {kind!r} is not supported")
        origin = joint.find("origin")
        joints.append(UrdfJoint(
            name=joint.get("name"), kind="fixed" if kind == "fixed" else "revolute",
            parent=joint.find("parent").get("link"), child=joint.find("child").get("link"),
            xyz=_vector(origin, "xyz", "0 0 0"), rpy=_vector(origin, "rpy", "0 0 0"),
            axis=_vector(joint.find("axis"), "xyz", "1 0 0")))
    children = {j.child for j in joints}
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise ValueError(f"a URDF needs exactly one root link, found {roots}")
    return RobotDescription(root.get("name"), roots[0], links, tuple(joints))


def joint_transform(joint: UrdfJoint, position: float = 0.0) -> Transform:
    rot = rpy_to_matrix(joint.rpy)
    if joint.kind != "fixed":
        rot = rot @ _axis_angle(joint.axis, position)
    return Transform(joint.parent, joint.child, joint.xyz.copy(), matrix_to_quat(rot))


def static_transforms(description: RobotDescription) -> list[Transform]:
    """The fixed joints' transforms (published once, on /tf_static)."""
    return [joint_transform(j) for j in description.fixed_joints]


def moving_transforms(description: RobotDescription,
                      positions: Mapping[str, float]) -> list[Transform]:
    """The moving joints' transforms at ``positions`` (joint name -> rad); all must be given."""
    missing = [j.name for j in description.moving_joints if j.name not in positions]
    if missing:
        raise KeyError(f"no position for joints {missing}")
    return [joint_transform(j, float(positions[j.name])) for j in description.moving_joints]


def compose(transforms: list[Transform], root: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World pose (position, rotation matrix) of every frame reachable from ``root``."""
    poses = {root: (np.zeros(3), np.eye(3))}
    pending = list(transforms)
    while pending:
        ready = [i for i, t in enumerate(pending) if t.parent in poses]
        if not ready:
            break
        for t in (pending[i] for i in ready):
            p, r = poses[t.parent]
            poses[t.child] = (p + r @ np.asarray(t.translation),
                              r @ quat_to_matrix(np.asarray(t.quat_wxyz)))
        pending = [t for i, t in enumerate(pending) if i not in ready]
    return poses
