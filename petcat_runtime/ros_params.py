"""Declare a node's ``ParameterTable`` on an rclpy node (the ROS half of
``petcat_runtime.params``).

``declare_parameters(node, SimConfig)`` declares every parameter with a ParameterDescriptor
built from its spec (description, type, range, choices, read-only), reads the values
(defaults, ``-p name:=value`` and params files), and returns the validated table. A wrong
type or an out-of-range value raises ``ConfigError`` naming the parameter; overrides the
node does not declare are only warned about, since a params file shared by every node
(``/**``) may hold other nodes' parameters.
"""

from __future__ import annotations

from typing import TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.node import Node

from petcat_runtime.params import ConfigError, ParameterTable, ParamSpec
from petcat_runtime.realtime import SchedulingResult

T = TypeVar("T", bound=ParameterTable)

_ROS_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor ``ros2 param describe`` shows for ``spec``."""
    d = ParameterDescriptor(name=spec.name, description=spec.doc, read_only=spec.read_only,
                            dynamic_typing=spec.dynamic_typing)
    if spec.dynamic_typing:
        d.additional_constraints = "a string or a number"
        return d
    d.type = _ROS_TYPES[spec.kind]
    bounded = spec.low is not None and spec.high is not None
    if spec.kind is int and bounded:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=0)]
    elif spec.kind is float and bounded:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                     to_value=float(spec.high), step=0.0)]
    elif spec.choices:
        d.additional_constraints = spec.valid_values()
    return d


def declare_parameters(node: Node, table: type[T]) -> T:
    """Declare every parameter of ``table`` on ``node`` and return the validated values."""
    values: dict[str, object] = {}
    for spec in table.specs():
        name = spec.name
        try:
            values[name] = node.declare_parameter(name, spec.default, descriptor(spec)).value
        except InvalidParameterTypeException as exc:
            raise ConfigError(f"parameter {name} must be of type {spec.type_name} (e.g. "
                              f"{name}:={spec.default!r}): {exc}", name) from None
        except (InvalidParameterValueException, ParameterException) as exc:
            raise ConfigError(f"parameter {name}: {exc} ({spec.doc})", name) from None
    # A warning, not an error: a params file shared by all nodes (/**) may hold others'.
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - set(node._parameters))
    if unknown:
        node.get_logger().warning(
            f"ignoring unknown parameters {unknown} (typo?); {node.get_name()} declares "
            f"{sorted(values)} (see {table.__module__}.{table.__qualname__})")
    return table.from_values(values)


def log_scheduling(node: Node, result: SchedulingResult) -> SchedulingResult:
    """Log what ``apply_realtime_priority`` did (a warning when it was refused)."""
    if result.requested and not result.applied:
        node.get_logger().warning(result.message)
    elif result.requested:
        node.get_logger().info(result.message)
    return result
