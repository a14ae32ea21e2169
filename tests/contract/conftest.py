"""Fixtures of the robot-driver conformance suite (``tests/contract/``).

The suite checks what docs/contract.md promises of the robot side against any driver
started by a shell command. Which drivers:

    pytest tests/contract                                   # both built-in drivers
    pytest tests/contract --driver-cmd kinematic            # one built-in (sim | kinematic)
    pytest tests/contract --driver-cmd "exec ros2 run my_go1 driver"   # yours (repeatable)
    PETCAT_DRIVER_CMD="exec python -m my_driver" pytest tests/contract

``--driver-cmd`` is only known when pytest is pointed at ``tests/contract`` (pytest reads
command-line options from the conftest files of the paths it is given); the environment
variable works from anywhere. A driver command runs under ``/bin/sh -c`` in the repository
root, in its own process group, with the private ROS_DOMAIN_ID and localhost-only discovery
that ``tests/conftest.py`` sets (those fixtures, ``ros_context`` included, apply here too).

What a driver reports on /diagnostics is part of the contract the suite checks: one
DiagnosticStatus carrying ``watchdog_engaged`` (``true``/``false``), ``commands_accepted``
(count of valid motor commands) and the ``rejected/<topic>/<reason>`` counters of
``petcat_msgs_py.diagnostics.RejectionCounter``.

Efforts on /joint_states must be the torque the motors apply under the contract's motor law
(the sim's and a Go1's ``tau_est``); ``--effort-tolerance`` / PETCAT_EFFORT_TOLERANCE
(N m, default 0.5) bounds the typical mismatch. A real Go1's estimated torque is noisier: run
it with a looser bound, say 2.
"""

from __future__ import annotations

import os

import pytest
from driver_harness import (
    ALL_TOPICS,
    BUILTIN_DRIVERS,
    COMMAND_TOPICS,
    DEFAULT_EFFORT_TOLERANCE,
    DRIVER_ENV,
    TOLERANCE_ENV,
    DriverProbe,
    DriverProcess,
    DriverSpec,
)


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("petcat driver conformance")
    group.addoption("--driver-cmd", action="append", default=[], metavar="CMD",
                    help="shell command that starts a robot driver, or a built-in name "
                         f"({', '.join(BUILTIN_DRIVERS)}); repeatable. Default: ${DRIVER_ENV} "
                         "if set, else every built-in driver")
    group.addoption("--effort-tolerance", type=float, default=None, metavar="NM",
                    help="bound (N m) on effort vs the motor law, default "
                         f"${TOLERANCE_ENV} or {DEFAULT_EFFORT_TOLERANCE}")


def driver_specs(config: pytest.Config) -> list[DriverSpec]:
    """The drivers to check: --driver-cmd values, else $PETCAT_DRIVER_CMD, else built-ins."""
    commands = list(config.getoption("driver_cmd", default=None) or [])
    if not commands and os.environ.get(DRIVER_ENV, "").strip():
        commands = [os.environ[DRIVER_ENV].strip()]
    if not commands:
        return list(BUILTIN_DRIVERS.values())
    specs = []
    for i, command in enumerate(commands):
        if command in BUILTIN_DRIVERS:
            specs.append(BUILTIN_DRIVERS[command])
        else:
            specs.append(DriverSpec(f"custom{i}", command))
    return specs


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "driver_spec" in metafunc.fixturenames:
        specs = driver_specs(metafunc.config)
        metafunc.parametrize("driver_spec", specs, ids=[s.name for s in specs],
                             scope="module")


@pytest.fixture(scope="session")
def effort_tolerance(pytestconfig: pytest.Config) -> float:
    value = pytestconfig.getoption("effort_tolerance", default=None)
    if value is None:
        value = float(os.environ.get(TOLERANCE_ENV, DEFAULT_EFFORT_TOLERANCE))
    return float(value)


@pytest.fixture(scope="module")
def driver(driver_spec: DriverSpec):
    """One driver process per driver spec and test module, always stopped."""
    proc = DriverProcess(driver_spec)
    try:
        yield proc
    finally:
        proc.stop()


def _probe(ros_context, driver: DriverProcess, listen: tuple[str, ...]):
    p = DriverProbe(ros_context, driver, listen)
    try:
        p.wait_for_state()
        yield p
    finally:
        p.close()


@pytest.fixture
def probe(ros_context, driver: DriverProcess):
    """A probe of every robot-side topic that has received the driver's first state."""
    yield from _probe(ros_context, driver, ALL_TOPICS)


@pytest.fixture
def command_probe(ros_context, driver: DriverProcess):
    """A lighter probe for the command tests: /joint_states and /diagnostics only."""
    yield from _probe(ros_context, driver, COMMAND_TOPICS)
