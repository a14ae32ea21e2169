"""A child process whose output is kept for failure reports and log counts, stopped the way
a ROS node expects (SIGINT first, then SIGTERM, then SIGKILL). No rclpy import.

Used by the node-level tests (``tests/helpers.SimProcess``, the driver conformance harness)
and by scripts that start nodes themselves (``scripts/eval_goal_following.py``).
"""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence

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
        try:
            if self.own_group:
                os.killpg(self.proc.pid, sig)
            elif self.proc.poll() is None:
                self.proc.send_signal(sig)
        except ProcessLookupError:
            pass

    def stop(self, grace: Sequence[float] = STOP_GRACE) -> int:
        """SIGINT, then SIGTERM, then SIGKILL, each given its ``grace`` seconds; then the log
        is closed. The exit status."""
        for sig, wait in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), grace,
                             strict=True):
            if self.proc.poll() is not None:
                break
            self.signal(sig)
            try:
                self.proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        if self.own_group:
            self.signal(signal.SIGKILL)  # anything it left behind in its group
        self.log.close()
        return self.proc.returncode
