"""Declarative parameter specifications shared by the cores and the nodes.

A :class:`ParameterSpec` names one parameter, its default, unit, allowed range
and whether it may change at run time. The ROS-free cores build their config
dataclasses from a flat ``{name: value}`` mapping validated against the specs;
the nodes declare ROS parameters from the same specs
(:mod:`pdsr_common.ros_parameters`), so defaults and ranges live in one place.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

ParameterValue = bool | int | float | str | list


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: name, default, meaning and allowed values.

    ``min_value``/``max_value`` bound numbers (inclusive unless ``min_exclusive``);
    ``choices`` restricts strings; ``read_only`` parameters cannot change after start.
    """

    name: str
    default: ParameterValue
    description: str
    unit: str = ""
    min_value: float | None = None
    max_value: float | None = None
    min_exclusive: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False

    def range_text(self) -> str:
        """Human-readable allowed range, for error messages and descriptors."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if isinstance(self.default, bool):
            return "true or false"
        if self.min_value is None and self.max_value is None:
            return "any finite value" if _is_number(self.default) else "any value"
        low = "-inf" if self.min_value is None else repr(self.min_value)
        high = "inf" if self.max_value is None else repr(self.max_value)
        left = "(" if self.min_exclusive or self.min_value is None else "["
        return f"{left}{low}, {high}]"

    def validate(self, value: Any) -> ParameterValue:
        """Return ``value`` converted to the spec's type, or raise ``ValueError``.

        The message names the parameter and its allowed range. Integers are accepted
        for float parameters (YAML writes ``80`` for ``80.0``); nothing is clamped.
        """
        default = self.default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ValueError(f"parameter '{self.name}' must be true or false, got {value!r}")
            return value
        if isinstance(default, float) or (
            isinstance(default, int) and not isinstance(default, bool)
        ):
            # numbers.Real/Integral also admit numpy scalars (the batch studies build configs)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"parameter '{self.name}' must be a number, got {value!r}")
            if isinstance(default, int):
                if not isinstance(value, numbers.Integral) and not float(value).is_integer():
                    raise ValueError(f"parameter '{self.name}' must be an integer, got {value!r}")
                value = int(value)
            number = float(value) if isinstance(default, float) else value
            if not math.isfinite(float(number)):
                raise ValueError(f"parameter '{self.name}' must be finite, got {value!r}")
            too_low = self.min_value is not None and (
                number <= self.min_value if self.min_exclusive else number < self.min_value
            )
            too_high = self.max_value is not None and number > self.max_value
            if too_low or too_high:
                unit = f" {self.unit}" if self.unit else ""
                raise ValueError(
                    f"parameter '{self.name}' = {value!r}{unit} is outside the allowed range "
                    f"{self.range_text()}"
                )
            return number
        if isinstance(default, str):
            if not isinstance(value, str):
                raise ValueError(f"parameter '{self.name}' must be a string, got {value!r}")
            if self.choices and value not in self.choices:
                raise ValueError(
                    f"parameter '{self.name}' = {value!r} is not allowed: {self.range_text()}"
                )
            return value
        if isinstance(default, list):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"parameter '{self.name}' must be a list, got {value!r}")
            return list(value)
        raise TypeError(f"unsupported default type for parameter '{self.name}'")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def resolve_parameters(
    specs: Iterable[ParameterSpec], values: Mapping[str, Any]
) -> dict[str, ParameterValue]:
    """Validate ``values`` against ``specs`` and fill in defaults.

    Keys in ``values`` that no spec names are ignored (config files are shared between
    nodes). Raises ``ValueError`` naming the first bad parameter.
    """
    resolved: dict[str, ParameterValue] = {}
    for spec in specs:
        resolved[spec.name] = (
            spec.validate(values[spec.name]) if spec.name in values else spec.default
        )
    return resolved
