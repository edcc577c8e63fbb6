"""Declare ROS 2 parameters from :class:`ParameterSpec` lists (the only ROS part of config)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from pdsr_common.parameter_registry import check_known
from pdsr_common.parameter_spec import ParameterSpec, ParameterValue
from pdsr_common.rclpy_compat import parameter_overrides


class ParameterError(ValueError):
    """A parameter value that a node refuses at start."""


def _descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    unit = f" [{spec.unit}]" if spec.unit else ""
    descriptor = ParameterDescriptor(
        description=f"{spec.description}{unit}",
        additional_constraints=f"allowed: {spec.range_text()}",
        read_only=spec.read_only,
        dynamic_typing=isinstance(spec.default, float),
    )
    # rclpy enforces closed ranges itself; open-ended ones are checked by ParameterSpec.validate.
    if spec.min_value is not None and spec.max_value is not None and not spec.min_exclusive:
        if isinstance(spec.default, float):
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(spec.min_value), to_value=float(spec.max_value))
            ]
        elif isinstance(spec.default, int) and not isinstance(spec.default, bool):
            descriptor.integer_range = [
                IntegerRange(from_value=int(spec.min_value), to_value=int(spec.max_value), step=1)
            ]
    return descriptor


def declare_parameters(node: Node, specs: Sequence[ParameterSpec]) -> dict[str, ParameterValue]:
    """Declare every spec on ``node`` and return the validated values.

    Raises :class:`ParameterError` naming the parameter and its allowed range when a
    value given at start (``--params-file`` or ``-p``) is refused, and naming the key and the
    closest known one when a given key is declared by no component of the project
    (:func:`pdsr_common.parameter_registry.check_known`; a key of another node is fine).
    """
    values: dict[str, ParameterValue] = {}
    for spec in specs:
        try:
            node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        except Exception as error:  # rclpy raises several exception types for bad overrides
            raise ParameterError(
                f"parameter '{spec.name}': {error} (allowed: {spec.range_text()})"
            ) from None
        raw = node.get_parameter(spec.name).value
        try:
            values[spec.name] = spec.validate(raw)
        except ValueError as error:
            raise ParameterError(str(error)) from None
    refuse_unknown_overrides(node)
    return values


def refuse_unknown_overrides(node: Node) -> None:
    """Raise :class:`ParameterError` for a parameter given to ``node`` at start that no
    component of the project (nor ``node`` itself) declares.

    Where the overrides cannot be read (:func:`pdsr_common.rclpy_compat.parameter_overrides`)
    nothing is checked (the version gate said so at import).
    """
    given = parameter_overrides(node)
    if not given:
        return
    try:
        check_known(given, also_known=node.get_parameters_by_prefix(""))
    except ValueError as error:
        raise ParameterError(str(error)) from None


def on_parameter_change(
    specs: Iterable[ParameterSpec],
    apply: Callable[[dict[str, ParameterValue]], None],
) -> Callable[[list[Parameter]], SetParametersResult]:
    """Build a set-parameters callback that validates changes before ``apply`` sees them.

    ``apply`` gets the validated ``{name: value}`` of the changed parameters and may
    raise ``ValueError`` to refuse the whole change (the old values are kept).
    """
    by_name = {spec.name: spec for spec in specs}

    def callback(parameters: list[Parameter]) -> SetParametersResult:
        changed: dict[str, ParameterValue] = {}
        try:
            for parameter in parameters:
                spec = by_name.get(parameter.name)
                if spec is None:
                    continue
                changed[spec.name] = spec.validate(parameter.value)
            if changed:
                apply(changed)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    return callback
