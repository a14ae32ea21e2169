#!/usr/bin/env python3
"""Record every contract topic to an MCAP file (ROS 2 profile, CDR), like `ros2 bag record`.

    python -m bringup.record --output run.mcap          # Ctrl-C / SIGTERM to finish

The file opens in Foxglove and in `ros2 bag info/play` (rosbag2's MCAP storage). Messages are
stored as the serialized CDR bytes received (no re-encoding), each with its message
definition as schema. run_all.py starts this as a supervised process for `--record PATH`.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import signal
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]

from petcat_msgs_py import topics  # noqa: E402

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80


def _share_dirs() -> list[pathlib.Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [pathlib.Path(p) / "share" for p in prefixes]


def msg_file(type_name: str) -> pathlib.Path:
    """Path of the .msg file of "pkg/Type" (or "pkg/msg/Type")."""
    pkg, name = type_name.split("/")[0], type_name.split("/")[-1]
    for share in _share_dirs():
        path = share / pkg / "msg" / f"{name}.msg"
        if path.exists():
            return path
    raise FileNotFoundError(
        f"no definition of {type_name} under {[str(s) for s in _share_dirs()]}; install "
        "ros-jazzy-common-interfaces or source /opt/ros/jazzy/setup.bash"
    )


def _field_types(text: str, pkg: str) -> list[str]:
    """Non-primitive field types of a .msg text, as "pkg/Type"."""
    out = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or "=" in line.split()[0] or len(line.split()) < 2:
            continue
        base = re.sub(r"\[.*\]$", "", line.split()[0])
        base = re.sub(r"<=\d+$", "", base)  # bounded strings
        if base in PRIMITIVES:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        elif "/" not in base:
            base = f"{pkg}/{base}"
        out.append(base)
    return out


def message_definition(type_name: str) -> str:
    """The concatenated ROS 2 message definition MCAP and rosbag2 store as schema."""
    pkg = type_name.split("/")[0]
    main = msg_file(type_name).read_text()
    seen: list[str] = []
    queue = _field_types(main, pkg)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.append(dep)
        queue.extend(_field_types(msg_file(dep).read_text(), dep.split("/")[0]))
    parts = [main.rstrip()]
    for dep in seen:
        p, n = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {p}/msg/{n}\n{msg_file(dep).read_text().rstrip()}")
    return "\n".join(parts) + "\n"


def schema_name(type_name: str) -> str:
    p, n = type_name.split("/")
    return f"{p}/msg/{n}"


class McapRecorder:
    """Subscribes (raw) to the contract topics and appends their bytes to an MCAP file."""

    def __init__(self, node, output: pathlib.Path, topic_names: list[str] | None = None) -> None:
        import importlib

        from mcap.writer import CompressionType, Writer

        from petcat_msgs_py.ros import qos

        self.output = output
        self._file = open(output, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="petcat")
        self.counts: dict[str, int] = {}
        self._sequence = 0
        names = topic_names or [t.name for t in topics.CONTRACT]
        for name in names:
            topic = topics.BY_NAME[name]
            pkg, msg = topic.msg_type.split("/")
            cls = getattr(importlib.import_module(f"{pkg}.msg"), msg)
            schema_id = self._writer.register_schema(
                name=schema_name(topic.msg_type), encoding="ros2msg",
                data=message_definition(topic.msg_type).encode())
            channel_id = self._writer.register_channel(
                topic=name, message_encoding="cdr", schema_id=schema_id)
            self.counts[name] = 0
            # Record with the topic's contract QoS so latched topics arrive too; sensor data is
            # best effort, and a reliable subscription would not match it.
            node.create_subscription(cls, name, self._callback(name, channel_id),
                                     qos.for_topic(name), raw=True)

    def _callback(self, name: str, channel_id: int):
        def on_message(data: bytes) -> None:
            now = time.time_ns()
            self._sequence += 1
            self._writer.add_message(channel_id=channel_id, log_time=now, data=data,
                                     publish_time=now, sequence=self._sequence)
            self.counts[name] += 1
        return on_message

    def close(self) -> None:
        self._writer.finish()
        self._file.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--output", type=pathlib.Path, required=True, help="MCAP file to write")
    p.add_argument("--topics", nargs="*", default=None,
                   help="subset of contract topics (default: all)")
    args = p.parse_args(argv)
    unknown = [t for t in (args.topics or []) if t not in topics.BY_NAME]
    if unknown:
        p.error(f"not contract topics: {unknown}")
    args.output.parent.mkdir(parents=True, exist_ok=True)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("petcat_recorder")
    recorder = McapRecorder(node, args.output, args.topics)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop["now"]:
            executor.spin_once(timeout_sec=0.1)
    finally:
        recorder.close()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.shutdown()
    total = sum(recorder.counts.values())
    print(f"[record] wrote {total} messages to {args.output}: "
          + ", ".join(f"{k} {v}" for k, v in recorder.counts.items() if v), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
