#!/usr/bin/env python3
"""Trained brain vs a uniform-random policy through the same masks: mean episode reward.

The code is ``petcat_brain.evaluate_main``; ``--help`` lists the options.
"""

from petcat_brain.evaluate_main import main

if __name__ == "__main__":
    raise SystemExit(main())
