"""bringup/child.py: the child process the node tests and scripts start."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import helpers  # noqa: F401  (puts the repository on sys.path for bringup)

from bringup.child import ChildProcess, ros_node_command, stop_processes

PY = sys.executable


def _wait_for(child: ChildProcess, text: str, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while text not in child.output():
        assert child.running and time.monotonic() < end, child.output()
        time.sleep(0.02)


def test_output_is_kept_and_counted_and_stop_returns_the_status():
    child = ChildProcess([PY, "-c", "print('a\\nb a\\nc', flush=True)"], name="printer")
    child.proc.wait(timeout=10)
    assert child.output() == "a\nb a\nc\n"
    assert child.count("a") == 2 and child.count("z") == 0
    assert not child.running and child.returncode == 0
    assert child.stop() == 0
    assert child.output() == ""  # the log is closed


def test_stop_escalates_past_an_ignored_sigint():
    child = ChildProcess([PY, "-c", "import signal, time; signal.signal(signal.SIGINT, "
                          "signal.SIG_IGN); print('ready', flush=True); time.sleep(30)"])
    _wait_for(child, "ready")
    t0 = time.monotonic()
    assert child.stop(grace=(0.5, 3.0, 3.0)) == -signal.SIGTERM
    assert time.monotonic() - t0 < 5.0


def test_own_group_stop_reaps_what_the_child_left_behind():
    child = ChildProcess(["/bin/sh", "-c", f"{PY} -c 'import time; time.sleep(30)' & "
                          "echo $! ; wait"], own_group=True, env={"PYTHONUNBUFFERED": "1"})
    end = time.monotonic() + 10.0
    while not child.output().strip() and time.monotonic() < end:
        time.sleep(0.02)
    grandchild = int(child.output().split()[0])
    child.stop(grace=(2.0, 2.0, 2.0))
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        try:
            os.kill(grandchild, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        raise AssertionError("the grandchild outlived its group's stop")


def test_ros_node_command():
    assert ros_node_command("petcat_sim", scene="flat", seed=3) == [
        PY, "-m", "petcat_sim", "--ros-args", "-p", "scene:=flat", "-p", "seed:=3"]


def test_stop_processes_stops_them_together_and_escalates_past_an_ignored_sigint():
    polite = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    stubborn = subprocess.Popen(
        [sys.executable, "-c", "import signal, sys, time; signal.signal(signal.SIGINT, "
         "signal.SIG_IGN); print('ready', flush=True); time.sleep(30)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert stubborn.stdout.readline().strip() == "ready"
        t0 = time.monotonic()
        stop_processes([polite, stubborn], grace=(1.0, 1.0, 3.0))
        assert time.monotonic() - t0 < 4.0  # one grace for both, not one each
        assert polite.returncode != 0 and polite.returncode != -9  # KeyboardInterrupt
        assert stubborn.returncode == -signal.SIGTERM  # SIGTERM after the SIGINT grace
    finally:
        for proc in (polite, stubborn):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        stubborn.stdout.close()
