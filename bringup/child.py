"""Child processes of tests and scripts: one whose output is kept for failure reports and
log counts (``ChildProcess``), and stopping any, the way a ROS node expects (SIGINT first,
then SIGTERM, then SIGKILL: ``stop_processes``). No rclpy import.

Used by the node-level tests (``tests/helpers.SimProcess``, the driver conformance harness,
the run_all tests) and by the scripts that start nodes themselves (eval_goal_following,
bench_*, measure_rollout).
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence

REPO = pathlib.Path(__file__).resolve().parents[1]
#: Seconds given to SIGINT, SIGTERM and SIGKILL in turn by ``ChildProcess.stop``.
STOP_GRACE = (5.0, 3.0, 3.0)


def ros_node_command(module: str, **params: object) -> list[str]:
    """``python -m module --ros-args -p name:=value ...``"""
    argv = [sys.executable, "-m", module, "--ros-args"]
    for name, value in params.items():
        argv += ["-p", f"{name}:={value}"]
    return argv


class ChildProcess:
    """``argv`` started in the repository root, stdout and stderr into a temporary file.

    ``own_group``: start it in a process group of its own and signal the whole group (for a
    shell command or a launcher whose children must not outlive it)."""

    def __init__(self, argv: Sequence[str], name: str | None = None, own_group: bool = False,
                 env: Mapping[str, str] | None = None) -> None:
        self.name = name or os.path.basename(argv[0])
        self.own_group = own_group
        self.log = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(list(argv), cwd=REPO, stdout=self.log,
                                     stderr=subprocess.STDOUT, start_new_session=own_group,
                                     env=None if env is None else {**os.environ, **env})
        self.started = time.monotonic()

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return self.proc.poll()

    def output(self) -> str:
        """Everything it wrote so far ("" once the log is closed)."""
        if self.log.closed:
            return ""
        self.log.flush()
        self.log.seek(0)
        text = self.log.read()
        self.log.seek(0, os.SEEK_END)
        return text

    def count(self, text: str) -> int:
        """Lines of its output so far that contain ``text``."""
        return sum(text in line for line in self.output().splitlines())

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the process (to its group with ``own_group``), if it is there."""
        send_signal(self.proc, sig, self.own_group)

    def stop(self, grace: Sequence[float] = STOP_GRACE) -> int:
        """``stop_processes`` on this one, then the log is closed. The exit status."""
        stop_processes([self.proc], grace, whole_group=self.own_group)
        if self.own_group:
            self.signal(signal.SIGKILL)  # anything it left behind in its group
        self.log.close()
        return self.proc.returncode


def send_signal(proc: subprocess.Popen, sig: int, whole_group: bool = False) -> None:
    """``sig`` to ``proc`` (to its whole process group with ``whole_group``); nothing if it
    is gone."""
    try:
        if whole_group:
            os.killpg(proc.pid, sig)
        elif proc.poll() is None:
            proc.send_signal(sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_processes(procs: Iterable[subprocess.Popen], grace: Sequence[float] = STOP_GRACE,
                   whole_group: bool = False) -> None:
    """Stop ``procs`` together: SIGINT to every one still running (to its whole process
    group with ``whole_group``: one started with ``start_new_session`` that runs others), up
    to ``grace[0]`` s for them all to exit, then SIGTERM and ``grace[1]`` s, then SIGKILL
    and ``grace[2]`` s, each only to those still running."""
    procs = list(procs)
    for sig, wait in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), grace, strict=True):
        running = [p for p in procs if p.poll() is None]
        if not running:
            return
        for proc in running:
            send_signal(proc, sig, whole_group)
        deadline = time.monotonic() + wait
        for proc in running:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
