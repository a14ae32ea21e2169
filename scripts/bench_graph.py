#!/usr/bin/env python3
"""Benchmark the whole graph (sim, skills, brain via bringup/run_all.py), not a test.

The code is ``petcat_tools.bench_graph``; ``--help`` lists the options.
"""

from petcat_tools.bench_graph import main

if __name__ == "__main__":
    raise SystemExit(main())
