"""Topic names, message types, frames and QoS kinds of the robot contract (docs/contract.md).

Plain data, no rclpy import: ``petcat_msgs_py.ros.qos`` turns the QoS kinds into rclpy profiles.
"""

from __future__ import annotations

from dataclasses import dataclass

from petcat_msgs_py import robot

JOINT_STATES = "/joint_states"
IMU = "/imu/data"
ODOM = "/odom"
CLOCK = "/clock"
MOTOR_COMMAND = "/petcat/motor_command"
SKILL = "/petcat/skill"
GOAL = "/petcat/goal"
CMD_VEL = "/cmd_vel"
ACTIVE_SKILL = "/petcat/active_skill"
MODE = "/petcat/mode"
MOOD = "/petcat/mood"
PLAY_TARGET = "/petcat/play_target"
PERSON = "/petcat/person"
TOUCH = "/petcat/touch"
ENTITIES = "/petcat/entities"
DIAGNOSTICS = "/diagnostics"

# REP 103/105 frames.
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
IMU_FRAME = "imu_link"

# Float64MultiArray layout labels of /petcat/motor_command (12 x 5, row-major). The row
# label lists the joints in order so a driver can check it commands the motors it thinks.
MOTOR_ROWS_LABEL = ",".join(robot.JOINT_NAMES)
MOTOR_COLUMNS_LABEL = "q,dq,kp,kd,tau"


@dataclass(frozen=True)
class Topic:
    name: str
    msg_type: str  # "package/Message"
    qos: str  # a key of petcat_msgs_py.ros.qos.PROFILES
    publisher: str
    subscribers: str


CONTRACT: tuple[Topic, ...] = (
    Topic(JOINT_STATES, "sensor_msgs/JointState", "sensor", "robot", "skills"),
    Topic(IMU, "sensor_msgs/Imu", "sensor", "robot", "skills, brain"),
    Topic(ODOM, "nav_msgs/Odometry", "sensor", "robot", "skills, brain"),
    Topic(CLOCK, "rosgraph_msgs/Clock", "clock", "sim", "all"),
    Topic(MOTOR_COMMAND, "std_msgs/Float64MultiArray", "command", "skills", "robot"),
    Topic(SKILL, "std_msgs/UInt8", "decision", "brain", "skills"),
    Topic(GOAL, "geometry_msgs/PointStamped", "decision", "brain", "skills"),
    Topic(CMD_VEL, "geometry_msgs/Twist", "default", "user", "skills"),
    Topic(ACTIVE_SKILL, "std_msgs/String", "latched", "skills", "all"),
    Topic(MODE, "std_msgs/String", "latched", "brain", "all"),
    Topic(MOOD, "std_msgs/Float32MultiArray", "default", "brain", "all"),
    Topic(PLAY_TARGET, "geometry_msgs/PointStamped", "sensor", "sim", "brain"),
    Topic(ENTITIES, "visualization_msgs/MarkerArray", "latched", "sim", "brain"),
    Topic(PERSON, "geometry_msgs/PointStamped", "sensor", "user", "brain"),
    Topic(TOUCH, "std_msgs/Float32", "default", "user", "brain"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/DiagnosticArray", "default", "every node", "all"),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in CONTRACT}

# Entity tags the sim publishes on /petcat/entities (marker namespace = tag).
ENTITY_TAGS: tuple[str, ...] = ("soft", "elevated", "warm", "play", "obstacle", "food")
