#!/usr/bin/env python3
"""Tune get_up's keyframes (petcat_skills.keyframes.GetUpKeyframes) by CMA-ES in simulation.

The code is ``petcat_skills.tune_get_up``; ``--help`` lists the options.
"""

from petcat_skills.tune_get_up import main

if __name__ == "__main__":
    raise SystemExit(main())
