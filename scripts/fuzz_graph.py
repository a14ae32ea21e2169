#!/usr/bin/env python3
"""Fuzz the running cat: malformed messages on every subscribed topic, bad parameters.

The code is ``petcat_tools.fuzz_graph``; ``--help`` lists the options.
"""

from petcat_tools.fuzz_graph import main

if __name__ == "__main__":
    raise SystemExit(main())
