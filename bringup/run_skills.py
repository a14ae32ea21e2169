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
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup import node_config  # noqa: E402
from petcat_skills.params import CLOCK_MODES, INITIAL_SKILLS  # noqa: E402


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    p = node_config.node_script_parser(__doc__)
    p.add_argument("--clock", choices=CLOCK_MODES, default="auto",
                   help="realtime: tick at 50 Hz on fresh state; lockstep: one tick per state "
                        "message; auto: tell them apart from the first states")
    p.add_argument("--skill", choices=INITIAL_SKILLS, default=None,
                   help="skill requested until the first /petcat/skill (default stay)")
    p.add_argument("--models-dir", type=pathlib.Path, default=None,
                   help="folder with walk.pt / crouch.pt and MANIFEST.json (default models/)")
    return node_config.parse_node_script_args(p, argv)


def node_params(args: argparse.Namespace) -> dict[str, str]:
    """The executor parameters the flags set (use_sim_time is added by run_node_script)."""
    params = {"clock_mode": args.clock}
    if args.skill is not None:
        params["initial_skill"] = args.skill
    if args.models_dir is not None:
        params["models_dir"] = str(args.models_dir.resolve())
    return params


def main(argv: list[str] | None = None) -> int:
    args, extra = parse_args(argv)
    return node_config.run_node_script("run_skills", "petcat_skills.node", args.use_sim_time,
                                       node_params(args), extra)


if __name__ == "__main__":
    sys.exit(main())
