"""ROS messages as ``ros2 topic echo`` prints them: YAML of the fields in declaration order.

Plain Python over the rosidl-generated classes (``get_fields_and_field_types`` and the field
attributes); no rclpy node or process is needed. Arrays (numpy or ``array.array``) become lists,
nested messages nested mappings, as in ``rosidl_runtime_py.message_to_yaml``, which the PyPI
wheels do not ship.
"""

from __future__ import annotations

import array
import importlib
import sys
from collections.abc import Sequence
from typing import Any

import yaml


class _OrderedDumper(yaml.SafeDumper):
    """A SafeDumper that keeps the fields' declaration order (plain dicts, no sorting)."""


def _represent_dict(dumper: yaml.SafeDumper, data: dict) -> yaml.Node:
    return dumper.represent_mapping("tag:yaml.org,2002:map", data.items())


_OrderedDumper.add_representer(dict, _represent_dict)


def is_message(value: Any) -> bool:
    """True for a rosidl-generated message instance."""
    return hasattr(type(value), "get_fields_and_field_types") and hasattr(value, "__slots__")


ELLIPSIS = "..."
"""What stands for the elements or characters cut by a truncate length (as ros2cli)."""


def to_plain(value: Any, truncate_length: int | None = None) -> Any:
    """A message, array or scalar as plain Python (dicts in field order, lists, scalars).

    ``truncate_length``: strings, byte strings and arrays longer than this keep their first
    ``truncate_length`` characters or elements and end in ``...`` (``ros2 topic echo
    --truncate-length``); only those are converted, so the work is bounded by it, not by the
    message. None: everything."""
    limit = truncate_length
    if is_message(value):
        return {name: to_plain(getattr(value, name), limit)
                for name in type(value).get_fields_and_field_types()}
    if isinstance(value, str):
        return value if limit is None or len(value) <= limit else value[:limit] + ELLIPSIS
    cut = limit is not None and _is_sized_array(value) and len(value) > limit
    if cut:
        value = value[:limit]
    if isinstance(value, (bytes, bytearray)):
        plain = list(value)
    elif isinstance(value, array.array):
        plain = value.tolist()
    elif hasattr(value, "tolist") and not isinstance(value, (int, float, bool)):
        plain = value.tolist()  # numpy arrays and numpy scalars
    elif isinstance(value, (list, tuple)):
        plain = [to_plain(item, limit) for item in value]
    else:
        return value
    return [*plain, ELLIPSIS] if cut else plain


def _is_sized_array(value: Any) -> bool:
    """An array field value (bytes, array.array, numpy array, list, tuple)."""
    if isinstance(value, (bytes, bytearray, array.array, list, tuple)):
        return True
    return hasattr(value, "tolist") and getattr(value, "ndim", 0) > 0


def message_to_yaml(message: Any, truncate_length: int | None = None) -> str:
    """Block-style YAML of ``message`` (a message or a field value), ending in a newline."""
    return yaml.dump(to_plain(message, truncate_length), Dumper=_OrderedDumper,
                     default_flow_style=False, allow_unicode=True, width=sys.maxsize,
                     sort_keys=False)


def get_field(message: Any, path: Sequence[str]) -> Any:
    """The field at ``path`` (e.g. ``["header", "stamp"]``); ValueError naming what exists."""
    value = message
    for depth, name in enumerate(path):
        fields = (list(type(value).get_fields_and_field_types())
                  if is_message(value) else [])
        if name not in fields:
            where = ".".join(path[:depth]) or type(message).__name__
            known = ", ".join(fields) if fields else "none (not a message)"
            raise ValueError(f"invalid field '{'.'.join(path)}': {where} has no field '{name}' "
                             f"(fields: {known})")
        value = getattr(value, name)
    return value


def format_echo(message: Any, field: Sequence[str] | None = None,
                truncate_length: int | None = None) -> str:
    """One ``ros2 topic echo`` record: the YAML (or the raw field value) and ``---``;
    ``truncate_length`` as in :func:`to_plain`."""
    value = get_field(message, field) if field else message
    if not is_message(value):
        return f"{to_plain(value, truncate_length)}\n---\n"
    return message_to_yaml(value, truncate_length) + "---\n"


def _element_type(field_type: str) -> str:
    """``sequence<pkg/Type, 5>`` / ``pkg/Type[3]`` / ``double`` -> ``pkg/Type`` / ``double``."""
    if field_type.startswith("sequence<"):
        field_type = field_type[len("sequence<"):-1].split(",")[0]
    return field_type.split("[")[0].strip()


FLOAT_TYPES = ("float", "double")
"""rosidl primitive types that take a YAML integer as a float (``theta: 1``)."""
INTEGER_RANGES = {
    "byte": (0, 255), "octet": (0, 255), "uint8": (0, 255),
    "int8": (-2**7, 2**7 - 1), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}
"""Value ranges of the rosidl integer types (``byte``/``octet`` become a ``bytes`` of one).
Jazzy's generated setters check nothing unless ROS_PYTHON_CHECK_FIELDS is set, so the values
are checked here."""


BYTE_TYPES = ("byte", "octet")


def check_primitive(element: str, value: Any) -> Any:
    """``value`` as a field of the primitive ``element`` type; ValueError saying why not."""
    if element in FLOAT_TYPES:
        if _is_int(value):
            return float(value)
        if not isinstance(value, float):
            raise ValueError(f"{value!r} is not a number")
        return value
    if element in INTEGER_RANGES:
        low, high = INTEGER_RANGES[element]
        if not _is_int(value):
            raise ValueError(f"{value!r} is not an integer")
        if not low <= value <= high:
            raise ValueError(f"{value} is outside [{low}, {high}]")
        return bytes([value]) if element in BYTE_TYPES else value
    if element in ("bool", "boolean"):
        if not isinstance(value, bool):
            raise ValueError(f"{value!r} is not true or false")
        return value
    if element in ("string", "wstring") or element.startswith(("string<", "wstring<")):
        if not isinstance(value, str):
            raise ValueError(f"{value!r} is not a string")
        return value
    return value


def _message_class_of(type_name: str) -> Any:
    package, _, name = type_name.rpartition("/")
    module = importlib.import_module(f"{package.split('/')[0]}.msg")
    return getattr(module, name)


def set_message_fields(message: Any, values: Any, path: str = "") -> None:
    """Fill ``message`` from a YAML mapping (``ros2 topic pub``'s values) in place: nested
    mappings for nested messages, lists for arrays. ValueError naming the field if a key is no
    field or a value has the wrong type (the message is then partly filled: discard it)."""
    if not isinstance(values, dict):
        where = f"field '{path}'" if path else "the values"
        raise ValueError(f"{where} must be a mapping (YAML 'name: value'), got {values!r}")
    fields = type(message).get_fields_and_field_types()
    for name, value in values.items():
        here = f"{path}.{name}" if path else str(name)
        if name not in fields:
            raise ValueError(f"{type(message).__name__} has no field '{here}' (fields: "
                             f"{', '.join(fields) or 'none'})")
        current = getattr(message, name)
        element = _element_type(fields[name])
        if is_message(current):
            set_message_fields(current, value, here)
            continue
        if "/" in element and isinstance(value, list):
            cls = _message_class_of(element)
            items = []
            for index, item in enumerate(value):
                built = cls()
                set_message_fields(built, item, f"{here}[{index}]")
                items.append(built)
            value = items
        else:
            array = fields[name].startswith("sequence<") or "[" in fields[name]
            try:
                if array != isinstance(value, list):
                    raise ValueError(f"{value!r} is not a list" if array
                                     else f"{value!r} is a list, not one value")
                value = ([check_primitive(element, item) for item in value] if array
                         else check_primitive(element, value))
            except ValueError as error:
                raise ValueError(f"field '{here}' ({fields[name]}): {error}") from None
        try:
            setattr(message, name, value)
        except (AssertionError, TypeError, ValueError, OverflowError) as error:
            reason = (str(error).strip().splitlines() or [type(error).__name__])[0]
            raise ValueError(f"field '{here}' ({fields[name]}): {value!r} does not fit "
                             f"({reason})") from None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)
