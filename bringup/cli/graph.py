"""What every ``petcat`` command that talks to the graph shares: the environment (ROS_DOMAIN_ID
42 and local discovery unless set, the loopback transport), one node in its own context spun
in bounded steps, and how a topic's type and QoS are found."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from typing import Any

from bringup.cli.messages import MessageError, canonical_type, message_class
from petcat_msgs_py import topics

#: run_all.py's domain (bringup/run_all.py DEFAULT_DOMAIN_ID).
DEFAULT_DOMAIN_ID = "42"
START_HINT = "start the cat in another terminal with `petcat run` (or `petcat run --no-brain`)"


class CliError(Exception):
    """Bad input or an absent graph: printed as ``petcat: error: ...``, exit status 1."""


def prepare_environment() -> None:
    """Before rclpy initialises: run_all.py's domain and discovery unless the user set them,
    and Fast DDS held to 127.0.0.1 and shared memory (``petcat_runtime.transport``)."""
    os.environ.setdefault("ROS_DOMAIN_ID", DEFAULT_DOMAIN_ID)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from petcat_runtime.transport import use_loopback_transport

    use_loopback_transport()


def domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", DEFAULT_DOMAIN_ID)


class StopRequest:
    """SIGINT and SIGTERM only set ``requested``: ``Graph.spin`` then raises
    KeyboardInterrupt between callbacks, never inside one (where rclpy would log it as a
    fatal callback error)."""

    requested = False

    @classmethod
    def install(cls) -> None:
        def handler(_signum: int, _frame: object) -> None:
            cls.requested = True

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


class Graph:
    """One node of this command in its own rclpy context, spun in bounded steps.

    A context manager: ``with Graph("echo") as g: ...``; leaving it destroys the node and
    shuts the context down."""

    def __init__(self, command: str) -> None:
        prepare_environment()
        StopRequest.install()
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        # No rclpy signal handlers: Ctrl-C and SIGTERM set StopRequest (installed above).
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"petcat_{command}_{os.getpid()}", context=self.context,
                                      start_parameter_services=False)
        # On 2 busy cores `petcat topics` measured /joint_states (250 Hz) at 100-230 Hz with
        # SingleThreadedExecutor, which could not keep up, and at 240-250 Hz with this one.
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> Graph:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def spin_once(self, timeout: float) -> None:
        """Run what is ready (waiting up to ``timeout`` s); KeyboardInterrupt after Ctrl-C."""
        self.executor.spin_once(timeout_sec=max(0.0, timeout))
        if StopRequest.requested:
            raise KeyboardInterrupt

    def spin(self, seconds: float) -> None:
        """Run callbacks for ``seconds`` (at least one wait)."""
        end = time.monotonic() + seconds
        while True:
            self.spin_once(min(0.05, end - time.monotonic()))
            if time.monotonic() >= end:
                return

    def drain(self, seconds: float) -> None:
        """Run callbacks for ``seconds`` even after Ctrl-C (a last message's delivery)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def spin_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Run callbacks until ``done()`` or ``timeout`` seconds; whether it was done."""
        end = time.monotonic() + timeout
        while not done():
            if time.monotonic() >= end:
                return False
            self.spin_once(min(0.05, end - time.monotonic()))
        return True

    def topic_types(self) -> dict[str, list[str]]:
        """Topics on the graph now -> their types (``pkg/Msg``)."""
        return {name: [canonical_type(t) for t in types]
                for name, types in self.node.get_topic_names_and_types()}

    def node_names(self) -> list[str]:
        """Fully qualified names of the other nodes on the graph now."""
        own = self.node.get_fully_qualified_name()
        names = {(ns.rstrip("/") + "/" + name) for name, ns in
                 self.node.get_node_names_and_namespaces()}
        return sorted(names - {own})

    def close(self) -> None:
        try:
            self.executor.remove_node(self.node)
            self.node.destroy_node()
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            if self.context.ok():
                import rclpy

                rclpy.shutdown(context=self.context)


def contract_names() -> str:
    return ", ".join(t.name for t in topics.CONTRACT)


def resolve_topic(graph: Graph, name: str, type_name: str | None, timeout: float,
                  ) -> tuple[str, type]:
    """A topic's type (name and class): the contract's for a contract topic (a different
    ``type_name`` is an error), else ``type_name``, else the graph's (waiting up to
    ``timeout`` s for the topic to appear)."""
    if not name.startswith("/"):
        name = "/" + name
    contract = topics.BY_NAME.get(name)
    try:
        if contract is not None:
            if type_name and canonical_type(type_name) != contract.msg_type:
                raise CliError(f"{name} is a contract topic of type {contract.msg_type}, not "
                               f"{canonical_type(type_name)} (docs/contract.md)")
            return contract.msg_type, message_class(contract.msg_type)
        if type_name:
            return canonical_type(type_name), message_class(type_name)
    except MessageError as exc:
        raise CliError(str(exc)) from None
    found: dict[str, list[str]] = {}

    def appeared() -> bool:
        found.update(graph.topic_types())
        return name in found

    if not graph.spin_until(appeared, timeout):
        others = sorted(found) if graph.node_names() else []
        raise CliError(
            f"no topic {name} on ROS_DOMAIN_ID={domain()} within {timeout:g} s. "
            + (f"Topics there now: {', '.join(others)}. " if others else
               f"No graph answers there: {START_HINT}. ")
            + f"Contract topics: {contract_names()}")
    type_name = found[name][0]
    try:
        return type_name, message_class(type_name)
    except MessageError as exc:
        raise CliError(f"{name}: {exc}") from None


def subscriber_qos(name: str, *, replay_latched: bool) -> Any:
    """A QoS that matches the topic's publishers: the contract's profile for contract topics
    (without the latched replay unless ``replay_latched``), else best effort (matches every
    publisher, reliable or not)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile

    from petcat_msgs_py.ros import qos

    if name in topics.BY_NAME:
        profile = qos.for_topic(name)
        if replay_latched or profile.durability != DurabilityPolicy.TRANSIENT_LOCAL:
            return profile
        return QoSProfile(history=profile.history, depth=profile.depth,
                          reliability=profile.reliability,
                          durability=DurabilityPolicy.VOLATILE)
    return qos.SENSOR


def publisher_qos(name: str) -> Any:
    from petcat_msgs_py.ros import qos

    return qos.for_topic(name) if name in topics.BY_NAME else qos.DEFAULT
