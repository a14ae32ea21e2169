#!/usr/bin/env python3
"""SIGKILL the skill executor, the brain and the sim of the running graph in turn and measure.

The code is ``petcat_tools.fault_inject``; ``--help`` lists the options.
"""

from petcat_tools.fault_inject import main

if __name__ == "__main__":
    raise SystemExit(main())
