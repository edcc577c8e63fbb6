"""ROS messages as ``ros2 topic echo`` prints them: YAML of the fields in declaration order.

Plain Python over the rosidl-generated classes (``get_fields_and_field_types`` and the field
attributes); no rclpy node or process is needed. Arrays (numpy or ``array.array``) become lists,
nested messages nested mappings, as in ``rosidl_runtime_py.message_to_yaml``, which the PyPI
wheels do not ship.
"""

from __future__ import annotations

import array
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


def to_plain(value: Any) -> Any:
    """A message, array or scalar as plain Python (dicts in field order, lists, scalars)."""
    if is_message(value):
        return {name: to_plain(getattr(value, name))
                for name in type(value).get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, array.array):
        return value.tolist()
    if hasattr(value, "tolist") and not isinstance(value, (str, int, float, bool)):
        return value.tolist()  # numpy arrays and numpy scalars
    if isinstance(value, (list, tuple)):
        return [to_plain(item) for item in value]
    return value


def message_to_yaml(message: Any) -> str:
    """Block-style YAML of ``message`` (a message or a field value), ending in a newline."""
    return yaml.dump(to_plain(message), Dumper=_OrderedDumper, default_flow_style=False,
                     allow_unicode=True, width=sys.maxsize, sort_keys=False)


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


def format_echo(message: Any, field: Sequence[str] | None = None) -> str:
    """One ``ros2 topic echo`` record: the YAML (or the raw field value) and ``---``."""
    value = get_field(message, field) if field else message
    if not is_message(value):
        return f"{to_plain(value)}\n---\n"
    return message_to_yaml(value) + "---\n"
