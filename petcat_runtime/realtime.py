"""Real-time scheduling for the timing-critical nodes (sim, skill executor), no rclpy.

On two shared cores the control loop's period jitter and state-to-command latency are set
by the scheduler, not by the Python code: measured with ``scripts/bench_graph.py --duration
60`` on this machine, the graph at normal priority had p99 jitter 6.9 ms and p99 latency
7.1 ms; with SCHED_FIFO 1.7 ms and 3.5 ms. ``apply_realtime_priority`` moves every thread of
the calling process (rclpy's executor, the DDS threads, the sim's physics thread) to
SCHED_FIFO; threads started later inherit it from their creator.

It needs root, CAP_SYS_NICE or an rtprio limit (``ulimit -r``); without one the node keeps
normal scheduling and says how to allow it. Linux' RT throttling
(``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) keeps a runaway FIFO thread
from locking the machine.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from petcat_runtime.params import param

#: The priority range a node parameter may ask for (99 is left to the kernel's own threads).
MAX_PRIORITY = 98

HOW_TO_ALLOW = (
    "to allow it, run the node as root, give its python CAP_SYS_NICE "
    "(sudo setcap cap_sys_nice+ep $(readlink -f $(which python3))) or add '<user> - rtprio "
    f"{MAX_PRIORITY}' to /etc/security/limits.conf; or set realtime_priority: 0")




def realtime_priority_param() -> int:
    """The ``realtime_priority`` node parameter (one definition for the sim and the skill
    executor): a dataclass field for a ``ParameterTable``."""
    return param(
        0, "SCHED_FIFO priority of every thread of this node, 1-98 (0 = normal scheduling). "
        "run_all.py sets it with --realtime-priority in realtime mode; needs root, "
        "CAP_SYS_NICE or an rtprio limit, else the node warns and runs at normal priority",
        low=0, high=MAX_PRIORITY)


@dataclass(frozen=True)
class SchedulingResult:
    """What ``apply_realtime_priority`` did: for the node's log and /diagnostics."""

    requested: int
    applied: bool
    threads: int
    message: str

    @property
    def summary(self) -> str:
        """A short value for /diagnostics."""
        if self.requested == 0:
            return "normal (realtime_priority 0)"
        if self.applied:
            return f"SCHED_FIFO {self.requested} ({self.threads} threads)"
        return f"normal (SCHED_FIFO {self.requested} refused)"


def _thread_ids() -> list[int]:
    try:
        return sorted(int(t) for t in os.listdir("/proc/self/task"))
    except OSError:  # no procfs: only the calling thread
        return [0]


def apply_realtime_priority(priority: int) -> SchedulingResult:
    """Put every thread of this process on SCHED_FIFO ``priority`` (0: leave scheduling
    alone). Never raises for a refusal: the result says what happened and how to fix it."""
    if not isinstance(priority, int) or isinstance(priority, bool) or not (
            0 <= priority <= MAX_PRIORITY):
        raise ValueError(f"realtime priority {priority!r} must be an integer 0-{MAX_PRIORITY} "
                         "(0 = normal scheduling)")
    if priority == 0:
        return SchedulingResult(0, False, 0, "normal scheduling (realtime_priority 0)")
    if not hasattr(os, "sched_setscheduler"):
        return SchedulingResult(priority, False, 0,
                                "SCHED_FIFO is not available on this platform (Linux only); "
                                "running at normal priority")
    param = os.sched_param(priority)
    done = 0
    for tid in _thread_ids():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done += 1
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
        except PermissionError:
            return SchedulingResult(
                priority, False, done,
                f"SCHED_FIFO priority {priority} refused (no permission); running at normal "
                f"priority, with more control-period jitter; {HOW_TO_ALLOW}")
        except OSError as err:
            return SchedulingResult(
                priority, False, done,
                f"SCHED_FIFO priority {priority} refused ({err}); running at normal priority")
    return SchedulingResult(priority, True, done,
                            f"SCHED_FIFO priority {priority} on {done} threads")

