"""Robot-driver conformance: what docs/contract.md promises of the robot side.

Runs against every driver ``tests/contract/conftest.py`` selects (by default the MuJoCo sim
and the kinematic driver, two unrelated implementations of the contract), each started once
per module and probed over DDS from a fresh rclpy Context per test:

- the graph: robot-side topics with the contract's types and compatible QoS, a motor
  command subscription, nothing published on the topics other nodes own;
- the messages: they decode with ``petcat_msgs_py.ros.codec`` (what skills and brain use), joint
  names in Unitree order, frames, SI units, the three messages of one instant share a stamp;
- rates: >= 50 Hz of wall time and of the driver's own stamps;
- time: /clock exactly when the driver runs on its own (simulated) time;
- the 12 x 5 motor command: accepted, counted, and run by the motor law (visible in the
  efforts), column by column;
- the watchdog: damping within 100 ms of the last command (efforts and /diagnostics), never
  while commands arrive at 50 Hz, released by the next valid command;
- bad commands: rejected, counted per reason on /diagnostics, never executed, never release
  damping, logs throttled, and the driver keeps running;
- SIGINT stops it.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("rclpy")

from driver_harness import (  # noqa: E402
    ACCEPTED_KEY,
    WATCHDOG_KEY,
    DriverProbe,
)
from helpers import bad_motor_commands  # noqa: E402
from rclpy.qos import QoSCompatibility, QoSProfile, qos_check_compatible  # noqa: E402

from petcat_msgs_py import robot, topics  # noqa: E402
from petcat_msgs_py.diagnostics import Level  # noqa: E402
from petcat_msgs_py.errors import ContractError  # noqa: E402
from petcat_msgs_py.ros import codec, qos  # noqa: E402
from petcat_msgs_py.types import MotorCommand  # noqa: E402

pytestmark = pytest.mark.ros

MIN_STATE_RATE_HZ = 50.0
STATE_TOPICS = (topics.JOINT_STATES, topics.IMU, topics.ODOM)
#: Topics a driver must publish (the sim also publishes /clock, play target and entities).
REQUIRED_PUBLISHED = (*STATE_TOPICS, topics.DIAGNOSTICS)
#: Contract topics other nodes publish: a driver must not.
NOT_THE_ROBOTS = tuple(t.name for t in topics.CONTRACT
                       if t.publisher not in ("robot", "sim", "every node"))
#: Allowance for DDS delivery and scheduling on a loaded machine when timing the watchdog
#: from the driver's stamps (plus two state periods for the sample that shows it).
WATCHDOG_SLACK = 0.03

# A stand with every column of the command in use, so a driver that drops or swaps the dq
# or tau column, or reads kp as kd, runs a different law: q = home, kp 35, kd 1,
# dq* = +1 rad/s on the hips (+1 N m through kd), tau = +2 N m on the thighs.
_DQ = np.zeros(robot.NUM_JOINTS)
_DQ[0::3] = 1.0
_TAU = np.zeros(robot.NUM_JOINTS)
_TAU[1::3] = 2.0
STAND = MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=1.0, dq=_DQ, tau=_TAU)
DAMPING = MotorCommand.damping()  # its torque law (kp 0, kd DAMPING_KD) does not use q


def _stamp(msg: object) -> float:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def _stamp_ns(msg: object) -> int:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _law_residual(cmd: MotorCommand, msg: object) -> float:
    """Largest |effort - the motor law of ``cmd``| over the joints of one JointState."""
    _, joints = codec.decode_joint_state(msg)
    return float(np.abs(joints.effort - cmd.torque(joints.position, joints.velocity)).max())


def _joint_samples(probe: DriverProbe, since: int = 0) -> list[tuple[float, float, object]]:
    """(receipt wall time, stamp, message) of /joint_states from index ``since``, stamp order."""
    out = [(t, _stamp(m), m) for t, m in probe.received[topics.JOINT_STATES][since:]]
    return sorted(out, key=lambda s: s[1])


def _endpoints(probe: DriverProbe, topic: str, publishers: bool) -> list[object]:
    get = (probe.node.get_publishers_info_by_topic if publishers
           else probe.node.get_subscriptions_info_by_topic)
    return [e for e in get(topic) if e.node_name != probe.node.get_name()]


def _offered(endpoint: object) -> QoSProfile:
    """The reliability and durability an endpoint advertises. (Graph profiles report
    deadline and liveliness lease as 'infinite' values that qos_check_compatible takes
    for finite ones; the contract sets neither.)"""
    return QoSProfile(depth=1, reliability=endpoint.qos_profile.reliability,
                      durability=endpoint.qos_profile.durability)


def _ros_type(contract_type: str) -> str:
    package, name = contract_type.split("/")
    return f"{package}/msg/{name}"


# --------------------------------------------------------------------------- graph


def test_graph_topics_types_and_qos(driver, probe):
    def graph_complete() -> bool:
        return (all(_endpoints(probe, t, True) for t in REQUIRED_PUBLISHED)
                and bool(_endpoints(probe, topics.MOTOR_COMMAND, False)))

    probe.spin_until(graph_complete, 10.0, "the driver's publishers and subscription")

    for topic in REQUIRED_PUBLISHED:
        contract = topics.BY_NAME[topic]
        for endpoint in _endpoints(probe, topic, True):
            assert endpoint.topic_type == _ros_type(contract.msg_type), (topic, endpoint)
            # What a contract subscriber asks for must match what the driver offers.
            verdict, why = qos_check_compatible(_offered(endpoint), qos.for_topic(topic))
            assert verdict != QoSCompatibility.ERROR, f"{topic}: {why}"
    subscriptions = _endpoints(probe, topics.MOTOR_COMMAND, False)
    for endpoint in subscriptions:
        assert endpoint.topic_type == "std_msgs/msg/Float64MultiArray", endpoint
        verdict, why = qos_check_compatible(qos.COMMAND, _offered(endpoint))
        assert verdict != QoSCompatibility.ERROR, f"{topics.MOTOR_COMMAND}: {why}"
    driver_nodes = {(e.node_namespace, e.node_name) for e in subscriptions}

    # Any other contract topic the driver publishes has the contract's type (the sim's
    # /clock, play target and entities), and it publishes none that other nodes own.
    for contract in topics.CONTRACT:
        mine = [e for e in _endpoints(probe, contract.name, True)
                if (e.node_namespace, e.node_name) in driver_nodes]
        for endpoint in mine:
            assert endpoint.topic_type == _ros_type(contract.msg_type), (contract, endpoint)
        if contract.name in NOT_THE_ROBOTS:
            assert not mine, f"the driver publishes {contract.name}, which the " \
                             f"{contract.publisher} owns"


# --------------------------------------------------------------------------- messages


def test_state_messages_follow_the_contract(driver, probe):
    probe.spin_for(1.0)
    counts = {t: len(probe.received[t]) for t in STATE_TOPICS}
    assert all(counts.values()), counts
    failures: list[str] = []
    for topic, decode in ((topics.JOINT_STATES, codec.decode_joint_state),
                          (topics.IMU, codec.decode_imu), (topics.ODOM, codec.decode_odometry)):
        for _, msg in probe.received[topic]:
            try:
                decode(msg)  # names, sizes, finiteness, frames, unit quaternions
            except ContractError as err:
                failures.append(f"{topic}: {err}")
    assert not failures, failures[:5]

    for _, msg in probe.received[topics.JOINT_STATES]:
        assert list(msg.name) == list(robot.JOINT_NAMES), "joints in Unitree order FR FL RR RL"
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == robot.NUM_JOINTS, \
            "position, velocity and effort of all 12 joints"
        q = np.asarray(msg.position)
        # Radians within the joint stops (degrees or a wrong order would leave them).
        assert np.all((q > robot.JOINT_LOWER - 0.1) & (q < robot.JOINT_UPPER + 0.1)), q
    for _, msg in probe.received[topics.IMU]:
        assert msg.header.frame_id == topics.IMU_FRAME
    for _, msg in probe.received[topics.ODOM]:
        assert (msg.header.frame_id, msg.child_frame_id) == (topics.ODOM_FRAME,
                                                             topics.BASE_FRAME)
    # Accelerometer: specific force in m/s^2, gravity included (REP 145): about 9.81 when
    # the trunk is not accelerating. Catches g units and gravity-compensated readings.
    accel = [np.linalg.norm([m.linear_acceleration.x, m.linear_acceleration.y,
                             m.linear_acceleration.z]) for _, m in probe.received[topics.IMU]]
    assert 8.0 < float(np.median(accel)) < 11.6, np.median(accel)

    # The skill executor assembles one robot state from the three messages of one instant.
    joint = {_stamp_ns(m) for _, m in probe.received[topics.JOINT_STATES]}
    for topic in (topics.IMU, topics.ODOM):
        other = {_stamp_ns(m) for _, m in probe.received[topic]}
        shared = len(joint & other) / len(joint)
        assert shared >= 0.9, f"only {shared:.0%} of /joint_states stamps also on {topic}"


def test_state_rates(driver, probe):
    probe.spin_for(0.5)  # discovery transients excluded from the window
    probe.received.clear()
    start = time.monotonic()
    probe.spin_for(3.0)
    window = time.monotonic() - start
    for topic in STATE_TOPICS:
        msgs = [m for _, m in probe.received[topic]]
        wall_rate = len(msgs) / window
        assert wall_rate >= MIN_STATE_RATE_HZ, f"{topic}: {wall_rate:.1f} Hz of wall time"
        stamps = np.array([_stamp(m) for m in msgs])
        assert np.all(np.diff(stamps) > 0), f"{topic}: stamps must strictly increase"
        period = float(np.median(np.diff(stamps)))
        assert period <= 1.0 / MIN_STATE_RATE_HZ + 1e-6, \
            f"{topic}: median stamp spacing {period * 1e3:.1f} ms"


def test_clock_only_when_simulated(driver, probe, driver_spec):
    probe.spin_for(1.0)
    clock = [m for _, m in probe.received[topics.CLOCK]]
    joints = [m for _, m in probe.received[topics.JOINT_STATES]]
    offset = time.time() - _stamp(joints[-1])  # ROS time is system time
    wall_stamped = abs(offset) < 1.0
    if driver_spec.simulated is not None:
        assert bool(clock) == driver_spec.simulated, (
            f"{driver_spec.name}: /clock {'seen' if clock else 'absent'}")
    if not clock:
        # Without /clock every node stamps and compares in system time: so must the driver.
        assert wall_stamped, (f"no /clock, but /joint_states stamps are {offset:.1f} s off "
                              "the system clock: publish /clock or stamp with ROS time")
        return
    # A simulated driver is the clock: its state stamps are instants of its /clock.
    clock_ns = [_stamp_ns(m) for m in clock]
    assert all(b > a for a, b in zip(clock_ns, clock_ns[1:], strict=False)), \
        "/clock must increase"
    # Either stream may lose samples to a busy subscriber (state is best effort, /clock keeps
    # the last 10), so ask for most, not all: a driver whose clock is not its state's time
    # shares almost none.
    joint_ns = {_stamp_ns(m) for m in joints}
    shared = len(joint_ns & set(clock_ns)) / len(joint_ns)
    assert shared >= 0.5, f"only {shared:.0%} of /joint_states stamps were published on /clock"
    assert len(clock) / len(joints) >= 0.5, "/clock with every state publish"


# --------------------------------------------------------------------------- motor command


def test_accepts_the_12x5_command_and_runs_the_motor_law(driver, command_probe,
                                                         effort_tolerance):
    probe = command_probe
    baseline = probe.next_status()
    accepted_before = int(baseline.values[ACCEPTED_KEY])
    q_before = np.asarray(probe.received[topics.JOINT_STATES][-1][1].position)
    sender = probe.sender(STAND)
    sent_before = probe.commands_sent
    start = time.monotonic()
    probe.spin_for(2.5, every=sender)
    report = probe.next_status(every=sender)
    sent = probe.commands_sent - sent_before
    accepted = int(report.values[ACCEPTED_KEY]) - accepted_before
    assert report.values[WATCHDOG_KEY] == "false", report
    # Reliable, keep-last-1 commands at 50 Hz: essentially all arrive. A few may have been
    # sent after the report went out.
    assert 0.8 * sent <= accepted <= sent, (accepted, sent)

    settled_samples = [s for s in _joint_samples(probe) if s[0] >= start + 1.5]
    settled = [m for _, _, m in settled_samples]
    assert len(settled) >= MIN_STATE_RATE_HZ * 0.9, len(settled)
    stand = np.array([_law_residual(STAND, m) for m in settled])
    damping = np.array([_law_residual(DAMPING, m) for m in settled])
    assert float(np.median(stand)) < effort_tolerance, (
        f"efforts do not follow tau = kp (q* - q) + kd (dq* - dq) + tau of the command: "
        f"median residual {np.median(stand):.3f} N m (columns q,dq,kp,kd,tau)")
    # The check must tell the command from damping, and no sample may be damping.
    assert float(np.median(damping)) > 4 * effort_tolerance, np.median(damping)
    # Where this process itself stalled for most of a watchdog period (a busy machine),
    # the driver rightly went limp: samples received during or just after are excused.
    stalls = sender.gaps_over(robot.WATCHDOG_TIMEOUT - WATCHDOG_SLACK)
    excused = [any(a <= t <= a + length + 0.3 for a, length in stalls)
               for t, _, _ in settled_samples]
    like_damping = [f"{stamp:.3f}" for (_, stamp, _), a, b, e in
                    zip(settled_samples, stand, damping, excused, strict=True)
                    if a >= b and not e]
    assert not like_damping, (
        f"damping while commands arrive at 50 Hz, at stamps {like_damping[:10]} "
        f"({len(like_damping)} of {len(settled)}; probe stalls excused: {len(stalls)})")
    # The joints go where the command sends them (up to what the load bends them by).
    q_after = np.asarray(settled[-1].position)
    error = float(np.mean(np.abs(q_after - STAND.q)))
    assert error < 0.25, (error, float(np.mean(np.abs(q_before - STAND.q))))


def test_damping_within_100ms_of_the_last_command(driver, command_probe, effort_tolerance):
    probe = command_probe
    sender = probe.sender(STAND)
    probe.spin_for(1.5, every=sender)
    # The driver's time when it got the last command: the newest state it had sent by then.
    last_state_stamp = max(_stamp(m) for _, m in probe.received[topics.JOINT_STATES][-20:])
    first_after = len(probe.received[topics.JOINT_STATES])
    probe.spin_for(0.6)
    report = probe.next_status()
    assert report.values[WATCHDOG_KEY] == "true", report
    assert report.level >= Level.WARN, "damping is shown as a warning on /diagnostics"

    samples = [(stamp, m) for _, stamp, m in _joint_samples(probe, first_after)
               if stamp > last_state_stamp]
    stamps = np.array([s for s, _ in samples])
    period = float(np.median(np.diff(stamps)))
    # Closer to the damping law than to the command's (impacts of the falling robot blur
    # both laws by a fraction of a N m; the two differ by the weight the legs carry).
    is_damping = [_law_residual(DAMPING, m) < _law_residual(STAND, m) for _, m in samples]
    assert any(is_damping), "efforts never followed the damping law (kp 0, kd " \
                            f"{robot.DAMPING_KD}) after the commands stopped"
    first = is_damping.index(True)
    latency = samples[first][0] - last_state_stamp
    assert latency <= robot.WATCHDOG_TIMEOUT + 2 * period + WATCHDOG_SLACK, (
        f"damping {latency * 1e3:.0f} ms after the last command")
    assert latency >= robot.WATCHDOG_TIMEOUT - WATCHDOG_SLACK, (
        f"damping after only {latency * 1e3:.0f} ms: the timeout is "
        f"{robot.WATCHDOG_TIMEOUT * 1e3:.0f} ms")
    not_damping = [f"{samples[i][0] - last_state_stamp:.3f}"
                   for i in range(first, len(samples)) if not is_damping[i]]
    assert not not_damping, ("damping must hold until the next valid command; not damping "
                             f"at these seconds after the last command: {not_damping[:10]}")
    damping_residual = np.median([_law_residual(DAMPING, m) for _, m in samples[first:]])
    assert damping_residual < effort_tolerance, (
        f"efforts after the watchdog: median {damping_residual:.3f} N m off tau = "
        f"-{robot.DAMPING_KD:g} dq (damping: kp 0, kd {robot.DAMPING_KD:g})")

    # The next valid command releases it.
    sender = probe.sender(STAND)
    resume = len(probe.received[topics.JOINT_STATES])
    probe.spin_for(0.6, every=sender)
    released = probe.next_status(every=sender)
    assert released.values[WATCHDOG_KEY] == "false", released
    # Samples received during or just after a stall of this process (a busy CI machine:
    # the driver rightly went limp again) are excused, as in the 50 Hz test above.
    stalls = sender.gaps_over(robot.WATCHDOG_TIMEOUT - WATCHDOG_SLACK)
    recent = [m for t, _, m in _joint_samples(probe, resume)[-10:]
              if not any(a <= t <= a + length + 0.3 for a, length in stalls)]
    assert recent, f"every sample after the release was during a probe stall: {stalls}"
    # The median: a stall of the driver itself (it shares two cores with CI) can trip a
    # sample or two to damping, which the watchdog is right to do.
    assert np.median([_law_residual(STAND, m) for m in recent]) < 4 * effort_tolerance, (
        f"after the release efforts do not follow the command (probe stalls: {stalls})")


# --------------------------------------------------------------------------- bad commands


def test_bad_commands_are_rejected_counted_and_survived(driver, command_probe,
                                                        effort_tolerance):
    probe = command_probe
    probe.spin_for(0.3)  # no valid command for 300 ms: damping
    baseline = probe.next_status()
    assert baseline.values[WATCHDOG_KEY] == "true", "an uncommanded driver must be damping"
    accepted_before = int(baseline.values[ACCEPTED_KEY])
    cases = bad_motor_commands(STAND)
    start = len(probe.received[topics.JOINT_STATES])
    for msg in cases.values():
        probe.command_pub.publish(msg)
        probe.spin_for(0.15)  # keep-last-1: let the driver take each one

    report = probe.next_status()
    if report.rejected_total < baseline.rejected_total + len(cases):
        report = probe.next_status()  # the counts may have just missed this report
    for reason in cases:
        got = report.rejected(topics.MOTOR_COMMAND, reason)
        assert got == baseline.rejected(topics.MOTOR_COMMAND, reason) + 1, (reason, report)
    assert report.rejected_total == baseline.rejected_total + len(cases)
    assert int(report.values[ACCEPTED_KEY]) == accepted_before
    assert report.values[WATCHDOG_KEY] == "true", "an invalid command must not end damping"

    # A flood: the driver keeps publishing, keeps damping, and logs a line now and then.
    log_before = driver.output().count(topics.MOTOR_COMMAND)
    flood = list(cases.values()) * 40
    flood_start = time.monotonic()
    for msg in flood:
        probe.command_pub.publish(msg)
        probe.executor.spin_once(timeout_sec=0.0)
    probe.spin_for(1.0)
    flooded = probe.next_status()
    assert flooded.rejected_total > report.rejected_total
    assert int(flooded.values[ACCEPTED_KEY]) == accepted_before
    assert flooded.values[WATCHDOG_KEY] == "true"
    log_lines = driver.output().count(topics.MOTOR_COMMAND) - log_before
    assert log_lines <= 20, f"{log_lines} log lines for {len(flood)} bad commands: throttle"

    samples = _joint_samples(probe, start)
    efforts = np.array([m.effort for _, _, m in samples])
    assert np.all(np.isfinite(efforts)), "a NaN reached the motors"
    # None of them ran: the motors stayed in damping throughout.
    ran = [f"{stamp:.3f}" for _, stamp, m in samples
           if _law_residual(DAMPING, m) >= _law_residual(STAND, m)]
    assert not ran, f"a rejected command reached the motors at stamps {ran[:10]}"
    assert np.median([_law_residual(DAMPING, m) for _, _, m in samples]) < effort_tolerance
    after = [t for t, _, _ in samples if t >= flood_start + 0.2]
    rate = len(after) / (time.monotonic() - flood_start - 0.2)
    assert rate >= MIN_STATE_RATE_HZ * 0.9, f"{rate:.0f} Hz of /joint_states after the flood"
    assert driver.running


# --------------------------------------------------------------------------- shutdown


def test_sigint_stops_the_driver(driver, probe):
    """Last in the module: it stops the module's driver (a second instance of the driver on
    the same graph could not be told apart from the first)."""
    driver.signal(2)  # SIGINT to its group, as Ctrl-C and bringup's supervisor send it
    deadline = time.monotonic() + 5.0
    while driver.running and time.monotonic() < deadline:
        probe.executor.spin_once(timeout_sec=0.05)
    assert not driver.running, f"still running 5 s after SIGINT:\n{driver.output()[-2000:]}"
    # 0, or death by the SIGINT itself (a shell wrapper reports 130).
    assert driver.proc.returncode in (0, -2, 130), (driver.proc.returncode,
                                                    driver.output()[-2000:])
    assert "Traceback" not in driver.output(), driver.output()[-2000:]
