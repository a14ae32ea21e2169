#!/usr/bin/env python3
"""Benchmark the sim (not a test): physics core speed and the realtime node's cost.

1. Physics core holding a stand (50 Hz hold command, 5 physics steps + one RobotState per
   control period, the loop training envs run), on one thread: sim s per wall s,
   median and best of ``--repeats`` (and per CPU second, which other load disturbs less).
   Target >= 100x real time.
2. ``python -m petcat_sim`` in realtime mode publishing state at 250 Hz for ``--node-seconds``,
   with this process subscribed to every state topic and sending hold commands at 50 Hz
   (the load of the real graph): achieved real-time factor from /clock over wall time
   (target >= 0.99) and the sim process's CPU share from /proc/<pid>/stat (target <= 30% of
   one core).

    python scripts/bench_sim.py                       # prints a table, writes runs/bench_sim.json
    python scripts/bench_sim.py --node-seconds 20 --out runs/bench_sim.json

The machine is shared: the load average is recorded next to the numbers.
"""

from __future__ import annotations

import os
import pathlib
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup.child import stop_processes  # noqa: E402
from petcat_msgs_py import robot  # noqa: E402
from petcat_msgs_py.types import MotorCommand  # noqa: E402
from petcat_sim.physics import PhysicsCore  # noqa: E402
from petcat_skills.cli import parse_dataclass_args  # noqa: E402
from petcat_tools import measure  # noqa: E402

HOLD = MotorCommand.create(q=robot.HOME_POSE, kp=robot.TEACHER_KP, kd=0.5)


@dataclass
class Args:
    core_seconds: float = 20.0  # sim seconds of physics per scene and repeat in part 1
    repeats: int = 5  # part 1 repeats per scene (median and best are reported)
    node_seconds: float = 20.0  # wall seconds of the realtime node measurement
    state_rate_hz: float = 250.0  # the node's state rate in part 2
    out: str = "runs/bench_sim.json"  # JSON results
    skip_node: bool = False  # only part 1


def parse_args() -> Args:
    return parse_dataclass_args(Args, description=__doc__)


# --------------------------------------------------------------------------- part 1


def bench_core(scene: str, sim_seconds: float, repeats: int) -> dict[str, object]:
    """Sim seconds per wall second of the stand-holding control loop on one core: each
    repeat resets to home and holds the stand for ``sim_seconds``."""
    core = PhysicsCore(scene=scene)
    periods = int(round(sim_seconds / robot.CONTROL_DT))
    walls, cpus, standing = [], [], True
    for _ in range(repeats):
        core.reset("home")
        for _ in range(50):  # warm-up, and let the stand settle
            core.step_control(HOLD)
        t0, cpu0 = time.perf_counter(), time.process_time()
        for _ in range(periods):
            state = core.step_control(HOLD)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - cpu0)
        standing &= bool(state.base.position[2] > 0.2 and not core.damping_engaged)
    sim = periods * robot.CONTROL_DT
    multiples = sorted(sim / w for w in walls)
    return {"scene": scene, "sim_seconds_per_repeat": sim, "wall_seconds": walls,
            "cpu_seconds": cpus, "realtime_multiple_median": statistics.median(multiples),
            "realtime_multiple_best": multiples[-1],
            "realtime_multiple_per_cpu_second": sim * repeats / sum(cpus),
            "still_standing": standing}


# --------------------------------------------------------------------------- part 2


def bench_node(seconds: float, state_rate_hz: float) -> dict[str, object]:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray

    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos
    from petcat_msgs_py.ros.codec import encode_motor_command
    from petcat_msgs_py.ros.diagnostics import parse_diagnostic_array

    measure.use_private_ros_domain(60, 30)
    sim = subprocess.Popen(
        [sys.executable, "-m", "petcat_sim", "--ros-args", "-p", "clock_mode:=realtime",
         "-p", f"state_rate_hz:={float(state_rate_hz)!r}"],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    from diagnostic_msgs.msg import DiagnosticArray

    rclpy.init()
    node = rclpy.create_node("bench_sim_probe")
    counts = dict.fromkeys((topics.JOINT_STATES, topics.IMU, topics.ODOM, topics.CLOCK), 0)
    last_clock = {"t": None}
    diag: list[dict[str, str]] = []

    def counter(topic):
        def cb(msg):
            counts[topic] += 1
            if topic == topics.CLOCK:
                last_clock["t"] = msg.clock.sec + msg.clock.nanosec * 1e-9
        return cb

    for topic, msg_type in ((topics.JOINT_STATES, JointState), (topics.IMU, Imu),
                            (topics.ODOM, Odometry), (topics.CLOCK, Clock)):
        node.create_subscription(msg_type, topic, counter(topic), qos.for_topic(topic))
    node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: diag.append(parse_diagnostic_array(m)["petcat_sim: sim"].values), 10)
    pub = node.create_publisher(Float64MultiArray, topics.MOTOR_COMMAND, qos.COMMAND)
    command = encode_motor_command(HOLD)
    executor = EventsExecutor()
    executor.add_node(node)
    next_command = time.monotonic()

    def spin_for(duration: float) -> None:
        nonlocal next_command
        end = time.monotonic() + duration
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.005)
            now = time.monotonic()
            if now >= next_command:
                pub.publish(command)
                next_command = max(next_command + robot.CONTROL_DT, now - robot.CONTROL_DT)

    try:
        deadline = time.monotonic() + 30.0
        while last_clock["t"] is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if last_clock["t"] is None:
            raise RuntimeError("the sim published no /clock within 30 s")
        spin_for(2.0)  # settle: discovery, first commands, caches warm
        for k in counts:
            counts[k] = 0
        wall0, sim0, cpu0 = time.monotonic(), last_clock["t"], measure.cpu_seconds(sim.pid)
        n_diag0 = len(diag)
        spin_for(seconds)
        wall = time.monotonic() - wall0
        sim_dt, cpu = last_clock["t"] - sim0, measure.cpu_seconds(sim.pid) - cpu0
        reports = diag[n_diag0:]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        stop_processes([sim])
    last = reports[-1] if reports else {}
    return {
        "state_rate_hz": state_rate_hz,
        "wall_seconds": wall,
        "sim_seconds": sim_dt,
        "real_time_factor": sim_dt / wall,
        "sim_cpu_share_of_one_core": cpu / wall,
        "received_hz": {k: v / wall for k, v in counts.items()},
        "node_reported_rtf": [float(r["real_time_factor"]) for r in reports],
        "overruns": int(last.get("overruns", -1)),
        "commands_accepted": int(last.get("commands_accepted", -1)),
        "watchdog_trips": int(last.get("watchdog_trips", -1)),
    }


# --------------------------------------------------------------------------- report


def main() -> int:
    args = parse_args()
    results = measure.results_header(asdict(args))
    # Part 1 runs on one thread (MuJoCo steps single-threaded). Not pinned to a CPU: on a
    # shared machine a pin forbids the scheduler to move us off a core another job is using.
    results["core"] = [bench_core(s, args.core_seconds, args.repeats)
                       for s in ("living_room", "flat")]
    if not args.skip_node:
        results["node"] = bench_node(args.node_seconds, args.state_rate_hz)
    results["machine"]["load_average_after"] = os.getloadavg()

    rows = []
    for c in results["core"]:
        rows.append((f"physics core, {c['scene']}, holding a stand (1 thread)",
                     f"{c['realtime_multiple_median']:.0f}x (best "
                     f"{c['realtime_multiple_best']:.0f}x, "
                     f"{c['realtime_multiple_per_cpu_second']:.0f}x/CPU s)", ">= 100x",
                     c["realtime_multiple_median"] >= 100 and c["still_standing"]))
    if "node" in results:
        n = results["node"]
        rows.append((f"sim node realtime, state {n['state_rate_hz']:g} Hz: real-time factor",
                     f"{n['real_time_factor']:.4f}", ">= 0.99", n["real_time_factor"] >= 0.99))
        rows.append(("sim node realtime: CPU share of one core",
                     f"{100 * n['sim_cpu_share_of_one_core']:.1f}%", "<= 30%",
                     n["sim_cpu_share_of_one_core"] <= 0.30))
        rx = n["received_hz"]
        rows.append(("  received by one subscriber (Hz)",
                     ", ".join(f"{k} {v:.1f}" for k, v in rx.items()), "", None))
    measure.print_table(rows, value_width=34)
    print(measure.load_line(results["machine"]))
    measure.write_json(REPO / args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
