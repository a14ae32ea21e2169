"""Node-level tests of the skill executor: ``SkillExecutorNode`` in-process against the real
sim node (``python -m petcat_sim``, flat scene) in a subprocess.

One sim per test class (lockstep standing, lockstep fallen, realtime), always stopped;
each test has its own rclpy Context, one EventsExecutor spinning the executor node and a
probe node in bounded loops. Lockstep runs as fast as the two processes go (several
hundred ticks per wall second), so a few hundred ticks of skill take a second or two.
The pure pieces of the node (stamp peeking, state assembly, tick schedule, parameters)
are tested first, without ROS.
"""

from __future__ import annotations

import json
import math
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("rclpy")

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, Twist  # noqa: E402
from helpers import REPO, SimProcess, sim_fixture  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from std_msgs.msg import Float64MultiArray, String, UInt8  # noqa: E402

from petcat_msgs_py import robot, topics  # noqa: E402
from petcat_msgs_py.diagnostics import Level, StatusReport  # noqa: E402
from petcat_msgs_py.ros import codec, qos  # noqa: E402
from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array  # noqa: E402
from petcat_msgs_py.types import Mode, SkillId  # noqa: E402
from petcat_runtime import manifest  # noqa: E402
from petcat_sim.physics import PhysicsCore  # noqa: E402
from petcat_skills.node import NODE_NAME, STATE_MESSAGES, SkillExecutorNode  # noqa: E402
from petcat_skills.params import ConfigError, ExecutorConfig  # noqa: E402
from petcat_skills.runner import (  # noqa: E402
    STATE_TOPICS,
    StateAssembler,
    TickGrid,
    peek_stamp_ns,
)
from petcat_skills.skills.policy_skill import WALK_SPEED  # noqa: E402

MS = 1_000_000  # ns
#: The sim seed whose fallen initial pose lands the robot on its back (checked in the test).
ON_ITS_BACK_SEED = 4


# --------------------------------------------------------------------------- pure pieces


@pytest.fixture(scope="module")
def standing_state():
    return PhysicsCore(scene="flat").reset("home")


def test_peek_stamp_reads_the_header_of_serialized_state_messages(standing_state):
    for msg in codec.encode_robot_state(standing_state):
        msg.header.stamp = codec.stamp_to_msg(12.345678912)
        assert peek_stamp_ns(serialize_message(msg)) == 12_345_678_912
    assert peek_stamp_ns(b"\x00\x01\x00") is None
    assert peek_stamp_ns(b"\x00\x03" + bytes(20)) is None  # parameter-list CDR: deserialize


def test_assembler_makes_one_state_per_instant_and_handles_republish_and_reordering():
    a = StateAssembler()
    j, i, o = STATE_TOPICS
    assert not a.add(j, 10, b"j10") and not a.add(i, 10, b"i10")
    assert a.add(o, 10, b"o10") and a.raw == {j: b"j10", i: b"i10", o: b"o10"}
    # The lockstep sim republishes the same instant: that is another state.
    assert not a.add(j, 10, b"j") and not a.add(i, 10, b"i") and a.add(o, 10, b"o")
    # Interleaved instants still complete; completing 30 drops the unfinished 20.
    assert not a.add(j, 20, b"j20") and not a.add(j, 30, b"j30")
    assert not a.add(i, 30, b"i30") and not a.add(i, 20, b"i20")
    assert a.add(o, 30, b"o30") and a.raw[j] == b"j30"
    assert not a.add(o, 20, b"o20")  # its joint and imu parts were dropped
    assert a.rounds == 3 and a.abandoned == 1


def _ticks(stamps) -> list[int]:
    grid, out = TickGrid(20 * MS), []
    for stamp in stamps:
        grid.observe(stamp)
        if grid.due(stamp):
            grid.consume(stamp)
            out.append(stamp)
    return out


def test_tick_grid_ticks_at_50_hz_of_state_time_for_any_state_rate():
    at_250 = _ticks(range(0, 2000 * MS, 4 * MS))
    assert len(at_250) == 100 and all(s % (20 * MS) == 0 for s in at_250)  # predictable
    at_333 = _ticks(range(1 * MS, 3001 * MS, 3 * MS))  # 20 ms is not a multiple of 3 ms
    intervals = np.diff(at_333)
    assert abs(len(at_333) - 150) <= 1 and intervals.min() >= 17 * MS
    assert np.mean(intervals) == pytest.approx(20 * MS, rel=0.01)
    assert len(_ticks(range(0, 1000 * MS, 10 * MS))) == 50
    assert len(_ticks(range(7 * MS, 1007 * MS, 20 * MS))) == 50  # off the grid's phase
    assert len(_ticks(range(0, 1000 * MS, 40 * MS))) == 25  # slower than 50 Hz: every state


def test_tick_grid_keeps_50_hz_from_a_jittery_50_hz_driver_and_restarts_after_a_reset():
    rng = np.random.default_rng(0)
    stamps = np.arange(0, 4000 * MS, 20 * MS) + rng.integers(-3 * MS, 3 * MS, 200)
    ticks = _ticks(stamps[stamps > 0].tolist())
    assert len(ticks) == len(stamps[stamps > 0])  # every state ticks, none skipped

    grid = TickGrid(20 * MS)
    for stamp in range(4_000 * MS, 5_001 * MS, 4 * MS):
        grid.observe(stamp)
    grid.consume(5_000 * MS)
    assert not grid.due(5_016 * MS) and grid.due(5_018 * MS)  # half a state period early
    assert grid.regressed(1_000 * MS) and not grid.regressed(5_004 * MS)


@pytest.mark.parametrize(
    ("values", "needle"),
    [
        ({"clock_mode": "wallclock"}, "clock_mode"),
        ({"control_rate_hz": 500.0}, "control_rate_hz"),
        ({"stale_timeout": math.nan}, "finite"),
        ({"control_rate_hz": 20.0, "stale_timeout": 0.04}, "exceed one control period"),
        ({"initial_skill": "hold"}, "initial_skill"),
        ({"decision_timeout": 0.5}, "decision_timeout"),
        ({"realtime_priority": 99}, "realtime_priority"),
        ({"stale_timeuot": 0.2}, "unknown"),
    ],
)
def test_bad_parameter_values_name_the_parameter(values, needle):
    with pytest.raises(ConfigError, match=needle):
        ExecutorConfig.from_values(values)


def test_every_parameter_has_a_description_and_the_defaults_validate():
    config = ExecutorConfig.from_values({})
    assert config.control_rate_hz == 50.0 and config.stale_timeout == robot.WATCHDOG_TIMEOUT
    for spec in ExecutorConfig.specs():
        assert len(spec.doc) > 20, spec.name
        assert (spec.low is None) == (spec.high is None), spec.name


# --------------------------------------------------------------------------- graph harness


@pytest.fixture(scope="class")
def lockstep_sim():
    yield from sim_fixture(scene="flat", clock_mode="lockstep")


@pytest.fixture(scope="class")
def fallen_lockstep_sim():
    yield from sim_fixture(scene="flat", clock_mode="lockstep", initial_pose="fallen",
                           seed=ON_ITS_BACK_SEED)


@pytest.fixture(scope="class")
def realtime_sim():
    yield from sim_fixture(scene="flat", clock_mode="realtime")


@pytest.fixture
def empty_models(tmp_path):
    """A models/ folder without walk.pt or crouch.pt (whatever the project has installed)."""
    (tmp_path / "MANIFEST.json").write_text('{"models": {}}\n')
    return tmp_path


class Graph:
    """The executor node plus a probe node (requests out, active skill and diagnostics in)."""

    def __init__(self, context: rclpy.context.Context, sim: SimProcess, **params: object):
        self.context, self.sim = context, sim
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.node = SkillExecutorNode(context=context, parameter_overrides=overrides)
        self.probe = rclpy.create_node("skills_probe", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.active: list[str] = []
        self.reports: list[StatusReport] = []
        self.commands: list[tuple[float, object]] = []
        p = self.probe
        p.create_subscription(String, topics.ACTIVE_SKILL, lambda m: self.active.append(m.data),
                              qos.LATCHED)
        p.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                              qos.DEFAULT)
        self.pub_skill = p.create_publisher(UInt8, topics.SKILL, qos.DECISION)
        self.pub_goal = p.create_publisher(PointStamped, topics.GOAL, qos.DECISION)
        self.pub_cmd_vel = p.create_publisher(Twist, topics.CMD_VEL, qos.DEFAULT)
        self.pub_mode = p.create_publisher(String, topics.MODE, qos.LATCHED)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        report = parse_diagnostic_array(msg).get(NODE_NAME)
        if report is not None:
            self.reports.append(report)

    def record_commands(self) -> None:
        def store(msg: Float64MultiArray) -> None:
            self.commands.append((time.monotonic(), codec.decode_motor_command(msg)))

        self.probe.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, store,
                                       qos.COMMAND)

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not done():
            assert self.sim.running, f"sim died while waiting for {what}:\n{self.sim.output()}"
            if time.monotonic() > end:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {what}; active skills "
                    f"{self.active[-10:]}, last diagnostics "
                    f"{self.reports[-1] if self.reports else None}\n"
                    f"sim output:\n{self.sim.output()[-2000:]}")
            self.executor.spin_once(timeout_sec=0.01)

    def spin_ticks(self, n: int, timeout: float = 30.0) -> None:
        target = self.node.core.stats.ticks + n
        self.spin_until(lambda: self.node.core.stats.ticks >= target, timeout, f"{n} ticks")

    def next_report(self, timeout: float = 5.0) -> StatusReport:
        n = len(self.reports)
        self.spin_until(lambda: len(self.reports) > n, timeout, "/diagnostics")
        return self.reports[-1]

    def wait_connected(self) -> None:
        pubs = (self.pub_skill, self.pub_goal, self.pub_cmd_vel, self.pub_mode)
        self.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 10.0,
                        "the executor's request subscriptions")

    def request(self, skill: int) -> None:
        self.pub_skill.publish(UInt8(data=int(skill)))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def make_graph(ros_context, empty_models):
    graphs: list[Graph] = []

    def make(sim: SimProcess, **params: object) -> Graph:
        params.setdefault("models_dir", str(empty_models))
        graphs.append(Graph(ros_context, sim, **params))
        return graphs[-1]

    yield make
    for g in graphs:
        g.close()


def trunk_height(g: Graph) -> float:
    return float(g.node.core.state.base.position[2])


def gravity_z(g: Graph) -> float:
    return float(g.node.core.state.projected_gravity[2])


# --------------------------------------------------------------------------- lockstep


class TestLockstep:
    def test_skill_switching_over_topics_and_a_latched_active_skill(self, lockstep_sim,
                                                                     make_graph):
        g = make_graph(lockstep_sim)
        g.spin_until(lambda: g.active[-1:] == ["stay"], 30.0, "active skill stay")
        assert g.node.runner.clock_mode == "lockstep"  # auto-detected from the republished state
        g.wait_connected()
        g.spin_ticks(20)
        g.request(SkillId.LIE_BELLY)
        g.spin_until(lambda: g.active[-1] == "lie_belly", 10.0, "active skill lie_belly")
        g.spin_until(lambda: g.node.core.active.done, 30.0, "lie_belly to finish")
        assert trunk_height(g) < 0.12 and gravity_z(g) < -0.9
        g.request(SkillId.HOLD)
        g.spin_ticks(20)
        assert g.active[-1] == "lie_belly"

        g.request(SkillId.STAY)
        g.spin_until(lambda: g.active[-1] == "stay", 10.0, "active skill stay again")
        g.spin_ticks(25)  # lying, the calves first move back into the Go1 range (~0.06 rad)
        lying = g.node.core.state.joints.position.copy()
        g.spin_ticks(100)
        assert trunk_height(g) < 0.12, "stay must hold the lying pose"
        assert np.abs(g.node.core.state.joints.position - lying).max() < 0.05
        assert g.active == ["stay", "lie_belly", "stay"]
        # Lockstep: one command per robot state, each advancing the sim one period.
        stats, counts = g.node.core.stats, g.node.runner.counts
        assert counts["commands_published"] == stats.ticks == counts["states_decoded"]

        late: list[str] = []
        listener = rclpy.create_node("late_listener", context=g.context)
        try:
            listener.create_subscription(String, topics.ACTIVE_SKILL,
                                         lambda m: late.append(m.data), qos.LATCHED)
            g.executor.add_node(listener)
            g.spin_until(lambda: bool(late), 5.0, "the latched active skill")
            assert late == ["stay"]
        finally:
            g.executor.remove_node(listener)
            listener.destroy_node()

    def test_walk_and_crouch_without_a_policy_warn_and_hold_stay(self, lockstep_sim,
                                                                  make_graph, capfd):
        g = make_graph(lockstep_sim, initial_skill="lie_belly")
        g.spin_until(lambda: g.active[-1:] == ["lie_belly"], 30.0, "active skill lie_belly")
        g.wait_connected()
        g.spin_ticks(10)
        g.request(SkillId.WALK)
        g.spin_until(lambda: g.active[-1] == "stay", 10.0, "stay instead of walk")
        g.request(SkillId.CROUCH)
        g.spin_until(lambda: "crouch" in g.node.core.stats.policy_missing, 10.0,
                     "the crouch request")
        g.spin_ticks(10)
        assert g.active == ["lie_belly", "stay"]  # never walk or crouch
        report = g.next_report()
        assert report.level == Level.WARN and "policy not installed: crouch, walk" in \
            report.message, report
        assert "walk.pt" in report.values["policy_missing.walk"]
        err = capfd.readouterr().err
        assert "policy not installed: walk needs a verified models/walk.pt" in err
        assert "holding stay instead" in err and "crouch.pt" in err
        g.request(SkillId.LIE_BELLY)  # the executor is not stuck in stay
        g.spin_until(lambda: g.active[-1] == "lie_belly", 10.0, "lie_belly again")

    def test_run_skills_script_drives_the_lockstep_sim(self, lockstep_sim, ros_context,
                                                        empty_models):
        proc = subprocess.Popen(
            [sys.executable, str(REPO / "bringup" / "run_skills.py"), "--models-dir",
             str(empty_models)], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True)
        probe = rclpy.create_node("run_skills_probe", context=ros_context)
        executor = EventsExecutor(context=ros_context)
        executor.add_node(probe)
        active: list[str] = []
        probe.create_subscription(String, topics.ACTIVE_SKILL, lambda m: active.append(m.data),
                                  qos.LATCHED)
        try:
            end = time.monotonic() + 40.0
            while not active and time.monotonic() < end and proc.poll() is None:
                executor.spin_once(timeout_sec=0.05)
            assert active == ["stay"], "no active skill from run_skills.py"
        finally:
            executor.shutdown()
            probe.destroy_node()
            proc.send_signal(signal.SIGINT)
            try:
                out, _ = proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, _ = proc.communicate()
        assert proc.returncode == 0, out
        assert "use_sim_time=true" in out and "clock_mode auto -> lockstep" in out, out


    def test_get_up_service_stands_a_lying_robot_then_resumes(self, lockstep_sim, make_graph):
        from std_srvs.srv import Trigger

        g = make_graph(lockstep_sim, initial_skill="lie_belly")
        g.spin_until(lambda: g.active[-1:] == ["lie_belly"], 30.0, "active skill lie_belly")
        g.spin_until(lambda: g.node.core.active.done, 30.0, "lie_belly to finish")
        assert trunk_height(g) < 0.12
        assert gravity_z(g) < -0.9  # belly down is not "fallen": only the service helps
        client = g.probe.create_client(Trigger, f"/{NODE_NAME}/get_up")
        g.spin_until(client.service_is_ready, 10.0, "the ~/get_up service")
        future = client.call_async(Trigger.Request())
        g.spin_until(future.done, 10.0, "the ~/get_up reply")
        assert future.result().success, future.result().message
        g.spin_until(lambda: g.active[-1] != "get_up" and len(g.active) > 2, 60.0,
                     "get_up to run and hand back")
        assert g.active == ["lie_belly", "get_up", "lie_belly"]
        assert trunk_height(g) > 0.25 and gravity_z(g) < -0.95  # stood up in between
        assert g.node.core.stats.falls_detected == 0


    def test_a_failing_skill_tick_sends_damping_and_the_node_survives(self, lockstep_sim,
                                                                       make_graph):
        g = make_graph(lockstep_sim)
        g.record_commands()
        g.spin_until(lambda: g.active[-1:] == ["stay"], 30.0, "active skill stay")
        g.spin_until(lambda: len(g.commands) > 5, 10.0, "commands")
        stay = g.node.core.active
        healthy_step = stay.step

        def broken_step(*args, **kwargs):
            raise IndexError("a bug in a skill")

        stay.step = broken_step
        try:
            g.spin_until(lambda: g.node.runner.counts["tick_errors"] >= 3, 10.0, "failing ticks")
            n = len(g.commands)
            g.spin_until(lambda: len(g.commands) >= n + 3, 10.0, "commands while failing")
            assert all(np.all(c.kp == 0) and np.all(c.kd > 0) for _, c in g.commands[n:])
            report = g.next_report()
            assert report.level == Level.ERROR and "IndexError: a bug in a skill" in \
                report.message, report
        finally:
            stay.step = healthy_step
        g.spin_until(lambda: np.any(g.commands[-1][1].kp > 0), 10.0, "stiff commands again")
        g.next_report()  # may still count failures from before the repair
        assert g.next_report().level == Level.OK


class TestFallRecovery:
    def test_get_up_from_the_back_then_the_requested_skill(self, fallen_lockstep_sim,
                                                            make_graph):
        g = make_graph(fallen_lockstep_sim)
        g.spin_until(lambda: bool(g.active), 30.0, "the first active skill")
        assert g.active[0] == "get_up", "a fallen robot must start in get_up"
        assert g.node.core.stats.falls_detected == 1
        g.wait_connected()
        g.spin_ticks(20)
        assert g.active[-1] == "get_up"
        g.request(SkillId.LIE_BELLY)  # remembered, obeyed once standing
        g.spin_until(lambda: g.active[-1] != "get_up", 60.0, "get_up to hand back")
        assert g.active == ["get_up", "lie_belly"]
        assert gravity_z(g) < -0.95 and trunk_height(g) > 0.2
        assert g.node.core.stats.recoveries == 1
        g.spin_until(lambda: g.node.core.active.done, 30.0, "lie_belly after recovery")
        assert trunk_height(g) < 0.12


# --------------------------------------------------------------------------- realtime


def _bad_state(state, stamp: float, what: str) -> tuple[object, object, object]:
    joint, imu, odom = codec.encode_robot_state(state)
    for msg in (joint, imu, odom):
        msg.header.stamp = codec.stamp_to_msg(stamp)
    if what == "joint_names":
        joint.name = [n.replace("RL_calf", "RL_tail") for n in joint.name]
    elif what == "non_unit_quaternion":
        imu.orientation.w = 3.0
    elif what == "wrong_frame":
        odom.header.frame_id = "map"
    return joint, imu, odom


class TestRealtime:
    def test_ticks_at_50_hz_then_damping_and_error_on_stale_state(self, realtime_sim,
                                                                   make_graph):
        g = make_graph(realtime_sim, decision_timeout=5.0)
        assert g.node.core.decision_timeout == 5.0  # the parameter reaches the core
        g.record_commands()
        g.spin_until(lambda: g.active[-1:] == ["stay"], 30.0, "active skill stay")
        assert g.node.runner.clock_mode == "realtime"  # auto-detected: the state advances alone

        # 50 Hz of robot-state time, one tick per 20 ms state (the sim publishes at 250 Hz).
        ticks0, rounds0 = g.node.core.stats.ticks, g.node.runner.counts["states_decoded"]
        stamp0 = g.node.core.state.stamp
        g.spin_ticks(100)
        ticks = g.node.core.stats.ticks - ticks0
        elapsed = g.node.core.state.stamp - stamp0
        assert ticks / elapsed == pytest.approx(50.0, rel=0.03)
        assert g.node.runner.counts["states_decoded"] - rounds0 == ticks  # only ticked states
        assert g.node.runner.state_age() < 0.05

        report = g.next_report()
        assert report.level == Level.OK and report.values["clock_mode_active"] == "realtime"
        assert float(report.values["tick_latency_ms_p50"]) > 0.0
        assert report.values["scheduling"] == "normal (realtime_priority 0)"

        # Freeze the sim: no more robot state.
        realtime_sim.proc.send_signal(signal.SIGSTOP)
        try:
            g.spin_until(lambda: g.active[-1] == "damping", 5.0, "active skill damping")
            assert g.node.runner.state_age() >= g.node.config.stale_timeout
            n = len(g.commands)  # the first damping command went out before the skill name
            report = g.next_report()
            g.spin_until(lambda: len(g.commands) >= n + 5, 5.0, "damping commands")
            assert report.level == Level.ERROR and "no fresh robot state" in report.message
            assert report.values["stale_state"] == "true"
            assert report.values["active_skill"] == "damping"
            damping = [c for _, c in g.commands[n:]]
            assert all(np.all(c.kp == 0) and np.all(c.kd > 0) for c in damping)
            assert all(np.all(np.isfinite(c.as_matrix())) for _, c in g.commands)
        finally:
            realtime_sim.proc.send_signal(signal.SIGCONT)
        g.spin_until(lambda: g.active[-1] == "stay", 10.0, "stay after the state returns")
        assert g.node.runner.counts["stale_episodes"] == 1
        report = g.next_report()
        assert report.level == Level.OK and report.values["stale_state"] == "false"

    def test_bad_messages_are_counted_logged_and_ignored(self, realtime_sim, make_graph,
                                                          standing_state, capfd):
        g = make_graph(realtime_sim)
        g.spin_until(lambda: g.active[-1:] == ["stay"], 30.0, "active skill stay")
        g.wait_connected()
        pub_state = {t: g.probe.create_publisher(m, t, qos.SENSOR)
                     for t, (m, _) in STATE_MESSAGES.items()}
        g.spin_until(lambda: all(p.get_subscription_count() > 0 for p in pub_state.values()),
                     10.0, "the executor's state subscriptions")

        g.request(99)
        nan_goal = codec.encode_point(np.zeros(3), 0.0)
        nan_goal.point.x = math.nan
        g.pub_goal.publish(nan_goal)
        g.pub_goal.publish(codec.encode_point(np.ones(3), 0.0, frame="map"))
        g.pub_goal.publish(codec.encode_point(np.array([500.0, 0.0, 0.0]), 0.0))
        g.pub_cmd_vel.publish(codec.encode_twist(9.0, 0.0, 0.0))
        g.pub_mode.publish(String(data="SLEEPING"))

        # Malformed robot state: whole instants (far from the sim's time), so they are decoded.
        rejected = g.node.runner.rejections
        cases = [("joint_names", topics.JOINT_STATES, "joint_names"),
                 ("non_unit_quaternion", topics.IMU, "out_of_range"),
                 ("wrong_frame", topics.ODOM, "wrong_frame")]
        for i, (what, topic, reason) in enumerate(cases):
            for attempt in range(20):  # best effort: a message may be lost
                for t, msg in zip(STATE_TOPICS, _bad_state(standing_state, 1000.0 + i +
                                                          attempt * 0.01, what), strict=True):
                    pub_state[t].publish(msg)
                try:
                    g.spin_until(lambda t=topic, r=reason: rejected.count(t, r) > 0, 0.3, what)
                    break
                except AssertionError:
                    continue
        pub_state[topics.ODOM].publish(b"\x00\x01\x00\x00\x01")  # truncated CDR

        def all_rejected() -> bool:
            return (rejected.count(topics.SKILL, "unknown_id") == 1
                    and rejected.count(topics.GOAL) == 3
                    and rejected.count(topics.CMD_VEL, "out_of_range") == 1
                    and rejected.count(topics.MODE, "unknown_id") == 1
                    and rejected.count(topics.ODOM, "invalid") >= 1
                    and all(rejected.count(t, r) >= 1 for _, t, r in cases))

        g.spin_until(all_rejected, 10.0, f"every rejection: {rejected.key_values()}")
        assert rejected.count(topics.GOAL, "non_finite") == 1
        assert rejected.count(topics.GOAL, "wrong_frame") == 1
        assert rejected.count(topics.GOAL, "out_of_range") == 1

        # Ignored: nothing changed, and the executor keeps ticking from the real state.
        core = g.node.core
        assert core.requested == SkillId.STAY and core.goal_xy is None
        assert core.cmd_vel is None and core.mode.value == "OBSERVING"
        g.spin_ticks(50)
        assert g.active[-1] == "stay" and core.state.stamp < 900.0
        report = g.next_report()
        assert report.rejected(topics.GOAL, "wrong_frame") == 1
        assert report.rejected(topics.JOINT_STATES, "joint_names") >= 1
        assert "messages rejected" in report.message and report.level == Level.OK
        err = capfd.readouterr().err
        assert "rejected /petcat/skill (unknown_id" in err and "valid ids" in err
        assert "rejected /petcat/goal (wrong_frame" in err and "frame 'odom'" in err
        assert "rejected /joint_states (joint_names" in err

        # And a good request still works.
        g.request(SkillId.LIE_BELLY)
        g.spin_until(lambda: g.active[-1] == "lie_belly", 5.0, "lie_belly")


def _installed_walk() -> pathlib.Path:
    """The project's verified models/ folder, or a skip naming why and the fix."""
    try:
        manifest.verified_path("walk.pt")
    except manifest.ModelIntegrityError as err:
        pytest.skip(f"no verified walk policy to walk with: {err}")
    return manifest.MODELS_DIR


@pytest.fixture
def fresh_lockstep_sim():
    """A lockstep sim for one test: the robot starts at the origin, whatever ran before."""
    yield from sim_fixture(scene="flat", clock_mode="lockstep")


def _base_xy(g: Graph) -> np.ndarray:
    return g.node.core.state.base.position[:2].copy()


class TestWalkOnTheGraph:
    def test_walks_to_a_goal_at_the_modes_speed_and_cmd_vel_overrides(self, fresh_lockstep_sim,
                                                                      make_graph):
        g = make_graph(fresh_lockstep_sim, models_dir=str(_installed_walk()))
        g.spin_until(lambda: g.active[-1:] == ["stay"], 30.0, "active skill stay")
        g.wait_connected()
        g.pub_mode.publish(String(data="EXPLORING"))
        g.spin_until(lambda: g.node.core.mode.value == "EXPLORING", 5.0, "mode EXPLORING")
        start, t0 = _base_xy(g), g.node.core.state.stamp
        goal = start + np.array([2.0, 0.0])
        g.pub_goal.publish(codec.encode_point(np.array([*goal, 0.0]), t0))
        g.request(SkillId.WALK)

        def distance() -> float:
            return float(np.hypot(*(goal - _base_xy(g))))

        g.spin_until(lambda: distance() < 0.15, 60.0, "the goal 2 m away")
        took = g.node.core.state.stamp - t0
        speed = WALK_SPEED[Mode.EXPLORING]
        # Start-up and the slow-down over the last metres included: the whole trip at
        # 75-125 % of the mode's speed.
        assert 0.75 * speed <= (2.0 - 0.15) / took <= 1.25 * speed, took
        g.spin_ticks(100)  # it stops there, standing
        assert distance() < 0.15 and g.node.core.stats.falls_detected == 0
        assert gravity_z(g) < -0.95 and trunk_height(g) > 0.2

        # /cmd_vel overrides the goal while it keeps coming: backwards, away from it.
        end = g.node.core.state.stamp + 2.0
        while g.node.core.state.stamp < end:
            g.pub_cmd_vel.publish(codec.encode_twist(-0.5, 0.0, 0.0))
            g.spin_until(lambda s=g.node.core.state.stamp: g.node.core.state.stamp > s + 0.02,
                         10.0, "ticks while driving by /cmd_vel")
        assert distance() > 0.5, "walk followed the goal, not the fresh /cmd_vel"
        # Once it stops coming, walk goes back to the goal.
        g.spin_until(lambda: distance() < 0.15, 60.0, "the goal again after /cmd_vel stopped")
        assert g.node.core.stats.falls_detected == 0
        assert g.active[-1] == "walk"


@pytest.mark.parametrize(
    ("param", "needle"),
    [("clock_mode:=bogus", "clock_mode"),
     ("stale_timeout:=0.01", "stale_timeout"),
     ("control_rate_hz:=fast", "control_rate_hz")],
)
def test_bad_parameters_exit_with_a_clear_error(param, needle):
    out = subprocess.run([sys.executable, "-m", "petcat_skills", "--ros-args", "-p", param],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "bad parameter" in out.stdout and needle in out.stdout, out.stdout + out.stderr


def test_goal_following_eval_script_reports_one_trial(tmp_path):
    """scripts/eval_goal_following.py (the README's graph numbers) end to end, one trial."""
    models = _installed_walk()
    out = tmp_path / "goal.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "eval_goal_following.py"), "--modes", "PLAYING",
         "--directions", "0", "--settle", "0.5", "--models-dir", str(models), "--out", str(out)],
        cwd=REPO, capture_output=True, text=True, timeout=240)
    report = json.loads(out.read_text())
    (row,) = report["trials"]
    assert row["mode"] == "PLAYING" and row["mode_speed"] == WALK_SPEED[Mode.PLAYING]
    assert {"reached", "cruise_speed", "final_distance", "fell", "watchdog_trips"} <= set(row)
    assert "reached" in proc.stdout and "wrote" in proc.stdout, proc.stdout + proc.stderr
    # Exit status 0 only when every trial reached its goal without a fall.
    assert (proc.returncode == 0) == (row["reached"] and not row["fell"]), proc.stderr
