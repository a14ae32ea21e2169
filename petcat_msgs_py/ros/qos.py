"""rclpy QoS profiles for the contract's QoS kinds (see ``topics.CONTRACT``)."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from petcat_msgs_py import topics

# Robot state at up to 250 Hz: best effort like sensor_msgs drivers, and a queue deep enough
# that a subscriber busy for a few ms does not drop samples.
SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
# Only the newest motor command matters; an old one must never be replayed.
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
DECISION = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Late joiners get the last value at once (ros2 topic echo /petcat/mode started late).
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
DEFAULT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK = DEFAULT

PROFILES: dict[str, QoSProfile] = {
    "sensor": SENSOR,
    "command": COMMAND,
    "decision": DECISION,
    "latched": LATCHED,
    "default": DEFAULT,
    "clock": CLOCK,
}


def for_topic(name: str) -> QoSProfile:
    """The contract QoS profile of a topic name, e.g. ``for_topic("/petcat/mode")``."""
    return PROFILES[topics.BY_NAME[name].qos]
