"""bringup.record: contract topics to MCAP, decodable with their stored schemas."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from bringup.record import McapRecorder, message_definition
from petcat_msgs_py import MotorCommand, robot, topics
from petcat_msgs_py.ros import codec, qos

mcap_ros2_reader = pytest.importorskip("mcap_ros2.reader", reason="mcap-ros2-support (dev extra)")


def test_every_contract_type_has_a_parseable_schema() -> None:
    from mcap_ros2._dynamic import generate_dynamic

    for t in topics.CONTRACT:
        pkg, name = t.msg_type.split("/")
        assert generate_dynamic(f"{pkg}/msg/{name}", message_definition(t.msg_type))


def test_records_latched_and_streamed_topics(ros_context, tmp_path) -> None:
    from std_msgs.msg import Float64MultiArray, String

    talker = rclpy.create_node("talker", context=ros_context)
    listener = rclpy.create_node("recorder", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(talker)
    executor.add_node(listener)
    try:
        mode_pub = talker.create_publisher(String, topics.MODE, qos.LATCHED)
        cmd_pub = talker.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND, qos.COMMAND)
        mode_pub.publish(codec.encode_string("PLAYING"))  # before the recorder exists
        out = tmp_path / "run.mcap"
        recorder = McapRecorder(listener, out, [topics.MODE, topics.MOTOR_COMMAND])
        cmd = MotorCommand.create(q=robot.HOME_POSE, kp=20.0, kd=0.5)
        for _ in range(500):
            if recorder.counts[topics.MOTOR_COMMAND] >= 20 and recorder.counts[topics.MODE]:
                break
            if cmd_pub.get_subscription_count():
                cmd_pub.publish(codec.encode_motor_command(cmd))
            executor.spin_once(timeout_sec=0.01)
        recorder.close()
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()
    seen: dict[str, list] = {}
    for m in mcap_ros2_reader.read_ros2_messages(str(out)):
        seen.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert seen[topics.MODE][0].data == "PLAYING"
    assert len(seen[topics.MOTOR_COMMAND]) >= 20
    first = seen[topics.MOTOR_COMMAND][0]
    np.testing.assert_allclose(np.reshape(first.data, (12, 5))[:, 2], 20.0)


def test_channels_carry_the_offered_qos_as_rosbag2_writes_it(ros_context, tmp_path) -> None:
    import yaml
    from mcap.reader import make_reader

    listener = rclpy.create_node("recorder", context=ros_context)
    try:
        out = tmp_path / "qos.mcap"
        McapRecorder(listener, out, [topics.MODE, topics.JOINT_STATES, topics.CLOCK]).close()
    finally:
        listener.destroy_node()
    with open(out, "rb") as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    latched = {topics.MODE, "/robot_description", "/tf_static"}
    assert latched | {topics.JOINT_STATES, topics.CLOCK, "/tf"} <= set(channels)
    for name, channel in channels.items():
        (profile,) = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert profile["durability"] == ("transient_local" if name in latched else "volatile")
        assert profile["history"] == "keep_last" and profile["depth"] >= 1
        assert set(profile["deadline"]) == {"sec", "nsec"}
    assert yaml.safe_load(channels[topics.JOINT_STATES].metadata["offered_qos_profiles"])[0][
        "reliability"] == "best_effort"
