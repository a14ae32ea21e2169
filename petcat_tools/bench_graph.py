#!/usr/bin/env python3
"""Benchmark the whole graph (sim, skills, brain via bringup/run_all.py), not a test.

    python scripts/bench_graph.py --duration 600             # the README's 10-minute run
    python scripts/bench_graph.py --duration 60 --out runs/bench_graph_60s.json

Starts run_all.py (realtime by default) and listens from this process, over a window of
``--duration`` wall seconds after a warm-up, to:

* **real-time factor**: simulated time advanced on /clock / wall time (target >= 0.98);
* **control-period jitter** of the skill executor: intervals between consecutive
  /petcat/motor_command, deviation from 20 ms, p50 / p99 (target p99 <= 2 ms), by the
  executor's DDS source timestamp (its own period: the target) and by this process's
  receive time (adds delivery and this listener's own scheduling);
* **state-to-command latency**: each command matched to the 20 ms-grid state it answers
  (``scripts/bench_skills_latency.py``'s matching), published -> published and
  published -> received (target p99 <= 5 ms);
* **CPU per node** (share of one core over the window, /proc/<pid>/stat) and **peak RSS
  per node** (VmHWM, /proc/<pid>/status) of the processes run_all supervises.

The sim and the executor run at run_all's SCHED_FIFO priority (``--realtime-priority``, 0 for
the normal-priority comparison) and so does this listener, so that "received" stands for a
realtime subscriber such as the sim. Prints a table and writes JSON. The machine is shared:
the load average is recorded too.
Runs on a private ROS_DOMAIN_ID unless you set one.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import stop_processes  # noqa: E402
from bringup.run_all import DEFAULT_REALTIME_PRIORITY  # noqa: E402
from petcat_runtime.realtime import apply_realtime_priority  # noqa: E402
from petcat_tools import bench_skills_latency as latency_bench  # noqa: E402
from petcat_tools import measure  # noqa: E402

CONTROL_PERIOD_NS = 20_000_000
#: how each supervised process is recognised from its command line
NODE_MARKERS = {"sim": "petcat_sim", "skills": "petcat_skills", "brain": "petcat_brain"}





def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--duration", type=float, default=600.0, help="wall seconds measured")
    p.add_argument("--warmup", type=float, default=5.0,
                   help="wall seconds after the first mode before measuring")
    p.add_argument("--clock", choices=("realtime", "lockstep"), default="realtime")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--realtime-priority", type=int, default=DEFAULT_REALTIME_PRIORITY,
                   help="passed to run_all.py (SCHED_FIFO of sim and executor; 0 = normal "
                   "scheduling, the before case). This listener takes it too, so that its "
                   "receive times are those of a realtime subscriber such as the sim")
    p.add_argument("--out", type=pathlib.Path, default=REPO / "runs" / "bench_graph.json")
    return p.parse_args(argv)


def _children(pid: int) -> list[int]:
    out = []
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            out.append(int(entry.name))
    return out


def node_pids(run_all_pid: int) -> dict[str, int]:
    """The supervised node processes of run_all, by name."""
    found = {}
    for pid in _children(run_all_pid):
        try:
            cmdline = pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        for name, marker in NODE_MARKERS.items():
            if marker.encode() in cmdline:
                found[name] = pid
    return found


def deviation_stats(times_ns: list[int]) -> dict[str, float]:
    """|interval - 20 ms| of consecutive times, in ms."""
    if len(times_ns) < 2:
        return {"n": 0}
    dt = np.diff(np.asarray(times_ns, dtype=np.int64))
    stats = measure.percentiles(np.abs(dt - CONTROL_PERIOD_NS) * 1e-6)
    stats["mean_interval_ms"] = float(dt.mean() * 1e-6)
    deviation = np.abs(dt - CONTROL_PERIOD_NS)
    stats["over_2ms"] = int(np.sum(deviation > 2_000_000))
    stats["over_10ms"] = int(np.sum(deviation > 10_000_000))
    return stats


def run(args: argparse.Namespace) -> dict[str, object]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray, String

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import codec, qos
    from petcat_skills.runner import peek_stamp_ns

    domain = measure.use_private_ros_domain(20, 70)
    cmd = [sys.executable, str(REPO / "bringup" / "run_all.py"), "--clock", args.clock,
           "--seed", str(args.seed), "--realtime-priority", str(args.realtime_priority),
           "--quiet"]
    print(f"[bench] ROS_DOMAIN_ID={domain} $ {' '.join(cmd)}", flush=True)
    proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("petcat_bench_graph", context=context)
    rec = {"on": False}
    clock: list[tuple[int, float]] = []  # (wall ns, sim s)
    tick_states: list[tuple[int, int]] = []
    commands: list[tuple[int, int]] = []  # (source ts, received ts)
    seen = {"mode": False, "command": False}

    def on_clock(msg: Clock) -> None:
        if rec["on"]:
            clock.append((time.monotonic_ns(), codec.stamp_from_msg(msg.clock)))

    def on_state(data: bytes, info: dict) -> None:
        stamp = peek_stamp_ns(data)
        if rec["on"] and stamp is not None and latency_bench.on_tick_grid(stamp):
            tick_states.append((stamp, info["source_timestamp"]))

    def on_command(_data: bytes, info: dict) -> None:
        seen["command"] = True
        if rec["on"]:
            commands.append((info["source_timestamp"], info["received_timestamp"]))

    node.create_subscription(Clock, topics.CLOCK, on_clock, qos.CLOCK)
    node.create_subscription(JointState, topics.JOINT_STATES, on_state, qos.SENSOR, raw=True)
    node.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, on_command, qos.COMMAND,
                             raw=True)
    node.create_subscription(String, topics.MODE, lambda _m: seen.update(mode=True),
                             qos.LATCHED)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    listener = apply_realtime_priority(args.realtime_priority if args.clock == "realtime" else 0)
    if listener.requested and not listener.applied:
        print(f"[bench] listener: {listener.message}", flush=True)

    def spin_until(deadline: float, stop=lambda: False) -> None:
        while time.monotonic() < deadline and proc.poll() is None and not stop():
            executor.spin_once(timeout_sec=0.01)

    pids: dict[str, int] = {}
    try:
        # Up = the brain's mode and the executor's commands both heard here: discovery of
        # this listener by each node takes its own few seconds on a loaded machine (a 4 s
        # window once began before any command had reached it).
        spin_until(time.monotonic() + 90, lambda: seen["mode"] and seen["command"])
        if not (seen["mode"] and seen["command"]):
            missing = " and ".join(k for k, v in (("/petcat/mode", seen["mode"]),
                                                  (topics.MOTOR_COMMAND, seen["command"]))
                                   if not v)
            raise RuntimeError(f"no {missing} within 90 s: the graph did not come up")
        spin_until(time.monotonic() + args.warmup)
        pids = node_pids(proc.pid)
        cpu0 = {n: measure.cpu_seconds(p) for n, p in pids.items()}
        rec["on"] = True
        wall0 = time.monotonic()
        spin_until(wall0 + args.duration)
        rec["on"] = False
        wall = time.monotonic() - wall0
        cpu = {n: (measure.cpu_seconds(p) - cpu0[n]) / wall for n, p in pids.items()}
        rss = {n: measure.peak_rss_mib(p) for n, p in pids.items()}
        restarted = sorted(set(NODE_MARKERS) - set(node_pids(proc.pid)) | {
            n for n, p in node_pids(proc.pid).items() if pids.get(n) != p})
    finally:
        stop_processes([proc], grace=(30.0, 3.0, 3.0), whole_group=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)

    rtf = None
    if len(clock) >= 2:
        rtf = (clock[-1][1] - clock[0][1]) / ((clock[-1][0] - clock[0][0]) * 1e-9)
    pub_pub, pub_rx, unmatched = latency_bench.match_commands(tick_states, commands)
    return {
        "wall_seconds": wall,
        "real_time_factor": rtf,
        "commands": len(commands),
        "command_rate_hz": len(commands) / wall,
        "jitter_received_ms": deviation_stats(sorted(r for _, r in commands)),
        "jitter_published_ms": deviation_stats(sorted(s for s, _ in commands)),
        "state_published_to_command_published_ms": measure.percentiles(pub_pub),
        "state_published_to_command_received_ms": measure.percentiles(pub_rx),
        "unmatched_commands": unmatched,
        "cpu_share_of_one_core": cpu,
        "peak_rss_mib": rss,
        "pids": pids,
        "nodes_restarted_or_missing": restarted,
        "run_all_exit": proc.returncode,
        "realtime_priority": args.realtime_priority if args.clock == "realtime" else 0,
        "listener_scheduling": listener.summary,
    }


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    machine = measure.machine_record()
    r = run(args)
    machine["load_average_after"] = os.getloadavg()
    results = {
        "machine": machine,
        "command": " ".join(["python scripts/bench_graph.py", *sys.argv[1:]]),
        "args": {k: str(v) for k, v in vars(args).items()},
        "result": r,
    }

    pct = measure.p50_p99_max
    rtf = r["real_time_factor"]
    rows = [
        ("real-time factor", "-" if rtf is None else f"{rtf:.3f}", ">= 0.98"),
        ("command rate (Hz)", f"{r['command_rate_hz']:.1f}", "50"),
        ("jitter |dt-20ms| published, p50/p99/max ms", pct(r["jitter_published_ms"]),
         "p99 <= 2"),
        ("jitter |dt-20ms| received, p50/p99/max ms", pct(r["jitter_received_ms"]), ""),
        ("periods off by > 2 ms / > 10 ms (published)",
         f"{r['jitter_published_ms'].get('over_2ms', 0)} / "
         f"{r['jitter_published_ms'].get('over_10ms', 0)} of {r['commands']}", ""),
        ("state pub -> cmd pub, p50/p99/max ms",
         pct(r["state_published_to_command_published_ms"]), "p99 <= 5"),
        ("state pub -> cmd received, p50/p99/max ms",
         pct(r["state_published_to_command_received_ms"]), ""),
    ]
    for n in r["pids"]:
        rows.append((f"{n}: CPU (share of a core) / peak RSS MiB",
                     f"{r['cpu_share_of_one_core'][n]:.2f} / {r['peak_rss_mib'][n]:.0f}", ""))
    width = max(len(a) for a, _, _ in rows)
    print(f"\nbench_graph: {r['wall_seconds']:.0f} s wall, clock {args.clock}, "
          f"{measure.load_line(machine)}")
    print(f"  sim + executor SCHED_FIFO priority {r['realtime_priority'] or 'off'}; "
          f"listener {r['listener_scheduling']}")
    for name, value, target in rows:
        print(f"  {name:<{width}}  {value:<24} {target}")
    if r["nodes_restarted_or_missing"]:
        print(f"  warning: restarted or missing during the run: {r['nodes_restarted_or_missing']}")
    measure.write_json(args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
