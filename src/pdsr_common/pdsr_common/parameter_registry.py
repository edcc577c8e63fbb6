"""The union of every installed component's parameters, and the unknown-key check.

Config files are shared by all nodes of a run (``/**``), so a key that one node does not
declare may belong to another. The rule: **a key is refused when no installed component of the
project declares it** (nor ROS itself: ``use_sim_time``, ``qos_overrides.*``, ...). The error
is one line naming the key and the closest known name.

Each package registers its schemas as Python entry points of the group
:data:`ENTRY_POINT_GROUP` in its setup.py (``"component = package.module:SPECS"``, the object a
tuple of :class:`ParameterSpec`). pdsr_common imports no other package: it finds the installed
ones through the entry points, so a robot install without the simulator knows no ``plant.*``.
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Iterable
from importlib.metadata import entry_points

from pdsr_common.parameter_spec import ParameterSpec

ENTRY_POINT_GROUP = "pdsr.parameters"
ROS_PARAMETERS: frozenset[str] = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters every rclpy node declares itself."""
ROS_PREFIXES: tuple[str, ...] = ("qos_overrides.",)
"""Namespaces of parameters that rclpy reads itself (QoS overrides of publishers/subscribers)."""


class UnknownParameterError(ValueError):
    """A parameter that no component of the project declares."""


@functools.cache
def registered_schemas() -> dict[str, tuple[ParameterSpec, ...]]:
    """``{component: specs}`` of every installed package, sorted by component name."""
    schemas: dict[str, tuple[ParameterSpec, ...]] = {}
    for point in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda p: p.name):
        schemas[point.name] = tuple(point.load())
    return schemas


@functools.cache
def known_parameters() -> frozenset[str]:
    """Every parameter name some installed component declares."""
    return frozenset(spec.name for specs in registered_schemas().values() for spec in specs)


def unknown_parameters(names: Iterable[str], also_known: Iterable[str] = ()) -> list[str]:
    """The names that neither a registered schema, ``also_known`` nor ROS declares (sorted)."""
    known = known_parameters() | frozenset(also_known)
    return sorted(name for name in set(names)
                  if name not in known and name not in ROS_PARAMETERS
                  and not name.startswith(ROS_PREFIXES))


def check_known(names: Iterable[str], also_known: Iterable[str] = ()) -> None:
    """Raise :class:`UnknownParameterError` (one line) for names that no component declares.

    The message names each unknown key and the closest known name (``difflib``), e.g.
    ``unknown parameter 'tsmc.gama' (closest known: 'tsmc.gamma')``.
    """
    extra = frozenset(also_known)
    unknown = unknown_parameters(names, extra)
    if not unknown:
        return
    known = sorted(known_parameters() | extra)
    parts = []
    for name in unknown:
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        hint = f"closest known: '{close[0]}'" if close else "no known parameter is close"
        parts.append(f"'{name}' ({hint})")
    noun = "parameter" if len(unknown) == 1 else "parameters"
    raise UnknownParameterError(f"unknown {noun} {', '.join(parts)}; every known parameter is "
                                "listed in docs/parameters.md")
