"""The brain node ``brain``: ROS I/O around ``BrainRunner``.

When the brain may decide, time in skill, mode-change stops and status are
``petcat_brain.runner``'s; this node wires them up. It decides on a one-shot timer re-armed
each time with a fresh period (U(1.5, 4.0) s, or the fixed ``decision_period``), on the node
clock (sim time with use_sim_time). Each decision publishes /petcat/goal (fitting the mode)
and then /petcat/skill. /petcat/mode is latched and published on every change; /petcat/mood
at ``mood_rate_hz``; /diagnostics at 1 Hz (steady clock, so a brain waiting for /clock still
reports).

Subscribes /odom, /imu/data (optional), /petcat/play_target, /petcat/active_skill,
/petcat/entities, and the people inputs /petcat/person (where someone is) and
/petcat/touch (petting), which act through the personality's touch_response and
approach_person. Bad messages are counted on /diagnostics, logged (throttled) and ignored.
/odom and /imu/data arrive at up to 250 Hz but matter only at a decision, so they are taken
serialized (no per-message deserialisation, about half the CPU) and decoded when the brain
decides; a bad one is counted then.

    python -m petcat_brain --ros-args -p seed:=3 -p decision_period:=2.0
    ros2 param set /brain forced_mode PLAYING     # '' frees the attractor again
"""

from __future__ import annotations

import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float32, Float32MultiArray, String, UInt8
from visualization_msgs.msg import MarkerArray

from petcat_brain.brain_core import BrainConfig, BrainCore, Decision, load_policy
from petcat_brain.installed import installed_skills
from petcat_brain.params import BrainParams
from petcat_brain.runner import BrainRunner
from petcat_msgs_py import topics
from petcat_msgs_py.diagnostics import Level
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros import codec, qos
from petcat_msgs_py.ros.diagnostics import build_diagnostic_array
from petcat_msgs_py.ros.entities import decode_entities
from petcat_msgs_py.ros.subscriptions import subscribe_checked
from petcat_msgs_py.types import Mode, Mood, SkillId
from petcat_msgs_py.types import projected_gravity as gravity_in_body
from petcat_runtime.manifest import ModelIntegrityError
from petcat_runtime.params import ConfigError
from petcat_runtime.ros_node import run_node
from petcat_runtime.ros_params import declare_parameters
from petcat_skills.fall import FALLEN_GRAVITY_Z

NODE_NAME = BrainParams.node_name
DIAGNOSTICS_PERIOD_S = 1.0


class BrainNode(Node):
    """Parameters, subscriptions, timers and publishers around ``BrainRunner``."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare_parameters(self, BrainParams)
        p = self.params
        policy, warning = load_policy(p.policy, seed=p.seed, background=True)
        if warning:
            self.get_logger().warning(warning)
        self.core = BrainCore(
            BrainConfig(
                seed=p.seed,
                attractor_enabled=p.attractor_enabled,
                mood_enabled=p.mood_enabled,
                decision_period=p.fixed_period,
                initial_mode=p.initial,
                forced_mode=p.forced,
                personality=p.loaded_personality,
            ),
            policy=policy,
        )
        self.get_logger().info(f"policy: {policy.name}; personality: {p.personality}")
        # Which skills the executor can run (their policies verify and load) is found in the
        # background like the policy, since it imports torch; the first decision waits.
        self.runner = BrainRunner(self.core, sink=self, log=self.get_logger(),
                                  find_installed=installed_skills, policy_warning=warning)
        self._odom_raw: bytes | None = None
        self._imu_raw: bytes | None = None

        self._pub_skill = self.create_publisher(UInt8, topics.SKILL, qos.DECISION)
        self._pub_goal = self.create_publisher(PointStamped, topics.GOAL, qos.DECISION)
        self._pub_mode = self.create_publisher(String, topics.MODE, qos.LATCHED)
        self._pub_mood = self.create_publisher(Float32MultiArray, topics.MOOD, qos.DEFAULT)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DEFAULT)

        self.create_subscription(Odometry, topics.ODOM, self._on_odom_raw, qos.SENSOR, raw=True)
        self.create_subscription(Imu, topics.IMU, self._on_imu_raw, qos.SENSOR, raw=True)
        self._subscribe(PointStamped, topics.PLAY_TARGET, qos.SENSOR, lambda msg:
                        self.runner.on_play_target(codec.decode_point(msg, "play target")[1],
                                                   self._now()))
        self._subscribe(PointStamped, topics.PERSON, qos.SENSOR, lambda msg:
                        self.runner.on_person(codec.decode_point(msg, "person")[1],
                                              self._now()))
        self._subscribe(Float32, topics.TOUCH, qos.DEFAULT, lambda msg:
                        self.runner.on_touch(codec.decode_touch(msg), self._now()))
        self._subscribe(String, topics.ACTIVE_SKILL, qos.LATCHED, lambda msg:
                        self.runner.on_active_skill(codec.decode_active_skill(msg),
                                                    self._now()))
        self._subscribe(MarkerArray, topics.ENTITIES, qos.LATCHED,
                        lambda msg: self.runner.on_entities(tuple(decode_entities(msg))))

        # Before /clock arrives (use_sim_time) the node clock reads 0: the core starts there
        # (so /petcat/mode is latched at once) and is re-anchored once the clock is valid.
        self.runner.start(self._now())

        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        # Armed once the clock is valid, so the first decision comes one period after the
        # sim starts rather than at once for a deadline that passed while time read 0.
        self._decision_timer = self.create_timer(1.0, self._on_decision_timer, autostart=False)
        if self.runner.clock_valid:
            self._arm_decision_timer()
        self.create_timer(1.0 / p.mood_rate_hz, self._on_mood_timer)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """A runtime change (only the non-read-only ones get here) must validate as a
        whole table, or it is refused with the reason."""
        updates = {p.name: p.value for p in params if p.name in BrainParams.names()}
        if updates:
            try:
                self.params.replaced(updates)
            except ConfigError as exc:
                shown = ", ".join(f"{k}={v!r}" for k, v in updates.items())
                self.get_logger().warning(f"rejected parameter {shown}: {exc}")
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        updates = {p.name: p.value for p in params if p.name in BrainParams.names()}
        if not updates:
            return
        self.params = self.params.replaced(updates)
        if "forced_mode" in updates:
            self.runner.force_mode(self.params.forced, self._now())
        if "decision_period" in updates:
            self.core.set_decision_period(self.params.fixed_period)
            self.get_logger().info(f"decision_period -> {self.params.decision_period}")

    # ------------------------------------------------------------------ timers
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _advance(self) -> float:
        now = self._now()
        if self.runner.advance(now):
            self._arm_decision_timer()
        return now

    def _arm_decision_timer(self) -> None:
        self._decision_timer.timer_period_ns = int(round(self.runner.next_period() * 1e9))
        self._decision_timer.reset()

    def _on_decision_timer(self) -> None:
        self._decision_timer.cancel()
        try:
            self.decide()
        finally:
            self._arm_decision_timer()

    def decide(self) -> Decision | None:
        """One decision, published; None (nothing published) while waiting."""
        now = self._advance()
        self._decode_latest_state(now)
        return self.runner.decide(now)

    def _on_mood_timer(self) -> None:
        self._advance()
        self._pub_mood.publish(codec.encode_mood(Mood(self.core.mood.values)))

    def destroy_node(self) -> None:
        self.runner.join()
        super().destroy_node()

    # ------------------------------------------------------------------ BrainSink
    def send_decision(self, decision: Decision) -> None:
        self._pub_goal.publish(codec.encode_point(decision.goal, decision.time))
        self._pub_skill.publish(codec.encode_skill(decision.skill))

    def send_skill(self, skill: SkillId) -> None:
        self._pub_skill.publish(codec.encode_skill(skill))

    def send_mode(self, mode: Mode) -> None:
        self._pub_mode.publish(codec.encode_string(mode.value))

    # ------------------------------------------------------------------ inputs
    def _subscribe(self, msg_type: type, topic: str, profile: object,
                   handler: Callable[[object], None]) -> None:
        subscribe_checked(self, msg_type, topic, profile, handler, self._reject)

    def _reject(self, topic: str, exc: ContractError) -> None:
        self.runner.reject(topic, exc, time.monotonic())

    def _on_odom_raw(self, data: bytes) -> None:
        self._odom_raw = data

    def _on_imu_raw(self, data: bytes) -> None:
        self._imu_raw = data

    def _decode_latest_state(self, now: float) -> None:
        """Decode the newest /odom and /imu/data received since the last decision."""
        if self._odom_raw is not None:
            msg = self._deserialize(self._odom_raw, Odometry, topics.ODOM)
            self._odom_raw = None
            if msg is not None:
                try:
                    self.runner.on_base(codec.decode_odometry(msg)[1], now)
                except ContractError as exc:
                    self._reject(topics.ODOM, exc)
        if self._imu_raw is not None:
            msg = self._deserialize(self._imu_raw, Imu, topics.IMU)
            self._imu_raw = None
            if msg is not None:
                try:
                    gravity_z = gravity_in_body(codec.decode_imu(msg)[1].orientation)[2]
                    self.runner.on_fallen(gravity_z > FALLEN_GRAVITY_Z, now)
                except ContractError as exc:
                    self._reject(topics.IMU, exc)

    def _deserialize(self, data: bytes, msg_type: type, topic: str) -> object | None:
        try:
            return deserialize_message(data, msg_type)
        except Exception as exc:  # noqa: BLE001 - any undecodable payload is just bad input
            self._reject(topic, ContractError(f"undecodable {msg_type.__name__}: {exc}"))
            return None

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[Level, str, dict[str, object]]:
        """The runner's status on the newest state received."""
        now = self._now()
        self._decode_latest_state(now)
        return self.runner.status(now)

    def publish_diagnostics(self) -> None:
        level, message, values = self.status()
        self._pub_diag.publish(build_diagnostic_array(
            NODE_NAME, self._now(), level, message, values, self.runner.rejections))


def main(args: list[str] | None = None) -> int:
    """Run the brain node until SIGINT or SIGTERM; exit status (2 for a bad parameter, or
    ``policy:=trained`` without a verified model)."""
    return run_node("petcat_brain", BrainNode, args, startup_errors=(ModelIntegrityError,))
