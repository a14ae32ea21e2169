#!/usr/bin/env python3
"""Benchmark the skill executor node (not a test): state-to-command latency against the real
sim in realtime mode, the tick rate, and the executor's CPU share.

Starts ``python -m petcat_sim`` (realtime, 250 Hz state) and ``python -m petcat_skills``
(use_sim_time, as run_all starts them) as subprocesses; this process listens to
/joint_states and /petcat/motor_command with DDS message info (SingleThreadedExecutor: the
EventsExecutor cannot hand out message info). Which state a command answers is known
without any help from the executor: it ticks on the states stamped at whole multiples of
20 ms (``petcat_skills.runner.TickGrid``), so each command is matched to the newest such
state published before it. Reported, p50 / p99 / max in ms:

* **state published -> command published**: sim's DDS source timestamp of /joint_states to
  the executor's source timestamp of its command (transport of the three state messages +
  assembly + decode + skill tick + encode);
* **state published -> command received**: to this process receiving the command (on the
  same host, about when the sim gets it);
* **inside the executor**: from its own /diagnostics (completing state message -> publish).

    python scripts/bench_skills_latency.py                 # 20 s, prints a table, writes JSON
    python scripts/bench_skills_latency.py --seconds 60 --out runs/bench_skills_latency.json

A state the executor missed (best-effort QoS) makes it tick on the next one, 4 ms later,
which this matching counts as 4 ms of extra latency: max and p99 are upper bounds. The
machine is shared: the load average is recorded next to the numbers.
"""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import stop_processes  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_tools import measure  # noqa: E402

TICK_NS = 20_000_000


@dataclass
class Args:
    seconds: float = 20.0  # wall seconds measured (after the warm-up)
    warmup: float = 3.0  # wall seconds between the first command and the measurement
    scene: str = field(default="living_room", metadata={"choices": ("living_room", "flat")})
    """sim scene"""
    sim_time: bool = True  # executor follows /clock (use_sim_time, as run_all starts it)
    out: str = "runs/bench_skills_latency.json"  # JSON results


def parse_args() -> Args:
    return parse_dataclass_args(Args, description=__doc__)


def on_tick_grid(stamp_ns: int, tolerance_ns: int = 1_000) -> bool:
    """A state the executor ticks on: stamped at a whole multiple of 20 ms, to within
    ``tolerance_ns`` (a driver's float clock can put it a nanosecond off)."""
    offset = stamp_ns % TICK_NS
    return min(offset, TICK_NS - offset) <= tolerance_ns


def match_commands(states: list[tuple[int, int]], commands: list[tuple[int, int]]
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """states: (stamp ns, source ts) of tick states; commands: (source ts, received ts).
    Returns latencies (ms) published->published and published->received, and the number of
    commands with no tick state before them."""
    src = np.array([s for _, s in states], dtype=np.int64)
    order = np.argsort(src)
    src = src[order]
    pub_pub, pub_rx, unmatched = [], [], 0
    for cmd_src, cmd_rx in commands:
        i = int(np.searchsorted(src, cmd_src)) - 1
        if i < 0:
            unmatched += 1
            continue
        pub_pub.append((cmd_src - src[i]) * 1e-6)
        pub_rx.append((cmd_rx - src[i]) * 1e-6)
    return np.array(pub_pub), np.array(pub_rx), unmatched


def run(args: Args) -> dict[str, object]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos
    from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array
    from petcat_skills.node import NODE_NAME
    from petcat_skills.runner import peek_stamp_ns

    domain = measure.use_private_ros_domain(30, 30)
    sim = subprocess.Popen(
        [sys.executable, "-m", "petcat_sim", "--ros-args", "-p", "clock_mode:=realtime",
         "-p", f"scene:={args.scene}"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    executor_cmd = [sys.executable, "-m", "petcat_skills", "--ros-args"]  # clock_mode auto
    if args.sim_time:
        executor_cmd += ["-p", "use_sim_time:=true"]
    skills = subprocess.Popen(executor_cmd, cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.STDOUT)

    rclpy.init()
    node = rclpy.create_node("bench_skills_probe")
    recording = {"on": False}
    tick_states: list[tuple[int, int]] = []
    other_states = {"n": 0}
    commands: list[tuple[int, int]] = []
    reports: list[dict[str, str]] = []
    sim_reports: list[dict[str, str]] = []

    def on_state(data: bytes, info: dict) -> None:
        if not recording["on"]:
            return
        stamp = peek_stamp_ns(data)
        if stamp is not None and on_tick_grid(stamp):
            tick_states.append((stamp, info["source_timestamp"]))
        else:
            other_states["n"] += 1

    seen_command = {"any": False}

    def on_command(_data: bytes, info: dict) -> None:
        seen_command["any"] = True
        if recording["on"]:
            commands.append((info["source_timestamp"], info["received_timestamp"]))

    def on_diagnostics(msg: DiagnosticArray) -> None:
        parsed = parse_diagnostic_array(msg)
        if NODE_NAME in parsed:
            reports.append(parsed[NODE_NAME].values)
        if "petcat_sim: sim" in parsed:
            sim_reports.append(parsed["petcat_sim: sim"].values)

    node.create_subscription(JointState, topics.JOINT_STATES, on_state, qos.SENSOR, raw=True)
    node.create_subscription(Float64MultiArray, topics.MOTOR_COMMAND, on_command,
                             qos.COMMAND, raw=True)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 50)
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    try:
        deadline = time.monotonic() + 60.0
        while not seen_command["any"] and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if not seen_command["any"]:
            raise RuntimeError("the executor sent no /petcat/motor_command within 60 s")
        spin_for(args.warmup)
        writers = {t: node.count_publishers(t) for t in (topics.JOINT_STATES,
                                                         topics.MOTOR_COMMAND)}
        if any(n != 1 for n in writers.values()):
            raise RuntimeError(f"publishers per topic {writers}: another graph shares "
                               f"ROS_DOMAIN_ID {domain}; set another one")
        recording["on"] = True
        n_reports, n_sim = len(reports), len(sim_reports)
        wall0, cpu0 = time.monotonic(), measure.cpu_seconds(skills.pid)
        sim_cpu0 = measure.cpu_seconds(sim.pid)
        spin_for(args.seconds)
        recording["on"] = False
        wall = time.monotonic() - wall0
        cpu = measure.cpu_seconds(skills.pid) - cpu0
        sim_cpu = measure.cpu_seconds(sim.pid) - sim_cpu0
        spin_for(1.2)  # one more diagnostics report covering the window's end
        window_reports = reports[n_reports:]
        window_sim = sim_reports[n_sim:]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_processes([skills, sim])

    pub_pub, pub_rx, unmatched = match_commands(tick_states, commands)
    inside = {k: [float(r[k]) for r in window_reports if k in r]
              for k in ("tick_latency_ms_p50", "tick_latency_ms_p99", "tick_latency_ms_max")}
    last = window_reports[-1] if window_reports else {}
    return {
        "wall_seconds": wall,
        "commands": len(commands),
        "command_rate_hz": len(commands) / wall,
        "tick_states_seen": len(tick_states),
        "other_states_seen": other_states["n"],
        "unmatched_commands": unmatched,
        "state_published_to_command_published_ms": measure.percentiles(pub_pub),
        "state_published_to_command_received_ms": measure.percentiles(pub_rx),
        "inside_executor_ms_per_report": inside,
        "executor_cpu_share_of_one_core": cpu / wall,
        "sim_cpu_share_of_one_core": sim_cpu / wall,
        "sim_real_time_factor": [float(r["real_time_factor"]) for r in window_sim],
        "executor_stale_episodes": int(last.get("stale_episodes", 0)),
        "executor_active_skill": last.get("active_skill", ""),
    }


def main() -> int:
    args = parse_args()
    results = measure.results_header(asdict(args))
    r = run(args)
    results["result"] = r
    results["machine"]["load_average_after"] = os.getloadavg()

    def row(name: str, stats: dict[str, float], target: str = "", ok: bool | None = None):
        return (name, measure.p50_p99_max(stats), target, ok if stats.get("n") else False)

    pp = r["state_published_to_command_published_ms"]
    pr = r["state_published_to_command_received_ms"]
    inside = r["inside_executor_ms_per_report"]
    rows = [
        row("state published -> command published (p50/p99/max ms)", pp, "p99 < 20",
            bool(pp.get("n")) and pp["p99"] < 20.0),
        row("state published -> command received (p50/p99/max ms)", pr),
        ("inside the executor, per 1 s report (median p50 / median p99)",
         f"{np.median(inside['tick_latency_ms_p50']):.2f} / "
         f"{np.median(inside['tick_latency_ms_p99']):.2f}" if inside["tick_latency_ms_p50"]
         else "no reports", "", None),
        ("commands per second (wall)", f"{r['command_rate_hz']:.2f}", "50 +- 1",
         abs(r["command_rate_hz"] - 50.0) <= 1.0),
        ("commands without a tick state before them", str(r["unmatched_commands"]), "0",
         r["unmatched_commands"] == 0),
        ("executor CPU share of one core", f"{100 * r['executor_cpu_share_of_one_core']:.1f}%",
         "", None),
        ("sim CPU share of one core", f"{100 * r['sim_cpu_share_of_one_core']:.1f}%", "", None),
        ("sim real-time factor (per report)",
         ", ".join(f"{x:.3f}" for x in r["sim_real_time_factor"][:6]), "", None),
        ("executor stale episodes during the run", str(r["executor_stale_episodes"]), "0",
         r["executor_stale_episodes"] == 0),
    ]
    measure.print_table(rows, value_width=26)
    print(f"{r['commands']} commands over {r['wall_seconds']:.1f} s; "
          f"{measure.load_line(results['machine'])}")
    measure.write_json(REPO / args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
