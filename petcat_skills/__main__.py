"""``python -m petcat_skills [--ros-args -p clock_mode:=lockstep -p use_sim_time:=true ...]``:
the skill executor node."""

import sys

from petcat_skills.node import main

if __name__ == "__main__":
    sys.exit(main(sys.argv))
