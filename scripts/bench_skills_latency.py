#!/usr/bin/env python3
"""Benchmark the skill executor node (not a test): state-to-command latency against the real sim in
realtime mode, the tick rate, and the executor's CPU share.

The code is ``petcat_tools.bench_skills_latency``; ``--help`` lists the options.
"""

from petcat_tools.bench_skills_latency import main

if __name__ == "__main__":
    raise SystemExit(main())
