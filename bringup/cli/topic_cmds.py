"""``petcat topics``, ``petcat echo``, ``petcat hz`` and ``petcat pub``: the graph's topics
like ``ros2 topic list -t`` / ``echo`` / ``hz`` / ``pub``, with the contract's types and QoS."""

from __future__ import annotations

import itertools
import statistics
import sys
import time
from dataclasses import dataclass, field

from bringup.cli.graph import (
    START_HINT,
    CliError,
    Graph,
    contract_names,
    domain,
    publisher_qos,
    resolve_topic,
    subscriber_qos,
)
from bringup.cli.messages import MessageError, fill_message, format_message, parse_yaml_mapping
from petcat_msgs_py import topics


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


# --------------------------------------------------------------------------- rates


@dataclass
class Arrivals:
    """Receipt times (monotonic s) and, when the message carries one, stamps (s)."""

    times: list[float] = field(default_factory=list)
    stamps: list[float] = field(default_factory=list)

    def add(self, stamp: float | None = None) -> None:
        self.times.append(time.monotonic())
        if stamp is not None:
            self.stamps.append(stamp)

    def rate(self) -> float | None:
        """Messages per wall second between the first and the last (None below two)."""
        if len(self.times) < 2 or self.times[-1] <= self.times[0]:
            return None
        return (len(self.times) - 1) / (self.times[-1] - self.times[0])

    def stamp_rate(self) -> float | None:
        """Messages per stamp second from the median stamp step: the publisher's own rate
        (per simulated second under sim time), whatever the transport dropped."""
        steps = [b - a for a, b in itertools.pairwise(self.stamps) if b > a]
        if len(steps) < 2:
            return None
        return 1.0 / statistics.median(steps)


def stamp_of(msg: object) -> float | None:
    """``header.stamp`` (or /clock's ``clock``) in seconds, if the message has one."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    if stamp is None:
        stamp = getattr(msg, "clock", None)
    if stamp is None or not hasattr(stamp, "nanosec"):
        return None
    return stamp.sec + stamp.nanosec * 1e-9


def silence_reason(graph: Graph, topic: str) -> str:
    """Why nothing may have arrived on ``topic``: no graph, no publisher, or a quiet one."""
    publishers = graph.node.count_publishers(topic)
    if publishers:
        return (f"it has {publishers} publisher(s) on ROS_DOMAIN_ID={domain()}, which sent "
                "nothing meanwhile")
    if not graph.node_names():
        return f"no graph on ROS_DOMAIN_ID={domain()}: {START_HINT}"
    contract = topics.BY_NAME.get(topic)
    by = f" (in the contract the {contract.publisher} publishes it)" if contract else ""
    return f"it has no publisher on ROS_DOMAIN_ID={domain()}{by}"


def emit(text: str) -> bool:
    """Print to stdout; False once stdout is closed (``petcat echo ... | head``)."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit
        return False
    return True


def _format_rate(rate: float | None) -> str:
    return "-" if rate is None else f"{rate:.1f} Hz"


# --------------------------------------------------------------------------- topics


#: ``petcat topics`` lists once the graph's endpoints have not changed for this long (s):
#: a participant missed in the first discovery burst shows up at its next announcement (3 s).
SETTLE = 3.0


def topics_command(window: float, discovery: float) -> int:
    """Print every topic on the graph with its type, publisher and subscriber counts and the
    rate measured over at least ``window`` seconds (longer while discovery goes on, up to
    ``discovery`` s more)."""
    from petcat_msgs_py.ros import qos

    with Graph("topics") as graph:
        own = {"/rosout", "/parameter_events"}
        found: dict[str, list[str]] = {}
        arrivals: dict[str, Arrivals] = {}

        def subscribe_new() -> None:
            for name, types in graph.topic_types().items():
                if name in found:
                    continue
                found[name] = types
                try:
                    from bringup.cli.messages import message_class

                    cls = message_class(types[0])
                except MessageError:
                    continue  # listed, but no rate: its package is not installed here
                arrivals[name] = counter = Arrivals()
                graph.node.create_subscription(cls, name, lambda _data, c=counter: c.add(),
                                               qos.SENSOR, raw=True)

        # Discovery first: a new participant learns the graph's endpoints over a second or
        # more (longer on a busy machine), so the rates are measured while the list settles.
        give_up = time.monotonic() + discovery
        while not set(found) - own:
            if time.monotonic() > give_up:
                raise CliError(f"no topics on ROS_DOMAIN_ID={domain()} after {discovery:g} s: "
                               f"{START_HINT}")
            subscribe_new()
            graph.spin(0.1)
        start = time.monotonic()
        snapshot: object = None
        settled_at = start
        while True:
            now = time.monotonic()
            subscribe_new()
            seen = sorted((name, graph.node.count_publishers(name),
                           graph.node.count_subscribers(name)) for name in found)
            if seen != snapshot:
                snapshot, settled_at = seen, now
            if now - start >= window and (now - settled_at >= SETTLE
                                          or now - start >= window + discovery):
                break
            graph.spin(0.1)
        window = time.monotonic() - start
        rows = []
        for name in sorted(found):
            pubs = graph.node.count_publishers(name)
            subs = graph.node.count_subscribers(name) - (1 if name in arrivals else 0)
            counter = arrivals.get(name)
            rate = counter.rate() if counter else None
            if counter and rate is None and counter.times:
                rate_text = f"{len(counter.times)} msg"
            else:
                rate_text = _format_rate(rate) if counter else "?"
            mark = "*" if name in topics.BY_NAME else " "
            rows.append((f"{mark} {name}", ", ".join(found[name]), str(pubs), str(subs),
                         rate_text))
    header = ("  topic", "type", "pubs", "subs", f"rate ({window:.1f} s)")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) if i < 2 else c.rjust(w)
                        for i, (c, w) in enumerate(zip(row, widths, strict=True))).rstrip())
    missing = [t.name for t in topics.CONTRACT if t.name not in found]
    print(f"(* = contract topic, docs/contract.md; ROS_DOMAIN_ID={domain()}"
          + (f"; contract topics not on the graph: {', '.join(missing)})" if missing else ")"))
    return 0


# --------------------------------------------------------------------------- echo


def echo_command(topic: str, count: int, timeout: float, type_name: str | None = None) -> int:
    """Print each message on ``topic`` as YAML, ``---`` after each (ros2 topic echo)."""
    topic = _absolute(topic)
    with Graph("echo") as graph:
        resolve_timeout = timeout if timeout else 10.0
        _type, cls = resolve_topic(graph, topic, type_name, resolve_timeout)
        received = [0]
        closed = [False]

        def on_message(msg: object) -> None:
            # (one spin may run several callbacks: the count is kept here)
            if not closed[0] and (count == 0 or received[0] < count):
                received[0] += 1
                closed[0] = not emit(format_message(msg) + "---\n")

        # The latched replay included: /petcat/mode prints at once, even when started late.
        graph.node.create_subscription(cls, topic, on_message,
                                       subscriber_qos(topic, replay_latched=True))
        start = time.monotonic()
        hinted = False
        try:
            while (count == 0 or received[0] < count) and not closed[0]:
                graph.spin(0.1)
                waited = time.monotonic() - start
                if received[0]:
                    continue
                if timeout and waited > timeout:
                    raise CliError(f"no message on {topic} within {timeout:g} s: "
                                   f"{silence_reason(graph, topic)}")
                if not hinted and waited > 5.0 and graph.node.count_publishers(topic) == 0:
                    hinted = True
                    print(f"petcat echo: still waiting for {topic}: "
                          f"{silence_reason(graph, topic)}", file=sys.stderr, flush=True)
        except KeyboardInterrupt:
            pass
    return 0


# --------------------------------------------------------------------------- hz


def hz_report(topic: str, arrivals: Arrivals, elapsed: float) -> str:
    times = arrivals.times
    line = f"{topic}: {_format_rate(arrivals.rate())} ({len(times)} messages in {elapsed:.1f} s"
    if len(times) >= 3:
        gaps = [b - a for a, b in itertools.pairwise(times)]
        line += (f"; period min {min(gaps) * 1e3:.1f} ms, max {max(gaps) * 1e3:.1f} ms, "
                 f"std {statistics.pstdev(gaps) * 1e3:.1f} ms")
    line += ")"
    stamped = arrivals.stamp_rate()
    if stamped is not None:
        line += f"; per stamp second: {stamped:.1f} Hz"
    return line


def hz_command(topic: str, duration: float, interval: float, timeout: float) -> int:
    """Print the rate of ``topic`` every ``interval`` s (ros2 topic hz); after ``duration``
    s (0 = until Ctrl-C) print the rate over the whole run and exit."""
    topic = _absolute(topic)
    with Graph("hz") as graph:
        _type, cls = resolve_topic(graph, topic, None, timeout)
        window = Arrivals()
        total = Arrivals()

        def on_message(msg: object) -> None:
            stamp = stamp_of(msg)
            window.add(stamp)
            total.add(stamp)

        graph.node.create_subscription(cls, topic, on_message,
                                       subscriber_qos(topic, replay_latched=False))
        if not graph.spin_until(lambda: bool(total.times), timeout):
            raise CliError(f"no message on {topic} within {timeout:g} s: "
                           f"{silence_reason(graph, topic)}")
        start = time.monotonic()
        next_report = start + interval
        try:
            while not duration or time.monotonic() - start < duration:
                graph.spin(min(0.1, max(0.0, next_report - time.monotonic())))
                now = time.monotonic()
                if interval and now >= next_report:
                    if not emit(hz_report(topic, window, now - next_report + interval) + "\n"):
                        return 0
                    window.times, window.stamps = window.times[-1:], window.stamps[-1:]
                    next_report = now + interval
        except KeyboardInterrupt:
            pass
        print(f"average over the run: {hz_report(topic, total, time.monotonic() - start)}",
              flush=True)
    return 0


# --------------------------------------------------------------------------- pub


def pub_command(topic: str, type_name: str | None, yaml_text: str, *, once: bool, rate: float,
                times: int, duration: float, wait: float, subscribers: int = 1) -> int:
    """Publish one message built from ``yaml_text`` once, ``times`` times or at ``rate`` Hz
    until ``duration`` s or Ctrl-C (ros2 topic pub), once ``subscribers`` subscriptions have
    matched (or ``wait`` s have passed)."""
    topic = _absolute(topic)
    if topic not in topics.BY_NAME and not type_name:
        raise CliError(f"{topic} is not a contract topic: give its type, e.g. petcat pub "
                       f"{topic} std_msgs/String 'data: hi' (contract topics, whose type is "
                       f"known: {contract_names()})")
    try:
        values = parse_yaml_mapping(yaml_text)
    except MessageError as exc:
        raise CliError(str(exc)) from None
    with Graph("pub") as graph:
        resolved, cls = resolve_topic(graph, topic, type_name, 0.0)
        try:
            msg = fill_message(cls(), values)
        except MessageError as exc:
            raise CliError(f"{resolved}: {exc}") from None
        publisher = graph.node.create_publisher(cls, topic, publisher_qos(topic))
        # Wait for the subscribers to match: a message sent before is lost to them (a new
        # participant learns the graph over a second or more).
        if not graph.spin_until(lambda: publisher.get_subscription_count() >= subscribers,
                                wait):
            print(f"petcat pub: {publisher.get_subscription_count()} of {subscribers} "
                  f"subscriber(s) on {topic} after {wait:g} s (ROS_DOMAIN_ID={domain()}); "
                  "publishing anyway", file=sys.stderr, flush=True)
        print(f"publishing {resolved} on {topic}:\n{format_message(msg)}", end="", flush=True)
        count = 1 if once else times
        sent = 0
        start = time.monotonic()
        try:
            while True:
                publisher.publish(msg)
                sent += 1
                if (count and sent >= count) or (duration and
                                                 time.monotonic() - start >= duration):
                    break
                graph.spin(max(0.0, start + sent / rate - time.monotonic()))
            graph.spin(0.5)  # let a reliable transport deliver the last one
        except KeyboardInterrupt:
            pass
        print(f"published {sent} message(s)", flush=True)
    return 0
