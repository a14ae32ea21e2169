#!/usr/bin/env python3
"""Measure the scripted skills against issue 3's targets; print a table, write JSON.

The code is ``petcat_skills.evaluate``; ``--help`` lists the options.
"""

from petcat_skills.evaluate import main

if __name__ == "__main__":
    raise SystemExit(main())
