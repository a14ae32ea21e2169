"""Test helpers shared by several test files (imported as ``helpers``: pytest puts tests/
on sys.path)."""

from __future__ import annotations

import pathlib
import signal
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]


class SimProcess:
    """``python -m petcat_sim --ros-args -p ...`` with its output kept for failure reports."""

    def __init__(self, **params: object) -> None:
        args = [sys.executable, "-m", "petcat_sim", "--ros-args"]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        self.log = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen(args, cwd=REPO, stdout=self.log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        self.log.seek(0)
        return self.log.read()

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        for sig, wait in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
        self.log.close()
        return self.proc.returncode
