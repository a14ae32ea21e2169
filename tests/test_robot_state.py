"""bringup.robot_state: /robot_description latched on the live graph, /tf where tf2_msgs is."""

from __future__ import annotations

import importlib.util

import pytest
from helpers import TopicProbe

from bringup.child import ChildProcess, ros_node_command
from petcat_msgs_py import description
from petcat_msgs_py.ros import qos

pytestmark = pytest.mark.ros


def test_the_description_is_latched_for_a_late_subscriber(ros_context) -> None:
    from std_msgs.msg import String

    node = ChildProcess(ros_node_command("bringup.robot_state"), name="robot_state")
    probe = TopicProbe(ros_context, node, "description_probe")
    late: list[String] = []
    try:
        probe.subscribe(description.ROBOT_DESCRIPTION, String, qos.LATCHED)
        probe.spin_until(lambda: probe.received[description.ROBOT_DESCRIPTION], 60.0,
                         "/robot_description")
        (_, msg), = probe.received[description.ROBOT_DESCRIPTION]
        assert msg.data == description.urdf_text()
        # Published once, long before this subscription: latched, it still arrives.
        probe.node.create_subscription(String, description.ROBOT_DESCRIPTION, late.append,
                                       qos.LATCHED)
        probe.spin_until(lambda: late, 30.0, "/robot_description for a late subscriber")
        assert late[0].data == description.urdf_text()
    finally:
        probe.close()
        node.stop()


@pytest.mark.skipif(importlib.util.find_spec("tf2_msgs") is None,
                    reason="tf2_msgs is not among the pip ROS wheels; live /tf is checked where "
                           "a system ROS 2 Jazzy is sourced (recordings carry /tf everywhere: "
                           "tests/test_recording_tf.py)")
def test_static_frames_are_latched_on_tf_static(ros_context) -> None:
    from tf2_msgs.msg import TFMessage

    node = ChildProcess(ros_node_command("bringup.robot_state"), name="robot_state")
    probe = TopicProbe(ros_context, node, "tf_probe")
    try:
        probe.subscribe(description.TF_STATIC, TFMessage, qos.LATCHED)
        probe.spin_until(lambda: probe.received[description.TF_STATIC], 60.0, "/tf_static")
        (_, msg), = probe.received[description.TF_STATIC]
        fixed = {j.child for j in description.parse_urdf(description.urdf_text()).fixed_joints}
        assert {t.child_frame_id for t in msg.transforms} == fixed
    finally:
        probe.close()
        node.stop()
