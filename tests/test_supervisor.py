"""bringup.supervisor: respawn with bounded retries, escalation, no process left behind."""

from __future__ import annotations

import os
import signal
import sys
import time

from bringup.supervisor import NodeSpec, Supervisor

SLEEPER = [sys.executable, "-c", "import time\nwhile True: time.sleep(0.05)"]
# Ignores SIGINT and SIGTERM: only SIGKILL stops it.
STUBBORN = [sys.executable, "-c",
            "import signal, time\n"
            "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
            "print('ready', flush=True)\n"
            "while True: time.sleep(0.05)"]
# Spawns a grandchild and sleeps: stopping the node must stop the grandchild too.
PARENT = [sys.executable, "-c",
          "import subprocess, sys, time\n"
          "p = subprocess.Popen([sys.executable, '-c',\n"
          "                      'import time\\nwhile True: time.sleep(1)'])\n"
          "print(p.pid, flush=True)\n"
          "while True: time.sleep(0.05)"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie still answers kill(0); read its state.
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _wait(predicate, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def test_killed_node_is_restarted_then_limit_holds() -> None:
    logs: list[str] = []
    sup = Supervisor([NodeSpec("worker", SLEEPER)], max_restarts=2, logger=logs.append)
    sup.start()
    try:
        for expected in (1, 2):
            pid = sup.pid("worker")
            os.kill(pid, signal.SIGKILL)
            assert _wait(lambda pid=pid: (sup.poll(), sup.pid("worker") != pid)[1])
            assert sup.alive("worker")
            assert len(sup.restart_events) == expected
        os.kill(sup.pid("worker"), signal.SIGKILL)
        assert _wait(lambda: (sup.poll(), not sup.alive("worker"))[1])
        sup.poll()
        assert not sup.alive("worker")
        assert any("restart limit" in line for line in logs)
    finally:
        sup.stop()


def test_stop_escalates_to_sigkill_and_leaves_nothing(tmp_path) -> None:
    sup = Supervisor([NodeSpec("stubborn", STUBBORN), NodeSpec("parent", PARENT)],
                     log_dir=str(tmp_path), sigint_grace=0.3, sigterm_grace=0.3)
    sup.start()
    assert _wait(lambda: (tmp_path / "parent.log").read_text().strip() != "")
    assert _wait(lambda: "ready" in (tmp_path / "stubborn.log").read_text())
    grandchild = int((tmp_path / "parent.log").read_text().split()[0])
    pids = [sup.pid("stubborn"), sup.pid("parent"), grandchild]
    t0 = time.monotonic()
    codes = sup.stop()
    assert time.monotonic() - t0 < 3.0
    assert codes["stubborn"] == -signal.SIGKILL
    assert _wait(lambda: not any(_alive(p) for p in pids), timeout=2.0)


def test_no_restart_while_stopping() -> None:
    sup = Supervisor([NodeSpec("worker", SLEEPER)])
    sup.start()
    sup.stop()
    assert sup.poll() == []
    assert not sup.alive("worker")


def test_a_staged_start_starts_each_node_once() -> None:
    # run_all's lockstep start: everything but the executor first, the rest later.
    sup = Supervisor([NodeSpec("first", SLEEPER), NodeSpec("later", SLEEPER)])
    try:
        sup.start(skip={"later"})
        assert sup.alive("first") and sup.pid("later") is None
        first = sup.pid("first")
        sup.start()
        assert sup.alive("later") and sup.pid("first") == first
    finally:
        codes = sup.stop()
    assert set(codes) == {"first", "later"} and not _alive(first)
