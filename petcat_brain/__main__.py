"""``python -m petcat_brain [--ros-args -p seed:=3 -p use_sim_time:=true ...]``: the brain."""

import sys

from petcat_brain.node import main

if __name__ == "__main__":
    sys.exit(main(sys.argv))
