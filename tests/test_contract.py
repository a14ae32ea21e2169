"""petcat_msgs_py: round trips through the ROS messages and every kind of bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from petcat_msgs_py import MotorCommand, RobotState, SkillId, errors, robot, topics
from petcat_msgs_py.ros import codec, qos
from petcat_msgs_py.types import (
    BaseSample,
    ImuSample,
    JointSample,
    Mode,
    Mood,
    projected_gravity,
    quat_to_matrix,
    yaw_of,
)


def _random_state(rng: np.random.Generator, stamp: float = 12.345678901) -> RobotState:
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    return RobotState(
        stamp=stamp,
        joints=JointSample(
            position=rng.uniform(robot.JOINT_LOWER, robot.JOINT_UPPER),
            velocity=rng.normal(size=12),
            effort=rng.normal(size=12),
        ),
        imu=ImuSample(quat, rng.normal(size=3), rng.normal(size=3)),
        base=BaseSample(rng.normal(size=3), quat, rng.normal(size=3), rng.normal(size=3)),
    )


def _command(**overrides: object) -> MotorCommand:
    fields = {"q": robot.HOME_POSE, "kp": 35.0, "kd": 0.5, "dq": 0.0, "tau": 0.0}
    fields.update(overrides)
    return MotorCommand.create(**fields)


# ---------------------------------------------------------------------- constants


def test_joint_names_are_unitree_order() -> None:
    assert robot.JOINT_NAMES[:3] == ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint")
    assert robot.JOINT_NAMES[-1] == "RL_calf_joint"
    assert [n.split("_")[0] for n in robot.JOINT_NAMES[::3]] == ["FR", "FL", "RR", "RL"]
    assert robot.SUBSTEPS == 5


def test_every_contract_topic_has_a_qos_profile() -> None:
    for t in topics.CONTRACT:
        assert qos.for_topic(t.name) is qos.PROFILES[t.qos]
    assert qos.for_topic(topics.MODE).durability.name == "TRANSIENT_LOCAL"
    assert qos.for_topic(topics.MOTOR_COMMAND).depth == 1


def test_skill_and_mode_parsing() -> None:
    assert SkillId.parse(3) is SkillId.LIE_BELLY
    assert SkillId.WALK.skill_name == "walk"
    with pytest.raises(errors.UnknownIdError, match="valid ids are 0 hold"):
        SkillId.parse(8)
    assert Mode.parse(" playing ") is Mode.PLAYING
    with pytest.raises(errors.UnknownIdError, match="valid modes are RESTING"):
        Mode.parse("SLEEPING")


# ---------------------------------------------------------------------- motor command


def test_motor_command_round_trip_is_exact() -> None:
    rng = np.random.default_rng(0)
    cmd = _command(
        q=rng.uniform(robot.JOINT_LOWER, robot.JOINT_UPPER),
        dq=rng.uniform(-1, 1, 12),
        kp=rng.uniform(0, 100, 12),
        kd=rng.uniform(0, 5, 12),
        tau=rng.uniform(-5, 5, 12),
    )
    msg = codec.encode_motor_command(cmd)
    assert [d.label for d in msg.layout.dim] == [",".join(robot.JOINT_NAMES), "q,dq,kp,kd,tau"]
    assert len(msg.data) == 60
    # Row-major: row i is joint i; column 2 is kp.
    assert msg.data[5 * 4 + 2] == cmd.kp[4]
    back = codec.decode_motor_command(msg)
    np.testing.assert_array_equal(back.as_matrix(), cmd.as_matrix())


def test_motor_command_torque_law_and_clipping() -> None:
    cmd = _command(kp=100.0, kd=2.0, tau=1.0)
    q = robot.HOME_POSE - 0.1
    tau = cmd.torque(q, np.full(12, 0.5))
    np.testing.assert_allclose(tau, 100 * 0.1 + 2 * (0 - 0.5) + 1.0)
    far = cmd.torque(robot.HOME_POSE - 2.0, np.zeros(12))
    np.testing.assert_allclose(far, robot.EFFORT_LIMIT)


@pytest.mark.parametrize(
    ("mutate", "error", "needle"),
    [
        (lambda m: m.data.pop(), errors.SizeError, "expected 60"),
        (lambda m: m.data.__setitem__(7, math.nan), errors.NonFiniteError, "index 7"),
        (lambda m: m.data.__setitem__(8, math.inf), errors.NonFiniteError, "non-finite"),
        (lambda m: m.data.__setitem__(2, 1e4), errors.RangeError, "kp"),
        (lambda m: m.data.__setitem__(3, -1.0), errors.RangeError, "kd"),
        (lambda m: m.data.__setitem__(4, 99.0), errors.RangeError, "tau"),
        (lambda m: m.data.__setitem__(5 * 2, 3.0), errors.RangeError, "FR_calf_joint"),
        (lambda m: setattr(m.layout.dim[1], "label", "kp,kd,q,dq,tau"), errors.LayoutError,
         "encode_motor_command"),
        (lambda m: m.layout.dim.pop(), errors.LayoutError, "layout"),
        (lambda m: setattr(m.layout.dim[0], "label", m.layout.dim[0].label.replace(
            "RL_calf", "tail")), errors.JointNameError, "tail_joint"),
    ],
)
def test_bad_motor_commands_raise_specific_errors(mutate, error, needle) -> None:
    msg = codec.encode_motor_command(_command())
    mutate(msg)
    with pytest.raises(error, match=needle):
        codec.decode_motor_command(msg)


def test_motor_command_rejects_garbage_object() -> None:
    with pytest.raises(errors.ContractError):
        codec.decode_motor_command(object())


def test_damping_command_has_no_stiffness() -> None:
    cmd = MotorCommand.damping(q=np.full(12, 9.0))
    assert np.all(cmd.kp == 0) and np.all(cmd.kd > 0)
    assert np.all(cmd.q <= robot.JOINT_UPPER)


# ---------------------------------------------------------------------- robot state


def test_robot_state_round_trip_is_exact() -> None:
    state = _random_state(np.random.default_rng(1))
    joint_msg, imu_msg, odom_msg = codec.encode_robot_state(state)
    assert joint_msg.name == list(robot.JOINT_NAMES)
    assert imu_msg.header.frame_id == "imu_link"
    assert (odom_msg.header.frame_id, odom_msg.child_frame_id) == ("odom", "base_link")
    back = codec.decode_robot_state(joint_msg, imu_msg, odom_msg)
    assert back.stamp == pytest.approx(state.stamp, abs=1e-9)
    for part in ("joints", "base"):
        for name, value in vars(getattr(state, part)).items():
            np.testing.assert_allclose(getattr(getattr(back, part), name), value, rtol=0,
                                       atol=1e-15)
    np.testing.assert_allclose(back.imu.orientation, state.imu.orientation, atol=1e-15)


def test_joint_state_in_any_order_is_reordered() -> None:
    state = _random_state(np.random.default_rng(2))
    msg = codec.encode_joint_state(state)
    perm = np.random.default_rng(3).permutation(12)
    msg.name = [msg.name[i] for i in perm]
    msg.position = [msg.position[i] for i in perm]
    msg.velocity = [msg.velocity[i] for i in perm]
    msg.effort = [msg.effort[i] for i in perm]
    _, sample = codec.decode_joint_state(msg)
    np.testing.assert_array_equal(sample.position, state.joints.position)


@pytest.mark.parametrize(
    ("mutate", "error", "needle"),
    [
        (lambda m: setattr(m, "name", [*m.name[:11], "tail_joint"]), errors.JointNameError,
         "tail_joint"),
        (lambda m: setattr(m, "name", m.name[:11]), errors.JointNameError, "missing"),
        (lambda m: setattr(m, "position", m.position[:5]), errors.SizeError, "position"),
        (lambda m: m.velocity.__setitem__(0, math.nan), errors.NonFiniteError, "velocity"),
    ],
)
def test_bad_joint_states(mutate, error, needle) -> None:
    msg = codec.encode_joint_state(_random_state(np.random.default_rng(4)))
    msg.position, msg.velocity = list(msg.position), list(msg.velocity)
    mutate(msg)
    with pytest.raises(error, match=needle):
        codec.decode_joint_state(msg)


def test_bad_imu_and_odometry() -> None:
    state = _random_state(np.random.default_rng(5))
    imu = codec.encode_imu(state)
    imu.orientation.w = 3.0
    with pytest.raises(errors.RangeError, match="norm"):
        codec.decode_imu(imu)
    imu = codec.encode_imu(state)
    imu.header.frame_id = "base"
    with pytest.raises(errors.FrameError, match="imu_link"):
        codec.decode_imu(imu)
    odom = codec.encode_odometry(state)
    odom.child_frame_id = "trunk"
    with pytest.raises(errors.FrameError, match="base_link"):
        codec.decode_odometry(odom)
    odom = codec.encode_odometry(state)
    odom.twist.twist.linear.x = math.inf
    with pytest.raises(errors.NonFiniteError):
        codec.decode_odometry(odom)


# ---------------------------------------------------------------------- brain side


def test_mood_round_trip_and_validation() -> None:
    mood = Mood.validated([0.5, -0.25, 1.0, -1.0, 0.0, 0.125])
    back = codec.decode_mood(codec.encode_mood(mood))
    np.testing.assert_allclose(back.values, mood.values, atol=1e-7)
    assert back["sociability"] == 1.0
    msg = codec.encode_mood(mood)
    msg.data = [0.0] * 5
    with pytest.raises(errors.SizeError):
        codec.decode_mood(msg)
    msg = codec.encode_mood(mood)
    msg.data = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    with pytest.raises(errors.RangeError, match="sociability"):
        codec.decode_mood(msg)
    msg = codec.encode_mood(mood)
    msg.layout.dim[0].label = "a,b,c,d,e,f"
    with pytest.raises(errors.LayoutError):
        codec.decode_mood(msg)


def test_skill_goal_twist_and_mode_messages() -> None:
    assert codec.decode_skill(codec.encode_skill(SkillId.STAY)) is SkillId.STAY
    with pytest.raises(errors.UnknownIdError):
        codec.decode_skill(type("M", (), {"data": 9})())
    stamp, xyz = codec.decode_point(codec.encode_point(np.array([1.0, -2.0, 0.0]), 3.5))
    assert stamp == pytest.approx(3.5) and xyz.tolist() == [1.0, -2.0, 0.0]
    bad = codec.encode_point(np.array([math.nan, 0.0, 0.0]), 0.0)
    with pytest.raises(errors.NonFiniteError):
        codec.decode_point(bad)
    with pytest.raises(errors.FrameError, match="odom"):
        codec.decode_point(codec.encode_point(np.zeros(3), 0.0, frame="map"))
    with pytest.raises(errors.RangeError):
        codec.decode_point(codec.encode_point(np.array([1e6, 0, 0]), 0.0))
    np.testing.assert_array_equal(codec.decode_twist(codec.encode_twist(0.2, 0.0, -0.5)),
                                  [0.2, 0.0, -0.5])
    with pytest.raises(errors.RangeError):
        codec.decode_twist(codec.encode_twist(5.0, 0.0, 0.0))
    assert codec.decode_mode(codec.encode_string("STALKING")) is Mode.STALKING


def test_stamp_conversion_handles_rounding() -> None:
    msg = codec.stamp_to_msg(1.9999999999)
    assert (msg.sec, msg.nanosec) == (2, 0)
    assert codec.stamp_from_msg(codec.stamp_to_msg(123.456)) == pytest.approx(123.456)


# ---------------------------------------------------------------------- geometry helpers


def test_projected_gravity_and_yaw() -> None:
    np.testing.assert_allclose(projected_gravity(np.array([1.0, 0, 0, 0])), [0, 0, -1])
    # Rolled 90 degrees about x (right side down): gravity points along body -y.
    roll = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    np.testing.assert_allclose(projected_gravity(roll), [0, -1, 0], atol=1e-12)
    rng = np.random.default_rng(6)
    for _ in range(5):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(projected_gravity(q), quat_to_matrix(q).T @ [0, 0, -1],
                                   atol=1e-12)
    yaw = 0.7
    assert yaw_of(np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])) == pytest.approx(yaw)
