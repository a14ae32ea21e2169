#!/usr/bin/env python3
"""Run the MuJoCo sim node alone (the robot side of the contract).

    python bringup/run_sim.py --duration 5              # realtime, stops after 5 sim seconds
    python bringup/run_sim.py --clock lockstep          # one control period per motor command
    python bringup/run_sim.py --viewer                  # MuJoCo's viewer (needs a display)
    python bringup/run_sim.py -p state_rate_hz:=100.0   # any sim parameter
    python bringup/run_sim.py --ros-args -r __ns:=/cat  # raw ROS arguments go through as well

Headless by default. Discovery is local only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
unless set. Every parameter, its description and range: ``petcat_sim.runner.SimConfig``
(or ``ros2 param describe /petcat_sim <name>`` where the ros2 CLI is installed).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_sim.runner import CLOCK_MODES, INITIAL_POSES, SCENES  # noqa: E402


def _ros_value(value: object) -> str:
    """A parameter value as rclpy parses it (floats keep their decimal point)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop after this many sim seconds (0 = until Ctrl-C)")
    p.add_argument("--clock", choices=CLOCK_MODES, default="realtime",
                   help="realtime: paced to the wall clock; lockstep: one 20 ms control "
                   "period per motor command")
    p.add_argument("--seed", type=int, default=0, help="random seed (fallen initial pose)")
    p.add_argument("--scene", choices=SCENES, default="living_room", help="world to load")
    p.add_argument("--pose", choices=INITIAL_POSES, default="home", help="initial pose")
    p.add_argument("--rtf", type=float, default=None,
                   help="realtime: sim seconds per wall second (default 1)")
    p.add_argument("--viewer", action="store_true", help="open MuJoCo's passive viewer")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NAME:=VALUE",
                   help="any other sim parameter, e.g. -p state_rate_hz:=100.0 (repeatable)")
    args, rest = p.parse_known_args(argv)
    if args.duration < 0:
        p.error("--duration must be >= 0")
    if args.viewer and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        p.error("--viewer needs a display but DISPLAY is unset; run without --viewer "
                "(headless) or use petcat_sim.render.FrameGrabber for offscreen frames")
    bad = [a for a in args.param if ":=" not in a]
    if bad:
        p.error(f"-p expects NAME:=VALUE, got {bad}")
    if rest and rest[0] != "--ros-args":
        p.error(f"unrecognised arguments {rest}; ROS arguments go after --ros-args")
    return args, rest[1:]


def ros_argv(args: argparse.Namespace, extra_ros: list[str]) -> list[str]:
    params = {
        "clock_mode": args.clock,
        "duration": float(args.duration),
        "seed": args.seed,
        "scene": args.scene,
        "initial_pose": args.pose,
        "viewer": args.viewer,
    }
    if args.rtf is not None:
        params["real_time_factor"] = float(args.rtf)
    out = ["run_sim", "--ros-args"]
    for name, value in params.items():
        out += ["-p", f"{name}:={_ros_value(value)}"]
    for assignment in args.param:
        out += ["-p", assignment]
    return out + extra_ros


def main(argv: list[str] | None = None) -> int:
    args, extra_ros = parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from petcat_sim.node import main as sim_main

    return sim_main(ros_argv(args, extra_ros))


if __name__ == "__main__":
    sys.exit(main())
