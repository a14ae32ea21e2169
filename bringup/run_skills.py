#!/usr/bin/env python3
"""Run the skill executor alone, following sim time when a /clock is being published.

    python bringup/run_skills.py                         # auto clock mode, auto sim time
    python bringup/run_skills.py --clock lockstep --skill lie_belly
    python bringup/run_skills.py --use-sim-time false -- -p stale_timeout:=0.2

Arguments after ``--`` go to the node's ``--ros-args`` unchanged. Drive it with
``/petcat/skill`` (UInt8: 1 walk, 2 crouch, 3 lie_belly, 4 stay), ``/petcat/goal`` and
``/cmd_vel``. Discovery is local only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) unless you
set it yourself. Every parameter, its description and range: ``petcat_skills.params``.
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
from petcat_skills.params import CLOCK_MODES, INITIAL_SKILLS  # noqa: E402


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--use-sim-time", choices=("auto", "true", "false"), default="auto",
                   help="follow /clock; auto: yes when a /clock publisher is found within "
                        f"{CLOCK_PROBE_S:.0f} s")
    p.add_argument("--clock", choices=CLOCK_MODES, default="auto",
                   help="realtime: tick at 50 Hz on fresh state; lockstep: one tick per state "
                        "message; auto: tell them apart from the first states")
    p.add_argument("--skill", choices=INITIAL_SKILLS, default=None,
                   help="skill requested until the first /petcat/skill (default stay)")
    p.add_argument("--models-dir", type=pathlib.Path, default=None,
                   help="folder with walk.pt / crouch.pt and MANIFEST.json (default models/)")
    return p.parse_args(argv), extra


def ros_arguments(args: argparse.Namespace, sim_time: bool, extra: list[str]) -> list[str]:
    params = {"use_sim_time": "true" if sim_time else "false", "clock_mode": args.clock}
    if args.skill is not None:
        params["initial_skill"] = args.skill
    if args.models_dir is not None:
        params["models_dir"] = str(args.models_dir.resolve())
    return ros_param_arguments(params, extra)


def main(argv: list[str] | None = None) -> int:
    args, extra = parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    sim_time = resolve_use_sim_time(args.use_sim_time, "run_skills")
    from petcat_skills.node import main as skills_main

    return skills_main(["run_skills", *ros_arguments(args, sim_time, extra)])


if __name__ == "__main__":
    sys.exit(main())
