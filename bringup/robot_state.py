#!/usr/bin/env python3
"""The robot description and TF tree on the live graph, like robot_state_publisher.

    python -m bringup.robot_state            # run_all.py starts it with every graph

Publishes /robot_description (std_msgs/String, latched) always. Where ``tf2_msgs`` imports
(a sourced system ROS 2 Jazzy; the pip wheels do not carry it) it also publishes /tf_static
once and /tf from /joint_states (the legs) and /odom (``odom -> base_link``), at most
``max_rate`` Hz each, so RViz2 and Foxglove show the cat. Recordings always carry the same
tree (bringup/record.py computes it from the recorded state).
"""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from std_msgs.msg import String

from petcat_msgs_py import description, topics
from petcat_msgs_py.ros import qos
from petcat_runtime.ros_node import run_node

try:
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage
except ImportError:  # pip-only install: the description is still published
    TFMessage = None

#: Highest /tf rate per source (Hz); RViz2 needs far less than the 250 Hz state.
MAX_RATE = 50.0


class MinimumInterval:
    """True at most once per ``interval`` of message stamps (a stamp going back resets it)."""

    def __init__(self, interval: float) -> None:
        self.interval = interval
        self._last: float | None = None

    def due(self, stamp: float) -> bool:
        if self._last is not None and 0.0 <= stamp - self._last < self.interval:
            return False
        self._last = stamp
        return True


def _transform_msg(t: description.Transform, stamp) -> TransformStamped:
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = t.parent
    msg.child_frame_id = t.child
    msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z = (
        float(v) for v in t.translation)
    r = msg.transform.rotation
    r.w, r.x, r.y, r.z = (float(v) for v in t.quat_wxyz)
    return msg


class RobotStateNode(Node):
    def __init__(self) -> None:
        super().__init__("petcat_robot_state")
        self.description = description.parse_urdf(description.urdf_text())
        pub = self.create_publisher(String, description.ROBOT_DESCRIPTION, qos.LATCHED)
        pub.publish(String(data=description.urdf_text()))
        if TFMessage is None:
            self.get_logger().info(
                "tf2_msgs is not installed (pip-only ROS): publishing /robot_description only; "
                "recordings (--record) carry /tf. Source /opt/ros/jazzy for a live /tf.")
            return
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        static = self.create_publisher(TFMessage, description.TF_STATIC, qos.LATCHED)
        now = self.get_clock().now().to_msg()
        static.publish(TFMessage(transforms=[
            _transform_msg(t, now) for t in description.static_transforms(self.description)]))
        self.tf = self.create_publisher(TFMessage, description.TF, qos.DEFAULT)
        self.legs_due, self.trunk_due = MinimumInterval(1 / MAX_RATE), MinimumInterval(1 / MAX_RATE)
        self.create_subscription(JointState, topics.JOINT_STATES, self.on_joint_states,
                                 qos.for_topic(topics.JOINT_STATES))
        self.create_subscription(Odometry, topics.ODOM, self.on_odom, qos.for_topic(topics.ODOM))

    def _refuse(self, topic: str, why: str) -> None:
        self.get_logger().warning(f"{topic}: {why}: no /tf for it", throttle_duration_sec=5.0)

    def on_joint_states(self, msg) -> None:
        stamp = msg.header.stamp
        if not self.legs_due.due(stamp.sec + stamp.nanosec * 1e-9):
            return
        if not all(math.isfinite(v) for v in msg.position):
            return self._refuse(topics.JOINT_STATES, "a position is not finite")
        try:
            edges = description.moving_transforms(
                self.description, dict(zip(msg.name, msg.position, strict=False)))
        except KeyError as exc:
            return self._refuse(topics.JOINT_STATES, f"missing {exc}")
        self.tf.publish(TFMessage(transforms=[_transform_msg(t, stamp) for t in edges]))

    def on_odom(self, msg) -> None:
        stamp = msg.header.stamp
        if not self.trunk_due.due(stamp.sec + stamp.nanosec * 1e-9):
            return
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z, q.w, q.x, q.y, q.z)):
            return self._refuse(topics.ODOM, "the pose is not finite")
        edge = description.Transform(msg.header.frame_id or topics.ODOM_FRAME,
                                     msg.child_frame_id or topics.BASE_FRAME,
                                     (p.x, p.y, p.z), (q.w, q.x, q.y, q.z))
        self.tf.publish(TFMessage(transforms=[_transform_msg(edge, stamp)]))


def main(args: list[str] | None = None) -> int:
    return run_node("petcat_robot_state", RobotStateNode, args)


if __name__ == "__main__":
    sys.exit(main())
