"""Subscriptions whose bad messages are rejected, not raised (the ROS half of
``petcat_msgs_py.errors``): a handler that raises ``ContractError`` hands the error to the
node's ``reject`` (count it on /diagnostics, log it with the fix) and the node keeps
running."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.subscription import Subscription

from petcat_msgs_py.errors import ContractError


def subscribe_checked(node: Node, msg_type: type, topic: str, profile: object,
                      handler: Callable[[object], None],
                      reject: Callable[[str, ContractError], None]) -> Subscription:
    """``node.create_subscription`` of ``handler``, with ``reject(topic, error)`` for every
    message the handler refuses with a ``ContractError``."""
    def callback(msg: object) -> None:
        try:
            handler(msg)
        except ContractError as exc:
            reject(topic, exc)

    return node.create_subscription(msg_type, topic, callback, profile)
