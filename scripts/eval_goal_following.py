#!/usr/bin/env python3
"""Goal-following of the walk skill on the ROS graph (sim + skills nodes, realtime): not a test.

The code is ``petcat_tools.goal_following``; ``--help`` lists the options.
"""

from petcat_tools.goal_following import main

if __name__ == "__main__":
    raise SystemExit(main())
