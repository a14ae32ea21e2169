#!/usr/bin/env python3
"""Print a contract topic like `ros2 topic echo` does, for installs without the ROS 2 CLI.

    python bringup/echo.py /petcat/mode
    python bringup/echo.py /petcat/mood --count 5
    python bringup/echo.py /joint_states --once

Uses the topic's contract QoS (so latched topics like /petcat/mode print at once, even when
started late) and the same ROS_DOMAIN_ID / discovery settings as run_all.py (42, localhost)
unless you set them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pathlib
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def message_class(type_name: str):
    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def format_message(msg: object, indent: int = 0) -> str:
    """YAML-style rendering of a ROS message, like ros2 topic echo."""
    pad = "  " * indent
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, "get_fields_and_field_types"):
            lines.append(f"{pad}{field}:")
            lines.append(format_message(value, indent + 1).rstrip("\n"))
        elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            items = list(value.tolist() if hasattr(value, "tolist") else value)
            if items and hasattr(items[0], "get_fields_and_field_types"):
                lines.append(f"{pad}{field}:")
                for item in items:
                    first, *rest = format_message(item, indent + 1).rstrip("\n").split("\n")
                    lines.append(f"{pad}- {first.lstrip()}")
                    lines.extend(rest)
            else:
                lines.append(f"{pad}{field}: {items}")
        elif isinstance(value, str):
            lines.append(f"{pad}{field}: {value!r}")
        else:
            lines.append(f"{pad}{field}: {value}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from petcat_msgs_py import topics
    from petcat_msgs_py.ros import qos

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("topic", help="one of: " + ", ".join(t.name for t in topics.CONTRACT))
    p.add_argument("--count", type=int, default=0, help="exit after this many messages")
    p.add_argument("--once", action="store_true", help="same as --count 1")
    p.add_argument("--timeout", type=float, default=0.0,
                   help="exit with status 1 if nothing arrives within this many seconds")
    args = p.parse_args(argv)
    topic = topics.BY_NAME.get(args.topic)
    if topic is None:
        p.error(f"{args.topic} is not a contract topic; choose one of "
                f"{', '.join(t.name for t in topics.CONTRACT)}")
    count = 1 if args.once else args.count
    os.environ.setdefault("ROS_DOMAIN_ID", "42")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from petcat_runtime.transport import use_loopback_transport

    use_loopback_transport()
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node("petcat_echo")
    received = {"n": 0}

    def on_message(msg: object) -> None:
        received["n"] += 1
        print(format_message(msg), end="", flush=True)
        print("---", flush=True)

    node.create_subscription(message_class(topic.msg_type), topic.name, on_message,
                             qos.for_topic(topic.name))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    start = node.get_clock().now()
    status = 0
    try:
        while rclpy.ok() and (count == 0 or received["n"] < count):
            executor.spin_once(timeout_sec=0.1)
            waited = (node.get_clock().now() - start).nanoseconds * 1e-9
            if args.timeout and received["n"] == 0 and waited > args.timeout:
                print(f"no message on {topic.name} within {args.timeout} s "
                      f"(ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']})", file=sys.stderr)
                status = 1
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.remove_node(node)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
