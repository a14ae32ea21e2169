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
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]

from bringup import node_config  # noqa: E402


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    p = node_config.node_script_parser(__doc__)
    p.add_argument("--seed", type=int, default=None, help="brain seed (parameter seed)")
    p.add_argument("--forced-mode", default=None, help="pin the mode, e.g. PLAYING")
    p.add_argument("--decision-period", default=None, help="'stochastic' or seconds")
    p.add_argument("--no-attractor", action="store_true", help="ablation: attractor off")
    p.add_argument("--no-mood", action="store_true", help="ablation: mood held at zero")
    return node_config.parse_node_script_args(p, argv)


def node_params(args: argparse.Namespace) -> dict[str, str]:
    """The brain parameters the flags set (use_sim_time is added by run_node_script)."""
    params = {}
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
    return params


def main(argv: list[str] | None = None) -> int:
    args, extra = parse_args(argv)
    return node_config.run_node_script("run_brain", "petcat_brain.node", args.use_sim_time,
                                       node_params(args), extra)


if __name__ == "__main__":
    sys.exit(main())
