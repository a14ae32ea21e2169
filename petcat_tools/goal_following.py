#!/usr/bin/env python3
"""Goal-following of the walk skill on the ROS graph (sim + skills nodes, realtime): not a test.

    python scripts/eval_goal_following.py                       # 4 modes x 4 directions
    python scripts/eval_goal_following.py --modes STALKING --directions 0 --out g.json

Starts the sim (flat floor, realtime) and the skill executor (with the installed
models/walk.pt) as processes, then from this process, for every (mode, direction): publishes
the mode, a goal ``--distance`` metres away in that direction from where the robot stands,
and ``walk``; and measures, from /odom and /imu, whether the goal is reached within
``--tolerance`` (the walk issue: 0.15 m), how long it took, the mean speed over the trip
against the mode's speed (``petcat_skills.skills.policy_skill.WALK_SPEED``), where it stood
2 s after arriving, and falls (projected gravity z > -0.5, or get_up dispatched).
Prints a table and writes JSON. Runs on a private ROS_DOMAIN_ID unless you set one.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import platform
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("ROS_DOMAIN_ID", "57")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_msgs.msg import String, UInt8  # noqa: E402

from bringup.child import ChildProcess, ros_node_command  # noqa: E402
from bringup.run_all import DEFAULT_REALTIME_PRIORITY  # noqa: E402
from petcat_msgs_py import topics  # noqa: E402
from petcat_msgs_py.ros import codec, qos  # noqa: E402
from petcat_msgs_py.types import GET_UP_SKILL, Mode, SkillId, quat_to_matrix  # noqa: E402
from petcat_runtime import manifest  # noqa: E402
from petcat_skills.fall import FALLEN_GRAVITY_Z  # noqa: E402
from petcat_skills.skills.policy_skill import GOAL_TOLERANCE, WALK_SPEED  # noqa: E402

MODES = ("STALKING", "OBSERVING", "EXPLORING", "PLAYING")
#: distances to the goal (m) between which the cruise speed is measured
CRUISE = (1.7, 1.0)
#: log lines of the sim's watchdog and of the executor's stale-state safe mode
WATCHDOG_LINE = "watchdog: no valid"
STALE_LINE = "no fresh robot state"
#: the goal and walk are published again this often (sim s), like the brain's decisions
REPUBLISH_S = 3.0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--modes", nargs="+", default=list(MODES), help="modes to walk in")
    p.add_argument("--directions", nargs="+", type=float, default=[0.0, 90.0, 180.0, -45.0],
                   help="goal directions (degrees, relative to the robot's heading)")
    p.add_argument("--distance", type=float, default=2.0, help="goal distance (m)")
    p.add_argument("--tolerance", type=float, default=0.15, help="reached within (m)")
    p.add_argument("--settle", type=float, default=2.0, help="sim seconds watched after arrival")
    p.add_argument("--models-dir", type=pathlib.Path, default=manifest.MODELS_DIR)
    p.add_argument("--realtime-priority", type=int, default=DEFAULT_REALTIME_PRIORITY,
                   help="SCHED_FIFO priority of sim and executor, as run_all.py gives them "
                   "(0 = normal scheduling)")
    p.add_argument("--out", type=pathlib.Path, default=REPO / "runs" / "goal_following.json")
    return p.parse_args(argv)


def start_node(module: str, **params: object) -> ChildProcess:
    """``python -m module --ros-args -p ...`` as a child process, its output kept."""
    return ChildProcess(ros_node_command(module, **params), name=module)


def check_running(child: ChildProcess) -> None:
    if not child.running:
        raise SystemExit(f"{child.name} exited with {child.returncode}:\n"
                         f"{child.output()[-3000:]}")


class Probe:
    """Publishes mode, goal and skill; follows /odom, /imu and the active skill."""

    def __init__(self, context: rclpy.context.Context, nodes: list[ChildProcess]) -> None:
        self.nodes = nodes
        self.node = rclpy.create_node("goal_following_probe", context=context)
        self.executor = EventsExecutor(context=context)
        self.executor.add_node(self.node)
        self.xy: np.ndarray | None = None
        self.yaw = 0.0
        self.stamp = 0.0
        self.gravity_z = -1.0
        self.active: list[str] = []
        n = self.node
        n.create_subscription(Odometry, topics.ODOM, self._on_odom, qos.SENSOR)
        n.create_subscription(Imu, topics.IMU, self._on_imu, qos.SENSOR)
        n.create_subscription(String, topics.ACTIVE_SKILL, lambda m: self.active.append(m.data),
                              qos.LATCHED)
        self.pub_mode = n.create_publisher(String, topics.MODE, qos.LATCHED)
        self.pub_goal = n.create_publisher(PointStamped, topics.GOAL, qos.DECISION)
        self.pub_skill = n.create_publisher(UInt8, topics.SKILL, qos.DECISION)

    def _on_odom(self, msg: Odometry) -> None:
        stamp, base = codec.decode_odometry(msg)
        self.stamp, self.xy = stamp, base.position[:2].copy()
        r = quat_to_matrix(base.orientation)
        self.yaw = math.atan2(r[1, 0], r[0, 0])

    def _on_imu(self, msg: Imu) -> None:
        _, imu = codec.decode_imu(msg)
        self.gravity_z = float(-quat_to_matrix(imu.orientation)[2, 2])

    def spin_until(self, done, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not done():
            for child in self.nodes:
                check_running(child)
            if time.monotonic() > end:
                raise SystemExit(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def trial(probe: Probe, mode: str, direction_deg: float, args: argparse.Namespace) -> dict:
    probe.pub_mode.publish(String(data=mode))
    start, t0 = probe.xy.copy(), probe.stamp
    heading = probe.yaw + math.radians(direction_deg)
    goal = start + args.distance * np.array([math.cos(heading), math.sin(heading)])
    sent = -math.inf

    def decide() -> None:
        # As the brain does (every 1.5-4 s): the executor stops a walk that no request has
        # renewed for 8 s (a dead brain must not leave the robot walking).
        nonlocal sent
        if probe.stamp - sent >= REPUBLISH_S:
            probe.pub_goal.publish(codec.encode_point(np.array([*goal, 0.0]), probe.stamp))
            probe.pub_skill.publish(UInt8(data=int(SkillId.WALK)))
            sent = probe.stamp

    decide()
    speed = WALK_SPEED[Mode.parse(mode)]
    limit = 3.0 * args.distance / speed + 10.0  # sim seconds before it counts as not reached
    worst_tilt, fell = -1.0, False
    first_active = len(probe.active)
    sim, skills = probe.nodes
    trips0 = sim.count(WATCHDOG_LINE)
    stale0 = skills.count(STALE_LINE)
    # Cruise speed: over the stretch from CRUISE[0] to CRUISE[1] m before the goal, after any
    # turn on the spot and before walk slows down for the stop (vx <= distance to go).
    crossed: dict[float, float] = {}

    def distance() -> float:
        return float(np.hypot(*(goal - probe.xy)))

    def watch() -> bool:
        nonlocal worst_tilt, fell
        decide()
        worst_tilt = max(worst_tilt, probe.gravity_z)
        for mark in CRUISE:
            if mark not in crossed and distance() < mark:
                crossed[mark] = probe.stamp
        fell = (fell or probe.gravity_z > FALLEN_GRAVITY_Z
                or GET_UP_SKILL in probe.active[first_active:])
        return distance() < args.tolerance or probe.stamp - t0 > limit

    probe.spin_until(watch, limit * 3 + 30.0, f"{mode} {direction_deg:+.0f} deg")
    reached = distance() < args.tolerance
    took = probe.stamp - t0
    cruise = (CRUISE[0] - CRUISE[1]) / max(crossed[CRUISE[1]] - crossed[CRUISE[0]], 1e-6) \
        if len(crossed) == len(CRUISE) else None
    settle_end = probe.stamp + args.settle

    def settled() -> bool:
        watch()  # falls and tilt count while it stands there too
        return probe.stamp >= settle_end

    probe.spin_until(settled, args.settle * 5 + 10.0, "the settle window")
    return {"mode": mode, "direction_deg": direction_deg, "mode_speed": speed,
            "reached": bool(reached), "time_s": float(took),
            "mean_speed": float((args.distance - args.tolerance) / took) if reached else None,
            "cruise_speed": cruise,
            "final_distance": distance(), "fell": bool(fell),
            "max_gravity_z": float(worst_tilt),
            # Where these are not 0 the machine starved a node: the cause of a fall is load.
            "watchdog_trips": sim.count(WATCHDOG_LINE) - trips0,
            "stale_state_errors": skills.count(STALE_LINE) - stale0}


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    manifest.verified_path("walk.pt", args.models_dir)  # a clear error before anything starts
    for mode in args.modes:
        Mode.parse(mode)
    load = os.getloadavg()
    priority = args.realtime_priority
    nodes = [start_node("petcat_sim", scene="flat", clock_mode="realtime",
                        realtime_priority=priority),
             start_node("petcat_skills", models_dir=str(args.models_dir),
                        realtime_priority=priority)]
    context = rclpy.context.Context()
    rclpy.init(context=context)
    probe = Probe(context, nodes)
    rows = []
    wall0 = time.monotonic()
    try:
        probe.spin_until(lambda: probe.xy is not None and probe.active[-1:] == ["stay"], 60.0,
                         "the sim and the executor to start")
        probe.spin_until(lambda: all(p.get_subscription_count() > 0 for p in
                                     (probe.pub_mode, probe.pub_goal, probe.pub_skill)),
                         10.0, "the executor's subscriptions")
        for mode in args.modes:
            for direction in args.directions:
                rows.append(trial(probe, mode, direction, args))
                r = rows[-1]
                print(f"{mode:<10} {direction:+6.0f} deg  reached={r['reached']!s:<5} "
                      f"t={r['time_s']:5.2f} s  final={r['final_distance']:.3f} m  "
                      f"fell={r['fell']}", flush=True)
    finally:
        probe.close()
        rclpy.shutdown(context=context)
        for child in reversed(nodes):
            child.stop()

    print(f"\n{'mode':<10} {'dir':>6} {'reached':>8} {'time s':>7} {'mean':>6} "
          f"{'cruise':>6} {'target':>6} {'final m':>8} {'fell':>5} {'wd':>3} {'stale':>5}")
    for r in rows:
        mean = f"{r['mean_speed']:.2f}" if r["mean_speed"] is not None else "-"
        cruise = f"{r['cruise_speed']:.2f}" if r["cruise_speed"] is not None else "-"
        print(f"{r['mode']:<10} {r['direction_deg']:+6.0f} {r['reached']!s:>8} "
              f"{r['time_s']:7.2f} {mean:>6} {cruise:>6} {r['mode_speed']:6.2f} "
              f"{r['final_distance']:8.3f} {r['fell']!s:>5} {r['watchdog_trips']:3d} "
              f"{r['stale_state_errors']:5d}")
    summary = {
        "trials": len(rows), "reached": sum(r["reached"] for r in rows),
        "falls": sum(r["fell"] for r in rows),
        "final_distance_max": max(r["final_distance"] for r in rows),
        "watchdog_trips": sum(r["watchdog_trips"] for r in rows),
        "stop_radius": GOAL_TOLERANCE, "tolerance": args.tolerance,
        "wall_s": time.monotonic() - wall0, "load_before": load, "load_after": os.getloadavg(),
        "host": platform.node(), "clock": "realtime", "scene": "flat",
        "realtime_priority": args.realtime_priority,
    }
    print(f"\nreached {summary['reached']}/{summary['trials']} within {args.tolerance} m, "
          f"falls {summary['falls']}, worst final distance "
          f"{summary['final_distance_max']:.3f} m (load {load[0]:.1f})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"summary": summary, "trials": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0 if summary["reached"] == summary["trials"] and summary["falls"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
