#!/usr/bin/env python3
"""A cat's day measured: run the whole graph (lockstep), record it, and print its posture
budget next to pet cats' (Smit et al. 2024).

The code is ``petcat_tools.behaviour_budget``; ``--help`` lists the options.
"""

from petcat_tools.behaviour_budget import main

if __name__ == "__main__":
    raise SystemExit(main())
