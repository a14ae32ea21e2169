"""Real-time scheduling of the timing-critical nodes: the realtime_priority parameter puts
every thread of the node on SCHED_FIFO (or says why it could not), run_all passes it to the
sim and the executor in realtime mode only, and bad values fail fast.

Priorities are only ever applied in child processes: the pytest process stays normal.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

from bringup import run_all
from petcat_runtime import realtime
from petcat_runtime.realtime import MAX_PRIORITY, apply_realtime_priority

PROBE = textwrap.dedent("""
    import os, threading, time
    from petcat_runtime.realtime import apply_realtime_priority
    early = threading.Thread(target=time.sleep, args=(2,), daemon=True)
    early.start()
    result = apply_realtime_priority(7)
    late = threading.Thread(target=time.sleep, args=(2,), daemon=True)
    late.start()
    if not result.applied:
        print("REFUSED", result.message)
        raise SystemExit(0)
    policies = {t: (os.sched_getscheduler(int(t)), os.sched_getparam(int(t)).sched_priority)
                for t in os.listdir("/proc/self/task")}
    print("POLICIES", sorted(set(policies.values())), len(policies), result.threads)
""")


def _fifo_allowed() -> tuple[bool, str]:
    """Whether this machine lets a child process take SCHED_FIFO (root or CAP_SYS_NICE)."""
    if not hasattr(os, "sched_setscheduler"):
        return False, "no sched_setscheduler on this platform"
    probe = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler("
                            "0, os.SCHED_FIFO, os.sched_param(1))"], capture_output=True)
    return probe.returncode == 0, probe.stderr.decode()[-200:]


def test_priority_zero_leaves_scheduling_alone() -> None:
    result = apply_realtime_priority(0)
    assert not result.applied and result.threads == 0
    assert result.summary == "normal (realtime_priority 0)"
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


@pytest.mark.parametrize("bad", [-1, MAX_PRIORITY + 1, 99, True, 2.5, "80"])
def test_bad_priority_is_refused_naming_the_range(bad) -> None:
    with pytest.raises(ValueError, match=f"0-{MAX_PRIORITY}"):
        apply_realtime_priority(bad)


def test_a_refusal_is_reported_with_the_fix_not_raised(monkeypatch) -> None:
    def refuse(*_args) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(realtime.os, "sched_setscheduler", refuse)
    result = apply_realtime_priority(80)
    assert not result.applied
    assert "CAP_SYS_NICE" in result.message and "realtime_priority: 0" in result.message
    assert result.summary == "normal (SCHED_FIFO 80 refused)"


def test_every_thread_of_the_process_and_its_later_threads_get_fifo() -> None:
    allowed, why = _fifo_allowed()
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         timeout=30, cwd=run_all.REPO, env={**os.environ,
                                                            "PYTHONPATH": str(run_all.REPO)})
    assert out.returncode == 0, out.stderr
    if not allowed:
        assert "REFUSED" in out.stdout and "CAP_SYS_NICE" in out.stdout, out.stdout
        pytest.skip(f"SCHED_FIFO not permitted here (not root, no CAP_SYS_NICE): {why}; the "
                    "refusal path was checked instead")
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("POLICIES"))
    policies, total, at_apply = line.removeprefix("POLICIES ").rsplit(" ", 2)
    # one policy for every thread: main, library threads, ours before and after the call
    assert policies == f"[({os.SCHED_FIFO}, 7)]", line
    assert int(total) == int(at_apply) + 1 and int(at_apply) >= 2, line


def _args(*argv: str):
    return run_all.parse_args(list(argv))


def _priority_of(spec) -> str | None:
    values = [a.split(":=", 1)[1] for a in spec.argv if a.startswith("realtime_priority:=")]
    return values[-1] if values else None


def test_run_all_gives_the_priority_to_sim_and_executor_in_realtime_only() -> None:
    specs = {s.name: s for s in run_all.node_specs(_args("--realtime-priority", "60"))}
    assert _priority_of(specs["sim"]) == "60" and _priority_of(specs["skills"]) == "60"
    assert _priority_of(specs["brain"]) is None  # decides at 1-2 Hz: never realtime
    default = {s.name: s for s in run_all.node_specs(_args())}
    assert _priority_of(default["skills"]) == str(run_all.DEFAULT_REALTIME_PRIORITY)
    lockstep = {s.name: s for s in run_all.node_specs(_args("--clock", "lockstep"))}
    assert _priority_of(lockstep["sim"]) == "0" and _priority_of(lockstep["skills"]) == "0"


@pytest.mark.parametrize("bad", ["99", "-1"])
def test_run_all_refuses_a_bad_priority(bad, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        _args("--realtime-priority", bad)
    assert exit_info.value.code == 2
    assert "--realtime-priority" in capsys.readouterr().err


def test_the_executor_node_puts_all_its_threads_on_fifo() -> None:
    """The node parameter end to end: `python -m petcat_skills -p realtime_priority:=5`."""
    pytest.importorskip("rclpy")
    from bringup.child import ChildProcess, ros_node_command

    allowed, why = _fifo_allowed()
    child = ChildProcess(ros_node_command("petcat_skills", realtime_priority=5,
                                          clock_mode="realtime"), name="skills")
    try:
        expected = "SCHED_FIFO priority 5 on" if allowed else "SCHED_FIFO priority 5 refused"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and child.running and not child.count(expected):
            time.sleep(0.1)
        assert child.count(expected), child.output()[-2000:]
        if not allowed:
            pytest.skip(f"SCHED_FIFO not permitted here: {why}; the node's warning was checked")
        tids = [int(t) for t in os.listdir(f"/proc/{child.proc.pid}/task")]
        policies = {(os.sched_getscheduler(t), os.sched_getparam(t).sched_priority)
                    for t in tids}
        assert policies == {(os.SCHED_FIFO, 5)}, policies
    finally:
        child.stop()
