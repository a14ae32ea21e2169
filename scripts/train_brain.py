#!/usr/bin/env python3
"""Train the brain (SB3 PPO on CPU in the physics brain env); see petcat_brain/train.py.

    python scripts/train_brain.py            # from scratch -> models/brain.zip + manifest
    python scripts/train_brain.py --resume   # continue runs/brain from its last checkpoint
    python scripts/train_brain.py --smoke    # the whole pipeline in seconds (CI)
"""

import sys

from petcat_brain.train import main

if __name__ == "__main__":
    sys.exit(main())
