#!/usr/bin/env python3
"""A brain rollout on in-process physics (paper 4.2) and its ablations (paper 4.3).

The code is ``petcat_brain.rollout_main``; ``--help`` lists the options.
"""

from petcat_brain.rollout_main import main

if __name__ == "__main__":
    raise SystemExit(main())
