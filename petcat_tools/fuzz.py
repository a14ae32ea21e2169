"""Seeded generators of malformed contract messages, for every topic a node subscribes to.

Each ``Fault`` is one bad message tagged with what is wrong with it (``kind``) and the
``ContractError.reason`` the receiving node must count it under on /diagnostics
(``expected``). The same seed gives the same faults, so a failing case can be replayed::

    gen = FaultGenerator(seed=0)
    for fault in gen.faults(topics.GOAL, 1000):
        publisher.publish(fault.message)      # expect rejected/<topic>/<fault.expected>

Robot state (/joint_states, /imu/data, /odom) is used by the skill executor only as whole
instants: the three messages with one stamp. A state fault is therefore an instant in
which one message is bad and the other two (``gen.instant(fault)``) are valid copies of the
reference state, stamped far from any real robot time (``FUZZ_EPOCH``) unless the fault is
about the stamp. Every fault is invalid by the contract: none of them may be accepted.

No node code here; message classes come from the standard ROS interface packages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float32, Float64MultiArray, MultiArrayDimension, String, UInt8
from visualization_msgs.msg import Marker, MarkerArray

from petcat_msgs_py import robot, topics
from petcat_msgs_py.ros import codec
from petcat_msgs_py.ros.entities import encode_entities
from petcat_msgs_py.types import (
    ACTIVE_SKILLS,
    BaseSample,
    ImuSample,
    JointSample,
    Mode,
    MotorCommand,
    RobotState,
    SkillId,
)

#: Topics each node subscribes to (node name -> topics), /clock aside (see NOT_FUZZED).
SUBSCRIPTIONS: dict[str, tuple[str, ...]] = {
    "petcat_sim": (topics.MOTOR_COMMAND,),
    "skill_executor": (topics.JOINT_STATES, topics.IMU, topics.ODOM, topics.SKILL,
                       topics.GOAL, topics.CMD_VEL, topics.MODE),
    "brain": (topics.ODOM, topics.IMU, topics.PLAY_TARGET, topics.ACTIVE_SKILL,
              topics.ENTITIES, topics.PERSON, topics.TOUCH),
}
#: Subscribed topics no generator covers, and why.
NOT_FUZZED: dict[str, str] = {
    topics.CLOCK: "read by rclpy's TimeSource (use_sim_time), not by petcat code: a rogue "
                  "/clock publisher is an exposure problem (docs/exposure.md), not a "
                  "validation one",
}
#: Every fuzzed topic once, in contract order.
FUZZED_TOPICS: tuple[str, ...] = tuple(
    t.name for t in topics.CONTRACT if any(t.name in s for s in SUBSCRIPTIONS.values()))
STATE_TOPICS: tuple[str, ...] = (topics.JOINT_STATES, topics.IMU, topics.ODOM)
MESSAGE_TYPES: dict[str, type] = {
    topics.MOTOR_COMMAND: Float64MultiArray,
    topics.JOINT_STATES: JointState,
    topics.IMU: Imu,
    topics.ODOM: Odometry,
    topics.SKILL: UInt8,
    topics.GOAL: PointStamped,
    topics.CMD_VEL: Twist,
    topics.MODE: String,
    topics.PLAY_TARGET: PointStamped,
    topics.ACTIVE_SKILL: String,
    topics.ENTITIES: MarkerArray,
    topics.PERSON: PointStamped,
    topics.TOUCH: Float32,
}
#: Stamps of fuzzed robot-state instants start here (s): far beyond any real run, so no
#: fuzzed message ever completes an instant together with the real robot's messages.
FUZZ_EPOCH = 1.0e6
#: Magnitudes used for "huge" values (all finite).
HUGE_VALUES = (1e6, 1e9, 1e30, 1e300, float(np.finfo(np.float32).max) * 10.0)
#: "Unknown joint" names.
BOGUS_JOINTS = ("FR_tail_joint", "head_joint", "", "fr_hip_joint", "FR_hip", "joint_0",
                "FR_hip_joint ", "RL_calf_joint2")


@dataclass(frozen=True)
class Fault:
    """One malformed message for ``topic``; ``message`` is a ROS message or serialized bytes."""

    topic: str
    kind: str
    """what is wrong, e.g. ``nan``, ``wrong_size``, ``unknown_joint``, ``stamp_zero+nan``"""
    expected: str
    """the ContractError.reason the node counts it under"""
    message: object
    index: int
    stamp: Time | None = None
    """the instant's stamp (robot-state faults: the companions carry the same one)"""
    bad_companions: bool = False
    """True when the companions share the fault (a bad stamp on the whole instant)"""


def default_reference() -> RobotState:
    """The robot standing at home at the odom origin (what valid companions copy)."""
    n = robot.NUM_JOINTS
    level = np.array([1.0, 0.0, 0.0, 0.0])
    return RobotState(
        stamp=0.0,
        joints=JointSample(robot.HOME_POSE.copy(), np.zeros(n), np.zeros(n)),
        imu=ImuSample(level, np.zeros(3), np.array([0.0, 0.0, 9.81])),
        base=BaseSample(np.array([0.0, 0.0, robot.HOME_TRUNK_HEIGHT]), level, np.zeros(3),
                        np.zeros(3)),
    )


@dataclass(frozen=True)
class _Entity:
    name: str
    tags: tuple[str, ...]
    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    shape: str = "box"


#: A small valid scene the entity faults corrupt (the fuzzer must not depend on petcat_sim).
_ENTITIES = (
    _Entity("cushion", ("soft",), (1.0, 1.0, 0.1), (0.3, 0.3, 0.1)),
    _Entity("shelf", ("elevated", "obstacle"), (-2.0, 2.5, 0.4), (0.5, 0.2, 0.4)),
    _Entity("toy", ("play",), (0.5, -1.0, 0.05), (0.05, 0.05, 0.05), "sphere"),
)


def _time(sec: int, nanosec: int) -> Time:
    return Time(sec=int(sec), nanosec=int(nanosec))


def _time_of(seconds: float) -> Time:
    return codec.stamp_to_msg(seconds)


# A kind: name, the reason it must be counted under, and a function (rng, valid message)
# -> malformed message (it may mutate and return the valid message it is given).
Mutator = Callable[[np.random.Generator, object], object]


@dataclass(frozen=True)
class Kind:
    name: str
    expected: str
    mutate: Mutator
    stamp: str = "fuzz"
    """``fuzz`` (FUZZ_EPOCH + index), ``zero``, ``out_of_order`` (decreasing), ``negative``,
    ``nanosec_overflow`` (robot-state kinds only)"""


def _huge(rng: np.random.Generator) -> float:
    return float(rng.choice(HUGE_VALUES)) * float(rng.choice((-1.0, 1.0)))


def _non_finite(rng: np.random.Generator) -> float:
    return float(rng.choice((math.nan, math.inf, -math.inf)))


def _wrong_size(rng: np.random.Generator, size: int) -> int:
    """A length other than ``size``: 0, one off, or anything up to 4x."""
    choice = rng.integers(4)
    if choice == 0:
        return 0
    if choice == 1:
        return size - 1
    if choice == 2:
        return size + 1
    n = int(rng.integers(1, 4 * size + 1))
    return n if n != size else size + 2


def _bad_word(rng: np.random.Generator, valid: tuple[str, ...], upper: bool) -> str:
    """A string that is not a valid name, even after strip() (and upper() for modes)."""
    pool = ("", " ", "sleeping", "NAPPING", "HUNTING", "walk_fast", "get-up", "DAMPING!",
            "stay stay", "lie belly", "\u00e9xploring", "RESTING\tNOW", "0", "-1", "None",
            "null", "🐈", "x" * 10_000, "PLAYING,RESTING", "RESTIN", "WALKING")
    while True:
        pick = rng.integers(len(pool) + 1)
        if pick < len(pool):
            word = pool[pick]
        else:  # random printable junk
            n = int(rng.integers(1, 40))
            word = "".join(chr(int(c)) for c in rng.integers(33, 127, n))
        probe = word.strip().upper() if upper else word
        if probe not in valid:
            return word


# --------------------------------------------------------------------------- motor command


def _matrix_msg(msg: Float64MultiArray) -> np.ndarray:
    return np.asarray(msg.data, dtype=np.float64).reshape(robot.NUM_JOINTS, 5).copy()


def _set_cell(rng: np.random.Generator, msg: Float64MultiArray, value: float,
              columns: tuple[int, ...] = (0, 1, 2, 3, 4)) -> Float64MultiArray:
    m = _matrix_msg(msg)
    m[int(rng.integers(robot.NUM_JOINTS)), int(rng.choice(columns))] = value
    msg.data = m.reshape(-1).tolist()
    return msg


def _cmd_wrong_size(rng, msg):
    n = _wrong_size(rng, robot.NUM_JOINTS * 5)
    msg.data = rng.uniform(-1.0, 1.0, n).tolist()
    return msg


def _cmd_empty(rng, msg):
    msg.data = []
    return msg


def _cmd_out_of_range(rng, msg):
    # q far past a stop, a gain above its maximum or negative, torque beyond the limit.
    m = _matrix_msg(msg)
    j, col = int(rng.integers(robot.NUM_JOINTS)), int(rng.integers(5))
    limits = {0: robot.JOINT_UPPER[j] + 1.0, 1: robot.VELOCITY_LIMIT[j] * 2.0,
              2: robot.KP_MAX * 1.5, 3: robot.KD_MAX * 3.0, 4: robot.EFFORT_LIMIT[j] * 2.0}
    m[j, col] = -1.0 if col in (2, 3) and rng.integers(2) else limits[col]
    msg.data = m.reshape(-1).tolist()
    return msg


def _cmd_unknown_joint(rng, msg):
    names = list(robot.JOINT_NAMES)
    names[int(rng.integers(len(names)))] = str(rng.choice(BOGUS_JOINTS))
    msg.layout.dim[0].label = ",".join(names)
    return msg


def _cmd_reordered_joints(rng, msg):
    names = list(robot.JOINT_NAMES)
    i, j = rng.choice(len(names), 2, replace=False)
    names[i], names[j] = names[j], names[i]
    msg.layout.dim[0].label = ",".join(names)
    return msg


def _cmd_bad_layout(rng, msg):
    choice = int(rng.integers(5))
    if choice == 0:
        msg.layout.dim = []
    elif choice == 1:
        msg.layout.dim[1].label = "q,dq,kd,kp,tau"
    elif choice == 2:
        msg.layout.data_offset = int(rng.integers(1, 100))
    elif choice == 3:
        msg.layout.dim[0].stride = 5
    else:
        msg.layout.dim = [*msg.layout.dim, MultiArrayDimension(label="extra", size=1, stride=1)]
    return msg


# --------------------------------------------------------------------------- joint state


def _js_wrong_size(rng, msg):
    field_name = str(rng.choice(("position", "velocity", "effort")))
    n = _wrong_size(rng, robot.NUM_JOINTS)
    if field_name == "effort" and n == 0:
        n = robot.NUM_JOINTS + 1  # an empty effort array is allowed (no torque sensing)
    setattr(msg, field_name, rng.uniform(-1.0, 1.0, n).tolist())
    return msg


def _js_no_names(_rng, msg):
    msg.name, msg.position, msg.velocity, msg.effort = [], [], [], []
    return msg


def _js_empty_position(_rng, msg):
    msg.position = []
    return msg


def _js_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        field_name = str(rng.choice(("position", "velocity", "effort")))
        values = list(getattr(msg, field_name))
        values[int(rng.integers(robot.NUM_JOINTS))] = value_fn(rng)
        setattr(msg, field_name, values)
        return msg
    return mutate


def _js_unknown_joint(rng, msg):
    names = list(msg.name)
    names[int(rng.integers(len(names)))] = str(rng.choice(BOGUS_JOINTS))
    msg.name = names
    return msg


def _js_duplicate_joint(rng, msg):
    names = list(msg.name)
    i, j = rng.choice(len(names), 2, replace=False)
    names[i] = names[j]
    msg.name = names
    return msg


def _js_missing_joint(rng, msg):
    keep = sorted(rng.choice(robot.NUM_JOINTS, robot.NUM_JOINTS - 1, replace=False))
    msg.name = [msg.name[i] for i in keep]
    msg.position = [msg.position[i] for i in keep]
    msg.velocity = [msg.velocity[i] for i in keep]
    msg.effort = [msg.effort[i] for i in keep]
    return msg


# --------------------------------------------------------------------------- imu, odometry


def _bad_frame(rng: np.random.Generator, valid: str) -> str:
    pool = ("", "map", "world", "base", "imu", "odom ", "/" + valid, valid.upper(),
            "base_link", "imu_link", "odom", "base_footprint", "camera_link")
    while True:
        frame = str(rng.choice(pool))
        if frame != valid:
            return frame


def _imu_frame(rng, msg):
    msg.header.frame_id = _bad_frame(rng, topics.IMU_FRAME)
    return msg


def _quat_not_unit(rng, q) -> None:
    scale = float(rng.choice((0.0, 0.5, 0.9, 1.01, 2.0, 1e3)))
    q.w, q.x, q.y, q.z = q.w * scale, q.x * scale, q.y * scale, q.z * scale


def _imu_quat(rng, msg):
    _quat_not_unit(rng, msg.orientation)
    return msg


def _imu_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        vec = msg.angular_velocity if rng.integers(2) else msg.linear_acceleration
        setattr(vec, str(rng.choice(("x", "y", "z"))), value_fn(rng))
        return msg
    return mutate


def _imu_nan_quat(rng, msg):
    setattr(msg.orientation, str(rng.choice(("w", "x", "y", "z"))), _non_finite(rng))
    return msg


def _odom_frame(rng, msg):
    if rng.integers(2):
        msg.header.frame_id = _bad_frame(rng, topics.ODOM_FRAME)
    else:
        msg.child_frame_id = _bad_frame(rng, topics.BASE_FRAME)
    return msg


def _odom_quat(rng, msg):
    _quat_not_unit(rng, msg.pose.pose.orientation)
    return msg


def _odom_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        vec = (msg.pose.pose.position, msg.twist.twist.linear,
               msg.twist.twist.angular)[int(rng.integers(3))]
        setattr(vec, str(rng.choice(("x", "y", "z"))), value_fn(rng))
        return msg
    return mutate


def _keep(_rng, msg):
    return msg


# --------------------------------------------------------------------------- requests


def _skill_unknown(rng, msg):
    msg.data = int(rng.integers(len(SkillId), 256))
    return msg


def _point_frame(rng, msg):
    msg.header.frame_id = _bad_frame(rng, topics.ODOM_FRAME)
    return msg


def _point_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        setattr(msg.point, str(rng.choice(("x", "y", "z"))), value_fn(rng))
        return msg
    return mutate


def _point_far(rng, msg):
    # Finite, past the 100 m a goal or a ball can be from the odom origin.
    setattr(msg.point, str(rng.choice(("x", "y", "z"))),
            float(rng.uniform(1.01, 1e3)) * robot.MAX_GOAL_DISTANCE * float(rng.choice((-1, 1))))
    return msg


def _point_stamp(stamp: Callable[[np.random.Generator], Time]) -> Mutator:
    def mutate(rng, msg):
        msg.header.stamp = stamp(rng)
        return msg
    return mutate


def _negative_stamp(rng: np.random.Generator) -> Time:
    return _time(-int(rng.integers(1, 2**31)), int(rng.integers(0, 1_000_000_000)))


def _overflow_stamp(rng: np.random.Generator) -> Time:
    return _time(int(rng.integers(0, 1000)), int(rng.integers(1_000_000_000, 2**32)))


def _touch_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        msg.data = value_fn(rng)
        return msg
    return mutate


def _twist_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    # Only (linear.x, linear.y, angular.z) command the walk; the other three are ignored.
    def mutate(rng, msg):
        vec, axis = ((msg.linear, "x"), (msg.linear, "y"), (msg.angular, "z"))[
            int(rng.integers(3))]
        setattr(vec, axis, value_fn(rng))
        return msg
    return mutate


def _twist_fast(rng, msg):
    i = int(rng.integers(3))
    v = float(robot.MAX_CMD_VEL[i]) * float(rng.uniform(1.01, 100.0)) * float(rng.choice((-1, 1)))
    if i == 0:
        msg.linear.x = v
    elif i == 1:
        msg.linear.y = v
    else:
        msg.angular.z = v
    return msg


def _mode_unknown(rng, msg):
    msg.data = _bad_word(rng, tuple(m.value for m in Mode), upper=True)
    return msg


def _active_unknown(rng, msg):
    msg.data = _bad_word(rng, ACTIVE_SKILLS, upper=False)
    return msg


# --------------------------------------------------------------------------- entities


def _marker(rng, msg) -> Marker:
    return msg.markers[int(rng.integers(len(msg.markers)))]


def _ent_frame(rng, msg):
    _marker(rng, msg).header.frame_id = _bad_frame(rng, topics.ODOM_FRAME)
    return msg


def _ent_unknown_tag(rng, msg):
    m = _marker(rng, msg)
    m.text = ",".join([*m.text.split(","), str(rng.choice(("fluffy", "SOFT", "bowl", "warm ",
                                                            "danger", "toy")))])
    if m.text.endswith(",warm "):  # "warm " strips to a valid tag
        m.text = m.text[:-1] + "th"
    return msg


def _ent_no_tags(rng, msg):
    _marker(rng, msg).text = str(rng.choice(("", ",", " , ")))
    return msg


def _ent_empty_name(rng, msg):
    _marker(rng, msg).ns = ""
    return msg


def _ent_duplicate_name(rng, msg):
    msg.markers[1].ns = msg.markers[0].ns
    return msg


def _ent_bad_type(rng, msg):
    _marker(rng, msg).type = int(rng.choice((Marker.ARROW, Marker.CYLINDER, Marker.LINE_STRIP,
                                             Marker.TEXT_VIEW_FACING, Marker.MESH_RESOURCE, 99)))
    return msg


def _ent_bad_action(rng, msg):
    _marker(rng, msg).action = int(rng.choice((Marker.DELETE, 1, 7)))
    return msg


def _ent_value(value_fn: Callable[[np.random.Generator], float]) -> Mutator:
    def mutate(rng, msg):
        m = _marker(rng, msg)
        vec = (m.pose.position, m.scale)[int(rng.integers(2))]
        setattr(vec, str(rng.choice(("x", "y", "z"))), value_fn(rng))
        return msg
    return mutate


def _ent_rotated(rng, msg):
    o = _marker(rng, msg).pose.orientation
    angle = float(rng.uniform(0.1, math.pi))
    o.w, o.z = math.cos(angle / 2), math.sin(angle / 2)
    return msg


def _ent_nonpositive_scale(rng, msg):
    setattr(_marker(rng, msg).scale, str(rng.choice(("x", "y", "z"))),
            -float(rng.uniform(0.0, 2.0)))
    return msg


def _ent_zero_quaternion(rng, msg):
    # A marker whose orientation was left unset: (0, 0, 0, 0) is not the identity.
    m = _marker(rng, msg)
    m.pose.orientation.w = 0.0
    return msg


# --------------------------------------------------------------------------- kinds per topic

_CONTENT_STATE: dict[str, tuple[Kind, ...]] = {
    topics.JOINT_STATES: (
        Kind("wrong_size", "wrong_size", _js_wrong_size),
        Kind("empty_arrays", "joint_names", _js_no_names),
        Kind("empty_position", "wrong_size", _js_empty_position),
        Kind("nan", "non_finite", _js_value(_non_finite)),
        Kind("huge", "out_of_range", _js_value(_huge)),
        Kind("unknown_joint", "joint_names", _js_unknown_joint),
        Kind("duplicate_joint", "joint_names", _js_duplicate_joint),
        Kind("missing_joint", "joint_names", _js_missing_joint),
    ),
    topics.IMU: (
        Kind("wrong_frame", "wrong_frame", _imu_frame),
        Kind("non_unit_quaternion", "out_of_range", _imu_quat),
        Kind("nan_orientation", "non_finite", _imu_nan_quat),
        Kind("nan", "non_finite", _imu_value(_non_finite)),
        Kind("huge", "out_of_range", _imu_value(_huge)),
    ),
    topics.ODOM: (
        Kind("wrong_frame", "wrong_frame", _odom_frame),
        Kind("non_unit_quaternion", "out_of_range", _odom_quat),
        Kind("nan", "non_finite", _odom_value(_non_finite)),
        Kind("huge", "out_of_range", _odom_value(_huge)),
    ),
}


def _state_kinds(topic: str) -> tuple[Kind, ...]:
    content = _CONTENT_STATE[topic]
    kinds = list(content)
    # Zero and backwards stamps are legal on their own (a robot clock starts at 0; a sim
    # reset goes back), so they ride on a content fault: the stamp path must still let the
    # content check see the message.
    for i, stamp in enumerate(("zero", "out_of_order")):
        carried = content[i % len(content)]
        kinds.append(Kind(f"stamp_{stamp}+{carried.name}", carried.expected, carried.mutate,
                          stamp))
    kinds.append(Kind("undecodable_cdr", "invalid", _keep))  # serialized, then truncated
    if topic == topics.JOINT_STATES:
        # A bad stamp spoils the whole instant; the executor decodes /joint_states first.
        kinds.append(Kind("stamp_negative", "out_of_range", _keep, "negative"))
        kinds.append(Kind("stamp_nanosec_overflow", "out_of_range", _keep, "nanosec_overflow"))
    return tuple(kinds)


def _point_kinds() -> tuple[Kind, ...]:
    return (
        Kind("wrong_frame", "wrong_frame", _point_frame),
        Kind("nan", "non_finite", _point_value(_non_finite)),
        Kind("huge", "out_of_range", _point_value(_huge)),
        Kind("too_far", "out_of_range", _point_far),
        Kind("stamp_negative", "out_of_range", _point_stamp(_negative_stamp)),
        Kind("stamp_nanosec_overflow", "out_of_range", _point_stamp(_overflow_stamp)),
    )


KINDS: dict[str, tuple[Kind, ...]] = {
    topics.MOTOR_COMMAND: (
        Kind("wrong_size", "wrong_size", _cmd_wrong_size),
        Kind("empty_array", "wrong_size", _cmd_empty),
        Kind("nan", "non_finite", lambda r, m: _set_cell(r, m, _non_finite(r))),
        Kind("huge", "out_of_range", lambda r, m: _set_cell(r, m, _huge(r))),
        Kind("out_of_range", "out_of_range", _cmd_out_of_range),
        Kind("unknown_joint", "joint_names", _cmd_unknown_joint),
        Kind("reordered_joints", "joint_names", _cmd_reordered_joints),
        Kind("bad_layout", "bad_layout", _cmd_bad_layout),
    ),
    **{t: _state_kinds(t) for t in STATE_TOPICS},
    topics.SKILL: (Kind("unknown_skill_id", "unknown_id", _skill_unknown),),
    topics.GOAL: _point_kinds(),
    topics.PLAY_TARGET: _point_kinds(),
    topics.PERSON: _point_kinds(),
    topics.TOUCH: (
        Kind("nan", "non_finite", _touch_value(_non_finite)),
        Kind("huge", "out_of_range", _touch_value(  # (float32: no 1e300)
            lambda r: float(r.choice((1e3, 1e9, 1e30))) * float(r.choice((-1.0, 1.0))))),
        Kind("negative", "out_of_range", _touch_value(lambda r: -float(r.uniform(0.01, 1)))),
        Kind("over_one", "out_of_range", _touch_value(lambda r: float(r.uniform(1.01, 10)))),
    ),
    topics.CMD_VEL: (
        Kind("nan", "non_finite", _twist_value(_non_finite)),
        Kind("huge", "out_of_range", _twist_value(_huge)),
        Kind("too_fast", "out_of_range", _twist_fast),
    ),
    topics.MODE: (Kind("unknown_mode", "unknown_id", _mode_unknown),),
    topics.ACTIVE_SKILL: (Kind("unknown_skill_name", "unknown_id", _active_unknown),),
    topics.ENTITIES: (
        Kind("wrong_frame", "wrong_frame", _ent_frame),
        Kind("unknown_tag", "unknown_id", _ent_unknown_tag),
        Kind("no_tags", "bad_layout", _ent_no_tags),
        Kind("empty_name", "bad_layout", _ent_empty_name),
        Kind("duplicate_name", "bad_layout", _ent_duplicate_name),
        Kind("bad_marker_type", "bad_layout", _ent_bad_type),
        Kind("bad_action", "bad_layout", _ent_bad_action),
        Kind("nan", "non_finite", _ent_value(_non_finite)),
        Kind("huge", "out_of_range", _ent_value(_huge)),
        Kind("rotated", "out_of_range", _ent_rotated),
        Kind("non_positive_scale", "out_of_range", _ent_nonpositive_scale),
        Kind("zero_quaternion", "out_of_range", _ent_zero_quaternion),
    ),
}


@dataclass
class FaultGenerator:
    """Malformed messages for the fuzzed topics, reproducible from ``seed``.

    ``reference`` is the valid robot state the state faults and their companions are built
    from; a fuzzer on a running graph may keep it current (the companions then look like
    the real robot, only their stamp is far off)."""

    seed: int = 0
    reference: RobotState = field(default_factory=default_reference)

    def __post_init__(self) -> None:
        seeds = np.random.SeedSequence(self.seed).spawn(len(FUZZED_TOPICS))
        self._rng = {t: np.random.default_rng(s) for t, s in zip(FUZZED_TOPICS, seeds,
                                                                 strict=True)}
        self._count = dict.fromkeys(FUZZED_TOPICS, 0)
        self._instants = 0  # across the state topics: no two fuzzed instants share a stamp

    # ------------------------------------------------------------------ valid messages
    def _valid(self, topic: str) -> object:
        ref = self.reference
        if topic == topics.MOTOR_COMMAND:
            return codec.encode_motor_command(MotorCommand.create(
                q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.5))
        if topic == topics.JOINT_STATES:
            return codec.encode_joint_state(ref)
        if topic == topics.IMU:
            return codec.encode_imu(ref)
        if topic == topics.ODOM:
            return codec.encode_odometry(ref)
        if topic == topics.SKILL:
            return codec.encode_skill(SkillId.STAY)
        if topic in (topics.GOAL, topics.PLAY_TARGET, topics.PERSON):
            return codec.encode_point(np.array([1.0, 0.5, 0.0]), 1.0)
        if topic == topics.TOUCH:
            return codec.encode_touch(0.5)
        if topic == topics.CMD_VEL:
            return codec.encode_twist(0.2, 0.0, 0.1)
        if topic == topics.MODE:
            return codec.encode_string(Mode.OBSERVING.value)
        if topic == topics.ACTIVE_SKILL:
            return codec.encode_string("stay")
        if topic == topics.ENTITIES:
            return encode_entities(_ENTITIES, 0.0)
        raise KeyError(f"no generator for {topic}; fuzzed topics are {FUZZED_TOPICS}")

    def _stamp(self, kind: Kind, rng: np.random.Generator) -> Time:
        index = self._instants
        self._instants += 1
        if kind.stamp == "zero":
            return _time(0, 0)
        if kind.stamp == "out_of_order":  # decreasing with the index, all in the past
            return _time_of(max(0.0, 1000.0 - 0.001 * index))
        if kind.stamp == "negative":
            return _negative_stamp(rng)
        if kind.stamp == "nanosec_overflow":
            return _overflow_stamp(rng)
        return _time_of(FUZZ_EPOCH + 0.001 * index)

    # ------------------------------------------------------------------ faults
    def fault(self, topic: str) -> Fault:
        """The next fault for ``topic`` (kinds in turn, their details drawn from the seed)."""
        rng = self._rng[topic]
        index = self._count[topic]
        self._count[topic] += 1
        kinds = KINDS[topic]
        kind = kinds[index % len(kinds)]
        message = kind.mutate(rng, self._valid(topic))
        stamp = None
        if topic in STATE_TOPICS:
            stamp = self._stamp(kind, rng)
            message.header.stamp = stamp
            if kind.name == "undecodable_cdr":
                message = _truncated(message, rng)
        return Fault(topic, kind.name, kind.expected, message, index, stamp,
                     bad_companions=kind.stamp in ("negative", "nanosec_overflow"))

    def faults(self, topic: str, n: int) -> Iterator[Fault]:
        for _ in range(n):
            yield self.fault(topic)

    def instant(self, fault: Fault) -> dict[str, object]:
        """The other two robot-state messages of a state fault's instant (same stamp)."""
        out = {}
        for topic in STATE_TOPICS:
            if topic != fault.topic:
                msg = self._valid(topic)
                msg.header.stamp = fault.stamp
                out[topic] = msg
        return out


def _truncated(message: object, rng: np.random.Generator) -> bytes:
    """The message serialized, then cut short after its header (or padded with junk): the
    stamp still reads, the rest does not deserialize."""
    from rclpy.serialization import serialize_message

    data = serialize_message(message)
    if rng.integers(2):
        return data[: int(rng.integers(12, max(13, len(data) // 2)))]
    return data[:12] + bytes([0xFF]) * int(rng.integers(4, 64))


def kinds_of(topic: str) -> tuple[str, ...]:
    """The fault kinds generated for ``topic``, in the order they cycle."""
    return tuple(k.name for k in KINDS[topic])
