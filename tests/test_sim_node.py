"""Node-level tests of the sim: ``python -m petcat_sim`` in a subprocess, probed over DDS.

One sim process per test class (realtime, lockstep), always stopped (SIGINT, then SIGTERM,
then SIGKILL); each test has its own rclpy Context and an EventsExecutor spun in bounded
loops. Rates are checked on wall-clock receipt and on sim-time stamps.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("rclpy")

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from helpers import (  # noqa: E402
    REPO,
    SimProcess,
    TopicProbe,
    bad_motor_commands,
    call_resending,
    sim_fixture,
)
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from petcat_msgs_py import robot, topics  # noqa: E402
from petcat_msgs_py.diagnostics import Level, StatusReport  # noqa: E402
from petcat_msgs_py.ros.codec import decode_point, decode_robot_state, stamp_from_msg  # noqa: E402
from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array  # noqa: E402
from petcat_msgs_py.ros.entities import decode_entities  # noqa: E402
from petcat_msgs_py.types import MotorCommand  # noqa: E402
from petcat_sim import scene  # noqa: E402

pytestmark = pytest.mark.ros

SIM_STATUS = "petcat_sim: sim"
STATE_TOPICS = {
    topics.JOINT_STATES: JointState,
    topics.IMU: Imu,
    topics.ODOM: Odometry,
    topics.CLOCK: Clock,
}
ROBOT_SIDE_TYPES = {
    topics.JOINT_STATES: "sensor_msgs/msg/JointState",
    topics.IMU: "sensor_msgs/msg/Imu",
    topics.ODOM: "nav_msgs/msg/Odometry",
    topics.CLOCK: "rosgraph_msgs/msg/Clock",
    topics.PLAY_TARGET: "geometry_msgs/msg/PointStamped",
    topics.ENTITIES: "visualization_msgs/msg/MarkerArray",
    topics.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}
HOLD = MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.5)


# --------------------------------------------------------------------------- sim process


@pytest.fixture(scope="class")
def realtime_sim():
    yield from sim_fixture(clock_mode="realtime")


@pytest.fixture(scope="class")
def lockstep_sim():
    yield from sim_fixture(clock_mode="lockstep")


# --------------------------------------------------------------------------- probe node


class Probe(TopicProbe):
    """A test node recording (wall time, message) per topic, spun in bounded loops."""

    def __init__(self, context: rclpy.context.Context, sim: SimProcess) -> None:
        super().__init__(context, sim, "sim_probe")
        self.sim = sim

    def diagnostics(self, since: int = 0) -> list[StatusReport]:
        return [parse_diagnostic_array(m)[SIM_STATUS]
                for _, m in self.received[topics.DIAGNOSTICS][since:]]

    def next_diagnostics(self, timeout: float = 4.0, every=None) -> StatusReport:
        n = len(self.received[topics.DIAGNOSTICS])
        self.spin_until(lambda: len(self.received[topics.DIAGNOSTICS]) > n, timeout,
                        "/diagnostics", every)
        return self.diagnostics(n)[-1]

    def send(self, cmd: MotorCommand = HOLD) -> None:
        super().send(cmd)


@pytest.fixture
def probe_factory(ros_context):
    probes = []

    def make(sim: SimProcess) -> Probe:
        probes.append(Probe(ros_context, sim))
        return probes[-1]

    yield make
    for p in probes:
        p.close()


def _stamp_ns(msg: object) -> int:
    stamp = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _wait_for_sim(probe: Probe) -> None:
    probe.subscribe(topics.CLOCK, Clock)
    probe.spin_until(lambda: probe.received[topics.CLOCK], 30.0, "the sim's first /clock")


# --------------------------------------------------------------------------- realtime


class TestRealtime:
    def test_topics_types_frames_and_rates(self, realtime_sim, probe_factory):
        probe = probe_factory(realtime_sim)
        for topic, msg_type in STATE_TOPICS.items():
            probe.subscribe(topic, msg_type)
        probe.subscribe(topics.PLAY_TARGET, PointStamped)
        probe.subscribe(topics.DIAGNOSTICS, DiagnosticArray)
        probe.spin_until(lambda: all(probe.received[t] for t in STATE_TOPICS), 30.0,
                         "all state topics")

        advertised = dict(probe.node.get_topic_names_and_types())
        for topic, type_name in ROBOT_SIDE_TYPES.items():
            assert advertised.get(topic) == [type_name], (topic, advertised.get(topic))
        assert advertised.get(topics.MOTOR_COMMAND) == ["std_msgs/msg/Float64MultiArray"]

        # Measure over a window that starts now (discovery transients excluded).
        probe.received.clear()
        window_start = time.monotonic()
        probe.spin_for(4.5)
        window = time.monotonic() - window_start

        for topic, expected in ((topics.JOINT_STATES, 250.0), (topics.IMU, 250.0),
                                (topics.ODOM, 250.0), (topics.CLOCK, 250.0),
                                (topics.PLAY_TARGET, 20.0)):
            msgs = [m for _, m in probe.received[topic]]
            wall_rate = len(msgs) / window
            stamps = np.array([_stamp_ns(m) for m in msgs]) * 1e-9
            sim_rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
            # The rate per simulated second is the sim's own (its stamps); per wall second
            # it is as good as the machine lets the physics thread keep pace, which
            # scripts/bench_sim.py measures: here it only has to be running in real time.
            assert sim_rate == pytest.approx(expected, rel=0.1), (topic, sim_rate)
            assert wall_rate >= 0.5 * expected, (topic, wall_rate)
            assert np.all(np.diff(stamps) > 0), f"{topic} stamps must increase"

        diag_times = [t for t, _ in probe.received[topics.DIAGNOSTICS]]
        assert len(diag_times) >= 3
        assert np.mean(np.diff(diag_times)) == pytest.approx(1.0, rel=0.1)
        report = probe.diagnostics()[-1]
        assert report.values["clock_mode"] == "realtime"
        assert float(report.values["real_time_factor"]) == pytest.approx(1.0, abs=0.05)

        joint = probe.received[topics.JOINT_STATES][-1][1]
        imu = probe.received[topics.IMU][-1][1]
        odom = probe.received[topics.ODOM][-1][1]
        assert list(joint.name) == list(robot.JOINT_NAMES)
        assert joint.header.frame_id == topics.BASE_FRAME
        assert imu.header.frame_id == topics.IMU_FRAME
        assert (odom.header.frame_id, odom.child_frame_id) == (topics.ODOM_FRAME,
                                                               topics.BASE_FRAME)
        state = decode_robot_state(joint, imu, odom)  # the codec accepts what the sim sends
        assert state.stamp > 0.0
        assert len(joint.effort) == robot.NUM_JOINTS
        q = state.joints.position
        assert np.all((q > robot.JOINT_LOWER - 0.05) & (q < robot.JOINT_UPPER + 0.05)), q
        assert np.abs(q).max() > 0.5, "joint positions must be the robot's, not zeros"
        assert 0.0 < state.base.position[2] < 0.5
        _, ball = decode_point(probe.received[topics.PLAY_TARGET][-1][1], "play target")
        assert ball[2] == pytest.approx(scene.BALL_RADIUS, abs=0.01)  # resting on the floor
        clock_stamps = {_stamp_ns(m) for _, m in probe.received[topics.CLOCK]}
        joint_stamps = {_stamp_ns(m) for _, m in probe.received[topics.JOINT_STATES]}
        assert len(clock_stamps & joint_stamps) >= 0.9 * len(joint_stamps)

    def test_watchdog_engages_after_100ms_and_releases(self, realtime_sim, probe_factory):
        probe = probe_factory(realtime_sim)
        probe.subscribe(topics.JOINT_STATES, JointState)
        probe.subscribe(topics.DIAGNOSTICS, DiagnosticArray)
        _wait_for_sim(probe)

        sender = _Every(0.02, probe.send)
        probe.spin_for(1.5, every=sender)  # hold the stand for a while
        held = probe.next_diagnostics(every=sender)
        assert held.values["watchdog_engaged"] == "false", held
        assert held.level == Level.OK or "watchdog" not in held.message
        trips_before = int(held.values["watchdog_trips"])

        # Stop commanding: the next report must show damping, 100 ms of sim time later.
        probe.spin_for(0.3)
        report = probe.next_diagnostics()
        assert report.values["watchdog_engaged"] == "true", report
        assert report.level == Level.WARN and "watchdog" in report.message
        assert int(report.values["watchdog_trips"]) == trips_before + 1
        last_cmd = float(report.values["last_command_at"])
        engaged = float(report.values["watchdog_engaged_at"])
        assert engaged - last_cmd == pytest.approx(robot.WATCHDOG_TIMEOUT, abs=1e-6)

        # Efforts follow the hold law before and the damping law (kp 0, kd 2) after.
        samples = [(stamp_from_msg(m.header.stamp), np.array(m.position),
                    np.array(m.velocity), np.array(m.effort))
                   for _, m in probe.received[topics.JOINT_STATES]]
        before = [s for s in samples if last_cmd - 0.2 < s[0] <= engaged - 0.008]
        after = [s for s in samples if engaged + 0.008 <= s[0] <= engaged + 0.2]
        assert len(before) > 20 and len(after) > 20

        def residuals(group):
            hold = np.mean([np.abs(e - HOLD.torque(q, dq)).max() for _, q, dq, e in group])
            damp = np.mean([np.abs(e + robot.DAMPING_KD * dq).max() for _, q, dq, e in group])
            return hold, damp

        hold_res, damp_res = residuals(before)
        assert hold_res < 0.5 < damp_res, (hold_res, damp_res)
        hold_res, damp_res = residuals(after)
        assert damp_res < 0.5 < hold_res, (hold_res, damp_res)

        # The next valid command releases it.
        probe.received[topics.JOINT_STATES].clear()
        sender = _Every(0.02, probe.send)
        probe.spin_for(0.3, every=sender)
        released = probe.next_diagnostics(every=sender)
        assert released.values["watchdog_engaged"] == "false", released
        assert float(released.values["watchdog_released_at"]) > engaged

        def hold_residual() -> float:
            recent = [(np.array(m.position), np.array(m.velocity), np.array(m.effort))
                      for _, m in probe.received[topics.JOINT_STATES][-20:]]
            if len(recent) < 20:
                return float("inf")
            return float(np.mean([np.abs(e - HOLD.torque(q, dq)).max() for q, dq, e in recent]))

        # The efforts follow the hold law again. Waited for, not sampled once: should this
        # process's 50 Hz sender stall for 100 ms (a loaded machine), the watchdog rightly
        # damps again until the next command, and the last states show that (seen once).
        probe.spin_until(lambda: hold_residual() < 0.5, 5.0, "efforts on the hold law again",
                         every=sender)

    def test_bad_commands_are_rejected_counted_and_survived(self, realtime_sim, probe_factory):
        probe = probe_factory(realtime_sim)
        probe.subscribe(topics.JOINT_STATES, JointState)
        probe.subscribe(topics.DIAGNOSTICS, DiagnosticArray)
        _wait_for_sim(probe)
        baseline = probe.next_diagnostics()

        cases = bad_motor_commands(HOLD)
        accepted_before = int(baseline.values["commands_accepted"])
        for msg in cases.values():
            probe.command_pub.publish(msg)
            probe.spin_for(0.15)  # depth-1 command QoS: let the sim take each one

        report = probe.next_diagnostics()
        if report.rejected_total < baseline.rejected_total + len(cases):
            report = probe.next_diagnostics()  # the counts may have just missed this one
        for reason in cases:
            got = report.rejected(topics.MOTOR_COMMAND, reason)
            assert got == baseline.rejected(topics.MOTOR_COMMAND, reason) + 1, (reason, report)
        assert report.rejected_total == baseline.rejected_total + len(cases)
        assert int(report.values["commands_accepted"]) == accepted_before
        assert "rejected" in report.message

        # Still alive and publishing.
        n = len(probe.received[topics.JOINT_STATES])
        probe.spin_until(lambda: len(probe.received[topics.JOINT_STATES]) > n + 50, 5.0,
                         "/joint_states after the bad commands")
        assert realtime_sim.running
        assert "rejected /petcat/motor_command (out_of_range" in realtime_sim.output()

    def test_late_subscriber_gets_latched_entities(self, realtime_sim, probe_factory):
        probe = probe_factory(realtime_sim)
        _wait_for_sim(probe)
        probe.spin_for(0.5)  # well after the sim published them
        probe.subscribe(topics.ENTITIES, MarkerArray)
        probe.spin_until(lambda: probe.received[topics.ENTITIES], 5.0, "latched entities")
        entities = decode_entities(probe.received[topics.ENTITIES][0][1])
        assert [e.name for e in entities] == [e.name for e in scene.ENTITIES]
        for got, want in zip(entities, scene.ENTITIES, strict=True):
            assert got.tags == want.tags
            np.testing.assert_allclose(got.center, want.center)
            np.testing.assert_allclose(got.half_size, want.half_size)
        tags = {t for e in entities for t in e.tags}
        assert {"soft", "elevated", "warm", "play"} <= tags


class _Every:
    """Call ``fn`` whenever ``period`` wall seconds have passed (driven from spin loops)."""

    def __init__(self, period: float, fn: Callable[[], None]) -> None:
        self.period, self.fn, self.next = period, fn, time.monotonic()

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self.next:
            self.fn()
            self.next = max(self.next + self.period, now - self.period)


# --------------------------------------------------------------------------- lockstep


class TestLockstep:
    def test_each_command_advances_one_control_period(self, lockstep_sim, probe_factory):
        probe = probe_factory(lockstep_sim)
        probe.subscribe(topics.JOINT_STATES, JointState)
        probe.subscribe(topics.DIAGNOSTICS, DiagnosticArray)
        _wait_for_sim(probe)  # the idle republish lets a late controller start the loop
        probe.spin_until(lambda: probe.received[topics.JOINT_STATES], 5.0, "first state")

        def latest(topic: str) -> int:
            return _stamp_ns(probe.received[topic][-1][1])

        start = latest(topics.JOINT_STATES)
        period_ns = round(robot.CONTROL_DT * 1e9)
        for i in range(1, 11):
            previous = start + (i - 1) * period_ns
            probe.send()
            probe.spin_until(lambda previous=previous: latest(topics.JOINT_STATES) > previous
                             and latest(topics.CLOCK) > previous,
                             5.0, f"the state after command {i}")
            assert latest(topics.JOINT_STATES) == start + i * period_ns
            assert latest(topics.CLOCK) == start + i * period_ns

        # No command, no time: only republishes of the same instant.
        n = len(probe.received[topics.JOINT_STATES])
        probe.spin_for(0.7)
        idle = [_stamp_ns(m) for _, m in probe.received[topics.JOINT_STATES][n:]]
        assert len(idle) >= 2, "lockstep must republish the state while idle"
        assert set(idle) == {start + 10 * period_ns}
        report = probe.next_diagnostics()
        assert report.values["clock_mode"] == "lockstep"
        assert int(report.values["commands_accepted"]) == 10
        assert report.values["watchdog_engaged"] == "false"  # sim time moves only on commands


    def test_reset_republishes_entities_and_restarts_the_state(self, lockstep_sim,
                                                                probe_factory):
        from std_srvs.srv import Trigger

        probe = probe_factory(lockstep_sim)
        probe.subscribe(topics.JOINT_STATES, JointState)
        probe.subscribe(topics.ENTITIES, MarkerArray)
        _wait_for_sim(probe)
        probe.spin_until(lambda: probe.received[topics.ENTITIES], 5.0, "latched entities")
        for _ in range(3):
            probe.send()
            probe.spin_for(0.05)
        client = probe.node.create_client(Trigger, "/petcat_sim/reset")
        probe.spin_until(client.service_is_ready, 10.0, "the ~/reset service")
        reply = call_resending(client, Trigger.Request(), probe.spin_up_to)
        assert reply.success, reply.message
        probe.spin_until(lambda: len(probe.received[topics.ENTITIES]) >= 2, 5.0,
                         "entities again after the reset")
        assert len(decode_entities(probe.received[topics.ENTITIES][-1][1])) == len(
            scene.ENTITIES)
        probe.spin_until(lambda: _stamp_ns(probe.received[topics.JOINT_STATES][-1][1]) == 0,
                         5.0, "the state at t=0 after the reset")
        q = np.array(probe.received[topics.JOINT_STATES][-1][1].position)
        np.testing.assert_allclose(q, robot.HOME_POSE, atol=1e-6)


# --------------------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    ("param", "needle"),
    [
        ("clock_mode:=bogus", "clock_mode"),
        ("state_rate_hz:=1000.0", "state_rate_hz"),
        ("scene:=kitchen", "scene"),
        ("seed:=abc", "seed"),
    ],
)
def test_bad_parameters_exit_with_a_clear_error(param, needle):
    out = subprocess.run(
        [sys.executable, "-m", "petcat_sim", "--ros-args", "-p", param],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )
    assert out.returncode == 2, out.stdout + out.stderr
    assert "bad parameter" in out.stdout and needle in out.stdout, out.stdout + out.stderr


def test_run_sim_script_runs_for_its_duration_and_exits_0():
    started = time.monotonic()
    out = subprocess.run(
        [sys.executable, str(REPO / "bringup" / "run_sim.py"), "--duration", "1"],
        cwd=REPO.parent, capture_output=True, text=True, timeout=60,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "realtime sim of scene 'living_room' started" in out.stdout + out.stderr
    assert time.monotonic() - started >= 1.0
