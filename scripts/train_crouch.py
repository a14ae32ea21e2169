#!/usr/bin/env python3
"""Train the crouch policy (models/crouch.pt) from scratch: SB3 PPO on CPU in CrouchEnv.

The code is ``petcat_skills.crouch.train``; ``--help`` lists the options.
"""

from petcat_skills.crouch.train import main

if __name__ == "__main__":
    raise SystemExit(main())
