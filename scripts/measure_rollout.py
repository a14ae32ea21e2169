#!/usr/bin/env python3
"""Roll the whole cat out (sim, skills, brain via bringup/run_all.py), record it, and write the
paper's Table 1 (per mode: visits, mean/std dwell, top skill dispatches), switches per minute,
median skill run-length, time upright, falls and get-up times, as Markdown + JSON, and a
mode/skill timeline PNG.

The code is ``petcat_tools.measure_rollout``; ``--help`` lists the options.
"""

from petcat_tools.measure_rollout import main

if __name__ == "__main__":
    raise SystemExit(main())
