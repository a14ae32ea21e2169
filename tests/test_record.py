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


def test_the_foxglove_layout_shows_what_a_recording_has() -> None:
    """docs/foxglove/petcat_layout.json: every panel path names a recorded topic and a field
    its message has; the 3D panel draws the URDF from /robot_description, following a frame
    of the TF tree."""
    import importlib
    import json
    import pathlib
    import re

    from petcat_msgs_py import description
    from petcat_msgs_py.types import MOOD_LABELS

    layout = json.loads((pathlib.Path(__file__).parents[1] / "docs" / "foxglove" /
                         "petcat_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        if isinstance(node, dict):
            for value in node.values():
                yield from leaves(value)
        elif isinstance(node, list):
            for value in node:
                yield from leaves(value)
        elif isinstance(node, str) and node in panels:
            yield node

    assert set(leaves(layout["layout"])) == set(panels), "every panel is placed, once"
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    assert len(paths) >= 10
    for path in paths:
        topic, *fields = path.split(".")
        assert topic in topics.BY_NAME, f"{path}: not a recorded topic"
        pkg, name = topics.BY_NAME[topic].msg_type.split("/")
        value = getattr(importlib.import_module(f"{pkg}.msg"), name)()
        for field in fields:
            attr, index = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", field).groups()
            value = getattr(value, attr)  # AttributeError names a field the type lacks
            if index is not None:
                assert topic == topics.MOOD and int(index) < len(MOOD_LABELS), path
    mood = [p["label"] for p in panels["Plot!mood"]["paths"]]
    assert mood == list(MOOD_LABELS)
    (urdf,) = [layer for layer in panels["3D!cat"]["layers"].values()
               if layer["layerId"] == "foxglove.Urdf"]
    assert urdf["sourceType"] == "topic" and urdf["topic"] == description.ROBOT_DESCRIPTION
    assert panels["3D!cat"]["followTf"] in description.parse_urdf(description.urdf_text()).links
    assert set(panels["3D!cat"]["topics"]) <= set(topics.BY_NAME)
