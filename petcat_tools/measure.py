"""What the measurement scripts (scripts/bench_*.py, scripts/measure_rollout.py) share: a
private ROS domain for the graph they start (``bringup.child.stop_processes`` stops it), a
process's CPU time and peak memory from /proc, percentile summaries, the machine record
written next to the numbers, the result table and the JSON file. No rclpy import.
"""

from __future__ import annotations

import fcntl
import json
import os
import pathlib
import platform
import sys
import tempfile
from collections.abc import Sequence

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- the graph


#: Domains leased by this process: id -> the open, flock()ed lease file (held until exit).
_LEASES: dict[int, int] = {}
#: run_all.py's domain: a user's running cat must never meet a test or a measurement.
_NEVER_LEASED = (42,)


def lease_ros_domain(base: int, span: int, lock_dir: pathlib.Path | None = None) -> int:
    """A ROS domain id in ``base .. base + span - 1`` that no other process on this machine
    holds: each petcat test session, benchmark and evaluation flock()s a file per domain
    and keeps it until it exits (the OS drops the lock of a crashed process). The search
    starts at ``pid % span`` so concurrent starts rarely contend."""
    lock_dir = lock_dir or pathlib.Path(tempfile.gettempdir()) / "petcat-ros-domains"
    lock_dir.mkdir(mode=0o777, exist_ok=True)
    start = os.getpid() % span
    for k in range(span):
        domain = base + (start + k) % span
        if domain in _LEASES:
            return domain
        if domain in _NEVER_LEASED:
            continue
        fd = os.open(lock_dir / f"{domain}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _LEASES[domain] = fd
        return domain
    raise RuntimeError(f"every ROS domain {base}..{base + span - 1} is held by another petcat "
                       "process on this machine; wait for one to finish or set ROS_DOMAIN_ID")


def use_private_ros_domain(base: int, span: int) -> str:
    """Set ROS_DOMAIN_ID to a domain leased for this process (``lease_ros_domain``) unless
    one is set, and localhost-only discovery, in this process's environment (the processes
    it starts inherit both), so a test session or a measurement never meets another graph
    on this machine. Returns the domain id."""
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(lease_ros_domain(base, span))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return os.environ["ROS_DOMAIN_ID"]


# --------------------------------------------------------------------------- /proc


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads) from /proc/<pid>/stat."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def peak_rss_mib(pid: int) -> float | None:
    """Peak resident set size (VmHWM) of a process in MiB; None when it is gone."""
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


# --------------------------------------------------------------------------- statistics


def percentiles(samples: Sequence[float] | np.ndarray) -> dict[str, float]:
    """n, p50, p99, max and mean of ``samples`` (only n, 0, when there are none)."""
    a = np.asarray(samples, dtype=float)
    if len(a) == 0:
        return {"n": 0}
    return {"n": int(len(a)), "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max()), "mean": float(a.mean())}


def p50_p99_max(stats: dict[str, float]) -> str:
    """``percentiles`` output as "p50 / p99 / max" (2 decimals), or "no samples"."""
    if not stats.get("n"):
        return "no samples"
    return f"{stats['p50']:.2f} / {stats['p99']:.2f} / {stats['max']:.2f}"


# --------------------------------------------------------------------------- report


def machine_record() -> dict[str, object]:
    """The machine and its load now; add ``load_average_after`` when the measurement ends
    (the machine is shared: the numbers are read next to the load)."""
    return {"cpus": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "load_average_before": os.getloadavg()}


def results_header(args: dict[str, object]) -> dict[str, object]:
    """The start of a results file: the machine record, the command as run (script path
    relative to the repository) and the parsed ``args``."""
    return {"machine": machine_record(),
            "command": " ".join([os.path.relpath(sys.argv[0], REPO), *sys.argv[1:]]),
            "args": args}


def load_line(machine: dict[str, object]) -> str:
    return (f"load average before {machine['load_average_before'][0]:.2f}, after "
            f"{machine['load_average_after'][0]:.2f} on {machine['cpus']} CPUs")


def print_table(rows: Sequence[tuple[str, str, str, bool | None]], value_width: int) -> None:
    """Rows of (measure, result, target, ok) under a header; ok None leaves the mark blank."""
    width = max(len(r[0]) for r in rows)
    print(f"\n{'measure':<{width}}  {'result':<{value_width}} {'target':<9} ok")
    for name, value, target, ok in rows:
        mark = "" if ok is None else ("yes" if ok else "NO")
        print(f"{name:<{width}}  {value:<{value_width}} {target:<9} {mark}")


def write_json(path: pathlib.Path, results: dict) -> None:
    """Write ``results`` to ``path`` (parents made) and say where."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=2) + "\n")
    shown = path.resolve()
    print(f"wrote {shown.relative_to(REPO) if shown.is_relative_to(REPO) else path}")
