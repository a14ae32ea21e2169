"""The one observation function and its mirror, the one action decoder: what a policy sees,
built from a contract ``RobotState``, and the motor command its action means.

Training envs call them on the physics core's state; the skill executor calls them on the
state it decoded from /joint_states, /imu/data and /odom. Same functions, same bytes (a test
proves it), so a policy never meets an input it was not trained on, and its action means
the same command in training and on the robot.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import MotorCommand, RobotState

#: Names and sizes of the proprioceptive blocks, in order (the walk teacher's layout).
PROPRIO_LAYOUT: tuple[tuple[str, int], ...] = (
    ("imu_linear_velocity", 3),
    ("gyro", 3),
    ("projected_gravity", 3),
    ("joint_position_offset", robot.NUM_JOINTS),
    ("joint_velocity", robot.NUM_JOINTS),
    ("last_action", robot.NUM_JOINTS),
)
PROPRIO_SIZE = sum(n for _, n in PROPRIO_LAYOUT)


def imu_linear_velocity(state: RobotState) -> np.ndarray:
    """Body-frame velocity of the IMU point: v_base + omega x r_imu (imu_link = base axes)."""
    w, r = state.base.angular_velocity, robot.IMU_OFFSET
    # w x r written out: the products np.cross forms, at a tenth of its cost (every tick)
    return state.base.linear_velocity + np.array([w[1] * r[2] - w[2] * r[1],
                                                  w[2] * r[0] - w[0] * r[2],
                                                  w[0] * r[1] - w[1] * r[0]])


def build_observation(
    state: RobotState,
    last_action: np.ndarray,
    command: np.ndarray,
    default_pose: np.ndarray = robot.HOME_POSE,
    imu_velocity: np.ndarray | None = None,
) -> np.ndarray:
    """float32 vector: PROPRIO_LAYOUT blocks followed by ``command`` (any length).

    ``imu_velocity`` is the first block when given (the velocity estimator's output, what a
    real Go1 has); without it the block comes from the state's odometry twist (the sim's
    ground truth)."""
    return np.concatenate(
        [
            imu_linear_velocity(state) if imu_velocity is None else imu_velocity,
            state.imu.angular_velocity,
            state.projected_gravity,
            state.joints.position - default_pose,
            state.joints.velocity,
            np.asarray(last_action, dtype=np.float64),
            np.asarray(command, dtype=np.float64),
        ]
    ).astype(np.float32)


class ActionDecoder:
    """A policy action -> its motor command: q* = ``default_pose`` + ``scale`` * action,
    clipped to the contract's joint range, with fixed gains."""

    def __init__(self, default_pose: np.ndarray, scale: float, kp: float | np.ndarray,
                 kd: float | np.ndarray) -> None:
        self.default_pose = np.asarray(default_pose, dtype=np.float64)
        self.scale = float(scale)
        self.kp = np.broadcast_to(np.asarray(kp, dtype=np.float64), (robot.NUM_JOINTS,))
        self.kd = np.broadcast_to(np.asarray(kd, dtype=np.float64), (robot.NUM_JOINTS,))

    def joint_targets(self, action: np.ndarray) -> np.ndarray:
        """q* of ``action`` before the range clip."""
        return self.default_pose + self.scale * np.asarray(action, dtype=np.float64)

    def command(self, action: np.ndarray) -> MotorCommand:
        q = np.clip(self.joint_targets(action), robot.JOINT_LOWER, robot.JOINT_UPPER)
        return MotorCommand.create(q=q, kp=self.kp, kd=self.kd)
