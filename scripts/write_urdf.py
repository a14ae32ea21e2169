#!/usr/bin/env python3
"""Write petcat_msgs_py/urdf/petcat_go1.urdf from the simulator's Go1 model.

    python scripts/write_urdf.py           # rewrite the file
    python scripts/write_urdf.py --check   # exit 1 if the file is out of date

Run it after changing petcat_sim/go1_model.py and commit both; tests/test_description.py
checks they match. The URDF is what /robot_description carries and what the TF tree follows.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from petcat_runtime.generated import write_or_check
from petcat_sim.urdf import build_urdf, committed_urdf_path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=pathlib.Path, default=committed_urdf_path(),
                   help="where to write (default: the contract package's copy)")
    p.add_argument("--check", action="store_true",
                   help="do not write; exit 1 if the file differs from what would be written")
    args = p.parse_args(argv)
    return write_or_check(args.output, build_urdf(), args.check, "python scripts/write_urdf.py")


if __name__ == "__main__":
    sys.exit(main())
