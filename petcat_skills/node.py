"""The skill executor node ``skill_executor``: ROS I/O around ``ExecutorRunner``.

When and on what the core ticks (state assembly, tick schedule, clock modes, stale
watchdog, collapse at start, status) is ``petcat_skills.runner``'s; this node wires it up:

- subscribes ``/joint_states``, ``/imu/data``, ``/odom`` (sensor QoS) serialized and hands
  the bytes to the runner, which decodes (through ``RosStateDecoder``) only the states it
  ticks;
- requests: ``/petcat/skill`` (UInt8 id, HOLD keeps the active skill), ``/petcat/goal``
  (PointStamped in odom), ``/cmd_vel`` (Twist), ``/petcat/mode`` (latched String); bad ones
  are counted per topic and reason on /diagnostics, logged once a second at most, and
  ignored;
- publishes ``/petcat/motor_command`` (command QoS), ``/petcat/active_skill`` (latched, on
  change) and ``/diagnostics``; service ``~/get_up`` runs get_up now (for a tangled robot
  the tilt test does not call fallen);
- timers on the steady clock: the stale watchdog at the control rate and /diagnostics. The
  node clock (sim time with ``use_sim_time``) only stamps /diagnostics.

    python -m petcat_skills --ros-args -p use_sim_time:=true
    python bringup/run_skills.py --clock lockstep
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Twist
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, String, UInt8
from std_srvs.srv import Trigger

from petcat_msgs_py import robot, topics
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import codec, qos
from petcat_msgs_py.ros.diagnostics import build_diagnostic_array
from petcat_msgs_py.ros.subscriptions import subscribe_checked
from petcat_msgs_py.types import MotorCommand
from petcat_runtime import manifest
from petcat_runtime.realtime import apply_realtime_priority
from petcat_runtime.ros_node import run_node
from petcat_runtime.ros_params import declare_parameters, log_scheduling
from petcat_skills.executor import SkillExecutorCore
from petcat_skills.params import ExecutorConfig
from petcat_skills.runner import STATE_TOPICS, ExecutorRunner

NODE_NAME = "skill_executor"
#: message type and contract decoder of each robot-state topic
STATE_MESSAGES: dict[str, tuple[type, Callable]] = {
    topics.JOINT_STATES: (JointState, codec.decode_joint_state),
    topics.IMU: (Imu, codec.decode_imu),
    topics.ODOM: (Odometry, codec.decode_odometry),
}


class RosStateDecoder:
    """Serialized robot-state messages -> contract types (the runner's ``StateDecoder``)."""

    def _deserialize(self, topic: str, data: bytes) -> object:
        msg_type = STATE_MESSAGES[topic][0]
        try:
            return deserialize_message(data, msg_type)
        except Exception as exc:  # noqa: BLE001 - any undecodable payload is just bad input
            raise ContractError(f"undecodable {msg_type.__name__} ({len(data)} bytes): "
                                f"{exc}") from None

    def stamp_ns(self, topic: str, data: bytes) -> int:
        stamp = self._deserialize(topic, data).header.stamp
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def decode(self, topic: str, data: bytes) -> object:
        return STATE_MESSAGES[topic][1](self._deserialize(topic, data))[1]


class SkillExecutorNode(Node):
    """Parameters, subscriptions, timers and publishers around ``ExecutorRunner``."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = declare_parameters(self, ExecutorConfig)
        c = self.config
        models_dir = pathlib.Path(c.models_dir) if c.models_dir else manifest.MODELS_DIR
        self.core = SkillExecutorCore(models_dir=models_dir, stale_timeout=c.stale_timeout,
                                      initial_skill=c.initial_skill_id,
                                      decision_timeout=c.decision_timeout,
                                      walk_velocity=c.walk_velocity)
        learned = self.core.preload_policies()
        self.get_logger().info(f"learned skills loaded: {', '.join(learned) or 'none'}")
        self.runner = ExecutorRunner(c, self.core, sink=self, decoder=RosStateDecoder(),
                                     log=self.get_logger())

        self._pub_command = self.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND,
                                                  qos.COMMAND)
        self._pub_active = self.create_publisher(String, topics.ACTIVE_SKILL, qos.LATCHED)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DEFAULT)
        for topic in STATE_TOPICS:
            self.create_subscription(STATE_MESSAGES[topic][0], topic,
                                     self._state_callback(topic), qos.SENSOR, raw=True)
        self._subscribe(UInt8, topics.SKILL, qos.DECISION,
                        lambda msg: self.runner.request_skill(getattr(msg, "data", None)))
        self._subscribe(PointStamped, topics.GOAL, qos.DECISION,
                        lambda msg: self.runner.set_goal(codec.decode_point(msg, "goal")[1][:2]))
        self._subscribe(Twist, topics.CMD_VEL, qos.DEFAULT,
                        lambda msg: self.runner.set_cmd_vel(codec.decode_twist(msg)))
        # Latched (the current mode on joining) but deeper than the publisher's depth 1: a
        # burst of bad messages must not push the brain's next mode out unread (fuzzing at
        # 20 Hz dropped 14 of 57 real mode changes with depth 1).
        self._subscribe(String, topics.MODE, QoSProfile(
            history=qos.LATCHED.history, depth=10, reliability=qos.LATCHED.reliability,
            durability=qos.LATCHED.durability),
            lambda msg: self.runner.set_mode(codec.decode_mode(msg)))
        self.create_service(Trigger, "~/get_up", self._on_get_up)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(c.control_period, self.runner.on_watchdog, clock=steady)
        self.create_timer(1.0 / c.diagnostics_rate_hz, self.publish_diagnostics, clock=steady)

        self.scheduling = log_scheduling(self, apply_realtime_priority(c.realtime_priority))
        for level, line in self.runner.startup_lines():
            getattr(self.get_logger(), level)(line)

    def _state_callback(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self.runner.on_state_message(topic, data, time.perf_counter())
        return callback

    def _subscribe(self, msg_type: type, topic: str, profile: object,
                   handler: Callable[[object], None]) -> None:
        subscribe_checked(self, msg_type, topic, profile, handler, self.runner.reject)

    def _on_get_up(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        response.success = True
        response.message = self.runner.get_up()
        return response

    # ------------------------------------------------------------------ ExecutorSink
    def _send(self, publisher: object, msg: object) -> bool:
        """Publish; False (nothing sent) once the context is shut down: SIGINT shuts it down
        while the executor may still hold a queued state callback."""
        try:
            publisher.publish(msg)
        except Exception:
            if self.context.ok():
                raise
            return False
        return True

    def send_command(self, command: MotorCommand) -> bool:
        return self._send(self._pub_command, codec.encode_motor_command(command))

    def send_active_skill(self, name: str) -> None:
        self._send(self._pub_active, codec.encode_string(name))

    def publish_diagnostics(self) -> None:
        level, message, values = self.runner.status()
        values["scheduling"] = self.scheduling.summary
        stamp = self.get_clock().now().nanoseconds * 1e-9
        self._send(self._pub_diag, build_diagnostic_array(
            NODE_NAME, stamp, level, message, values, self.runner.rejections))


def _on_stop(node: SkillExecutorNode, signal_name: str | None) -> None:
    if signal_name is not None:
        node.get_logger().info(
            f"{node.core.stats.ticks} ticks run; the robot's watchdog damps in "
            f"{robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms without commands")


def main(args: list[str] | None = None) -> int:
    """Run the skill executor until SIGINT or SIGTERM; exit status (2 for a bad parameter).

    A signal ends the spin loop and the node is torn down after it (``run_node``): with
    rclpy's own handlers a queued tick failed to publish on the shut-down context."""
    return run_node("petcat_skills", SkillExecutorNode, args, stop=_on_stop)
