#!/usr/bin/env python3
"""Evaluate the walk policy against the teacher: command grid (with and without one control step of
latency), random-command rollouts, lateral pushes, inference time. Seeded; prints tables and
writes JSON.

The code is ``petcat_skills.walk.report``; ``--help`` lists the options.
"""

from petcat_skills.walk.report import main

if __name__ == "__main__":
    raise SystemExit(main())
