"""/diagnostics messages: one DiagnosticStatus per node, built and read back."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from petcat_msgs_py.diagnostics import Level, RejectionCounter, StatusReport, format_value
from petcat_msgs_py.errors import ContractError
from petcat_msgs_py.ros.codec import stamp_from_msg, stamp_to_msg


def build_diagnostic_array(
    name: str,
    stamp: float,
    level: Level,
    message: str,
    values: Mapping[str, object] | Iterable[tuple[str, object]] = (),
    rejections: RejectionCounter | None = None,
    hardware_id: str = "",
) -> DiagnosticArray:
    """One DiagnosticStatus named ``name`` (the node) with ``values`` and rejection counts."""
    items = values.items() if isinstance(values, Mapping) else values
    status = DiagnosticStatus(
        level=bytes([int(level)]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=format_value(v)) for k, v in items],
    )
    if rejections is not None:
        status.values.extend(KeyValue(key=k, value=v) for k, v in rejections.key_values())
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp_to_msg(stamp)
    return msg


def parse_diagnostic_array(msg: object) -> dict[str, StatusReport]:
    """DiagnosticArray -> {status name: StatusReport}; raises ContractError if malformed."""
    try:
        stamp = stamp_from_msg(msg.header.stamp)
        statuses = list(msg.status)
        out = {}
        for s in statuses:
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            out[s.name] = StatusReport(
                name=s.name,
                level=Level(level),
                message=s.message,
                values={kv.key: kv.value for kv in s.values},
                stamp=stamp,
            )
    except (AttributeError, TypeError, ValueError, IndexError) as exc:
        raise ContractError(f"diagnostics: not a diagnostic_msgs/DiagnosticArray ({exc})") from None
    return out
