#!/usr/bin/env python3
"""Soak the whole cat for an hour of simulated time and check it stays healthy.

The code is ``petcat_tools.soak``; ``--help`` lists the options.
"""

from petcat_tools.soak import main

if __name__ == "__main__":
    raise SystemExit(main())
