#!/usr/bin/env python3
"""Train the body-velocity estimator (models/velocity_estimator.pt) on CPU.

The code is ``petcat_skills.walk.train_velocity_estimator``; ``--help`` lists the options.
"""

from petcat_skills.walk.train_velocity_estimator import main

if __name__ == "__main__":
    raise SystemExit(main())
