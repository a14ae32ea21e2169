"""The project's own Unitree Go1 MJCF, authored in code from the Go1's physical facts.

One leg is described once (front-right) and mirrored: hips mirror front/back and left/right,
thighs mirror left/right only, calves are identical on every leg (that is how the Go1's
link inertias are laid out). Collision primitives are the full-collision set: trunk
cylinders, hip cylinders, three thigh and two calf capsules per leg and a foot sphere.
Motors are plain torque actuators whose PD law is written by the physics core each control
step (tau = kp (q* - q) + kd (dq* - dq) + tau_ff, clipped to the effort limits).

A cat look (ginger coat, head, ears, tail) is drawn with massless visual geoms only; it
changes neither inertia nor contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import quat_to_matrix

# --- trunk -------------------------------------------------------------------------------
TRUNK_MASS = 5.204
TRUNK_COM = (0.0223, 0.002, -0.0005)
TRUNK_INERTIA_QUAT = (-0.0034209, 0.7052041, 0.0001067, 0.7089961)
TRUNK_DIAG_INERTIA = (0.0716565, 0.0630105, 0.0168101)
TRUNK_CYLINDER = (0.058, 0.125)  # radius, half-length, axis along x, at y = +-0.04
START_HEIGHT = 0.445

HIP_OFFSET = (0.1881, 0.04675)  # |x|, |y| of the hip joints in the trunk frame
THIGH_OFFSET_Y = 0.08
LINK_LENGTH = 0.213  # thigh and calf


@dataclass(frozen=True)
class LinkInertia:
    mass: float
    com: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    diag: tuple[float, float, float]

    def full(self, mirror_x: bool, mirror_y: bool) -> tuple[np.ndarray, np.ndarray]:
        """(com, 3x3 inertia) of this link mirrored through the chosen body planes."""
        m = np.diag([-1.0 if mirror_x else 1.0, -1.0 if mirror_y else 1.0, 1.0])
        rot = quat_to_matrix(np.array(self.quat))
        inertia = rot @ np.diag(self.diag) @ rot.T
        return m @ np.array(self.com), m @ inertia @ m


# Front-right leg facts.
HIP = LinkInertia(
    0.68, (-0.0049166, 0.0076261, -8.86e-05),
    (0.507341, 0.514169, 0.495027, 0.482891), (0.0007341, 0.0004684, 0.0003987),
)
THIGH = LinkInertia(
    1.009, (-0.0030472, 0.019315, -0.0305004),
    (0.6524298, -0.0272313, 0.0775126, 0.7533828), (0.0047872, 0.004609, 0.0007093),
)
CALF = LinkInertia(
    0.195862, (0.0042986, 0.0009767, -0.146197),
    (0.6912463, 0.0035747, 0.0051112, 0.7225923), (0.0014977, 0.0014847, 3.58e-05),
)

ARMATURE = 0.005
JOINT_DAMPING = 0.5
FRICTION_LOSS = {"hip": 0.3, "thigh": 0.3, "calf": 1.0}

# Collision capsules of a thigh and a calf: (name, radius, half-length, pos, quat).
THIGH_CAPSULES = (
    ("thigh1", 0.015, 0.08, (-0.02, 0.0, -0.08), (1.0, 0.0, 0.0, 0.0)),
    ("thigh2", 0.015, 0.0509902, (-0.01, 0.0, -0.05), (0.9951333, 0.0, 0.0985376, 0.0)),
    ("thigh3", 0.015, 0.0223607, (-0.01, 0.0, -0.18), (0.973249, 0.0, -0.2297529, 0.0)),
)
CALF_CAPSULES = (
    ("calf1", 0.01, 0.0657647, (0.01, 0.0, -0.065), (0.9970887, 0.0, -0.0762506, 0.0)),
    ("calf2", 0.01, 0.0364005, (0.01, 0.0, -0.165), (0.9903343, 0.0, 0.1387012, 0.0)),
)
HIP_CYLINDER = (0.046, 0.02, 0.045)  # radius, half-length, |y| offset; axis along y
FOOT_RADIUS = 0.023

BODY_FRICTION = "1.0 0.005 0.0001"
SOLIMP = "0.9 0.95 0.001 0.5 2"
FOOT_SOLIMP = "0.9 0.95 0.023 0.5 2"

COAT = "0.85 0.52 0.22 1"
COAT_DARK = "0.55 0.30 0.12 1"
LEG_COLOR = "0.25 0.22 0.20 1"


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.asarray(values).reshape(-1))


def _inertial(link: LinkInertia, mirror_x: bool, mirror_y: bool) -> str:
    com, i = link.full(mirror_x, mirror_y)
    full = (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])
    return f'<inertial pos="{_fmt(com)}" mass="{link.mass}" fullinertia="{_fmt(full)}"/>'


def _joint(leg: str, kind: str, axis: str) -> str:
    j = robot.leg_joint_index(leg, kind)
    return (
        f'<joint name="{leg}_{kind}_joint" axis="{axis}" '
        f'range="{robot.JOINT_LOWER[j]} {robot.JOINT_UPPER[j]}" armature="{ARMATURE}" '
        f'damping="{JOINT_DAMPING}" frictionloss="{FRICTION_LOSS[kind]}"/>'
    )


def _capsules(prefix: str, capsules: tuple, color: str) -> str:
    return "\n".join(
        f'<geom name="{prefix}_{name}" class="collision" type="capsule" '
        f'size="{r} {h}" pos="{_fmt(pos)}" quat="{_fmt(q)}" rgba="{color}"/>'
        for name, r, h, pos, q in capsules
    )


def _leg(leg: str) -> str:
    front, left = leg[0] == "F", leg[1] == "L"
    sx, sy = (1 if front else -1), (1 if left else -1)
    p = leg.lower()
    return f"""
<body name="{leg}_hip" pos="{sx * HIP_OFFSET[0]} {sy * HIP_OFFSET[1]} 0">
  {_inertial(HIP, mirror_x=not front, mirror_y=left)}
  {_joint(leg, "hip", "1 0 0")}
  <geom name="{p}_hip" class="collision" type="cylinder"
        size="{HIP_CYLINDER[0]} {HIP_CYLINDER[1]}" pos="0 {sy * HIP_CYLINDER[2]} 0"
        quat="0.7071068 0.7071068 0 0" rgba="{COAT_DARK}"/>
  <body name="{leg}_thigh" pos="0 {sy * THIGH_OFFSET_Y} 0">
    {_inertial(THIGH, mirror_x=False, mirror_y=left)}
    {_joint(leg, "thigh", "0 1 0")}
    {_capsules(p, THIGH_CAPSULES, COAT)}
    <body name="{leg}_calf" pos="0 0 {-LINK_LENGTH}">
      {_inertial(CALF, mirror_x=False, mirror_y=False)}
      {_joint(leg, "calf", "0 1 0")}
      {_capsules(p, CALF_CAPSULES, LEG_COLOR)}
      <geom name="{leg}" class="foot" size="{FOOT_RADIUS}" pos="0 0 {-LINK_LENGTH}"/>
      <site name="{leg}" pos="0 0 {-LINK_LENGTH}" size="0.01"/>
    </body>
  </body>
</body>"""


def _cat_look() -> str:
    """Massless visual geoms: coat, head, ears, tail."""
    return f"""
<geom class="look" type="box" size="0.19 0.075 0.056" rgba="{COAT}"/>
<geom class="look" type="box" size="0.16 0.077 0.01" pos="-0.02 0 0.05" rgba="{COAT_DARK}"/>
<geom class="look" type="sphere" size="0.065" pos="0.25 0 0.045" rgba="{COAT}"/>
<geom class="look" type="sphere" size="0.03" pos="0.305 0 0.03" rgba="0.95 0.85 0.75 1"/>
<geom class="look" type="box" size="0.012 0.02 0.028" pos="0.245 0.035 0.11"
      euler="0.35 0 0" rgba="{COAT_DARK}"/>
<geom class="look" type="box" size="0.012 0.02 0.028" pos="0.245 -0.035 0.11"
      euler="-0.35 0 0" rgba="{COAT_DARK}"/>
<geom class="look" type="sphere" size="0.009" pos="0.305 0.025 0.065" rgba="0.2 0.6 0.2 1"/>
<geom class="look" type="sphere" size="0.009" pos="0.305 -0.025 0.065" rgba="0.2 0.6 0.2 1"/>
<geom class="look" type="capsule" size="0.014" fromto="-0.19 0 0.03 -0.33 0 0.2"
      rgba="{COAT}"/>
<geom class="look" type="capsule" size="0.013" fromto="-0.33 0 0.2 -0.36 0 0.31"
      rgba="{COAT_DARK}"/>"""


def _motors() -> str:
    rows = []
    for j, name in enumerate(robot.JOINT_NAMES):
        limit = robot.EFFORT_LIMIT[j]
        # gain 1 on ctrl, affine bias -kp q - kd dq: the core writes kp/kd into biasprm and
        # kp q* + kd dq* + tau_ff into ctrl; forcerange does the motor-driver clipping.
        rows.append(
            f'<general name="{name[:-6]}" joint="{name}" gaintype="fixed" gainprm="1" '
            f'biastype="affine" biasprm="0 0 0" ctrllimited="false" forcelimited="true" '
            f'forcerange="{-limit} {limit}"/>'
        )
    return "\n".join(rows)


def _sensors() -> str:
    return """
<gyro name="gyro" site="imu"/>
<accelerometer name="accelerometer" site="imu"/>
<velocimeter name="local_linvel" site="imu"/>
<framequat name="orientation" objtype="site" objname="imu"/>"""


def go1_defaults() -> str:
    """<default> classes used by the Go1 body (collision, foot, look)."""
    return f"""
<default class="go1">
  <default class="collision">
    <geom contype="1" conaffinity="1" condim="1" friction="{BODY_FRICTION}"
          solimp="{SOLIMP}" group="0"/>
  </default>
  <default class="foot">
    <geom type="sphere" contype="1" conaffinity="1" condim="3" friction="{BODY_FRICTION}"
          solimp="{FOOT_SOLIMP}" rgba="0.1 0.1 0.1 1" group="0"/>
  </default>
  <default class="look">
    <geom contype="0" conaffinity="0" density="0" group="1"/>
  </default>
</default>"""


def go1_body(pos: tuple[float, float, float] = (0.0, 0.0, START_HEIGHT)) -> str:
    """The <body name="trunk"> element with its legs, IMU and head sites."""
    r, h = TRUNK_CYLINDER
    legs = "".join(_leg(leg) for leg in robot.LEG_NAMES)
    return f"""
<body name="trunk" pos="{_fmt(pos)}" childclass="go1">
  <freejoint name="base"/>
  <inertial pos="{_fmt(TRUNK_COM)}" mass="{TRUNK_MASS}" quat="{_fmt(TRUNK_INERTIA_QUAT)}"
            diaginertia="{_fmt(TRUNK_DIAG_INERTIA)}"/>
  <geom name="trunk_right" class="collision" type="cylinder" size="{r} {h}" pos="0 -0.04 0"
        quat="0.7071068 0 0.7071068 0" group="3"/>
  <geom name="trunk_left" class="collision" type="cylinder" size="{r} {h}" pos="0 0.04 0"
        quat="0.7071068 0 0.7071068 0" group="3"/>
  {_cat_look()}
  <site name="imu" pos="{_fmt(robot.IMU_OFFSET)}" size="0.01"/>
  <site name="head" pos="0.3 0 0" size="0.01"/>
  <!-- trackcom follows the subtree of the body it is in: here the robot, not the room's
       furniture (a worldbody camera tracked the whole model's centre of mass) -->
  <camera name="follow" mode="trackcom" pos="0.8 -1.4 0.355"
          xyaxes="0.87 0.5 0 -0.2 0.35 0.92"/>
  {legs}
</body>"""


def go1_actuators_and_sensors() -> str:
    return f"<actuator>{_motors()}</actuator>\n<sensor>{_sensors()}</sensor>"


# Physics options the walking teacher was trained with: Euler, explicit joint damping
# (eulerdamp off), one solver iteration, dt 0.004.
OPTION = (
    f'<option timestep="{robot.PHYSICS_DT}" iterations="1" ls_iterations="5" '
    'integrator="Euler"><flag eulerdamp="disable"/></option>'
)
