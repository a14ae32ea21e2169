#!/usr/bin/env python3
"""Write bringup/config/default.yaml from the nodes' parameter tables.

    python scripts/write_default_config.py           # rewrite the file
    python scripts/write_default_config.py --check   # exit 1 if the file is out of date

Run it after changing a parameter (its default, description or range) in
petcat_sim.runner.SimConfig, petcat_skills.params.ExecutorConfig or
petcat_brain.params.BrainParams, and commit both. tests/test_config.py checks they match.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from bringup.node_config import DEFAULT_PATH, render_default
from petcat_runtime.generated import write_or_check


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    shown = DEFAULT_PATH.relative_to(DEFAULT_PATH.parents[2])  # bringup/config/default.yaml
    p.add_argument("--output", type=pathlib.Path, default=DEFAULT_PATH,
                   help=f"where to write (default {shown})")
    p.add_argument("--check", action="store_true",
                   help="do not write; exit 1 if the file differs from what would be written")
    args = p.parse_args(argv)
    return write_or_check(args.output, render_default(), args.check,
                          "python scripts/write_default_config.py")


if __name__ == "__main__":
    sys.exit(main())
