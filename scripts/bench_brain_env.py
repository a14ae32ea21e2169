#!/usr/bin/env python3
"""Benchmark the brain's training env (not a test): physics-backed decisions per wall second.

The code is ``petcat_tools.bench_brain_env``; ``--help`` lists the options.
"""

from petcat_tools.bench_brain_env import main

if __name__ == "__main__":
    raise SystemExit(main())
