"""The brain node ``brain``: a thin ROS wrapper of ``BrainCore``.

Decides on a one-shot timer re-armed each time with a fresh period (U(1.5, 4.0) s, or the
fixed ``decision_period``), on the node clock (sim time with use_sim_time). Each decision
publishes /petcat/goal (fitting the mode) and then /petcat/skill. /petcat/mode is latched and
published on every change; /petcat/mood at ``mood_rate_hz``; /diagnostics at 1 Hz (steady
clock, so a brain waiting for /clock still reports). While /petcat/active_skill is
``get_up`` (or the IMU says the trunk is fallen) the brain publishes no decision.

Subscribes /odom, /imu/data (optional), /petcat/play_target, /petcat/active_skill and
/petcat/entities. Bad messages are counted on /diagnostics, logged (throttled) and ignored.
/odom and /imu/data arrive at up to 250 Hz but matter only at a decision, so they are taken
serialized (no per-message deserialisation, about half the CPU) and decoded when the brain
decides; a bad one is counted then.

    python -m petcat_brain --ros-args -p seed:=3 -p decision_period:=2.0
    ros2 param set /brain forced_mode PLAYING     # '' frees the attractor again
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu
from std_msgs.msg import Float32MultiArray, String, UInt8
from visualization_msgs.msg import MarkerArray

from petcat_brain.brain_core import BrainConfig, BrainCore, Decision, load_policy
from petcat_brain.installed import installed_skills
from petcat_brain.observation import ObservationInputs
from petcat_brain.params import BrainParams
from petcat_msgs_py import codec, manifest, qos, topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter, build_diagnostic_array
from petcat_msgs_py.entities import decode_entities
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.manifest import ModelIntegrityError
from petcat_msgs_py.params import ConfigError
from petcat_msgs_py.ros_main import run_node
from petcat_msgs_py.ros_params import declare_parameters
from petcat_msgs_py.ros_subscriptions import subscribe_checked
from petcat_msgs_py.types import GET_UP_SKILL as GET_UP
from petcat_msgs_py.types import MOOD_LABELS, BaseSample, Mood, SkillId
from petcat_msgs_py.types import projected_gravity as gravity_in_body
from petcat_skills.fall import FALLEN_GRAVITY_Z

NODE_NAME = BrainParams.node_name
#: A play target not heard from for this long (node clock) is no longer seen.
PLAY_TARGET_TIMEOUT_S = 1.0
#: Odometry / IMU older than this (node clock) is not used: the brain waits for fresh data.
STATE_TIMEOUT_S = 2.0
DIAGNOSTICS_PERIOD_S = 1.0
#: Sampled periods and decision times kept for inspection (tests, dashboards).
HISTORY = 1000


class BrainNode(Node):
    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = declare_parameters(self, BrainParams)
        p = self.params
        self.rejections = RejectionCounter()
        self.counts: collections.Counter = collections.Counter()
        self.decision_periods: collections.deque[float] = collections.deque(maxlen=HISTORY)
        """the periods sampled for the decision timer, in order"""
        self.decision_times: collections.deque[float] = collections.deque(maxlen=HISTORY)
        """node-clock times of the published decisions"""
        self.last_decision: Decision | None = None

        policy, warning = load_policy(p.policy, seed=p.seed, background=True)
        self.policy_warning = warning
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
            ),
            policy=policy,
        )
        self.get_logger().info(f"policy: {policy.name}")
        # Which skills the executor can run (their policies verify and load): found in the
        # background like the policy, since it imports torch; the first decision waits.
        self._installed: frozenset[SkillId] | None = None
        self._installed_finder = threading.Thread(target=self._find_installed, daemon=True)
        self._installed_finder.start()

        self._base: BaseSample | None = None
        self._base_at = -math.inf
        self._odom_raw: bytes | None = None
        self._imu_fallen = False
        self._imu_at = -math.inf
        self._imu_raw: bytes | None = None
        self._play_target: np.ndarray | None = None
        self._play_target_at = -math.inf
        self._active_skill: str | None = None
        self._skill_since: float | None = None
        self._entities_heard = False

        self._pub_skill = self.create_publisher(UInt8, topics.SKILL, qos.DECISION)
        self._pub_goal = self.create_publisher(PointStamped, topics.GOAL, qos.DECISION)
        self._pub_mode = self.create_publisher(String, topics.MODE, qos.LATCHED)
        self._pub_mood = self.create_publisher(Float32MultiArray, topics.MOOD, qos.DEFAULT)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DEFAULT)

        self.create_subscription(Odometry, topics.ODOM, self._on_odom_raw, qos.SENSOR, raw=True)
        self.create_subscription(Imu, topics.IMU, self._on_imu_raw, qos.SENSOR, raw=True)
        self._subscribe(PointStamped, topics.PLAY_TARGET, qos.SENSOR, self._on_play_target)
        self._subscribe(String, topics.ACTIVE_SKILL, qos.LATCHED, self._on_active_skill)
        self._subscribe(MarkerArray, topics.ENTITIES, qos.LATCHED, self._on_entities)

        # Before /clock arrives (use_sim_time) the node clock reads 0: start the core there
        # (so /petcat/mode is latched at once) and re-anchor it without elapsed time once the
        # clock becomes valid.
        now = self._now()
        self._clock_valid = now > 0.0
        self._started_at = now
        self._publish_mode_changes(self.core.start(now))

        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        # Armed once the clock is valid, so the first decision comes one period after the
        # sim starts rather than at once for a deadline that passed while time read 0.
        self._decision_timer = self.create_timer(1.0, self._on_decision_timer, autostart=False)
        if self._clock_valid:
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
        now = self._now()
        if "forced_mode" in updates:
            mode = self.params.forced
            self.get_logger().info(f"forced_mode -> {mode.value if mode else 'free'}")
            self._publish_mode_changes(self.core.set_forced_mode(mode, now))
        if "decision_period" in updates:
            self.core.set_decision_period(self.params.fixed_period)
            self.get_logger().info(f"decision_period -> {self.params.decision_period}")

    # ------------------------------------------------------------------ time
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _advance(self) -> float:
        """Advance the core to the node clock; publishes mode changes. Returns now."""
        now = self._now()
        if not self._clock_valid and now > 0.0:
            self._clock_valid = True
            self._started_at = now
            self.core.rebase(now)
            self._arm_decision_timer()
        self._publish_mode_changes(self.core.advance(now))
        return now

    def _arm_decision_timer(self) -> None:
        period = self.core.next_period()
        self.decision_periods.append(period)
        self._decision_timer.timer_period_ns = int(round(period * 1e9))
        self._decision_timer.reset()

    # ------------------------------------------------------------------ decisions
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
        if self._active_skill == GET_UP or self.fallen(now):
            self.counts["skipped_get_up"] += 1
            return None
        if not self.odometry_fresh(now):
            self.counts["waiting_for_odom"] += 1
            self.get_logger().warning(
                f"no valid {topics.ODOM} in the last {STATE_TIMEOUT_S} s: not deciding (is the "
                "sim or robot driver running, on this ROS_DOMAIN_ID?)", throttle_duration_sec=5.0)
            return None
        if self._models_loading():
            # Waiting for them here would block this executor's mood and mode updates for
            # seconds (tens of sim seconds in lockstep) and then publish the missed mode
            # changes in one burst.
            self.counts["waiting_for_models"] += 1
            self.get_logger().info("the policy and skill models are still loading: not "
                                   "deciding yet", throttle_duration_sec=5.0)
            return None
        since = self._skill_since if self._skill_since is not None else self._started_at
        seen = now - self._play_target_at <= PLAY_TARGET_TIMEOUT_S
        inputs = ObservationInputs(base=self._base, time_in_skill=max(0.0, now - since),
                                   play_target=self._play_target if seen else None)
        self._use_installed_skills()
        try:
            decision = self.core.decide(inputs, now)
        except ValueError as exc:  # a non-finite observation from odd but valid input
            self.counts["decision_errors"] += 1
            self.get_logger().error(f"brain decision failed: {exc}", throttle_duration_sec=5.0)
            return None
        self._pub_goal.publish(codec.encode_point(decision.goal, now))
        self._pub_skill.publish(codec.encode_skill(decision.skill))
        self.decision_times.append(now)
        self.last_decision = decision
        self.counts["decisions"] += 1
        self.counts[f"outcome/{decision.outcome.value}"] += 1
        if decision.not_installed:
            self.counts["masked_not_installed"] += 1
        self.get_logger().debug(
            f"{decision.mode.value if decision.mode else '-'}: {decision.proposed.skill_name}"
            f" -> {decision.skill.skill_name} ({decision.outcome.value}), goal "
            f"{np.round(decision.goal[:2], 2).tolist()}")
        return decision

    def destroy_node(self) -> None:
        # A start-up thread still importing torch when the interpreter exits aborts the
        # process ("terminate called without an active exception"): let it finish first.
        finder = self._installed_finder
        if finder is not None:
            finder.join(timeout=60.0)
        super().destroy_node()

    def _find_installed(self) -> None:
        # After the policy's own background load: two threads importing torch at once can
        # deadlock (a respawned brain once never decided again).
        wait_loaded = getattr(self.core.policy, "wait_loaded", None)
        if wait_loaded is not None:
            wait_loaded()
        try:
            self._installed = installed_skills()
        except Exception:  # noqa: BLE001 - never without a mask: the scripted skills only
            self._installed = frozenset(s for s in SkillId if s not in (SkillId.WALK,
                                                                        SkillId.CROUCH))

    def _models_loading(self) -> bool:
        """The policy or the installed-skill check is still loading in the background."""
        finder = self._installed_finder
        return (not getattr(self.core.policy, "loaded", True)
                or (finder is not None and finder.is_alive()))

    def _use_installed_skills(self) -> None:
        """Mask decisions to the installed skills, as in training (once, at the first one)."""
        if self._installed_finder is None:
            return
        self._installed_finder.join()
        self._installed_finder = None
        self.core.installed = self._installed
        missing = sorted(s.skill_name for s in SkillId if s not in self._installed)
        if missing:
            self.get_logger().warning(
                f"no verified policy for {', '.join(missing)} in {manifest.MODELS_DIR}: "
                "decisions for them become HOLD, as in training (see README 'Retraining')")

    def _publish_mode_changes(self, changes: list) -> None:
        for change in changes:
            self._pub_mode.publish(codec.encode_string(change.mode.value))
            self.counts["mode_changes"] += 1
            self.get_logger().info(f"mode {change.previous.value if change.previous else '-'}"
                                   f" -> {change.mode.value} ({change.reason})")
        stop = self.core.stop_blocked() if changes else None
        if stop is not None:  # e.g. walking when RESTING begins: stay now, not next decision
            self._pub_skill.publish(codec.encode_skill(stop))
            self.counts["blocked_skill_stopped"] += 1

    def _on_mood_timer(self) -> None:
        self._advance()
        self._pub_mood.publish(codec.encode_mood(Mood(self.core.mood.values)))

    # ------------------------------------------------------------------ inputs
    def _subscribe(self, msg_type: type, topic: str, profile: object,
                   handler: Callable[[object], None]) -> None:
        subscribe_checked(self, msg_type, topic, profile, handler, self._reject)

    def _reject(self, topic: str, exc: ContractError) -> None:
        if self.rejections.record_error(topic, exc, time.monotonic()):
            self.get_logger().warning(self.rejections.log_line(topic, exc.reason))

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
                    _, self._base = codec.decode_odometry(msg)
                    self._base_at = now
                except ContractError as exc:
                    self._reject(topics.ODOM, exc)
        if self._imu_raw is not None:
            msg = self._deserialize(self._imu_raw, Imu, topics.IMU)
            self._imu_raw = None
            if msg is not None:
                try:
                    _, sample = codec.decode_imu(msg)
                    gravity_z = gravity_in_body(sample.orientation)[2]
                    self._imu_fallen, self._imu_at = bool(gravity_z > FALLEN_GRAVITY_Z), now
                except ContractError as exc:
                    self._reject(topics.IMU, exc)

    def _deserialize(self, data: bytes, msg_type: type, topic: str) -> object | None:
        try:
            return deserialize_message(data, msg_type)
        except Exception as exc:  # noqa: BLE001 - any undecodable payload is just bad input
            self._reject(topic, ContractError(f"undecodable {msg_type.__name__}: {exc}"))
            return None

    def odometry_fresh(self, now: float) -> bool:
        return self._base is not None and now - self._base_at <= STATE_TIMEOUT_S

    def fallen(self, now: float) -> bool:
        """The IMU (when there is one) says the trunk is fallen; the executor's get_up is
        the primary signal, this guards the gap before it reports."""
        return self._imu_fallen and now - self._imu_at <= STATE_TIMEOUT_S

    def _on_play_target(self, msg: PointStamped) -> None:
        _, xyz = codec.decode_point(msg, "play target")
        self._play_target, self._play_target_at = xyz, self._now()

    def _on_active_skill(self, msg: String) -> None:
        name = codec.decode_active_skill(msg)
        if name != self._active_skill:
            if name == GET_UP:
                self.get_logger().info("get_up active: the brain waits")
            self._active_skill, self._skill_since = name, self._now()

    def _on_entities(self, msg: MarkerArray) -> None:
        entities = tuple(decode_entities(msg))
        self.core.set_entities(entities)
        self._entities_heard = True
        self.counts["entity_updates"] += 1

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> tuple[Level, str, dict[str, object]]:
        mode = self.core.mode
        values: dict[str, object] = {
            "mode": mode.value if mode else "none (attractor off)",
            "forced_mode": self.core.forced_mode.value if self.core.forced_mode else "",
            "policy": self.core.policy.name,
            # bringup's lockstep start waits for this before the sim's clock may move
            "models_loaded": not self._models_loading(),
            "active_skill": self._active_skill or "",
            "node_time": self._now(),
            "last_period_s": self.decision_periods[-1] if self.decision_periods else 0.0,
            "entities_from_topic": self._entities_heard,
            "skills_installed": ",".join(sorted(s.skill_name for s in self.core.installed)),
            **{f"mood/{k}": float(v) for k, v in zip(MOOD_LABELS, self.core.mood.values,
                                                     strict=True)},
            **dict(sorted(self.counts.items())),
        }
        now = self._now()
        self._decode_latest_state(now)
        if not self.odometry_fresh(now):
            return Level.WARN, f"waiting for {topics.ODOM}", values
        if self._active_skill == GET_UP or self.fallen(now):
            return Level.OK, "waiting: get_up", values
        if self._models_loading():
            return Level.OK, "waiting: loading the policy and skill models", values
        if self.policy_warning:
            return Level.WARN, "deciding with a uniform-random policy (no trained brain)", values
        return Level.OK, "deciding", values

    def publish_diagnostics(self) -> None:
        level, message, values = self.status()
        self._pub_diag.publish(build_diagnostic_array(
            NODE_NAME, self._now(), level, message, values, self.rejections))


def main(args: list[str] | None = None) -> int:
    """Run the brain node until SIGINT or SIGTERM; exit status (2 for a bad parameter, or
    ``policy:=trained`` without a verified model)."""
    return run_node("petcat_brain", BrainNode, args, startup_errors=(ModelIntegrityError,))
