"""petcat_msgs_py: the robot contract in code (docs/contract.md).

Plain-Python types and constants import without rclpy::

    from petcat_msgs_py import MotorCommand, RobotState, SkillId, Mode, robot, topics

ROS message conversion lives in ``petcat_msgs_py.ros.codec`` and QoS in ``petcat_msgs_py.ros.qos``
(both need rclpy and the common interfaces).
"""

from petcat_msgs_py import errors, robot, topics
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.types import (
    ACTIVE_SKILLS,
    MOOD_LABELS,
    BaseSample,
    ImuSample,
    JointSample,
    Mode,
    Mood,
    MotorCommand,
    RobotState,
    SkillId,
    projected_gravity,
    quat_to_matrix,
    yaw_of,
)

__all__ = [
    "ACTIVE_SKILLS",
    "MOOD_LABELS",
    "BaseSample",
    "ContractError",
    "ImuSample",
    "JointSample",
    "Mode",
    "Mood",
    "MotorCommand",
    "RobotState",
    "SkillId",
    "errors",
    "projected_gravity",
    "quat_to_matrix",
    "robot",
    "topics",
    "yaw_of",
]
