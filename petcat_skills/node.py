"""The skill executor node ``skill_executor``: a thin ROS wrapper of ``SkillExecutorCore``.

Robot state in, one motor command per control tick out:

- ``/joint_states``, ``/imu/data``, ``/odom`` (sensor QoS) are taken serialized. Their
  header stamps are read straight from the CDR bytes, and the three messages of one instant
  (same stamp, as the sim and a Go1 driver publish them) make one robot state. Only a state
  that is going to be ticked is deserialized and decoded with ``petcat_msgs_py.codec``: at
  250 Hz robot state that is one in five.
- **realtime**: event-driven. The core ticks on the first fresh state at or after each
  control period (``control_rate_hz``, 50) of robot-state time, so a command leaves
  within a fraction of a millisecond of the state it answers (one period of latency
  visibly degrades walking: scripts/eval_walk.py's latency grid). A steady-clock watchdog
  at the control rate covers the stale case: no fresh robot state for ``stale_timeout``
  (100 ms) -> the core's damping command at the control rate, active skill ``damping``,
  ERROR on /diagnostics.
- **lockstep**: every robot state message is one tick (the sim advances one 20 ms period
  per command and republishes its state while it waits). A lockstep sim without state is
  frozen, not running open-loop, so a stale state is reported (ERROR) but no damping is
  sent: an unanswered extra command would advance the sim and leave two commands
  circulating for the rest of the run.
- A realtime robot whose legs are folded under the trunk, or whose trunk is not upright, at
  the first state was let down by its watchdog while no executor ran (e.g. a respawn after a
  crash): get_up runs first.
- ``clock_mode:=auto`` (default) decides from the first states before sending anything:
  a state that advances on its own is realtime, the same state republished is lockstep.

Requests: ``/petcat/skill`` (UInt8 id, HOLD keeps the active skill), ``/petcat/goal``
(PointStamped in odom), ``/cmd_vel`` (Twist), ``/petcat/mode`` (latched String). Bad ones are
counted per topic and reason on /diagnostics, logged once a second at most, and ignored.
Publishes ``/petcat/motor_command`` (command QoS), ``/petcat/active_skill`` (latched, on
change) and ``/diagnostics`` (active and requested skill, clock mode, stale state, falls,
recoveries, missing policies, rejections per topic and reason, state-to-command latency).
A skill tick that raises is answered with damping and reported, not a dead node. Service
``~/get_up`` runs get_up now (for a tangled robot the tilt test does not call fallen).

The core's clock is the steady clock (stale detection must run when the robot's time
stops); the node clock (sim time with ``use_sim_time``) only stamps /diagnostics.

    python -m petcat_skills --ros-args -p use_sim_time:=true
    python bringup/run_skills.py --clock lockstep
"""

from __future__ import annotations

import collections
import math
import pathlib
import struct
import time
from collections.abc import Callable

import numpy as np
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

from petcat_msgs_py import codec, manifest, qos, robot, topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter, build_diagnostic_array
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.realtime import apply_realtime_priority
from petcat_msgs_py.ros_main import run_node
from petcat_msgs_py.ros_params import declare_parameters, log_scheduling
from petcat_msgs_py.ros_subscriptions import subscribe_checked
from petcat_msgs_py.types import MotorCommand, RobotState, SkillId
from petcat_skills import fall
from petcat_skills.executor import ExecutorOutput, SkillExecutorCore, is_folded
from petcat_skills.params import NOMINAL_RATE_HZ, ExecutorConfig

NODE_NAME = "skill_executor"
STATE_TYPES: dict[str, type] = {
    topics.JOINT_STATES: JointState,
    topics.IMU: Imu,
    topics.ODOM: Odometry,
}
#: Ticks whose state-to-command latency /diagnostics summarises.
LATENCY_WINDOW = 500
#: While stale, the error is logged again this often (s).
STALE_LOG_PERIOD = 5.0
_FIX = {
    topics.SKILL: "request ignored, the active skill continues",
    topics.GOAL: "goal ignored; publish a finite geometry_msgs/PointStamped in frame 'odom' "
                 "(petcat_msgs_py.codec.encode_point)",
    topics.CMD_VEL: "ignored; publish a finite geometry_msgs/Twist within the walk policy's "
                    f"range |vx, vy, wz| <= {codec.MAX_CMD_VEL.tolist()}",
    topics.MODE: "mode ignored",
}
_STATE_FIX = ("state ignored; the robot driver must publish the contract's /joint_states, "
              "/imu/data and /odom (petcat_msgs_py.codec.encode_robot_state)")


def peek_stamp_ns(data: bytes) -> int | None:
    """``header.stamp`` (ns) of a serialized JointState, Imu or Odometry (their first field is
    the header) without deserializing it; None unless it is plain CDR with room for a stamp."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class StateAssembler:
    """Groups /joint_states, /imu/data and /odom into robot states: the three topics with one
    stamp. The three arrive on separate readers, so a few partial instants are kept at once
    (arrival order across topics is not guaranteed); completing one drops the older partial
    ones. A stamp repeated after it completed is another state (the lockstep sim republishes
    while it waits for a command).

    ``settle_on_complete=False``: the older partial instants are dropped only by ``settle``,
    once the caller has found the completed state usable, so a malformed instant stamped in
    the future cannot push out the real robot's instant in progress."""

    #: Partial instants kept at once; older ones are dropped (counted in ``abandoned``).
    MAX_PENDING = 4

    def __init__(self, settle_on_complete: bool = True) -> None:
        self.settle_on_complete = settle_on_complete
        self.raw: dict[str, bytes] = {}
        """the messages of the state completed last, by topic"""
        self.latest_stamp: dict[str, int] = {}
        self.rounds = 0
        self.abandoned = 0
        self._pending: dict[int, dict[str, bytes]] = {}

    def add(self, topic: str, stamp_ns: int, data: bytes) -> bool:
        """Store one message; True when it completes a state (then ``raw`` holds it)."""
        self.latest_stamp[topic] = stamp_ns
        parts = self._pending.setdefault(stamp_ns, {})
        parts[topic] = data
        if len(parts) < len(STATE_TYPES):
            if len(self._pending) > self.MAX_PENDING:
                del self._pending[next(iter(self._pending))]
                self.abandoned += 1
            return False
        del self._pending[stamp_ns]
        if self.settle_on_complete:
            self.settle(stamp_ns)
        self.raw = parts
        self.rounds += 1
        return True

    def settle(self, stamp_ns: int) -> None:
        """The state at ``stamp_ns`` is in use: drop the partial instants older than it."""
        older = [s for s in self._pending if s < stamp_ns]
        for s in older:
            del self._pending[s]
        self.abandoned += len(older)


class TickGrid:
    """Realtime tick schedule in robot-state time: the first fresh state at or after each
    multiple of the control period ticks. Anchored to multiples of the period (not to the
    first tick), so it realigns by itself after a gap, and which states tick is predictable
    (with the sim at 250 Hz: the states stamped at whole multiples of 20 ms).

    A state up to half a state period early (at most a quarter control period) still
    ticks, so a 50 Hz driver with a few ms of stamp jitter is not ticked at 25 Hz; the
    state period is estimated from the stamps (``observe``)."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = int(period_ns)
        self.max_tolerance_ns = self.period_ns // 4
        self.state_period_ns: float | None = None
        """running estimate of the robot-state period (ns)"""
        self.next_due: int | None = None
        self.last: int | None = None
        self._previous: int | None = None

    def reset(self) -> None:
        self.next_due = self.last = self._previous = None

    def observe(self, stamp_ns: int) -> None:
        """Every fresh robot state, ticked or not."""
        if self._previous is not None and stamp_ns > self._previous:
            step = stamp_ns - self._previous
            old = self.state_period_ns
            self.state_period_ns = float(step) if old is None else 0.9 * old + 0.1 * step
        self._previous = stamp_ns

    @property
    def tolerance_ns(self) -> int:
        if self.state_period_ns is None:
            return 0
        return min(self.max_tolerance_ns, int(self.state_period_ns) // 2)

    def regressed(self, stamp_ns: int) -> bool:
        """Robot time went backwards (a sim reset): the schedule must restart."""
        return self.last is not None and stamp_ns < self.last

    def due(self, stamp_ns: int) -> bool:
        return self.next_due is None or stamp_ns >= self.next_due - self.tolerance_ns

    def consume(self, stamp_ns: int) -> None:
        """A tick happened on ``stamp_ns``."""
        self.last = stamp_ns
        p = self.period_ns
        self.next_due = ((stamp_ns + self.tolerance_ns) // p + 1) * p


class SkillExecutorNode(Node):
    """Parameters, subscriptions, tick scheduling and publishing around the core."""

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
        self.rejections = RejectionCounter()
        self.counts: collections.Counter = collections.Counter()
        self.clock_mode: str | None = None if c.clock_mode == "auto" else c.clock_mode
        """realtime or lockstep; None while auto-detection waits for a second state"""
        self.latencies: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)
        """seconds from the message completing a robot state to its command being published"""
        self.active_skill: str | None = None
        """the last value published on /petcat/active_skill"""
        self._assembler = StateAssembler(settle_on_complete=False)
        self._grid = TickGrid(round(c.control_period * 1e9))
        self._detect_stamp: int | None = None
        self._round_stamp: int | None = None
        self._tick_stamp: int | None = None
        self._first_state_at: float | None = None
        self._fresh_at = -math.inf  # steady time of the last fresh, usable robot state
        self._message_at = -math.inf  # steady time of the last robot state message
        self._stale = False
        self._stale_logged_at = -math.inf
        self.last_tick_error = ""
        self._tick_errors_reported = 0

        self._pub_command = self.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND,
                                                  qos.COMMAND)
        self._pub_active = self.create_publisher(String, topics.ACTIVE_SKILL, qos.LATCHED)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DEFAULT)
        for topic, msg_type in STATE_TYPES.items():
            self.create_subscription(msg_type, topic, self._state_callback(topic), qos.SENSOR,
                                     raw=True)
        self._subscribe(UInt8, topics.SKILL, qos.DECISION, self._on_skill)
        self._subscribe(PointStamped, topics.GOAL, qos.DECISION, self._on_goal)
        self._subscribe(Twist, topics.CMD_VEL, qos.DEFAULT, self._on_cmd_vel)
        # Latched (the current mode on joining) but deeper than the publisher's depth 1: a
        # burst of bad messages must not push the brain's next mode out unread (fuzzing at
        # 20 Hz dropped 14 of 57 real mode changes with depth 1).
        self._subscribe(String, topics.MODE, QoSProfile(
            history=qos.LATCHED.history, depth=10, reliability=qos.LATCHED.reliability,
            durability=qos.LATCHED.durability), self._on_mode)
        self.create_service(Trigger, "~/get_up", self._on_get_up)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(c.control_period, self._on_watchdog, clock=steady)
        self.create_timer(1.0 / c.diagnostics_rate_hz, self.publish_diagnostics, clock=steady)

        self.scheduling = log_scheduling(self, apply_realtime_priority(c.realtime_priority))

        speed = c.control_rate_hz / NOMINAL_RATE_HZ
        if abs(speed - 1.0) > 1e-9:
            self.get_logger().warning(
                f"control_rate_hz {c.control_rate_hz:g}: the skills are timed in ticks of "
                f"{1e3 / NOMINAL_RATE_HZ:.0f} ms and the policies trained at "
                f"{NOMINAL_RATE_HZ:g} Hz, so they will run {speed:.2g}x as fast as designed")
        self.get_logger().info(
            f"skill executor up: clock_mode {c.clock_mode}, {c.control_rate_hz:g} Hz, stale "
            f"after {c.stale_timeout * 1e3:.0f} ms, requested {c.initial_skill}; waiting for "
            f"{', '.join(STATE_TYPES)}")

    # ------------------------------------------------------------------ robot state
    def _state_callback(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            self._on_state_message(topic, data, time.perf_counter())
        return callback

    def _on_state_message(self, topic: str, data: bytes, received: float) -> None:
        self._message_at = time.monotonic()
        stamp = peek_stamp_ns(data)
        if stamp is None:  # not plain CDR (or garbage): let the deserializer judge it
            msg = self._deserialize(data, topic)
            if msg is None:
                return
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._assembler.add(topic, stamp, data):
            self._on_state(stamp, received)

    def _on_state(self, stamp: int, received: float) -> None:
        """A complete robot state (three messages, one stamp)."""
        fresh = stamp != self._round_stamp
        self._round_stamp = stamp
        if self.clock_mode is None and not self._detect_clock_mode(stamp):
            return
        if self.clock_mode == "lockstep":
            self._check_lockstep_stamp(stamp)
            self._tick_on_state(stamp, received)
            return
        if not fresh:
            return
        regressed = self._grid.regressed(stamp)
        self._grid.observe(stamp)
        if not regressed and not self._grid.due(stamp):
            self._assembler.settle(stamp)
            self._mark_fresh(time.monotonic())  # decoded lazily: only ticked states
            return
        # Time going back restarts the schedule only once such a state decodes: a malformed
        # instant with an old stamp must neither reset it nor log a line per message.
        if self._tick_on_state(stamp, received):
            if regressed:
                self.get_logger().info(
                    f"robot state time went back from {self._grid.last * 1e-9:.3f} to "
                    f"{stamp * 1e-9:.3f} s (sim reset?): restarted the tick schedule")
                self._grid.reset()
            self._grid.consume(stamp)

    def _detect_clock_mode(self, stamp: int) -> bool:
        """clock_mode auto: compare the second robot state with the first (no command has
        been sent yet). True once decided."""
        first = self._detect_stamp
        if first is None or stamp < first:  # a reset in between: start over
            self._detect_stamp = stamp
            return False
        if stamp == first:
            self.clock_mode = "lockstep"
            why = f"the robot state at t={stamp * 1e-9:.3f} s was republished unchanged"
        else:
            self.clock_mode = "realtime"
            why = f"the robot state advanced {(stamp - first) * 1e-6:.1f} ms on its own"
        self.get_logger().info(f"clock_mode auto -> {self.clock_mode}: {why}")
        return True

    def _check_lockstep_stamp(self, stamp: int) -> None:
        last = self._tick_stamp
        if last is not None and 0 < stamp - last < self._grid.period_ns // 2:
            self.counts["lockstep_fast_states"] += 1
            self.get_logger().warning(
                f"clock_mode lockstep, but the robot state advanced only "
                f"{(stamp - last) * 1e-6:.1f} ms since the last tick: this robot runs in "
                "realtime, and the skills now tick on every state; use clock_mode:=realtime "
                "or auto", throttle_duration_sec=5.0)

    def _tick_on_state(self, stamp: int, received: float) -> bool:
        """Decode the current round, give it to the core and tick; False if it was bad."""
        state = self._decode_round(stamp)
        if state is None:
            return False
        now = time.monotonic()
        try:
            self.core.update_state(state, now)
        except ContractError as exc:
            self._reject(topics.IMU if "imu" in str(exc) else topics.JOINT_STATES, exc)
            return False
        self._assembler.settle(stamp)
        self._mark_fresh(now)
        self._tick_stamp = stamp
        if self.core.stats.ticks == 0 and self.clock_mode == "realtime" and (
                is_folded(state) or not fall.is_upright(state)):
            # A realtime robot without commands damps and sinks: onto its belly from a stance,
            # often onto a hip, tilted, from mid-gait. Found so at start, the executor that held
            # it died (or none ever did). Stand it up first.
            self.counts["collapsed_at_start"] += 1
            self.core.recover()
            self.get_logger().info("legs folded or trunk tilted at start (the robot's "
                                   "watchdog let it collapse): get_up first, then "
                                   f"{self.core.requested.skill_name}")
        self._tick(now)
        self.latencies.append(time.perf_counter() - received)
        return True

    def _tick(self, now: float) -> None:
        """One core tick, published. A bug in a skill must not leave the robot on its last
        command or kill the node: it is logged, counted, and answered with damping."""
        try:
            out = self.core.tick(now)
        except Exception as exc:  # noqa: BLE001 - the safety net for the unexpected
            self.counts["tick_errors"] += 1
            self.last_tick_error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"skill tick failed ({self.last_tick_error}); sending "
                                    "damping. This is a bug: please report it",
                                    throttle_duration_sec=5.0)
            q = None if self.core.state is None else self.core.state.joints.position
            self._send(self._pub_command, codec.encode_motor_command(MotorCommand.damping(q)))
            return
        self._publish(out)

    def _decode_round(self, stamp: int) -> RobotState | None:
        msgs = {}
        for topic in STATE_TYPES:
            msgs[topic] = self._deserialize(self._assembler.raw[topic], topic)
            if msgs[topic] is None:
                return None
        self.counts["states_decoded"] += 1
        decoded = []
        for topic, decode in ((topics.JOINT_STATES, codec.decode_joint_state),
                              (topics.IMU, codec.decode_imu),
                              (topics.ODOM, codec.decode_odometry)):
            try:
                decoded.append(decode(msgs[topic])[1])
            except ContractError as exc:
                self._reject(topic, exc)
                return None
        joints, imu, base = decoded
        return RobotState(stamp=stamp * 1e-9, joints=joints, imu=imu, base=base)

    def _deserialize(self, data: bytes, topic: str) -> object | None:
        try:
            return deserialize_message(data, STATE_TYPES[topic])
        except Exception as exc:  # noqa: BLE001 - any undecodable payload is just bad input
            self._reject(topic, ContractError(f"undecodable {STATE_TYPES[topic].__name__} "
                                              f"({len(data)} bytes): {exc}"))
            return None

    def _mark_fresh(self, now: float) -> None:
        if self._first_state_at is None:
            self._first_state_at = now
        if self._stale:
            self.get_logger().info(
                f"fresh robot state again after {(now - self._fresh_at) * 1e3:.0f} ms; "
                f"resuming {self.core.requested.skill_name}")
            self._stale = False
        self._fresh_at = now

    # ------------------------------------------------------------------ stale watchdog
    def state_age(self, now: float | None = None) -> float:
        """Seconds (steady clock) since the last fresh robot state; inf before the first."""
        return (time.monotonic() if now is None else now) - self._fresh_at

    def _on_watchdog(self) -> None:
        if self._first_state_at is None or self.clock_mode is None:
            return
        now = time.monotonic()
        age = self.state_age(now)
        if age < self.config.stale_timeout - 1e-9:
            return
        entering = not self._stale
        if entering:
            self._stale = True
            self.counts["stale_episodes"] += 1
        if self.clock_mode == "realtime":
            self._tick(now)
            return
        if entering or now - self._stale_logged_at >= STALE_LOG_PERIOD:
            self._stale_logged_at = now
            self.get_logger().error(f"{self.stale_reason(now)}; lockstep: the sim steps only "
                                    "on commands, so the robot is frozen (no damping sent)")

    def stale_reason(self, now: float | None = None) -> str:
        """Why there is no fresh robot state, for logs and /diagnostics."""
        now = time.monotonic() if now is None else now
        why = (f"no fresh robot state for {self.state_age(now) * 1e3:.0f} ms (limit "
               f"{self.config.stale_timeout * 1e3:.0f} ms)")
        if now - self._message_at >= self.config.stale_timeout:
            return why + f": nothing on {', '.join(STATE_TYPES)}; is the robot driver or sim up?"
        latest = self._assembler.latest_stamp
        stamps = ", ".join(f"{t} {latest[t] * 1e-9:.3f}" for t in STATE_TYPES if t in latest)
        if len(latest) == len(STATE_TYPES) and len(set(latest.values())) == 1:
            if self.clock_mode == "realtime" and self._round_stamp in latest.values():
                return why + (f": the same state (t={self._round_stamp * 1e-9:.3f} s) repeats; "
                              "a lockstep sim waiting for commands? use clock_mode:=auto")
            return why + f": states arrive but are rejected (see rejected/*; last: {stamps})"
        return why + (f": the three state topics never share a stamp (latest: {stamps}); the "
                      "executor needs them from the same instant")

    # ------------------------------------------------------------------ output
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

    def _publish(self, out: ExecutorOutput) -> None:
        if not self._send(self._pub_command, codec.encode_motor_command(out.command)):
            return
        self.counts["commands_published"] += 1
        for warning in out.warnings:
            self.get_logger().warning(warning)
        if out.active_skill != self.active_skill:
            self.get_logger().info(f"active skill {self.active_skill or '-'} -> "
                                   f"{out.active_skill} (requested {out.requested_skill})")
            self._send(self._pub_active, codec.encode_string(out.active_skill))
            self.active_skill = out.active_skill
        if out.error is not None:
            now = time.monotonic()
            if out.switched or now - self._stale_logged_at >= STALE_LOG_PERIOD:
                self._stale_logged_at = now
                self.get_logger().error(f"{self.stale_reason(now)}; sending damping")

    # ------------------------------------------------------------------ requests
    def _subscribe(self, msg_type: type, topic: str, profile: object,
                   handler: Callable[[object], None]) -> None:
        subscribe_checked(self, msg_type, topic, profile, handler, self._reject)

    def _reject(self, topic: str, exc: ContractError) -> None:
        if self.rejections.record_error(topic, exc, time.monotonic()):
            fix = _FIX.get(topic, _STATE_FIX)
            self.get_logger().warning(f"{self.rejections.log_line(topic, exc.reason)}; {fix}")

    def _on_skill(self, msg: UInt8) -> None:
        before = self.core.requested
        skill = self.core.request_skill(getattr(msg, "data", None))
        self.counts["skill_requests"] += 1
        if skill != SkillId.HOLD and skill != before:
            self.get_logger().info(f"requested {skill.skill_name} (active "
                                   f"{self.core.active_name})")

    def _on_goal(self, msg: PointStamped) -> None:
        _, xyz = codec.decode_point(msg, "goal")
        self.core.set_goal(xyz[:2])
        self.counts["goals"] += 1

    def _on_cmd_vel(self, msg: Twist) -> None:
        self.core.set_cmd_vel(codec.decode_twist(msg), time.monotonic())
        self.counts["cmd_vel"] += 1

    def _on_mode(self, msg: String) -> None:
        self.core.set_mode(codec.decode_mode(msg))
        self.counts["modes"] += 1

    def _on_get_up(self, _request: Trigger.Request, response: Trigger.Response
                   ) -> Trigger.Response:
        self.core.recover()
        self.counts["get_up_requests"] += 1
        response.success = True
        response.message = (f"get_up from the next tick, then back to "
                            f"{self.core.requested.skill_name}")
        return response

    # ------------------------------------------------------------------ diagnostics
    def latency_summary(self) -> dict[str, float]:
        """p50 / p99 / max (ms) of the recent state-to-command latencies inside the node."""
        if not self.latencies:
            return {}
        ms = np.asarray(self.latencies) * 1e3
        return {"tick_latency_ms_p50": float(np.percentile(ms, 50)),
                "tick_latency_ms_p99": float(np.percentile(ms, 99)),
                "tick_latency_ms_max": float(ms.max())}

    def status(self) -> tuple[Level, str, dict[str, object]]:
        now = time.monotonic()
        core = self.core
        a = self._assembler
        values: dict[str, object] = {
            "clock_mode": self.config.clock_mode,
            "clock_mode_active": self.clock_mode or "detecting",
            "control_rate_hz": self.config.control_rate_hz,
            "stale_timeout": self.config.stale_timeout,
            "scheduling": self.scheduling.summary,
            **core.diagnostics(),
            "stale_state": self._stale,
            "state_age_ms": -1.0 if self._first_state_at is None else self.state_age(now) * 1e3,
            "last_state_stamp": -1.0 if self._round_stamp is None else self._round_stamp * 1e-9,
            "state_rounds": a.rounds,
            "state_rounds_incomplete": a.abandoned,
            **self.latency_summary(),
            **dict(sorted(self.counts.items())),
        }
        if self._first_state_at is None:
            level, message = Level.WARN, f"waiting for robot state on {', '.join(STATE_TYPES)}"
            if self.clock_mode is None and self._detect_stamp is not None:
                message = ("clock_mode auto: one robot state so far, waiting for the next to "
                           "tell realtime from lockstep")
        elif self._stale:
            level = Level.ERROR
            action = "sending damping" if self.clock_mode == "realtime" else "sim frozen"
            message = f"{self.stale_reason(now)}; {action}"
        else:
            level = Level.OK
            message = (f"{core.active_name} (requested {core.requested.skill_name}), "
                       f"{self.clock_mode}")
            missing = sorted(core.stats.policy_missing)
            if missing:
                level = Level.WARN
                message += (f"; policy not installed: {', '.join(missing)} (requests for it "
                            "hold stay)")
        errors = self.counts["tick_errors"]
        if errors > self._tick_errors_reported:
            level = Level.ERROR
            message += f"; {errors} skill ticks failed (last: {self.last_tick_error})"
            self._tick_errors_reported = errors
        if self.rejections.total:
            message += f"; {self.rejections.total} messages rejected"
        return level, message, values

    def publish_diagnostics(self) -> None:
        level, message, values = self.status()
        stamp = self.get_clock().now().nanoseconds * 1e-9
        self._send(self._pub_diag, build_diagnostic_array(
            NODE_NAME, stamp, level, message, values, self.rejections))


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
