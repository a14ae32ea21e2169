#!/usr/bin/env python3
"""Benchmark the sim (not a test): physics core speed and the realtime node's cost.

The code is ``petcat_tools.bench_sim``; ``--help`` lists the options.
"""

from petcat_tools.bench_sim import main

if __name__ == "__main__":
    raise SystemExit(main())
