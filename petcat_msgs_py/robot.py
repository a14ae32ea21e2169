"""Unitree Go1 constants shared by every tier: joint order, limits, timing, home pose.

One concept, one place: the model builder, the physics core, the skills and a real-robot
driver all read these numbers from here. Values are the Go1 facts (Unitree SDK order).
"""

from __future__ import annotations

import numpy as np

LEG_NAMES: tuple[str, ...] = ("FR", "FL", "RR", "RL")
JOINT_KINDS: tuple[str, ...] = ("hip", "thigh", "calf")
JOINT_NAMES: tuple[str, ...] = tuple(
    f"{leg}_{kind}_joint" for leg in LEG_NAMES for kind in JOINT_KINDS
)
NUM_JOINTS = len(JOINT_NAMES)

# Control and physics timing (docs/contract.md).
PHYSICS_DT = 0.004
CONTROL_DT = 0.02
SUBSTEPS = round(CONTROL_DT / PHYSICS_DT)
WATCHDOG_TIMEOUT = 0.1

# Per-joint limits, tiled over the four legs in JOINT_NAMES order.
_HIP_RANGE = (-0.863, 0.863)
_THIGH_RANGE = (-0.686, 4.501)
_CALF_RANGE = (-2.818, -0.888)
JOINT_LOWER = np.array([_HIP_RANGE[0], _THIGH_RANGE[0], _CALF_RANGE[0]] * 4)
JOINT_UPPER = np.array([_HIP_RANGE[1], _THIGH_RANGE[1], _CALF_RANGE[1]] * 4)
# The range a real Go1 may be commanded to (docs/real_go1.md, "Limits to enforce on
# hardware"): the intersection of the contract's range above and the Unitree SDK's
# (go1_const.h: hip +-1.047, thigh -0.663..2.966, calf -2.721..-0.837).
_HIP_ENFORCE = (-0.863, 0.863)
_THIGH_ENFORCE = (-0.663, 2.966)
_CALF_ENFORCE = (-2.721, -0.888)
ENFORCE_LOWER = np.array([_HIP_ENFORCE[0], _THIGH_ENFORCE[0], _CALF_ENFORCE[0]] * 4)
ENFORCE_UPPER = np.array([_HIP_ENFORCE[1], _THIGH_ENFORCE[1], _CALF_ENFORCE[1]] * 4)
# Peak joint torque (N m) and joint speed at which the motor has no torque left (rad/s):
# the <limit effort= velocity=> of Unitree's Go1 URDF (unitree_ros, go1_description).
# Commanded velocities beyond VELOCITY_LIMIT are bogus.
EFFORT_LIMIT = np.array([23.7, 23.7, 35.55] * 4)
VELOCITY_LIMIT = np.array([30.1, 30.1, 20.06] * 4)
_TORQUE_PER_SPEED = EFFORT_LIMIT / VELOCITY_LIMIT

# Gains a command may carry. Unitree's low-level API accepts more; we cap lower because
# nothing here needs more and a typo should not reach a motor. KD_MAX also keeps the sim
# stable: its explicit Euler integrator (what the walking teacher was trained with) chatters
# above kd ~ 6 on the Go1's light calves (measured: kd 8 holding a stand -> 13 rad/s jitter).
KP_MAX = 200.0
KD_MAX = 5.0
# Damping mode used by the watchdog (the real robot's safe mode): no stiffness, some damping.
DAMPING_KD = 2.0

# Standing pose (trunk z 0.278 m), FR FL RR RL x hip thigh calf.
HOME_POSE = np.array([0.1, 0.9, -1.8, -0.1, 0.9, -1.8, 0.1, 0.9, -1.8, -0.1, 0.9, -1.8])
HOME_TRUNK_HEIGHT = 0.278
# Belly on the floor, legs folded as far as a real Go1's calves go (-2.72 rad, inside the
# SDK's -2.721; the contract's own stop at -2.818 would fold them 0.1 rad further).
BELLY_POSE = np.array(
    [-0.35, 1.18, -2.72, 0.35, 1.18, -2.72, -0.38, 1.17, -2.72, 0.38, 1.17, -2.72]
)

# Position servo gains the walking teacher was trained with (its joint damping of 0.5 is
# part of the model, so its commands carry kd 0).
TEACHER_KP = 35.0

# The IMU sits off the trunk origin, unrotated (so imu_link and base_link share axes).
IMU_OFFSET = np.array([-0.01592, -0.06659, -0.00617])


def torque_limits(dq: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) joint torque the motors can give at joint speeds ``dq``.

    A DC motor's torque-speed line: full EFFORT_LIMIT at rest, falling linearly to none at
    VELOCITY_LIMIT in the direction of motion, and full EFFORT_LIMIT when braking against
    it (the form of Isaac Lab's ``DCMotor`` actuator, with saturation torque = peak torque).
    ``out``: two arrays to write the limits into (the physics does, every physics step).
    """
    lower, upper = out if out is not None else (np.empty(NUM_JOINTS), np.empty(NUM_JOINTS))
    slope_dq = _TORQUE_PER_SPEED * dq
    np.minimum(np.maximum(np.subtract(EFFORT_LIMIT, slope_dq, out=upper), 0.0, out=upper),
               EFFORT_LIMIT, out=upper)
    np.minimum(np.maximum(np.add(EFFORT_LIMIT, slope_dq, out=lower), 0.0, out=lower),
               EFFORT_LIMIT, out=lower)
    np.negative(lower, out=lower)
    return lower, upper


def outside_enforce_range(q: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Per joint: True where a target lies outside the range a real Go1 may be sent."""
    q = np.asarray(q, dtype=np.float64)
    return (q < ENFORCE_LOWER - tolerance) | (q > ENFORCE_UPPER + tolerance)


def stiff_targets_outside_enforce_range(q: np.ndarray, kp: np.ndarray) -> np.ndarray:
    """Per joint: True where a command holds a target (kp > 0) outside the range a real Go1
    may be sent. Targets of joints with kp 0 (damping) do nothing and do not count."""
    return outside_enforce_range(q) & (np.asarray(kp) > 0)


def leg_joint_index(leg: str, kind: str) -> int:
    """Index of one joint in JOINT_NAMES, e.g. leg_joint_index("RL", "calf") == 11."""
    return JOINT_NAMES.index(f"{leg}_{kind}_joint")

#: Goals, play targets and entities farther than this from odom (m) are not in the room.
MAX_GOAL_DISTANCE = 100.0
#: /cmd_vel limits |vx, vy, wz| (m/s, m/s, rad/s): the walk policy's command range.
MAX_CMD_VEL = np.array([1.5, 1.0, 1.5])
