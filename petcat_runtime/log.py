"""Where the runners' log lines go (no rclpy): an rclpy logger, or anything with the same
three methods, and a throttle for repeated lines of one kind."""

from __future__ import annotations

import math
from typing import Protocol


class Log(Protocol):
    def info(self, message: str) -> None: ...
    def warning(self, message: str) -> None: ...
    def error(self, message: str) -> None: ...


class Throttle:
    """At most one line per kind every ``period`` seconds (of the caller's clock)."""

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self._last: dict[str, float] = {}

    def __call__(self, kind: str, now: float) -> bool:
        """True when a line of ``kind`` may be logged at ``now`` (and remembers it)."""
        if now - self._last.get(kind, -math.inf) < self.period:
            return False
        self._last[kind] = now
        return True
