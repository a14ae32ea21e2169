"""When and on what the skill executor ticks (no rclpy): robot-state assembly, the tick
schedule, clock-mode detection, the stale watchdog, collapse at start, requests and status.

``ExecutorRunner`` drives a ``SkillExecutorCore`` and hands each command to an
``ExecutorSink`` (the ROS node, or anything with the same two methods), so the timing logic
is testable and reusable without a ROS graph; the node only wires topics, parameters and
timers to it. Decoding the serialized messages is the node's (``StateDecoder``).

- **realtime**: event-driven. The core ticks on the first fresh state at or after each
  control period (``control_rate_hz``, 50) of robot-state time, so a command leaves within a
  fraction of a millisecond of the state it answers. ``on_watchdog`` (a steady-clock timer
  at the control rate) covers the stale case: no fresh robot state for ``stale_timeout`` ->
  the core's damping command, active skill ``damping``, ERROR in ``status``.
- **lockstep**: every robot state message is one tick (the sim advances one 20 ms period per
  command and republishes its state while it waits). A lockstep sim without state is frozen,
  not running open-loop, so a stale state is reported (ERROR) but no damping is sent: an
  unanswered extra command would advance the sim and leave two commands circulating.
- **auto** decides from the first states before sending anything: a state that advances on
  its own is realtime, the same state republished is lockstep.
- A realtime robot whose legs are folded under the trunk, or whose trunk is not upright, at
  the first state was let down by its watchdog while no executor ran (e.g. a respawn after a
  crash): get_up runs first.

Only a state that is going to be ticked is decoded: at 250 Hz robot state that is one in
five. The clock is the steady clock (stale detection must run when the robot's time stops).
"""

from __future__ import annotations

import collections
import math
import struct
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from petcat_msgs_py import topics
from petcat_msgs_py.diagnostics import Level, RejectionCounter
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.types import MotorCommand, RobotState, SkillId
from petcat_runtime.log import Log, Throttle
from petcat_skills.executor import ExecutorOutput, SkillExecutorCore
from petcat_skills.params import NOMINAL_RATE_HZ, ExecutorConfig

#: The three topics of one robot state, in the order a ``RobotState`` is built from them.
STATE_TOPICS = (topics.JOINT_STATES, topics.IMU, topics.ODOM)
#: Ticks whose state-to-command latency ``status`` summarises.
LATENCY_WINDOW = 500
#: While stale, the error is logged again this often (s).
STALE_LOG_PERIOD = 5.0
#: Repeated warnings of one kind (a lockstep robot running realtime, failing ticks): at most
#: one line this often (s).
WARNING_PERIOD = 5.0
_FIX = {
    topics.SKILL: "request ignored, the active skill continues",
    topics.GOAL: "goal ignored; publish a finite geometry_msgs/PointStamped in frame 'odom' "
                 "(petcat_msgs_py.ros.codec.encode_point)",
    topics.CMD_VEL: "ignored; publish a finite geometry_msgs/Twist within the walk policy's "
                    "range |vx, vy, wz| <= MAX_CMD_VEL (petcat_msgs_py.ros.codec)",
    topics.MODE: "mode ignored",
}
_STATE_FIX = ("state ignored; the robot driver must publish the contract's /joint_states, "
              "/imu/data and /odom (petcat_msgs_py.ros.codec.encode_robot_state)")


class ExecutorSink(Protocol):
    """Where the runner's output goes (the node's publishers)."""

    def send_command(self, command: MotorCommand) -> bool:
        """Publish one motor command; False if nothing could be sent (shutting down)."""

    def send_active_skill(self, name: str) -> None:
        """Publish the active skill (latched; called on change only)."""


class StateDecoder(Protocol):
    """Serialized robot-state messages -> contract types; raises ``ContractError``."""

    def stamp_ns(self, topic: str, data: bytes) -> int:
        """``header.stamp`` of a message ``peek_stamp_ns`` could not read."""

    def decode(self, topic: str, data: bytes) -> object:
        """The ``JointsState`` / ``ImuState`` / ``BaseState`` one message carries."""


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
        if len(parts) < len(STATE_TOPICS):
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


class ExecutorRunner:
    """The executor core, ticked on robot state (or the stale watchdog), with its status."""

    def __init__(self, config: ExecutorConfig, core: SkillExecutorCore, sink: ExecutorSink,
                 decoder: StateDecoder, log: Log,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.core = core
        self.sink = sink
        self.decoder = decoder
        self.log = log
        self._clock = clock
        self.rejections = RejectionCounter()
        self.counts: collections.Counter = collections.Counter()
        self.clock_mode: str | None = None if config.clock_mode == "auto" else config.clock_mode
        """realtime or lockstep; None while auto-detection waits for a second state"""
        self.latencies: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)
        """seconds from the message completing a robot state to its command being sent"""
        self.active_skill: str | None = None
        """the last active skill handed to the sink"""
        self.last_tick_error = ""
        self._assembler = StateAssembler(settle_on_complete=False)
        self._grid = TickGrid(round(config.control_period * 1e9))
        self._detect_stamp: int | None = None
        self._round_stamp: int | None = None
        self._tick_stamp: int | None = None
        self._first_state_at: float | None = None
        self._fresh_at = -math.inf  # steady time of the last fresh, usable robot state
        self._message_at = -math.inf  # steady time of the last robot state message
        self._stale = False
        self._stale_logged_at = -math.inf
        self._throttle = Throttle(WARNING_PERIOD)
        self._tick_errors_reported = 0

    def startup_lines(self) -> list[tuple[str, str]]:
        """(level, line) to log once the node is up."""
        c = self.config
        lines = []
        speed = c.control_rate_hz / NOMINAL_RATE_HZ
        if abs(speed - 1.0) > 1e-9:
            lines.append(("warning",
                f"control_rate_hz {c.control_rate_hz:g}: the skills are timed in ticks of "
                f"{1e3 / NOMINAL_RATE_HZ:.0f} ms and the policies trained at "
                f"{NOMINAL_RATE_HZ:g} Hz, so they will run {speed:.2g}x as fast as designed"))
        lines.append(("info",
            f"skill executor up: clock_mode {c.clock_mode}, {c.control_rate_hz:g} Hz, stale "
            f"after {c.stale_timeout * 1e3:.0f} ms, requested {c.initial_skill}; waiting for "
            f"{', '.join(STATE_TOPICS)}"))
        return lines

    # ------------------------------------------------------------------ robot state
    def on_state_message(self, topic: str, data: bytes, received: float) -> None:
        """One serialized /joint_states, /imu/data or /odom; ``received`` is its arrival
        (``time.perf_counter``), the start of the state-to-command latency."""
        self._message_at = self._clock()
        stamp = peek_stamp_ns(data)
        if stamp is None:  # not plain CDR (or garbage): let the deserializer judge it
            try:
                stamp = self.decoder.stamp_ns(topic, data)
            except ContractError as exc:
                self.reject(topic, exc)
                return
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
            self._mark_fresh(self._clock())  # decoded lazily: only ticked states
            return
        # Time going back restarts the schedule only once such a state decodes: a malformed
        # instant with an old stamp must neither reset it nor log a line per message.
        if self._tick_on_state(stamp, received):
            if regressed:
                self.log.info(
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
        self.log.info(f"clock_mode auto -> {self.clock_mode}: {why}")
        return True

    def _check_lockstep_stamp(self, stamp: int) -> None:
        last = self._tick_stamp
        if last is not None and 0 < stamp - last < self._grid.period_ns // 2:
            self.counts["lockstep_fast_states"] += 1
            self._warn_throttled(
                "lockstep_fast_states",
                f"clock_mode lockstep, but the robot state advanced only "
                f"{(stamp - last) * 1e-6:.1f} ms since the last tick: this robot runs in "
                "realtime, and the skills now tick on every state; use clock_mode:=realtime "
                "or auto")

    def _tick_on_state(self, stamp: int, received: float) -> bool:
        """Decode the current round, give it to the core and tick; False if it was bad."""
        state = self._decode_round(stamp)
        if state is None:
            return False
        now = self._clock()
        try:
            self.core.update_state(state, now)
        except ContractError as exc:
            self.reject(topics.IMU if "imu" in str(exc) else topics.JOINT_STATES, exc)
            return False
        self._assembler.settle(stamp)
        self._mark_fresh(now)
        self._tick_stamp = stamp
        if (self.core.stats.ticks == 0 and self.clock_mode == "realtime"
                and self.core.get_up_if_collapsed(tilted_counts=True)):
            # A realtime robot without commands damps and sinks: onto its belly from a stance,
            # often onto a hip, tilted, from mid-gait. Found so at start, the executor that held
            # it died (or none ever did).
            self.log.info("legs folded or trunk tilted at start (the robot's watchdog let it "
                          f"collapse): get_up first, then {self.core.requested.skill_name}")
        self._tick(now)
        self.latencies.append(time.perf_counter() - received)
        return True

    def _tick(self, now: float) -> None:
        """One core tick, sent. A bug in a skill must not leave the robot on its last command
        or kill the node: it is logged, counted, and answered with damping."""
        try:
            out = self.core.tick(now)
        except Exception as exc:  # noqa: BLE001 - the safety net for the unexpected
            self.counts["tick_errors"] += 1
            self.last_tick_error = f"{type(exc).__name__}: {exc}"
            self._warn_throttled("tick_errors", f"skill tick failed ({self.last_tick_error}); "
                                 "sending damping. This is a bug: please report it",
                                 level="error")
            q = None if self.core.state is None else self.core.state.joints.position
            self.sink.send_command(MotorCommand.damping(q))
            return
        self._send(out)

    def _decode_round(self, stamp: int) -> RobotState | None:
        parts = []
        for topic in STATE_TOPICS:
            try:
                parts.append(self.decoder.decode(topic, self._assembler.raw[topic]))
            except ContractError as exc:
                self.reject(topic, exc)
                return None
        self.counts["states_decoded"] += 1
        joints, imu, base = parts
        return RobotState(stamp=stamp * 1e-9, joints=joints, imu=imu, base=base)

    def _mark_fresh(self, now: float) -> None:
        if self._first_state_at is None:
            self._first_state_at = now
        if self._stale:
            self.log.info(f"fresh robot state again after {(now - self._fresh_at) * 1e3:.0f} "
                          f"ms; resuming {self.core.requested.skill_name}")
            self._stale = False
        self._fresh_at = now

    # ------------------------------------------------------------------ stale watchdog
    def state_age(self, now: float | None = None) -> float:
        """Seconds (steady clock) since the last fresh robot state; inf before the first."""
        return (self._clock() if now is None else now) - self._fresh_at

    def on_watchdog(self) -> None:
        """The steady-clock timer at the control rate."""
        if self._first_state_at is None or self.clock_mode is None:
            return
        now = self._clock()
        if self.state_age(now) < self.config.stale_timeout - 1e-9:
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
            self.log.error(f"{self.stale_reason(now)}; lockstep: the sim steps only on "
                           "commands, so the robot is frozen (no damping sent)")

    def stale_reason(self, now: float | None = None) -> str:
        """Why there is no fresh robot state, for logs and /diagnostics."""
        now = self._clock() if now is None else now
        why = (f"no fresh robot state for {self.state_age(now) * 1e3:.0f} ms (limit "
               f"{self.config.stale_timeout * 1e3:.0f} ms)")
        if now - self._message_at >= self.config.stale_timeout:
            return why + f": nothing on {', '.join(STATE_TOPICS)}; is the robot driver or sim up?"
        latest = self._assembler.latest_stamp
        stamps = ", ".join(f"{t} {latest[t] * 1e-9:.3f}" for t in STATE_TOPICS if t in latest)
        if len(latest) == len(STATE_TOPICS) and len(set(latest.values())) == 1:
            if self.clock_mode == "realtime" and self._round_stamp in latest.values():
                return why + (f": the same state (t={self._round_stamp * 1e-9:.3f} s) repeats; "
                              "a lockstep sim waiting for commands? use clock_mode:=auto")
            return why + f": states arrive but are rejected (see rejected/*; last: {stamps})"
        return why + (f": the three state topics never share a stamp (latest: {stamps}); the "
                      "executor needs them from the same instant")

    # ------------------------------------------------------------------ output
    def _send(self, out: ExecutorOutput) -> None:
        if not self.sink.send_command(out.command):
            return
        self.counts["commands_published"] += 1
        for warning in out.warnings:
            self.log.warning(warning)
        if out.active_skill != self.active_skill:
            self.log.info(f"active skill {self.active_skill or '-'} -> {out.active_skill} "
                          f"(requested {out.requested_skill})")
            self.sink.send_active_skill(out.active_skill)
            self.active_skill = out.active_skill
        if out.error is not None:
            now = self._clock()
            if out.switched or now - self._stale_logged_at >= STALE_LOG_PERIOD:
                self._stale_logged_at = now
                self.log.error(f"{self.stale_reason(now)}; sending damping")

    def _warn_throttled(self, kind: str, line: str, level: str = "warning") -> None:
        if self._throttle(kind, self._clock()):
            getattr(self.log, level)(line)

    # ------------------------------------------------------------------ requests
    def reject(self, topic: str, exc: ContractError) -> None:
        """Count a bad message (logged once a second per topic and reason at most)."""
        if self.rejections.record_error(topic, exc, self._clock()):
            fix = _FIX.get(topic, _STATE_FIX)
            self.log.warning(f"{self.rejections.log_line(topic, exc.reason)}; {fix}")

    def request_skill(self, value: object) -> None:
        """/petcat/skill. Raises ContractError for an unknown id."""
        before = self.core.requested
        skill = self.core.request_skill(value)
        self.counts["skill_requests"] += 1
        if skill != SkillId.HOLD and skill != before:
            self.log.info(f"requested {skill.skill_name} (active {self.core.active_name})")

    def set_goal(self, xy: object) -> None:
        self.core.set_goal(xy)
        self.counts["goals"] += 1

    def set_cmd_vel(self, velocity: object) -> None:
        self.core.set_cmd_vel(velocity, self._clock())
        self.counts["cmd_vel"] += 1

    def set_mode(self, mode: object) -> None:
        self.core.set_mode(mode)
        self.counts["modes"] += 1

    def get_up(self) -> str:
        """Run get_up from the next tick (the ``~/get_up`` service); its reply."""
        self.core.recover()
        self.counts["get_up_requests"] += 1
        return f"get_up from the next tick, then back to {self.core.requested.skill_name}"

    # ------------------------------------------------------------------ status
    def latency_summary(self) -> dict[str, float]:
        """p50 / p99 / max (ms) of the recent state-to-command latencies."""
        if not self.latencies:
            return {}
        ms = np.asarray(self.latencies) * 1e3
        return {"tick_latency_ms_p50": float(np.percentile(ms, 50)),
                "tick_latency_ms_p99": float(np.percentile(ms, 99)),
                "tick_latency_ms_max": float(ms.max())}

    def status(self) -> tuple[Level, str, dict[str, object]]:
        """/diagnostics level, message and values."""
        now = self._clock()
        core, c, a = self.core, self.config, self._assembler
        values: dict[str, object] = {
            "clock_mode": c.clock_mode,
            "clock_mode_active": self.clock_mode or "detecting",
            "control_rate_hz": c.control_rate_hz,
            "stale_timeout": c.stale_timeout,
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
            level, message = Level.WARN, f"waiting for robot state on {', '.join(STATE_TOPICS)}"
            if self.clock_mode is None and self._detect_stamp is not None:
                message = ("clock_mode auto: one robot state so far, waiting for the next to "
                           "tell realtime from lockstep")
        elif self._stale:
            level = Level.ERROR
            action = "sending damping" if self.clock_mode == "realtime" else "sim frozen"
            message = f"{self.stale_reason(now)}; {action}"
        else:
            level = Level.OK
            message = f"{core.active_name} (requested {core.requested.skill_name}), " \
                      f"{self.clock_mode}"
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
