"""Node parameter tables (no rclpy): one place for each parameter's name, default,
description and valid values, and one validation for all of them.

A node's parameters are a frozen dataclass deriving from ``ParameterTable`` whose fields are
made with ``param``::

    @dataclass(frozen=True)
    class SimConfig(ParameterTable):
        node_name: ClassVar[str] = "petcat_sim"
        state_rate_hz: float = param(250.0, "rate of /joint_states ...", low=1.0, high=250.0)

``SimConfig.specs()`` lists a ``ParamSpec`` per field (the ROS side builds its
ParameterDescriptors from them: ``petcat_runtime.ros_params``), and
``SimConfig.from_values(values)`` validates a mapping of values (types, finiteness, ranges,
choices, unknown names, then the table's cross-field ``check``), raising ``ConfigError``
naming the parameter, the bad value and what is valid. The same tables validate
``run_all.py --config`` files before any node starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import ClassVar, TypeVar

import numpy as np

_SPEC_KEY = "petcat_param"

T = TypeVar("T", bound="ParameterTable")


class ConfigError(ValueError):
    """A parameter with a bad value; the message names it and the valid values.

    ``parameter`` is the parameter's name (None for errors about the table as a whole)."""

    def __init__(self, message: str, parameter: str | None = None) -> None:
        super().__init__(message)
        self.parameter = parameter

    def scoped(self, scope: str) -> ConfigError:
        """The same error with the parameter named ``scope.parameter`` (e.g. ``brain.seed``)."""
        message = str(self)
        if self.parameter is None:
            return ConfigError(f"{scope}: {message}")
        if message.startswith(self.parameter):
            text = f"{scope}.{message}"
        else:
            text = f"{scope}.{self.parameter}: {message}"
        return ConfigError(text, parameter=f"{scope}.{self.parameter}")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: what ``param`` recorded, plus the field's name."""

    name: str
    default: object
    doc: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True
    """false: settable at runtime (``ros2 param set``)"""
    dynamic_typing: bool = False
    """true: a string or a number (the ROS type is not fixed)"""
    convert: Callable[[object], object] | None = None
    """maps an accepted string to its canonical form (e.g. 'playing' -> 'PLAYING') or raises
    ValueError with the reason; runs before the choices check"""

    @property
    def kind(self) -> type:
        """bool, int, float or str: the type of the default."""
        return type(self.default)

    @property
    def type_name(self) -> str:
        if self.dynamic_typing:
            return "string or number"
        return {bool: "bool", int: "int", float: "float", str: "string"}[self.kind]

    def valid_values(self) -> str:
        """What is valid, in words (for comments, descriptors and messages)."""
        if self.choices is not None:
            return "one of: " + ", ".join(c if c else "''" for c in self.choices)
        if self.low is not None or self.high is not None:
            return f"range {_interval(self.low, self.high)}"
        return ""


def param(default: object, doc: str, *, low: float | None = None, high: float | None = None,
          choices: tuple[str, ...] | None = None, read_only: bool = True,
          dynamic_typing: bool = False,
          convert: Callable[[object], object] | None = None) -> object:
    """A ``ParameterTable`` field: its default, one-line description and valid values."""
    if type(default) not in (bool, int, float, str):
        raise TypeError(f"parameter default {default!r} must be a bool, int, float or str")
    return field(default=default, metadata={_SPEC_KEY: {
        "doc": doc, "low": low, "high": high, "choices": choices, "read_only": read_only,
        "dynamic_typing": dynamic_typing, "convert": convert}})


def _fmt(x: float | None, missing: str) -> str:
    if x is None:
        return missing
    return str(x) if isinstance(x, int) else f"{x:g}"


def _interval(low: float | None, high: float | None) -> str:
    return f"[{_fmt(low, '-inf')}, {_fmt(high, 'inf')}]"


def _check_value(spec: ParamSpec, value: object, ros_types: bool) -> object:
    """The validated (and, for numbers, normalised) value, or ConfigError."""
    name = spec.name
    is_number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))
    if spec.dynamic_typing:
        if not (isinstance(value, str) or is_number):
            raise ConfigError(f"{name} = {value!r} must be a string or a number", name)
        if is_number:
            value = float(value) if isinstance(value, (float, np.floating)) else int(value)
    elif spec.kind is bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{name} = {value!r} must be true or false", name)
        value = bool(value)
    elif spec.kind is int:
        if not is_number or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{name} = {value!r} must be an integer", name)
        value = int(value)
    elif spec.kind is float:
        if not is_number:
            raise ConfigError(f"{name} = {value!r} must be a number", name)
        if ros_types and isinstance(value, (int, np.integer)):
            raise ConfigError(f"{name} = {value!r} must be written as a floating-point number "
                              f"({float(value)!r}): ROS 2 reads {value!r} as an integer and "
                              "the node would refuse it", name)
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value!r} must be finite", name)
    elif not isinstance(value, str):
        raise ConfigError(f"{name} = {value!r} must be a string", name)
    if spec.convert is not None and isinstance(value, str):
        try:
            value = spec.convert(value)
        except ValueError as exc:
            raise ConfigError(f"{name} = {value!r}: {exc}", name) from None
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(f"{name} = {value!r} is not one of {list(spec.choices)}", name)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and (
            spec.low is not None and value < spec.low
            or spec.high is not None and value > spec.high):
        raise ConfigError(f"{name} = {value!r} is outside {_interval(spec.low, spec.high)}",
                          name)
    return value


class ParameterTable:
    """Base of a node's parameter dataclass (``@dataclass(frozen=True)``, ``param`` fields)."""

    #: The ROS node name these parameters belong to (the section of a params file).
    node_name: ClassVar[str] = ""

    @classmethod
    def specs(cls) -> tuple[ParamSpec, ...]:
        """Every parameter, in declaration order."""
        cached = cls.__dict__.get("_specs")
        if cached is None:
            out = []
            for f in fields(cls):
                meta = f.metadata.get(_SPEC_KEY)
                if meta is None:
                    raise TypeError(f"{cls.__name__}.{f.name} is not made with param()")
                out.append(ParamSpec(name=f.name, default=f.default, **meta))
            cached = tuple(out)
            cls._specs = cached
        return cached

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(s.name for s in cls.specs())

    @classmethod
    def spec(cls, name: str) -> ParamSpec:
        for s in cls.specs():
            if s.name == name:
                return s
        raise KeyError(name)

    @classmethod
    def from_values(cls: type[T], values: Mapping[str, object], *, ros_types: bool = False,
                    scope: str | None = None) -> T:
        """Validate ``values`` (missing names take their defaults); ConfigError naming the
        parameter, the bad value and what is valid.

        ``ros_types``: also refuse what a ROS 2 node would refuse to declare (an integer
        for a floating-point parameter), for values read from a params file.
        ``scope``: name parameters ``scope.name`` in errors (e.g. the node name)."""
        try:
            unknown = sorted(set(values) - set(cls.names()))
            if unknown:
                raise ConfigError(f"unknown {cls.node_name or cls.__name__} parameters "
                                  f"{unknown}; valid: {list(cls.names())}", unknown[0])
            out = {s.name: _check_value(s, values.get(s.name, s.default), ros_types)
                   for s in cls.specs()}
            table = cls(**out)
            table.check()
        except ConfigError as exc:
            if scope is None:
                raise
            raise exc.scoped(scope) from None
        return table

    def check(self) -> None:
        """Cross-field checks, after every value passed its own: raise ConfigError."""

    def as_dict(self) -> dict[str, object]:
        return {name: getattr(self, name) for name in self.names()}

    def replaced(self: T, updates: Mapping[str, object]) -> T:
        """A validated copy with ``updates`` applied (runtime parameter changes)."""
        return type(self).from_values({**self.as_dict(), **updates})
