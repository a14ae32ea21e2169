#!/usr/bin/env python3
"""Play one skill in the lockstep rig and film it, e.g.
``python scripts/play_skill.py walk --vx 0.5 --seconds 5 --video walk.mp4``.

The code is ``petcat_skills.play``; ``--help`` lists the options.
"""

from petcat_skills.play import main

if __name__ == "__main__":
    raise SystemExit(main())
