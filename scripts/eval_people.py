#!/usr/bin/env python3
"""After a touch, does the cat approach or settle near the person? Seeded trials.

The code is ``petcat_brain.eval_people``; ``--help`` lists the options.
"""

from petcat_brain.eval_people import main

if __name__ == "__main__":
    raise SystemExit(main())
