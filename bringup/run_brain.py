#!/usr/bin/env python3
"""Run the brain node alone, following sim time when a /clock is being published.

    python bringup/run_brain.py                          # auto: sim time if /clock exists
    python bringup/run_brain.py --seed 3 --forced-mode PLAYING
    python bringup/run_brain.py --use-sim-time false -- -p decision_period:=2.0

Arguments after ``--`` go to the node's ``--ros-args`` unchanged. Discovery is local only
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless you set it yourself.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bringup.node_config import (  # noqa: E402
    CLOCK_PROBE_S,
    resolve_use_sim_time,
    ros_param_arguments,
)


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--use-sim-time", choices=("auto", "true", "false"), default="auto",
                   help="follow /clock; auto: yes when a /clock publisher is found within "
                        f"{CLOCK_PROBE_S:.0f} s")
    p.add_argument("--seed", type=int, default=None, help="brain seed (parameter seed)")
    p.add_argument("--forced-mode", default=None, help="pin the mode, e.g. PLAYING")
    p.add_argument("--decision-period", default=None, help="'stochastic' or seconds")
    p.add_argument("--no-attractor", action="store_true", help="ablation: attractor off")
    p.add_argument("--no-mood", action="store_true", help="ablation: mood held at zero")
    return p.parse_args(argv), extra


def ros_arguments(args: argparse.Namespace, sim_time: bool, extra: list[str]) -> list[str]:
    params = {"use_sim_time": "true" if sim_time else "false"}
    if args.seed is not None:
        params["seed"] = str(args.seed)
    if args.forced_mode is not None:
        params["forced_mode"] = args.forced_mode
    if args.decision_period is not None:
        params["decision_period"] = args.decision_period
    if args.no_attractor:
        params["attractor_enabled"] = "false"
    if args.no_mood:
        params["mood_enabled"] = "false"
    return ros_param_arguments(params, extra)


def main(argv: list[str] | None = None) -> int:
    args, extra = parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sim_time = resolve_use_sim_time(args.use_sim_time, "run_brain")
    from petcat_brain.node import main as brain_main

    return brain_main(["run_brain", *ros_arguments(args, sim_time, extra)])


if __name__ == "__main__":
    sys.exit(main())
