"""Config dataclasses as parameter schemas: every parameter declared once, on its field.

A config dataclass names its namespace in ``PARAMETER_PREFIX`` (e.g. ``"robot."``) and declares
each parameter as a field::

    @dataclass(frozen=True)
    class RobotParameters:
        PARAMETER_PREFIX: ClassVar[str] = "robot."
        shell_mass: float = parameter(0.3, "shell mass m_s", "kg", min_value=0.0,
                                      min_exclusive=True)

        def __post_init__(self) -> None:
            check_fields(self)          # the ranges of the fields (from the schema)
            ...                         # cross-field rules only

Nested configs are :func:`group` fields; parameters defined elsewhere (the run-wide keys of
:mod:`pdsr_common.run_parameters`) are :func:`shared` fields. From the fields come the
:class:`ParameterSpec` list (:func:`specs_of`: ROS descriptors, ranges, docs/parameters.md), the
flat-name binding (:func:`from_parameters`, :func:`to_parameters`) and the range checks
(:func:`check_fields`). Adding a parameter is one edit: one field (then regenerate
docs/parameters.md: ``python -m pdsr_common.parameter_docs --write docs/parameters.md``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from pdsr_common.parameter_registry import check_known
from pdsr_common.parameter_spec import ParameterSpec, ParameterValue

PREFIX_ATTRIBUTE = "PARAMETER_PREFIX"
POSITIVE: Mapping[str, Any] = MappingProxyType({"min_value": 0.0, "min_exclusive": True})
"""``**POSITIVE`` in :func:`parameter`: the range ``(0, inf]`` of a gain, mass, rate, ..."""
_SPEC = "pdsr_common.spec"
_GROUP = "pdsr_common.group"


@dataclasses.dataclass(frozen=True)
class _FieldParameter:
    """What :func:`parameter` stores on a field; the name comes from the class prefix."""

    description: str
    unit: str
    name: str | None
    min_value: float | None
    max_value: float | None
    min_exclusive: bool
    choices: tuple[str, ...]
    read_only: bool


def parameter(default: ParameterValue, description: str, unit: str = "", *,
              name: str | None = None, min_value: float | None = None,
              max_value: float | None = None, min_exclusive: bool = False,
              choices: tuple[str, ...] = (), read_only: bool = True) -> Any:
    """A dataclass field that is a parameter.

    Its flat name is the class's ``PARAMETER_PREFIX`` + the field name, unless ``name`` is given
    (the full flat name, e.g. ``smc.lambda`` for the field ``lambda_``). ``read_only``: fixed
    for a run (the default); ``False`` lets a node change it at run time.
    """
    meta = _FieldParameter(description, unit, name, min_value, max_value, min_exclusive,
                           tuple(choices), read_only)
    return dataclasses.field(default=default, metadata={_SPEC: meta})


def shared(spec: ParameterSpec) -> Any:
    """A field bound to a parameter defined once elsewhere (name, default and range of ``spec``)."""
    return dataclasses.field(default=spec.default, metadata={_SPEC: spec})


def group(cls: type) -> Any:
    """A field holding a nested config dataclass (its parameters use its own prefix)."""
    return dataclasses.field(default_factory=cls, metadata={_GROUP: cls})


def _field_spec(cls: type, f: dataclasses.Field) -> ParameterSpec:
    meta = f.metadata[_SPEC]
    if isinstance(meta, ParameterSpec):
        return meta
    name = meta.name or getattr(cls, PREFIX_ATTRIBUTE) + f.name
    return ParameterSpec(name=name, default=f.default, description=meta.description,
                         unit=meta.unit, min_value=meta.min_value, max_value=meta.max_value,
                         min_exclusive=meta.min_exclusive, choices=meta.choices,
                         read_only=meta.read_only)


@functools.cache
def _own_fields(cls: type) -> tuple[tuple[str, ParameterSpec], ...]:
    """``(attribute, spec)`` of the parameter fields declared directly on ``cls``."""
    return tuple((f.name, _field_spec(cls, f)) for f in dataclasses.fields(cls)
                 if _SPEC in f.metadata)


@functools.cache
def _bindings(cls: type) -> tuple[tuple[tuple[str, ...], ParameterSpec], ...]:
    """``(attribute path, spec)`` of every parameter of ``cls`` and its groups, in field order."""
    out: list[tuple[tuple[str, ...], ParameterSpec]] = []
    for f in dataclasses.fields(cls):
        if _SPEC in f.metadata:
            out.append(((f.name,), _field_spec(cls, f)))
        elif _GROUP in f.metadata:
            out += [((f.name, *path), spec) for path, spec in _bindings(f.metadata[_GROUP])]
    names = [spec.name for _, spec in out]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise TypeError(f"{cls.__name__}: parameter(s) declared twice: {', '.join(duplicates)}")
    return tuple(out)


def specs_of(cls: type) -> tuple[ParameterSpec, ...]:
    """Every parameter of the config class ``cls`` (with its groups), in field order."""
    return tuple(spec for _, spec in _bindings(cls))


def check_fields(obj: Any) -> None:
    """Validate the parameter fields of ``obj`` (not its groups) against their specs.

    For ``__post_init__``: raises ``ValueError`` naming the parameter and its allowed range;
    an integer given for a float parameter is stored as a float.
    """
    for attribute, spec in _own_fields(type(obj)):
        value = getattr(obj, attribute)
        checked = spec.validate(value)
        if type(checked) is not type(value):
            object.__setattr__(obj, attribute, checked)


def from_parameters(cls: type, values: Mapping[str, Any]) -> Any:
    """Build ``cls`` from a flat ``{name: value}`` mapping; missing names take the defaults.

    Names of other components are ignored; a name that no component of the project declares
    is refused (:func:`pdsr_common.parameter_registry.check_known`: one line naming it and the
    closest known name). Raises ``ValueError`` naming the first bad parameter.
    """
    check_known(values, also_known=(spec.name for spec in specs_of(cls)))
    return _build(cls, values)


def _build(cls: type, values: Mapping[str, Any]) -> Any:
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if _SPEC in f.metadata:
            spec = _field_spec(cls, f)
            if spec.name in values:
                kwargs[f.name] = spec.validate(values[spec.name])
        elif _GROUP in f.metadata:
            kwargs[f.name] = _build(f.metadata[_GROUP], values)
    return cls(**kwargs)


def to_parameters(obj: Any) -> dict[str, ParameterValue]:
    """The flat ``{name: value}`` mapping of a config (inverse of :func:`from_parameters`)."""
    out: dict[str, ParameterValue] = {}
    for path, spec in _bindings(type(obj)):
        value = obj
        for attribute in path:
            value = getattr(value, attribute)
        out[spec.name] = value
    return out
