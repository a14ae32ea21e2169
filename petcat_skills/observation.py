"""The one observation function: what a policy sees, built from a contract ``RobotState``.

Training envs call it on the physics core's state; the skill executor calls it on the state
it decoded from /joint_states, /imu/data and /odom. Same function, same bytes (a test
proves it), so a policy never meets an input it was not trained on.
"""

from __future__ import annotations

import numpy as np

from petcat_msgs_py import robot
from petcat_msgs_py.types import RobotState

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
    return state.base.linear_velocity + np.cross(state.base.angular_velocity, robot.IMU_OFFSET)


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
