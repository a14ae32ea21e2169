"""The driver conformance harness: driver processes and the probe node (no fixtures).

Used by ``tests/contract/conftest.py`` (fixtures) and the suite's tests; importable by other
tests that need to start a robot driver command and watch it over DDS.
"""

from __future__ import annotations

import collections
import os
import pathlib
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

REPO = pathlib.Path(__file__).resolve().parents[2]
DRIVER_ENV = "PETCAT_DRIVER_CMD"
TOLERANCE_ENV = "PETCAT_EFFORT_TOLERANCE"
DEFAULT_EFFORT_TOLERANCE = 0.5

#: /diagnostics keys every driver reports (see the module docstring).
WATCHDOG_KEY = "watchdog_engaged"
ACCEPTED_KEY = "commands_accepted"

#: Every robot-side topic the probe can record.
ALL_TOPICS = ("/joint_states", "/imu/data", "/odom", "/clock", "/diagnostics")
#: What the command tests need: efforts and the driver's status.
COMMAND_TOPICS = ("/joint_states", "/diagnostics")

#: How long a driver may take from process start to its first /joint_states.
STARTUP_TIMEOUT = 30.0


@dataclass(frozen=True)
class DriverSpec:
    """A driver under test: a shell command and, for the built-ins, whether it is a sim
    (publishes /clock and stamps with its own time). ``simulated`` None: decided from the
    driver's stamps (see test_clock_only_when_simulated)."""

    name: str
    command: str
    simulated: bool | None = None


def _python_module(module: str) -> str:
    return f"exec {shlex.quote(sys.executable)} -m {module}"


BUILTIN_DRIVERS: dict[str, DriverSpec] = {
    "sim": DriverSpec("sim", _python_module("petcat_sim"), simulated=True),
    "kinematic": DriverSpec("kinematic", _python_module("petcat_sim.kinematic_driver"),
                            simulated=False),
}


# --------------------------------------------------------------------------- driver process


class DriverProcess:
    """A driver command under ``/bin/sh -c`` in its own process group; output kept."""

    def __init__(self, spec: DriverSpec) -> None:
        self.spec = spec
        self.log = tempfile.TemporaryFile(mode="w+")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen(["/bin/sh", "-c", spec.command], cwd=REPO, env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.started = time.monotonic()

    def output(self) -> str:
        if self.log.closed:
            return ""
        self.log.seek(0)
        text = self.log.read()
        self.log.seek(0, os.SEEK_END)
        return text

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def stop(self, grace: tuple[float, float, float] = (5.0, 3.0, 3.0)) -> int:
        """SIGINT, then SIGTERM, then SIGKILL to the whole group; the exit status."""
        for sig, wait in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), grace,
                             strict=True):
            if self.proc.poll() is not None:
                break
            self.signal_group(sig)
            try:
                self.proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        self.signal_group(signal.SIGKILL)  # anything the driver left behind in its group
        return self.proc.returncode

    def close(self) -> None:
        self.stop()
        self.log.close()


# --------------------------------------------------------------------------- probe node


class DriverProbe:
    """A test node recording (wall receipt time, message) per topic; bounded spin loops."""

    def __init__(self, context: object, driver: DriverProcess,
                 listen: tuple[str, ...] = ALL_TOPICS) -> None:
        """``listen``: the robot-side topics to record (fewer is lighter on a busy CPU)."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.experimental import EventsExecutor
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState
        from std_msgs.msg import Float64MultiArray

        from petcat_msgs_py import qos, topics

        types = {topics.JOINT_STATES: JointState, topics.IMU: Imu, topics.ODOM: Odometry,
                 topics.CLOCK: Clock, topics.DIAGNOSTICS: DiagnosticArray}
        self.driver = driver
        self.listen = listen
        self.node = rclpy.create_node("driver_conformance_probe", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, object]]] = collections.defaultdict(list)
        for topic in listen:
            self._subscribe(topic, types[topic], qos.for_topic(topic))
        self.command_pub = self.node.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND,
                                                      qos.COMMAND)
        self.commands_sent = 0

    def _subscribe(self, topic: str, msg_type: type, profile: object) -> None:
        def store(msg: object, topic: str = topic) -> None:
            self.received[topic].append((time.monotonic(), msg))

        self.node.create_subscription(msg_type, topic, store, profile)

    # ------------------------------------------------------------------ spinning
    def spin_until(self, done: Callable[[], bool], timeout: float, what: str,
                   every: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + timeout
        while not done():
            if not self.driver.running:
                raise AssertionError(f"driver {self.driver.spec.name!r} exited "
                                     f"(status {self.driver.proc.returncode}) while waiting "
                                     f"for {what}:\n{self.driver.output()[-3000:]}")
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}\n"
                                     f"driver output:\n{self.driver.output()[-3000:]}")
            self.executor.spin_once(timeout_sec=0.005)
            if every is not None:
                every()

    def spin_for(self, seconds: float, every: Callable[[], None] | None = None) -> None:
        end = time.monotonic() + seconds
        self.spin_until(lambda: time.monotonic() >= end, seconds + 5.0, "time", every)

    def wait_for_state(self) -> None:
        from petcat_msgs_py import topics

        left = max(5.0, STARTUP_TIMEOUT - (time.monotonic() - self.driver.started))
        state = [t for t in (topics.JOINT_STATES, topics.IMU, topics.ODOM) if t in self.listen]
        self.spin_until(lambda: all(self.received[t] for t in state), left,
                        f"the driver's first {', '.join(state)}")
        # Commands sent before the driver's subscription matched this publisher are lost.
        self.spin_until(lambda: self.command_pub.get_subscription_count() > 0, 10.0,
                        f"the driver's subscription to {topics.MOTOR_COMMAND}")

    # ------------------------------------------------------------------ commands
    def send(self, cmd: object) -> None:
        from petcat_msgs_py.codec import encode_motor_command

        self.command_pub.publish(encode_motor_command(cmd))
        self.commands_sent += 1

    def sender(self, cmd: object, period: float = 0.02) -> Every:
        """A callable for ``every=``: sends ``cmd`` each ``period`` of wall time."""
        return Every(period, lambda: self.send(cmd))

    # ------------------------------------------------------------------ diagnostics
    def driver_statuses(self, since: int = 0) -> list[object]:
        """The driver's StatusReport from each /diagnostics message received since index
        ``since`` (the status that carries the watchdog key)."""
        from petcat_msgs_py import topics
        from petcat_msgs_py.diagnostics import parse_diagnostic_array

        out = []
        for _, msg in self.received[topics.DIAGNOSTICS][since:]:
            found = [s for s in parse_diagnostic_array(msg).values()
                     if WATCHDOG_KEY in s.values]
            assert len(found) <= 1, f"several statuses carry {WATCHDOG_KEY!r}: {found}"
            out.extend(found)
        return out

    def next_status(self, timeout: float = 4.0, every: Callable[[], None] | None = None
                    ) -> object:
        """The next driver status published from now on."""
        from petcat_msgs_py import topics

        n = len(self.received[topics.DIAGNOSTICS])
        self.spin_until(lambda: self.driver_statuses(n), timeout,
                        f"a /diagnostics status with {WATCHDOG_KEY!r} and {ACCEPTED_KEY!r}",
                        every)
        return self.driver_statuses(n)[-1]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


class Every:
    """Call ``fn`` whenever ``period`` wall seconds have passed (driven from spin loops)."""

    def __init__(self, period: float, fn: Callable[[], None]) -> None:
        self.period, self.fn, self.next = period, fn, time.monotonic()
        self.calls: list[float] = []

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self.next:
            self.fn()
            self.calls.append(now)
            self.next = max(self.next + self.period, now - self.period)

    def gaps_over(self, limit: float) -> list[tuple[float, float]]:
        """(start, length) of every gap between calls longer than ``limit`` seconds: where
        this process stalled (a busy machine), not the driver."""
        return [(a, b - a) for a, b in zip(self.calls, self.calls[1:], strict=False)
                if b - a > limit]
