#!/usr/bin/env python3
"""Measure the crouch policy against issue 5's bar; print a table, write JSON.

The code is ``petcat_skills.crouch.report``; ``--help`` lists the options.
"""

from petcat_skills.crouch.report import main

if __name__ == "__main__":
    raise SystemExit(main())
