#!/usr/bin/env python3
"""Record every contract topic to an MCAP file (ROS 2 profile, CDR), like `ros2 bag record`.

    python -m bringup.record --output run.mcap          # Ctrl-C / SIGTERM to finish

The file opens in Foxglove and in `ros2 bag info/play` (rosbag2's MCAP storage). Messages are
stored as the serialized CDR bytes received (no re-encoding), each with its message
definition as schema and the publisher's QoS in rosbag2's `offered_qos_profiles` form, so
latched topics replay latched. `log_time` is the graph's clock (/clock, sim time) like
`ros2 bag record --use-sim-time`; `--wall-clock` for a robot without /clock. The recording
also carries /robot_description and the TF tree (/tf_static once, /tf at every /joint_states
and /odom stamp), computed from the URDF, so Foxglove shows the cat without a system ROS.
run_all.py starts this as a supervised process for `--record PATH`.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import signal
import sys
import time

import numpy as np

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


def message_definition(type_name: str, main: str | None = None) -> str:
    """The concatenated ROS 2 message definition MCAP and rosbag2 store as schema.

    ``main`` is the type's own .msg text when its package is not installed (tf2_msgs)."""
    pkg = type_name.split("/")[0]
    main = main if main is not None else msg_file(type_name).read_text()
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


# tf2_msgs is not among the pip ROS wheels; its one-line definition is all MCAP needs.
TF_MESSAGE = ("tf2_msgs/TFMessage", "geometry_msgs/TransformStamped[] transforms\n")
STRING = "std_msgs/String"


def offered_qos_yaml(profile) -> str:
    """An rclpy QoSProfile as rosbag2 (Jazzy, metadata version 9) stores it per channel."""
    def duration(d) -> str:
        sec, nsec = divmod(int(d.nanoseconds), 1_000_000_000)
        return f"\n    sec: {sec}\n    nsec: {nsec}"
    return (f"- history: {profile.history.name.lower()}\n"
            f"  depth: {profile.depth}\n"
            f"  reliability: {profile.reliability.name.lower()}\n"
            f"  durability: {profile.durability.name.lower()}\n"
            f"  deadline:{duration(profile.deadline)}\n"
            f"  lifespan:{duration(profile.lifespan)}\n"
            f"  liveliness: {profile.liveliness.name.lower()}\n"
            f"  liveliness_lease_duration:{duration(profile.liveliness_lease_duration)}\n"
            f"  avoid_ros_namespace_conventions: false\n")


def _stamp(t_ns: int) -> dict:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def _tf_dict(transforms, t_ns: int) -> dict:
    return {"transforms": [
        {"header": {"stamp": _stamp(t_ns), "frame_id": t.parent}, "child_frame_id": t.child,
         "transform": {
             "translation": dict(zip("xyz", map(float, t.translation), strict=True)),
             "rotation": dict(zip("wxyz", map(float, t.quat_wxyz), strict=True))}}
        for t in transforms]}


def _message_class(name: str) -> type:
    """The rclpy message class of a contract topic."""
    import importlib

    pkg, msg = topics.BY_NAME[name].msg_type.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), msg)


class McapRecorder:
    """Subscribes (raw) to the contract topics and appends their bytes to an MCAP file, with
    the robot description and TF tree derived from the recorded joint states and odometry."""

    def __init__(self, node, output: pathlib.Path, topic_names: list[str] | None = None,
                 wall_clock: bool = False) -> None:

        from mcap.writer import CompressionType, Writer
        from mcap_ros2._dynamic import serialize_dynamic
        from rclpy.serialization import deserialize_message

        from petcat_msgs_py import description
        from petcat_msgs_py.ros import qos

        self.output = output
        self._file = open(output, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="petcat")
        self.counts: dict[str, int] = {}
        self._sequence = 0
        self._wall_clock = wall_clock
        self._now_ns = 0  # the graph's clock: the newest /clock received
        self._deserialize = deserialize_message
        self._description = description.parse_urdf(description.urdf_text())
        self._transforms = description
        names = topic_names or [t.name for t in topics.CONTRACT]
        self._classes = {name: _message_class(name) for name in {*names, topics.CLOCK}}
        for name in names:
            topic = topics.BY_NAME[name]
            cls = self._classes[name]
            channel_id = self._channel(name, topic.msg_type, qos.for_topic(name))
            self.counts[name] = 0
            # Record with the topic's contract QoS so latched topics arrive too; sensor data is
            # best effort, and a reliable subscription would not match it.
            node.create_subscription(cls, name, self._callback(name, channel_id),
                                     qos.for_topic(name), raw=True)
        if not wall_clock and topics.CLOCK not in names:
            node.create_subscription(self._classes[topics.CLOCK], topics.CLOCK,
                                     self._on_clock, qos.CLOCK, raw=True)
        # Derived channels: written by the recorder itself, encoded from their schema text.
        tf_text = message_definition(*TF_MESSAGE)
        self._encode_tf = serialize_dynamic(schema_name(TF_MESSAGE[0]), tf_text)[
            schema_name(TF_MESSAGE[0])]
        encode_string = serialize_dynamic(schema_name(STRING), message_definition(STRING))[
            schema_name(STRING)]
        self._tf_channel = self._channel(description.TF, TF_MESSAGE[0], qos.DEFAULT,
                                         text=tf_text)
        static = self._channel(description.TF_STATIC, TF_MESSAGE[0], qos.LATCHED, text=tf_text)
        robot_description = self._channel(description.ROBOT_DESCRIPTION, STRING, qos.LATCHED)
        self._write(static, self._encode_tf(_tf_dict(
            description.static_transforms(self._description), 0)), description.TF_STATIC)
        self._write(robot_description, encode_string({"data": description.urdf_text()}),
                    description.ROBOT_DESCRIPTION)
        self.counts[description.TF] = 0

    def _channel(self, topic: str, msg_type: str, profile, text: str | None = None) -> int:
        schema_id = self._writer.register_schema(
            name=schema_name(msg_type), encoding="ros2msg",
            data=(text or message_definition(msg_type)).encode())
        return self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=schema_id,
            metadata={"offered_qos_profiles": offered_qos_yaml(profile)})

    def _log_time(self, stamp_ns: int = 0) -> int:
        """The graph's clock; a state message is never logged before its own stamp (it can
        arrive ahead of the /clock message of its instant)."""
        return time.time_ns() if self._wall_clock else max(self._now_ns, stamp_ns)

    def _write(self, channel_id: int, data: bytes, name: str, stamp_ns: int = 0) -> None:
        now = self._log_time(stamp_ns)
        self._sequence += 1
        self._writer.add_message(channel_id=channel_id, log_time=now, data=data,
                                 publish_time=now, sequence=self._sequence)
        self.counts[name] = self.counts.get(name, 0) + 1

    def _on_clock(self, data: bytes) -> None:
        clock = self._deserialize(data, self._classes[topics.CLOCK]).clock
        self._now_ns = max(self._now_ns, clock.sec * 1_000_000_000 + clock.nanosec)

    def _tf_edges(self, name: str, msg) -> list:
        """/tf for one state message: the legs from /joint_states, the trunk from /odom.

        Empty for a malformed state (the nodes' own checks report it)."""
        d = self._transforms
        if name == topics.JOINT_STATES:
            if not np.all(np.isfinite(msg.position)):
                return []
            try:
                return d.moving_transforms(self._description,
                                           dict(zip(msg.name, msg.position, strict=False)))
            except KeyError:
                return []
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        if not np.all(np.isfinite([p.x, p.y, p.z, q.w, q.x, q.y, q.z])):
            return []
        return [d.Transform(msg.header.frame_id or topics.ODOM_FRAME,
                            msg.child_frame_id or topics.BASE_FRAME,
                            (p.x, p.y, p.z), (q.w, q.x, q.y, q.z))]

    def _callback(self, name: str, channel_id: int):
        stamped = name in (topics.JOINT_STATES, topics.IMU, topics.ODOM)

        def on_message(data: bytes) -> None:
            if name == topics.CLOCK and not self._wall_clock:
                self._on_clock(data)
            if not stamped:
                self._write(channel_id, data, name)
                return
            msg = self._deserialize(data, self._classes[name])
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            self._write(channel_id, data, name, stamp_ns)
            if name != topics.IMU:
                edges = self._tf_edges(name, msg)
                if edges:
                    self._write(self._tf_channel, self._encode_tf(_tf_dict(edges, stamp_ns)),
                                self._transforms.TF, stamp_ns)
        return on_message

    def close(self) -> None:
        self._writer.finish()
        self._file.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--output", type=pathlib.Path, required=True, help="MCAP file to write")
    p.add_argument("--topics", nargs="*", default=None,
                   help="subset of contract topics (default: all)")
    p.add_argument("--wall-clock", action="store_true",
                   help="stamp log_time with the wall clock (a robot without /clock)")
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
    recorder = McapRecorder(node, args.output, args.topics, wall_clock=args.wall_clock)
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
