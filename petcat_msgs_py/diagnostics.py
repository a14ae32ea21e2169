"""What every node reports on /diagnostics: rejected input counted by (topic, reason).

``RejectionCounter`` is plain Python (cores and tests use it without rclpy); it also decides
when a rejection may be logged again, so a flood of bad messages gives one warning per
second per (topic, reason) instead of one per message. ``StatusReport`` is a status read
back. ``petcat_msgs_py.ros.diagnostics`` turns a node's status into
``diagnostic_msgs/DiagnosticArray`` and reads one back (tests, dashboards)::

    counter = RejectionCounter()
    if counter.record("/petcat/motor_command", err.reason, str(err), now):
        logger.warning(counter.log_line("/petcat/motor_command", err.reason))
    msg = build_diagnostic_array("petcat_sim", stamp, Level.OK, "running",
                                 {"commands_accepted": 3}, counter)
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from petcat_msgs_py.errors import ContractError

#: Prefix of the per-reason rejection keys: ``rejected/<topic>/<reason>``.
REJECTED_PREFIX = "rejected/"
REJECTED_TOTAL = "rejected_total"
LAST_REJECTION = "last_rejection"


class Level(enum.IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass
class _Entry:
    count: int = 0
    last_error: str = ""
    last_logged: float = -math.inf
    suppressed: int = 0  # rejections since the last log line


class RejectionCounter:
    """Counts rejected messages per (topic, reason) and throttles their log lines."""

    def __init__(self, log_period: float = 1.0) -> None:
        self.log_period = float(log_period)
        self._entries: dict[tuple[str, str], _Entry] = {}
        self.last_error = ""

    def record(self, topic: str, reason: str, error: str, now: float) -> bool:
        """Count one rejection; True when the caller should log it now (throttled by
        ``log_period`` seconds of ``now``, any monotonic clock)."""
        entry = self._entries.setdefault((topic, reason), _Entry())
        entry.count += 1
        entry.last_error = error
        self.last_error = f"{topic}: {error}"
        if now - entry.last_logged >= self.log_period:
            entry.last_logged = now
            return True
        entry.suppressed += 1
        return False

    def record_error(self, topic: str, err: ContractError, now: float) -> bool:
        """``record`` for a ContractError: its ``reason`` is the key."""
        return self.record(topic, err.reason, str(err), now)

    def log_line(self, topic: str, reason: str) -> str:
        """The warning to log after ``record`` returned True; resets the suppressed count."""
        entry = self._entries[(topic, reason)]
        more = f" ({entry.suppressed} more since the last warning)" if entry.suppressed else ""
        entry.suppressed = 0
        return f"rejected {topic} ({reason}, {entry.count} so far): {entry.last_error}{more}"

    def count(self, topic: str | None = None, reason: str | None = None) -> int:
        """Rejections matching ``topic`` and ``reason`` (None matches any)."""
        return sum(
            e.count
            for (t, r), e in self._entries.items()
            if (topic is None or t == topic) and (reason is None or r == reason)
        )

    @property
    def total(self) -> int:
        return self.count()

    def by_reason(self, topic: str | None = None) -> dict[str, int]:
        out: dict[str, int] = {}
        for (t, r), e in self._entries.items():
            if topic is None or t == topic:
                out[r] = out.get(r, 0) + e.count
        return out

    def key_values(self) -> list[tuple[str, str]]:
        """``rejected/<topic>/<reason>`` counts, the total and the last error text."""
        kv = [
            (f"{REJECTED_PREFIX}{t}/{r}", str(e.count))
            for (t, r), e in sorted(self._entries.items())
        ]
        kv.append((REJECTED_TOTAL, str(self.total)))
        kv.append((LAST_REJECTION, self.last_error))
        return kv

    def snapshot(self) -> RejectionCounter:
        """An independent copy (to read counts outside the lock that guards this one)."""
        copy = RejectionCounter(self.log_period)
        copy._entries = {k: _Entry(**vars(e)) for k, e in self._entries.items()}
        copy.last_error = self.last_error
        return copy


def format_value(value: object) -> str:
    """A diagnostics value as its key/value string."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


@dataclass(frozen=True)
class StatusReport:
    """A DiagnosticStatus read back: level, message, key/value strings."""

    name: str
    level: Level
    message: str
    values: dict[str, str]
    stamp: float

    def rejected(self, topic: str, reason: str) -> int:
        return int(self.values.get(f"{REJECTED_PREFIX}{topic}/{reason}", "0"))

    @property
    def rejected_total(self) -> int:
        return int(self.values.get(REJECTED_TOTAL, "0"))
