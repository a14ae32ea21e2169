#!/usr/bin/env python3
"""Sim-to-sim check: every skill's evaluation in the nominal physics and in one no skill was
trained or tuned in, side by side.

The code is ``petcat_skills.sim2sim``; ``--help`` lists the options.
"""

from petcat_skills.sim2sim import main

if __name__ == "__main__":
    raise SystemExit(main())
