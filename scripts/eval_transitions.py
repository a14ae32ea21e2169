#!/usr/bin/env python3
"""Every skill-to-skill transition, many seeded times: does the robot stay on its feet?

The code is ``petcat_skills.transitions``; ``--help`` lists the options.
"""

from petcat_skills.transitions import main

if __name__ == "__main__":
    raise SystemExit(main())
