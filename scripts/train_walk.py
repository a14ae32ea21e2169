#!/usr/bin/env python3
"""Train the walk policy (models/walk.pt) on CPU: calibrate, distil, fine-tune, export.

The code is ``petcat_skills.walk.train``; ``--help`` lists the options.
"""

from petcat_skills.walk.train import main

if __name__ == "__main__":
    raise SystemExit(main())
