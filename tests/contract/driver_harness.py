"""The driver conformance harness: driver processes and the probe node (no fixtures).

Used by ``tests/contract/conftest.py`` (fixtures) and the suite's tests; importable by other
tests that need to start a robot driver command and watch it over DDS.
"""

from __future__ import annotations

import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from helpers import ChildProcess, TopicProbe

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


class DriverProcess(ChildProcess):
    """A driver command under ``/bin/sh -c`` in its own process group; output kept.
    ``stop()`` signals the whole group and reaps what the driver left behind in it."""

    def __init__(self, spec: DriverSpec) -> None:
        self.spec = spec
        super().__init__(["/bin/sh", "-c", spec.command], name=f"driver {spec.name!r}",
                         own_group=True, env={"PYTHONUNBUFFERED": "1"})


# --------------------------------------------------------------------------- probe node


class DriverProbe(TopicProbe):
    """A test node recording (wall receipt time, message) per topic; bounded spin loops."""

    def __init__(self, context: object, driver: DriverProcess,
                 listen: tuple[str, ...] = ALL_TOPICS) -> None:
        """``listen``: the robot-side topics to record (fewer is lighter on a busy CPU)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Imu, JointState

        from petcat_msgs_py import topics

        super().__init__(context, driver, "driver_conformance_probe")
        types = {topics.JOINT_STATES: JointState, topics.IMU: Imu, topics.ODOM: Odometry,
                 topics.CLOCK: Clock, topics.DIAGNOSTICS: DiagnosticArray}
        self.driver = driver
        self.listen = listen
        for topic in listen:
            self.subscribe(topic, types[topic])

    # ------------------------------------------------------------------ spinning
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
    def sender(self, cmd: object, period: float = 0.02) -> Every:
        """A callable for ``every=``: sends ``cmd`` each ``period`` of wall time."""
        return Every(period, lambda: self.send(cmd))

    # ------------------------------------------------------------------ diagnostics
    def driver_statuses(self, since: int = 0) -> list[object]:
        """The driver's StatusReport from each /diagnostics message received since index
        ``since`` (the status that carries the watchdog key)."""
        from petcat_msgs_py import topics
        from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array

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
