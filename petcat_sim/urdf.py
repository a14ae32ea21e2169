"""The Go1's URDF, generated from the compiled MJCF so both describe the same robot.

Bodies become links (the trunk is ``base_link``), hinges become revolute joints with the
contract's limits, the IMU and foot sites become fixed frames (``imu_link``, ``FR_foot`` ...).
Rendered geoms become <visual>, colliding geoms <collision>; a capsule, which URDF viewers do
not draw, is written as a cylinder and two spheres. Write the committed copy with
``python scripts/write_urdf.py``.
"""

from __future__ import annotations

import pathlib
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from petcat_msgs_py import robot, topics
from petcat_msgs_py.description import URDF_RESOURCE, matrix_to_rpy
from petcat_msgs_py.types import quat_to_matrix
from petcat_sim.scene import load_model

ROBOT_NAME = "petcat_go1"
VISIBLE_GROUPS = (0, 1, 2)
INERTIA_TERMS = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2),
                 "izz": (2, 2)}
SITE_FRAMES = {"imu": topics.IMU_FRAME, **{leg: f"{leg}_foot" for leg in robot.LEG_NAMES}}


def _f(values: np.ndarray) -> str:
    return " ".join(f"{v:.8g}" if abs(v) > 1e-12 else "0" for v in np.atleast_1d(values))


def _origin(pos: np.ndarray, rot: np.ndarray) -> str:
    return f'<origin xyz="{_f(pos)}" rpy="{_f(matrix_to_rpy(rot))}"/>'


def _link_name(model: mujoco.MjModel, body: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
    return topics.BASE_FRAME if name == "trunk" else name


def _shapes(model: mujoco.MjModel, geom: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(URDF geometry element, position, rotation) pieces drawing one geom."""
    kind, size = mujoco.mjtGeom(int(model.geom_type[geom])), model.geom_size[geom]
    pos, rot = model.geom_pos[geom].copy(), quat_to_matrix(model.geom_quat[geom])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return [(f'<box size="{_f(2 * size)}"/>', pos, rot)]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [(f'<sphere radius="{_f(size[0])}"/>', pos, rot)]
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        pieces = [(f'<cylinder radius="{_f(size[0])}" length="{_f(2 * size[1])}"/>', pos, rot)]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            for end in (-1.0, 1.0):
                pieces.append((f'<sphere radius="{_f(size[0])}"/>',
                               pos + rot @ np.array([0.0, 0.0, end * size[1]]), rot))
        return pieces
    raise ValueError(f"geom {geom}: MuJoCo type {kind} has no URDF primitive")


def _link(model: mujoco.MjModel, body: int) -> str:
    lines = [f"  <link name={quoteattr(_link_name(model, body))}>"]
    if model.body_mass[body] > 0:
        rot = quat_to_matrix(model.body_iquat[body])
        inertia = rot @ np.diag(model.body_inertia[body]) @ rot.T
        lines += [
            "    <inertial>",
            f'      <origin xyz="{_f(model.body_ipos[body])}" rpy="0 0 0"/>',
            f'      <mass value="{_f(model.body_mass[body])}"/>',
            "      <inertia " + " ".join(
                f'{k}="{inertia[i, j]:.8g}"' for k, (i, j) in INERTIA_TERMS.items()) + "/>",
            "    </inertial>",
        ]
    for geom in np.flatnonzero(model.geom_bodyid == body):
        colour = _f(model.geom_rgba[geom])
        for shape, pos, rot in _shapes(model, int(geom)):
            if model.geom_group[geom] in VISIBLE_GROUPS:
                lines += ["    <visual>", f"      {_origin(pos, rot)}",
                          f"      <geometry>{shape}</geometry>",
                          f'      <material name="rgba {colour}"><color rgba="{colour}"/>'
                          "</material>", "    </visual>"]
            if model.geom_contype[geom] or model.geom_conaffinity[geom]:
                lines += ["    <collision>", f"      {_origin(pos, rot)}",
                          f"      <geometry>{shape}</geometry>", "    </collision>"]
    lines.append("  </link>")
    return "\n".join(lines)


def _revolute(model: mujoco.MjModel, body: int) -> str:
    joint = int(model.body_jntadr[body])
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    index = robot.JOINT_NAMES.index(name)
    parent = _link_name(model, int(model.body_parentid[body]))
    return "\n".join([
        f'  <joint name="{name}" type="revolute">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{_link_name(model, body)}"/>',
        f"    {_origin(model.body_pos[body], quat_to_matrix(model.body_quat[body]))}",
        f'    <axis xyz="{_f(model.jnt_axis[joint])}"/>',
        f'    <limit lower="{robot.JOINT_LOWER[index]:.6g}" upper="{robot.JOINT_UPPER[index]:.6g}" '
        f'effort="{robot.EFFORT_LIMIT[index]:.6g}" velocity="{robot.VELOCITY_LIMIT[index]:.6g}"/>',
        f'    <dynamics damping="{_f(model.dof_damping[model.jnt_dofadr[joint]])}" '
        f'friction="{_f(model.dof_frictionloss[model.jnt_dofadr[joint]])}"/>',
        "  </joint>",
    ])


def _site_frame(model: mujoco.MjModel, site: int, frame: str) -> str:
    parent = _link_name(model, int(model.site_bodyid[site]))
    return "\n".join([
        f'  <link name="{frame}"/>',
        f'  <joint name="{frame}_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{frame}"/>',
        f"    {_origin(model.site_pos[site], quat_to_matrix(model.site_quat[site]))}",
        "  </joint>",
    ])


def build_urdf() -> str:
    """URDF text of the petcat Go1, from the simulator's own model."""
    model = load_model("flat")
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
    bodies = [b for b in range(model.nbody) if model.body_rootid[b] == trunk]
    parts = [
        '<?xml version="1.0"?>',
        "<!-- Generated by petcat_sim/urdf.py from the petcat Go1 MJCF; do not edit by hand:",
        "     python scripts/write_urdf.py -->",
        f'<robot name="{ROBOT_NAME}">',
    ]
    parts += [_link(model, b) for b in bodies]
    parts += [_revolute(model, b) for b in bodies if b != trunk]
    for site in range(model.nsite):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if name in SITE_FRAMES:
            parts.append(_site_frame(model, site, SITE_FRAMES[name]))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def committed_urdf_path() -> pathlib.Path:
    """Where the contract package keeps its copy (the file ``description.urdf_text`` reads)."""
    package, name = URDF_RESOURCE
    return pathlib.Path(__import__(package).__file__).parent / name


def write_urdf(path: pathlib.Path | None = None) -> pathlib.Path:
    path = path or committed_urdf_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_urdf())
    return path
