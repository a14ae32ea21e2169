#!/usr/bin/env python3
"""Print a topic like `ros2 topic echo` does, for installs without the ROS 2 CLI: the same
as `petcat echo` (bringup/cli/, docs/cli.md), kept for the commands in the docs.

    python bringup/echo.py /petcat/mode
    python bringup/echo.py /petcat/mood --count 5
    python bringup/echo.py /joint_states --once

Uses the topic's contract QoS (so latched topics like /petcat/mode print at once, even when
started late) and the same ROS_DOMAIN_ID / discovery settings as run_all.py (42, localhost)
unless you set them.
"""

from __future__ import annotations

import pathlib
import sys

if __package__ in (None, ""):  # run as a script: bringup/ is on sys.path, the project not
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from bringup.cli import main as petcat_main  # noqa: E402
from bringup.cli.messages import format_message, message_class  # noqa: E402, F401


def main(argv: list[str] | None = None) -> int:
    """``petcat echo`` with these arguments (TOPIC [--count N] [--once] [--timeout S])."""
    return petcat_main(["echo", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
