"""The ``petcat`` command line (bringup/cli/, docs/cli.md) against a running graph.

One ``run_all.py --no-brain`` graph (realtime) serves the module; each command runs as a
subprocess (``python -m bringup.cli``, what the ``petcat`` console script calls) while a
probe node in this process watches the graph: topics, echo, hz, pub, param and teleop do
what they say, and bad input or an absent graph gives a one-line error. The graph and every
command run on the private ROS_DOMAIN_ID tests/conftest.py leases (inherited).
"""

from __future__ import annotations

import math
import os
import pty
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import pytest

pytest.importorskip("rclpy")

from helpers import REPO  # noqa: E402

from bringup.child import stop_processes  # noqa: E402
from petcat_msgs_py import topics  # noqa: E402
from petcat_msgs_py.ros import qos  # noqa: E402

pytestmark = pytest.mark.ros

PETCAT = [sys.executable, "-m", "bringup.cli"]
RUN_ALL = [sys.executable, str(REPO / "bringup" / "run_all.py")]
#: SIGINT, SIGTERM, SIGKILL graces for run_all (it stops its nodes first)
RUN_ALL_GRACE = (10.0, 3.0, 3.0)
#: A cap in simulated seconds; the fixture stops the graph when the module is done.
GRAPH_DURATION = 3600
#: The executor loads its policies before it reports a skill (slow on 2 busy cores).
READY_TIMEOUT = 240.0
#: The sim's state rate per simulated second (petcat_sim state_rate_hz).
STATE_RATE_HZ = 250.0
#: (base, span) of the domains a graph-less check leases (test sessions lease 10..99).
EMPTY_DOMAINS = (100, 2)


@dataclass
class Result:
    args: list[str]
    returncode: int
    stdout: str
    stderr: str

    def __str__(self) -> str:
        return (f"petcat {' '.join(self.args)} -> {self.returncode}\n--- stdout\n"
                f"{self.stdout}\n--- stderr\n{self.stderr}")


class GraphProbe:
    """run_all.py's process and a node of this test watching the graph in bounded spins."""

    def __init__(self, context: object, proc: subprocess.Popen, log: str) -> None:
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String, UInt8

        self.proc, self.log = proc, log
        self.node = rclpy.create_node("test_petcat_cli_probe", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.yaw: float | None = None
        self._turn_origin: float | None = None
        self.turned = 0.0
        self.active: list[str] = []
        self.twists: list[tuple[float, float, float]] = []
        self.skills: list[int] = []
        self.joint_times: list[float] = []
        sub = self.node.create_subscription
        sub(Odometry, topics.ODOM, self._on_odom, qos.SENSOR)
        sub(JointState, topics.JOINT_STATES, lambda _m: self.joint_times.append(
            time.monotonic()), qos.SENSOR)
        sub(String, topics.ACTIVE_SKILL, lambda m: self.active.append(m.data), qos.LATCHED)
        sub(Twist, topics.CMD_VEL, lambda m: self.twists.append(
            (m.linear.x, m.linear.y, m.angular.z)), qos.DEFAULT)
        sub(UInt8, topics.SKILL, lambda m: self.skills.append(m.data), qos.DECISION)

    def _on_odom(self, msg: object) -> None:
        q = msg.pose.pose.orientation
        self.yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y ** 2 + q.z ** 2))
        if self._turn_origin is not None:
            self.turned = max(self.turned, angle_between(self.yaw, self._turn_origin))

    def turn_from(self, yaw: float) -> None:
        """From now on ``turned`` is the largest heading change from ``yaw`` (rad)."""
        self._turn_origin, self.turned = yaw, 0.0

    def output(self) -> str:
        with open(self.log) as f:
            return f.read()[-6000:]

    def spin(self, seconds: float) -> None:
        if self.proc.poll() is not None:
            raise AssertionError(f"run_all.py exited ({self.proc.returncode}):\n"
                                 f"{self.output()}")
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def spin_until(self, done: Callable[[], bool], timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not done():
            if time.monotonic() > end:
                raise AssertionError(f"no {what} within {timeout:g} s; run_all.py:\n"
                                     f"{self.output()}")
            self.spin(0.05)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def graph(tmp_path_factory: pytest.TempPathFactory):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    log = str(tmp_path_factory.mktemp("petcat_cli") / "run_all.log")
    probe = None
    with open(log, "w") as out:
        proc = subprocess.Popen([*RUN_ALL, "--no-brain", "--quiet", "--seed", "1",
                                 "--duration", str(GRAPH_DURATION)], cwd=REPO, stdout=out,
                                stderr=subprocess.STDOUT)
    try:
        probe = GraphProbe(context, proc, log)
        probe.spin_until(lambda: probe.yaw is not None and bool(probe.active), READY_TIMEOUT,
                         "/odom and /petcat/active_skill from the graph")
        yield probe
    finally:
        stop_processes([proc], RUN_ALL_GRACE)
        if probe is not None:
            probe.close()
        rclpy.shutdown(context=context)


def start(*args: str, stdin: int | None = subprocess.DEVNULL,
          env: dict[str, str] | None = None) -> tuple[subprocess.Popen, object, object]:
    out, err = tempfile.TemporaryFile("w+"), tempfile.TemporaryFile("w+")
    proc = subprocess.Popen([*PETCAT, *args], cwd=REPO, stdin=stdin, stdout=out, stderr=err,
                            text=True, env=env)
    return proc, out, err


def finish(proc: subprocess.Popen, out: object, err: object, args: tuple[str, ...],
           graph: GraphProbe | None, timeout: float) -> Result:
    """Wait (spinning the probe) for a command started with ``start``; kill it if late."""
    try:
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            if graph is not None:
                graph.spin(0.1)
            else:
                time.sleep(0.1)
        late = proc.poll() is None
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
    out.seek(0)
    err.seek(0)
    result = Result(list(args), proc.returncode, out.read(), err.read())
    out.close()
    err.close()
    assert not late, f"still running after {timeout:g} s: {result}"
    return result


def petcat(*args: str, graph: GraphProbe | None = None, timeout: float = 90.0,
           env: dict[str, str] | None = None) -> Result:
    proc, out, err = start(*args, env=env)
    return finish(proc, out, err, args, graph, timeout)


def angle_between(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


# --------------------------------------------------------------------------- no graph


def test_the_console_script_runs_the_cli() -> None:
    tomllib = pytest.importorskip("tomllib")
    with open(REPO / "pyproject.toml", "rb") as f:
        scripts = tomllib.load(f)["project"]["scripts"]
    assert scripts["petcat"] == "bringup.cli:main"
    result = petcat("--help")
    assert result.returncode == 0, result
    for command in ("run", "topics", "echo", "hz", "pub", "param", "teleop"):
        assert re.search(rf"^\s+{command}\s", result.stdout, re.MULTILINE), result
    installed = os.path.join(os.path.dirname(sys.executable), "petcat")
    if os.path.exists(installed):  # registered by pip install -e . (make setup)
        run = subprocess.run([installed, "run", "--help"], capture_output=True, text=True,
                             timeout=60)
        assert run.returncode == 0 and "--no-brain" in run.stdout, run.stdout + run.stderr


def test_without_a_graph_the_commands_say_how_to_start_one() -> None:
    from petcat_tools.measure import lease_ros_domain

    # A second domain, outside the range test sessions lease theirs from: nobody is on it.
    empty = lease_ros_domain(EMPTY_DOMAINS[0], EMPTY_DOMAINS[1])
    env = dict(os.environ, ROS_DOMAIN_ID=str(empty))
    echo = petcat("echo", "/petcat/mode", "--timeout", "3", env=env)
    assert echo.returncode == 1, echo
    assert "no graph" in echo.stderr and "petcat run" in echo.stderr, echo
    listing = petcat("topics", "--discovery", "3", env=env)
    assert listing.returncode == 1 and "petcat run" in listing.stderr, listing
    param = petcat("param", "list", "skill_executor", "--timeout", "3", env=env)
    assert param.returncode == 1 and "petcat run" in param.stderr, param


# --------------------------------------------------------------------------- the graph


def test_topics_lists_the_contract_topics_with_types_and_rates(graph: GraphProbe) -> None:
    result = petcat("topics", "--window", "2", graph=graph)
    assert result.returncode == 0, result
    rows = {}
    for line in result.stdout.splitlines():
        m = re.match(r"^([* ]) (/\S+)\s+(\S+)\s+(\d+)\s+(\d+)\s+(.+?)\s*$", line)
        if m:
            rows[m.group(2)] = (m.group(1), m.group(3), int(m.group(4)), m.group(6))
    # every one has a publisher or a subscriber in this --no-brain graph, but the people
    # topics: a user publishes them and only the brain listens
    for topic in topics.CONTRACT:
        if topic.publisher == "user" and topic.subscribers == "brain":
            assert topic.name not in rows, result
            assert topic.name in result.stdout.split("contract topics not on the graph:")[1]
            continue
        assert topic.name in rows, f"{topic.name} missing\n{result}"
        mark, type_name, _pubs, _rate = rows[topic.name]
        assert (mark, type_name) == ("*", topic.msg_type), result
    for name in (topics.JOINT_STATES, topics.MOTOR_COMMAND):
        rate = re.fullmatch(r"([0-9.]+) Hz", rows[name][3])
        assert rows[name][2] >= 1 and rate and float(rate.group(1)) > 0, result
    assert rows["/rosout"][0] == " ", result  # not a contract topic


def test_echo_prints_joint_states_and_the_latched_active_skill(graph: GraphProbe) -> None:
    result = petcat("echo", topics.JOINT_STATES, "--count", "2", "--timeout", "60",
                    graph=graph)
    assert result.returncode == 0, result
    assert result.stdout.count("\n---\n") == 2, result
    assert "frame_id: 'base_link'" in result.stdout and "'FR_hip_joint'" in result.stdout
    assert re.search(r"^position: \[-?[0-9]", result.stdout, re.MULTILINE), result
    # Latched: printed at once although it was published long before echo started. The
    # shim bringup/echo.py runs the same code.
    for command in (PETCAT + ["echo"], [sys.executable, str(REPO / "bringup" / "echo.py")]):
        shown = subprocess.run([*command, topics.ACTIVE_SKILL, "--once", "--timeout", "60"],
                               cwd=REPO, capture_output=True, text=True, timeout=120)
        assert shown.returncode == 0, shown.stdout + shown.stderr
        assert re.fullmatch(r"data: '[a-z_]+'\n---\n", shown.stdout), shown.stdout


def test_hz_reports_the_sims_state_rate(graph: GraphProbe) -> None:
    first = len(graph.joint_times)
    result = petcat("hz", topics.JOINT_STATES, "--duration", "4", "--interval", "1",
                    "--timeout", "60", graph=graph)
    assert result.returncode == 0, result
    final = re.search(r"^average over the run: /joint_states: ([0-9.]+) Hz \((\d+) messages"
                      r".*per stamp second: ([0-9.]+) Hz$", result.stdout, re.MULTILINE)
    assert final, result
    wall, count, stamped = float(final.group(1)), int(final.group(2)), float(final.group(3))
    assert len(re.findall(r"^/joint_states: [0-9.]+ Hz", result.stdout, re.MULTILINE)) >= 2
    # The sim stamps its states 4 ms of sim time apart: the median stamp step is exact
    # whatever the load drops.
    assert abs(stamped - STATE_RATE_HZ) <= 0.05 * STATE_RATE_HZ, result
    # In wall time the rate follows the real-time factor: compare with what this probe
    # received meanwhile (generously: both receivers share two busy cores).
    times = graph.joint_times[first:]
    probe_rate = (len(times) - 1) / (times[-1] - times[0])
    assert count > 100 and 0.6 * probe_rate <= wall <= 1.4 * probe_rate, (probe_rate, result)


def test_pub_on_cmd_vel_turns_the_walking_cat(graph: GraphProbe) -> None:
    # Two subscribers: the executor and this probe (-w 2: a message sent before the
    # executor matched would be lost to it).
    walk = petcat("pub", topics.SKILL, "data: 1", "--once", "-w", "2", "--wait", "60",
                  graph=graph)
    assert walk.returncode == 0 and "published 1 message(s)" in walk.stdout, walk
    graph.spin_until(lambda: graph.active[-1:] == ["walk"], 60.0, "active skill walk")
    yaw0 = graph.yaw
    twists = len(graph.twists)
    args = ("pub", topics.CMD_VEL, "angular: {z: 0.8}", "--rate", "10", "--duration", "300")
    proc, out, err = start(*args)
    try:
        # Turning in place: no wall in the living room is in the way.
        graph.spin_until(lambda: angle_between(graph.yaw, yaw0) > 0.5, 120.0,
                         "turn of 0.5 rad under /cmd_vel")
        # (the probe may learn of the new publisher later than the executor did)
        graph.spin_until(lambda: (0.0, 0.0, 0.8) in graph.twists[twists:], 60.0,
                         "/cmd_vel at the probe")
    finally:
        proc.terminate()  # SIGTERM: it stops like Ctrl-C
        result = finish(proc, out, err, args, graph, 30.0)
    assert result.returncode == 0, result
    assert "publishing geometry_msgs/Twist on /cmd_vel" in result.stdout, result
    sent = int(re.search(r"published (\d+) message", result.stdout).group(1))
    assert sent >= 1, result


def test_param_list_get_and_set_round_trip(graph: GraphProbe) -> None:
    listing = petcat("param", "list", "skill_executor", graph=graph)
    assert listing.returncode == 0, listing
    assert re.search(r"^decision_timeout\s+8\.0\s+\(read-only\)$", listing.stdout, re.M)
    assert re.search(r"^use_sim_time\s+true$", listing.stdout, re.M), listing
    got = petcat("param", "get", "petcat_sim", "state_rate_hz", graph=graph)
    assert got.returncode == 0 and got.stdout == "state_rate_hz: 250.0\n", got
    # use_sim_time is the executor's one writable parameter (its clock stamps /diagnostics
    # only): off and on again.
    try:
        for value in ("false", "true"):
            changed = petcat("param", "set", "skill_executor", "use_sim_time", value,
                             graph=graph)
            assert changed.returncode == 0, changed
            assert changed.stdout == f"set /skill_executor use_sim_time: {value}\n", changed
            now = petcat("param", "get", "/skill_executor", "use_sim_time", graph=graph)
            assert now.returncode == 0 and now.stdout == f"use_sim_time: {value}\n", now
    finally:
        petcat("param", "set", "skill_executor", "use_sim_time", "true", graph=graph)
    refused = petcat("param", "set", "skill_executor", "decision_timeout", "9", graph=graph)
    assert refused.returncode == 1 and "read-only" in refused.stderr, refused
    kept = petcat("param", "get", "skill_executor", "decision_timeout", graph=graph)
    assert kept.stdout == "decision_timeout: 8.0\n", kept


@pytest.mark.parametrize(("args", "status", "needle"), [
    (("pub", "/cmd_vel", "linear: [1"), 1, "bad YAML"),
    (("pub", "/cmd_vel", "linar: {x: 0.1}"), 1, "Twist has no field 'linar'"),
    (("pub", "/cmd_vel", "linear: {x: fast}"), 1, "linear.x: expected a number"),
    (("pub", "/cmd_vel", "std_msgs/String", "data: hi"), 1, "of type geometry_msgs/Twist"),
    (("pub", "/not_in_the_contract", "data: 1"), 2, "give its type"),
    (("echo", "/no_such_topic", "--timeout", "3"), 1, "no topic /no_such_topic"),
    (("param", "get", "skill_executor", "no_such_param"), 1, "has no parameter"),
    (("param", "list", "no_such_node", "--timeout", "3"), 1, "no node /no_such_node"),
    (("teleop", "--vx", "5"), 1, "beyond the walk's limit"),
])
def test_bad_input_gets_a_clear_error(graph: GraphProbe, args: tuple[str, ...], status: int,
                                      needle: str) -> None:
    result = petcat(*args, graph=graph)
    assert result.returncode == status and needle in result.stderr, result
    assert "Traceback" not in result.stderr, result


def test_teleop_with_a_fixed_command_publishes_twist_and_walk(graph: GraphProbe) -> None:
    twists, skills = len(graph.twists), len(graph.skills)
    graph.turn_from(graph.yaw)
    result = petcat("teleop", "--wz", "0.6", "--duration", "6", "--rate", "10", graph=graph)
    graph.spin(1.0)  # the last messages
    assert result.returncode == 0, result
    sent = int(re.search(r"sent (\d+) Twist", result.stdout).group(1))
    assert 30 <= sent <= 65, result  # 10 Hz for 6 s
    assert graph.turned > 0.3, f"turned {graph.turned:.2f} rad only\n{result}"
    received = graph.twists[twists:]
    # (the probe may have matched teleop's publisher a few seconds late on a busy machine)
    assert (0.0, 0.0, 0.6) in received, (received, result)
    assert received[-1] == (0.0, 0.0, 0.0), "teleop did not stop the cat at the end"
    requested = graph.skills[skills:]  # walk once a second while moving, stay at the end
    assert set(requested) == {1, 4} and requested[-1] == 4, (requested, result)


def _started_teleop(graph: GraphProbe, proc: subprocess.Popen, out: object,
                    twists: int) -> None:
    """Wait until teleop printed its key map and the probe receives its (zero) Twist, so
    that no key's command is sent before the probe listens."""
    deadline = time.monotonic() + 90.0
    while "w / up" not in _peek(out) or (0.0, 0.0, 0.0) not in graph.twists[twists:]:
        assert proc.poll() is None, f"teleop exited ({proc.returncode})\n{_peek(out)}"
        assert time.monotonic() < deadline, f"teleop never started\n{_peek(out)}"
        graph.spin(0.1)


def test_teleop_reads_keys_from_a_pipe(graph: GraphProbe) -> None:
    twists = len(graph.twists)
    args = ("teleop", "--key-interval", "0.5", "--rate", "20", "--no-skill")
    proc, out, err = start(*args, stdin=subprocess.PIPE)
    try:
        _started_teleop(graph, proc, out, twists)
        proc.stdin.write("wwd?x")  # ? is not a key: ignored
        proc.stdin.close()
    finally:
        result = finish(proc, out, err, args, graph, 90.0)
    graph.spin(1.0)
    assert result.returncode == 0, result
    assert "vx +0.20 m/s  vy +0.00 m/s  wz -0.30 rad/s" in result.stdout, result
    sent = graph.twists[twists:]
    assert (0.1, 0.0, 0.0) in sent and (0.2, 0.0, -0.3) in sent, sent
    assert sent[-1] == (0.0, 0.0, 0.0), sent


def test_teleop_reads_a_terminal_in_raw_mode(graph: GraphProbe) -> None:
    twists = len(graph.twists)
    master, slave = pty.openpty()
    args = ("teleop", "--rate", "20", "--no-skill")
    try:
        proc, out, err = start(*args, stdin=slave)
        os.close(slave)
        slave = -1
        try:
            _started_teleop(graph, proc, out, twists)
            # An arrow key (an escape sequence: one key in raw mode), a plain key, quit.
            for keys in ("\x1b[A", "q", "x"):
                os.write(master, keys.encode())
                graph.spin(0.5)
        finally:
            result = finish(proc, out, err, args, graph, 60.0)
    finally:
        os.close(master)
        if slave >= 0:
            os.close(slave)
    graph.spin(1.0)
    assert result.returncode == 0, result
    assert "vx +0.10 m/s  vy +0.10 m/s  wz +0.00 rad/s" in result.stdout, result
    sent = graph.twists[twists:]
    assert (0.1, 0.0, 0.0) in sent and (0.1, 0.1, 0.0) in sent, sent
    assert sent[-1] == (0.0, 0.0, 0.0), sent


def _peek(out: object) -> str:
    out.seek(0)
    text = out.read()
    out.seek(0, os.SEEK_END)
    return text
