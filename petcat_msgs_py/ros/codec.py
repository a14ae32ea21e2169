"""Encode contract types into standard ROS messages and decode + validate them back.

Every ``decode_*`` raises a ``ContractError`` subclass naming the problem; nodes turn it into
a warning and a /diagnostics count, never a crash. Decoders accept any object with the
message's attributes and never trust its types.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import (
    Float32,
    Float32MultiArray,
    Float64MultiArray,
    MultiArrayDimension,
    MultiArrayLayout,
    String,
    UInt8,
)

from petcat_msgs_py import robot, topics
from petcat_msgs_py.errors import (
    ContractError,
    FrameError,
    JointNameError,
    LayoutError,
    NonFiniteError,
    RangeError,
    UnknownIdError,
)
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
    as_vector,
)

# --------------------------------------------------------------------------- time


def stamp_to_msg(t: float) -> Time:
    """Seconds -> builtin_interfaces/Time (negative times clamp to 0)."""
    t = max(0.0, float(t))
    sec = int(math.floor(t))
    nanosec = int(round((t - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return Time(sec=sec, nanosec=nanosec)


def stamp_from_msg(stamp: object) -> float:
    try:
        return float(stamp.sec) + float(stamp.nanosec) * 1e-9
    except (AttributeError, TypeError, ValueError):
        raise ContractError("header.stamp is not a builtin_interfaces/Time") from None


def _checked_stamp(header: object, what: str) -> float:
    """``header.stamp`` in seconds; a negative time or nanosec >= 1e9 is a RangeError (a
    robot clock never reads that, and such a stamp would pass any staleness check)."""
    try:
        sec, nanosec = int(header.stamp.sec), int(header.stamp.nanosec)
    except (AttributeError, TypeError, ValueError):
        raise ContractError(f"{what}: header.stamp is not a builtin_interfaces/Time") from None
    if sec < 0 or not 0 <= nanosec < 1_000_000_000:
        raise RangeError(f"{what}: header.stamp (sec {sec}, nanosec {nanosec}) is not a valid "
                         "time: sec must be >= 0 and nanosec in [0, 1e9)")
    return sec + nanosec * 1e-9


def _quat_from_msg(q: object, what: str) -> np.ndarray:
    """geometry_msgs/Quaternion (x, y, z, w) -> unit (w, x, y, z)."""
    try:
        wxyz = as_vector([q.w, q.x, q.y, q.z], 4, what)
    except AttributeError:
        raise ContractError(f"{what}: not a geometry_msgs/Quaternion") from None
    norm = float(np.linalg.norm(wxyz))
    if abs(norm - 1.0) > 1e-3:
        raise RangeError(f"{what}: quaternion norm {norm:.4g} is not 1; normalise it")
    return wxyz / norm


def _set_quat(q_msg: object, wxyz: np.ndarray) -> None:
    q_msg.w, q_msg.x, q_msg.y, q_msg.z = (float(v) for v in wxyz)


def _vec3(v: object, what: str) -> np.ndarray:
    try:
        return as_vector([v.x, v.y, v.z], 3, what)
    except AttributeError:
        raise ContractError(f"{what}: not a geometry_msgs/Vector3 or Point") from None


def _set_vec3(v_msg: object, values: np.ndarray) -> None:
    v_msg.x, v_msg.y, v_msg.z = (float(v) for v in values)


# Plausibility bounds on robot state: far beyond anything a Go1 or the sim reports (a
# falling robot included), so only absurd values trip them (wrong units, uninitialised
# memory, an overflow upstream). Finite but absurd values must not reach a policy.
JOINT_POSITION_MARGIN = 1.0  # rad beyond the joint limits
MAX_JOINT_VELOCITY = 1e3  # rad/s
MAX_JOINT_EFFORT = 1e3  # Nm
MAX_ANGULAR_VELOCITY = 1e3  # rad/s
MAX_ACCELERATION = 1e5  # m/s^2
MAX_ODOM_DISTANCE = 1e4  # m from the odom origin
MAX_LINEAR_VELOCITY = 1e2  # m/s


def _check_magnitude(values: np.ndarray, limit: float, what: str) -> np.ndarray:
    worst = float(np.max(np.abs(values))) if values.size else 0.0
    if worst > limit:
        raise RangeError(f"{what}: |value| {worst:.4g} exceeds the plausible {limit:g}; check "
                         "units and the sender")
    return values


def _check_frame(header: object, expected: str, what: str) -> None:
    frame = getattr(header, "frame_id", None)
    if frame != expected:
        raise FrameError(f"{what}: frame_id {frame!r}, expected {expected!r}")


# --------------------------------------------------------------------------- motor command


def encode_motor_command(cmd: MotorCommand) -> Float64MultiArray:
    """12 x 5 row-major matrix, rows in JOINT_NAMES order, columns q, dq, kp, kd, tau."""
    n, k = robot.NUM_JOINTS, len(MotorCommand.FIELDS)
    layout = MultiArrayLayout(
        dim=[
            MultiArrayDimension(label=topics.MOTOR_ROWS_LABEL, size=n, stride=n * k),
            MultiArrayDimension(label=topics.MOTOR_COLUMNS_LABEL, size=k, stride=k),
        ],
        data_offset=0,
    )
    return Float64MultiArray(layout=layout, data=cmd.as_matrix().reshape(-1).tolist())


def decode_motor_command(msg: object) -> MotorCommand:
    n, k = robot.NUM_JOINTS, len(MotorCommand.FIELDS)
    try:
        dims = list(msg.layout.dim)
        offset = int(msg.layout.data_offset)
        data = msg.data
    except (AttributeError, TypeError, ValueError):
        raise LayoutError("motor command: not a std_msgs/Float64MultiArray") from None
    expected = [(topics.MOTOR_ROWS_LABEL, n, n * k), (topics.MOTOR_COLUMNS_LABEL, k, k)]
    got = [(d.label, int(d.size), int(d.stride)) for d in dims]
    if dims and dims[0].label != topics.MOTOR_ROWS_LABEL:
        names = dims[0].label.split(",")
        unknown = [j for j in names if j not in robot.JOINT_NAMES]
        if unknown or len(names) == n:
            raise JointNameError(
                f"motor command rows name joints {unknown or names}; the contract's rows are "
                f"{list(robot.JOINT_NAMES)} in that order"
            )
    if got != expected or offset != 0:
        raise LayoutError(
            f"motor command layout {got} (offset {offset}) is not the contract's {expected}; "
            "build it with petcat_msgs_py.ros.codec.encode_motor_command"
        )
    flat = as_vector(data, n * k, "motor command data")
    m = flat.reshape(n, k)
    return MotorCommand.validated(**{f: m[:, i] for i, f in enumerate(MotorCommand.FIELDS)})


# --------------------------------------------------------------------------- robot state


def encode_joint_state(state: RobotState) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp_to_msg(state.stamp)
    msg.header.frame_id = topics.BASE_FRAME
    msg.name = list(robot.JOINT_NAMES)
    msg.position = state.joints.position.tolist()
    msg.velocity = state.joints.velocity.tolist()
    msg.effort = state.joints.effort.tolist()
    return msg


def decode_joint_state(msg: object) -> tuple[float, JointSample]:
    """Returns (stamp, sample) in JOINT_NAMES order; joints may arrive in any order."""
    n = robot.NUM_JOINTS
    try:
        names = [str(x) for x in msg.name]
        header = msg.header
        position, velocity, effort = msg.position, msg.velocity, msg.effort
    except (AttributeError, TypeError):
        raise ContractError("joint state: not a sensor_msgs/JointState") from None
    unknown = sorted(set(names) - set(robot.JOINT_NAMES))
    if unknown:
        raise JointNameError(
            f"joint state: unknown joint names {unknown}; expected {list(robot.JOINT_NAMES)}"
        )
    if len(names) != n or len(set(names)) != n:
        missing = sorted(set(robot.JOINT_NAMES) - set(names))
        raise JointNameError(f"joint state: {len(names)} names, missing {missing}")
    order = [names.index(j) for j in robot.JOINT_NAMES]
    pos = as_vector(position, n, "joint state position")[order]
    vel = as_vector(velocity, n, "joint state velocity")[order]
    eff = np.zeros(n) if len(effort) == 0 else as_vector(effort, n, "joint state effort")[order]
    lower = robot.JOINT_LOWER - JOINT_POSITION_MARGIN
    upper = robot.JOINT_UPPER + JOINT_POSITION_MARGIN
    outside = (pos < lower) | (pos > upper)
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise RangeError(f"joint state position[{robot.JOINT_NAMES[i]}] = {pos[i]:.4g} is outside "
                         f"[{lower[i]:.4g}, {upper[i]:.4g}] (the joint limits "
                         f"+- {JOINT_POSITION_MARGIN:g} rad); check units and joint order")
    _check_magnitude(vel, MAX_JOINT_VELOCITY, "joint state velocity")
    _check_magnitude(eff, MAX_JOINT_EFFORT, "joint state effort")
    return _checked_stamp(header, "joint state"), JointSample(pos, vel, eff)


def encode_imu(state: RobotState) -> Imu:
    msg = Imu()
    msg.header.stamp = stamp_to_msg(state.stamp)
    msg.header.frame_id = topics.IMU_FRAME
    _set_quat(msg.orientation, state.imu.orientation)
    _set_vec3(msg.angular_velocity, state.imu.angular_velocity)
    _set_vec3(msg.linear_acceleration, state.imu.linear_acceleration)
    return msg


def decode_imu(msg: object) -> tuple[float, ImuSample]:
    try:
        header = msg.header
        orientation, gyro, accel = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    except AttributeError:
        raise ContractError("imu: not a sensor_msgs/Imu") from None
    _check_frame(header, topics.IMU_FRAME, "imu")
    sample = ImuSample(
        orientation=_quat_from_msg(orientation, "imu orientation"),
        angular_velocity=_check_magnitude(_vec3(gyro, "imu angular_velocity"),
                                          MAX_ANGULAR_VELOCITY, "imu angular_velocity"),
        linear_acceleration=_check_magnitude(_vec3(accel, "imu linear_acceleration"),
                                             MAX_ACCELERATION, "imu linear_acceleration"),
    )
    return _checked_stamp(header, "imu"), sample


def encode_odometry(state: RobotState) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp_to_msg(state.stamp)
    msg.header.frame_id = topics.ODOM_FRAME
    msg.child_frame_id = topics.BASE_FRAME
    _set_vec3(msg.pose.pose.position, state.base.position)
    _set_quat(msg.pose.pose.orientation, state.base.orientation)
    _set_vec3(msg.twist.twist.linear, state.base.linear_velocity)
    _set_vec3(msg.twist.twist.angular, state.base.angular_velocity)
    return msg


def decode_odometry(msg: object) -> tuple[float, BaseSample]:
    try:
        header, child = msg.header, msg.child_frame_id
        pose, twist = msg.pose.pose, msg.twist.twist
    except AttributeError:
        raise ContractError("odometry: not a nav_msgs/Odometry") from None
    _check_frame(header, topics.ODOM_FRAME, "odometry")
    if child != topics.BASE_FRAME:
        raise FrameError(f"odometry: child_frame_id {child!r}, expected {topics.BASE_FRAME!r}")
    sample = BaseSample(
        position=_check_magnitude(_vec3(pose.position, "odometry position"),
                                  MAX_ODOM_DISTANCE, "odometry position"),
        orientation=_quat_from_msg(pose.orientation, "odometry orientation"),
        linear_velocity=_check_magnitude(_vec3(twist.linear, "odometry linear velocity"),
                                         MAX_LINEAR_VELOCITY, "odometry linear velocity"),
        angular_velocity=_check_magnitude(_vec3(twist.angular, "odometry angular velocity"),
                                          MAX_ANGULAR_VELOCITY, "odometry angular velocity"),
    )
    return _checked_stamp(header, "odometry"), sample


def encode_robot_state(state: RobotState) -> tuple[JointState, Imu, Odometry]:
    return encode_joint_state(state), encode_imu(state), encode_odometry(state)


def decode_robot_state(joint_msg: object, imu_msg: object, odom_msg: object) -> RobotState:
    """Assemble a RobotState; its stamp is the joint state's."""
    stamp, joints = decode_joint_state(joint_msg)
    _, imu = decode_imu(imu_msg)
    _, base = decode_odometry(odom_msg)
    return RobotState(stamp=stamp, joints=joints, imu=imu, base=base)


# --------------------------------------------------------------------------- brain side


def encode_mood(mood: Mood) -> Float32MultiArray:
    size = len(MOOD_LABELS)
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=",".join(MOOD_LABELS), size=size, stride=size)]
    )
    return Float32MultiArray(layout=layout, data=[float(v) for v in mood.values])


def decode_mood(msg: object) -> Mood:
    try:
        dims = list(msg.layout.dim)
        data = msg.data
    except AttributeError:
        raise LayoutError("mood: not a std_msgs/Float32MultiArray") from None
    if len(dims) != 1 or dims[0].label != ",".join(MOOD_LABELS):
        raise LayoutError(f"mood: layout must be one dimension labelled {','.join(MOOD_LABELS)}")
    return Mood.validated(data)


def encode_skill(skill: SkillId) -> UInt8:
    return UInt8(data=int(skill))


def decode_skill(msg: object) -> SkillId:
    return SkillId.parse(getattr(msg, "data", None))


def encode_string(text: str) -> String:
    return String(data=text)


def decode_mode(msg: object) -> Mode:
    return Mode.parse(getattr(msg, "data", ""))


def decode_active_skill(msg: object) -> str:
    """/petcat/active_skill -> one of ACTIVE_SKILLS, or UnknownIdError naming them."""
    name = str(getattr(msg, "data", ""))
    if name not in ACTIVE_SKILLS:
        raise UnknownIdError(f"active skill {name!r} is not one of {list(ACTIVE_SKILLS)}")
    return name


def encode_point(xyz: np.ndarray, stamp: float, frame: str = topics.ODOM_FRAME) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = stamp_to_msg(stamp)
    msg.header.frame_id = frame
    _set_vec3(msg.point, xyz)
    return msg




def decode_point(msg: object, what: str = "goal") -> tuple[float, np.ndarray]:
    """PointStamped in odom -> (stamp, xyz); rejects other frames, NaN and absurd values."""
    try:
        header, point = msg.header, msg.point
    except AttributeError:
        raise ContractError(f"{what}: not a geometry_msgs/PointStamped") from None
    _check_frame(header, topics.ODOM_FRAME, what)
    xyz = _vec3(point, what)
    if np.linalg.norm(xyz) > robot.MAX_GOAL_DISTANCE:
        raise RangeError(f"{what}: {xyz.tolist()} is more than {robot.MAX_GOAL_DISTANCE} m "
                         "from odom")
    return _checked_stamp(header, what), xyz


def encode_touch(intensity: float) -> Float32:
    return Float32(data=float(intensity))


def decode_touch(msg: object) -> float:
    """std_msgs/Float32 -> petting intensity in [0, 1] (0: none, 1: firm)."""
    try:
        value = float(msg.data)
    except (AttributeError, TypeError, ValueError):
        raise ContractError("touch: not a std_msgs/Float32") from None
    if not math.isfinite(value):
        raise NonFiniteError("touch: intensity is not finite; send 0 (none) to 1 (firm)")
    if not 0.0 <= value <= 1.0:
        raise RangeError(f"touch: intensity {value:g} is outside [0, 1] (0: none, 1: firm)")
    return value


def decode_twist(msg: object) -> np.ndarray:
    """Twist -> (vx, vy, wz); rejects non-finite values and speeds beyond robot.MAX_CMD_VEL."""
    try:
        v = np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=np.float64)
    except (AttributeError, TypeError, ValueError):
        raise ContractError("cmd_vel: not a geometry_msgs/Twist") from None
    v = as_vector(v, 3, "cmd_vel")
    if np.any(np.abs(v) > robot.MAX_CMD_VEL):
        raise RangeError(f"cmd_vel (vx, vy, wz) = {v.tolist()} exceeds "
                         f"{robot.MAX_CMD_VEL.tolist()}")
    return v


def encode_twist(vx: float, vy: float, wz: float) -> Twist:
    msg = Twist()
    msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(wz)
    return msg

