"""``python -m petcat_sim [--ros-args -p clock_mode:=lockstep ...]``: run the sim node."""

import sys

from petcat_sim.node import main

if __name__ == "__main__":
    sys.exit(main(sys.argv))
