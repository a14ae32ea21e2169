"""ROS messages as text and back: the YAML-style rendering ``petcat echo`` prints and the
YAML mapping ``petcat pub`` reads (what ``ros2 topic echo`` and ``ros2 topic pub`` do, without
``rosidl_runtime_py``, which the pip wheels do not ship)."""

from __future__ import annotations

import importlib
import re
from typing import Any

import yaml

#: "pkg/Msg", "pkg/msg/Msg"
_TYPE_NAME = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)/(?:msg/)?([A-Z][A-Za-z0-9_]*)$")
_INTEGER = ("int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "byte",
            "char", "octet")
_FLOAT = ("float", "double", "float32", "float64")


class MessageError(ValueError):
    """A type name, YAML text or field value that does not fit (the message says how)."""


def canonical_type(type_name: str) -> str:
    """``"geometry_msgs/msg/Twist"`` or ``"geometry_msgs/Twist"`` -> ``"geometry_msgs/Twist"``."""
    m = _TYPE_NAME.match(type_name.strip())
    if m is None:
        raise MessageError(f"{type_name!r} is not a message type (expected package/Message, "
                           "e.g. geometry_msgs/Twist or std_msgs/msg/String)")
    return f"{m.group(1)}/{m.group(2)}"


def looks_like_type(text: str) -> bool:
    """``"std_msgs/String"`` yes, ``"data: 1"`` no."""
    return _TYPE_NAME.match(text.strip()) is not None


def message_class(type_name: str) -> type:
    """The Python class of a ROS message type name (``"std_msgs/String"``)."""
    package, name = canonical_type(type_name).split("/")
    try:
        module = importlib.import_module(f"{package}.msg")
    except ImportError:
        raise MessageError(f"message package {package!r} is not installed "
                           f"(for {type_name})") from None
    cls = getattr(module, name, None)
    if cls is None:
        raise MessageError(f"{package} has no message {name!r}")
    return cls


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


def parse_yaml_mapping(text: str) -> dict[str, Any]:
    """``'linear: {x: 0.3}'`` -> ``{"linear": {"x": 0.3}}``; empty text is ``{}``."""
    try:
        data = yaml.safe_load(text) if text.strip() else {}
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        mark = getattr(exc, "problem_mark", None)
        where = f" at column {mark.column + 1}" if mark is not None else ""
        raise MessageError(f"bad YAML {text!r}: {problem}{where}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise MessageError(f"the message must be a YAML mapping of field: value (e.g. "
                           f"'linear: {{x: 0.3}}'), not {type(data).__name__} {data!r}")
    return data


def element_type(field_type: str) -> tuple[str, bool]:
    """``"sequence<double, 3>"`` -> ``("double", True)``, ``"geometry_msgs/Point"`` ->
    ``("geometry_msgs/Point", False)``: the element type and whether the field is an array."""
    if field_type.startswith("sequence<") and field_type.endswith(">"):
        return re.sub(r",\s*\d+$", "", field_type[len("sequence<"):-1]), True
    array = re.match(r"^(.*)\[\d*\]$", field_type)
    if array:
        return array.group(1), True
    return field_type, False


def _convert(value: Any, field_type: str, where: str) -> Any:
    base, is_array = element_type(field_type)
    if is_array:
        if not isinstance(value, (list, tuple)):
            raise MessageError(f"{where}: expected a list for {field_type}, got {value!r}")
        return [_convert(v, base, f"{where}[{i}]") for i, v in enumerate(value)]
    if base == "boolean":
        if not isinstance(value, bool):
            raise MessageError(f"{where}: expected true or false, got {value!r}")
        return value
    if base in _INTEGER:
        if isinstance(value, bool) or not isinstance(value, int):
            raise MessageError(f"{where}: expected an integer ({base}), got {value!r}")
        return bytes([value]) if base in ("byte", "octet") else value
    if base in _FLOAT:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise MessageError(f"{where}: expected a number ({base}), got {value!r}")
        return float(value)
    if base.startswith(("string", "wstring")):
        if not isinstance(value, str):
            raise MessageError(f"{where}: expected a string, got {value!r} (quote it)")
        return value
    return value


def fill_message(msg: Any, values: dict[str, Any], where: str = "") -> Any:
    """Set ``msg``'s fields from a mapping (nested mappings for nested messages, lists of
    mappings for message arrays); unknown fields and wrong types raise ``MessageError``."""
    fields = msg.get_fields_and_field_types()
    name = type(msg).__name__
    for key, value in values.items():
        path = f"{where}{key}"
        if key not in fields:
            raise MessageError(f"{name} has no field {path!r}; its fields: "
                               f"{', '.join(fields)}")
        field_type = fields[key]
        element, is_array = element_type(field_type)
        if "/" in element:  # a nested message or an array of them
            cls = message_class(element)
            if not is_array:
                if not isinstance(value, dict):
                    raise MessageError(f"{path}: expected a mapping for {field_type}, got "
                                       f"{value!r}")
                fill_message(getattr(msg, key), value, f"{path}.")
                continue
            if not isinstance(value, list):
                raise MessageError(f"{path}: expected a list of {element}, got "
                                   f"{value!r}")
            value = [fill_message(cls(), v if isinstance(v, dict) else _not_a_mapping(
                v, f"{path}[{i}]"), f"{path}[{i}].") for i, v in enumerate(value)]
        else:
            value = _convert(value, field_type, path)
        try:
            setattr(msg, key, value)
        except (AssertionError, TypeError, ValueError) as exc:
            raise MessageError(f"{path}: {value!r} does not fit {field_type} ({exc})") from None
    return msg


def _not_a_mapping(value: Any, where: str) -> dict:
    raise MessageError(f"{where}: expected a mapping, got {value!r}")
