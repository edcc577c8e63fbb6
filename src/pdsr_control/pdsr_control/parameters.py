"""Controller configuration: one frozen dataclass, built from flat ``{name: value}`` mappings.

Parameter names (the keys of ``config/tsmc.yaml`` under ``/**: ros__parameters``) and their
defaults, units and ranges are declared once, on the fields of :class:`ControllerConfig` and of
its groups (``model.*``, ``tsmc.*``, ``smc.*``, ``position_hold.*``, ``output.*``;
:mod:`pdsr_common.parameter_schema`): the paper's gains and the reference robot of
docs/model-notes.md. ``ControllerConfig.from_parameters`` validates once (ranges per field,
then the cross-field checks) and raises ``ValueError`` naming the parameter.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

from pdsr_common.parameter_schema import (
    check_fields,
    from_parameters,
    group,
    parameter,
    shared,
    specs_of,
    to_parameters,
)
from pdsr_common.parameter_spec import ParameterSpec, ParameterValue
from pdsr_common.run_parameters import CONTROL_RATE_HZ, MODE, REALTIME_SPECS

from pdsr_control.controller_base import Discretization, OutputLimits
from pdsr_control.controller_model import ControllerModel
from pdsr_control.delay_compensation import DelayCompensation
from pdsr_control.plugins import BUILT_IN, controller_names, load_plugin, refuse_options
from pdsr_control.position_hold import PositionHoldConfig
from pdsr_control.smc import SmcGains
from pdsr_control.tsmc import TsmcGains

CONTROLLER_CHOICES = controller_names()
"""``tsmc``, ``smc`` and every plug-in of the ``pdsr_control.controllers`` entry points."""
DEFAULT_GAP_THRESHOLD = 10
"""Missing samples tolerated before the node treats the stream as interrupted."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a controller and the controller node need (see :data:`PARAMETER_SPECS`).

    Attributes:
        controller: ``"tsmc"`` (paper), ``"smc"`` (baseline) or a registered plug-in
            (:mod:`pdsr_control.plugins`).
        control_rate_hz: control rate [Hz] (run-wide); the observer and the position-hold
            filter integrate with ``1 / control_rate_hz``.
        model: the controller's robot model (``model.*``).
        tsmc: TSMC gains (``tsmc.*``).
        smc: SMC gains (``smc.*``).
        boundary_width: ``boundary_layer.width``; 0 = the paper's discontinuous ``sign``.
        position_hold: outer loop (``position_hold.*``), off by default.
        limits: output saturation (``output.torque_min/max``) [N m].
        gap_threshold: missing samples (seq) tolerated before an observer reset (node only).
        discretization: ``discretization`` (explicit = the paper),
            ``implicit.disturbance_prediction``, ``implicit.disturbance_filter_hz``,
            ``implicit.velocity_filter_hz`` and ``implicit.sampled_surface``; fixed at start.
        delay_compensation: ``delay_compensation.*`` (implicit TSMC; off by default); fixed
            at start.
        plugin_gains: a plug-in's own parameters (its ``config_class``); None for the TSMC
            and the SMC (their gains are ``tsmc``/``smc``).
    """

    PARAMETER_PREFIX: ClassVar[str] = ""

    controller: str = parameter("tsmc", "control law: 'tsmc' (paper), 'smc' (baseline) or a "
                                "registered plug-in (docs/controllers.md)",
                                choices=CONTROLLER_CHOICES)
    control_rate_hz: float = shared(CONTROL_RATE_HZ)
    model: ControllerModel = group(ControllerModel)
    tsmc: TsmcGains = group(TsmcGains)
    smc: SmcGains = group(SmcGains)
    boundary_width: float = parameter(
        0.0, "boundary layer of sign(): sat(x/width); 0 = off (paper)",
        name="boundary_layer.width", min_value=0.0, read_only=False)
    position_hold: PositionHoldConfig = group(PositionHoldConfig)
    limits: OutputLimits = group(OutputLimits)
    gap_threshold: int = parameter(DEFAULT_GAP_THRESHOLD,
                                   "missing samples tolerated before the observer is reset",
                                   "samples", min_value=0, read_only=False)
    discretization: Discretization = group(Discretization)
    delay_compensation: DelayCompensation = group(DelayCompensation)
    plugin_gains: Any = field(default=None)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.discretization.sampled_surface and self.controller != "tsmc":
            raise ValueError("parameter 'implicit.sampled_surface' applies to the TSMC only "
                             f"(the {self.controller} has no terminal surface)")
        if self.delay_compensation.enabled:
            if self.controller != "tsmc" or not self.discretization.implicit:
                raise ValueError("parameter 'delay_compensation.periods' != 0 needs controller "
                                 "'tsmc' with discretization 'implicit'")
            if self.position_hold.enabled:
                raise ValueError("parameter 'delay_compensation.periods' != 0 and "
                                 "position_hold.enabled exclude each other (the prediction "
                                 "does not cover the outer loop)")
        if self.boundary_width > 0.0 and self.discretization.implicit:
            raise ValueError("parameter 'boundary_layer.width' must be 0 with discretization "
                             "'implicit' (the implicit law replaces sign() by a projection)")
        nyquist = 0.5 * self.control_rate_hz
        for name in ("disturbance_filter_hz", "velocity_filter_hz"):
            cutoff = getattr(self.discretization, name)
            if cutoff > 0.0 and self.controller != "tsmc" and name == "disturbance_filter_hz":
                raise ValueError(f"parameter 'implicit.{name}' > 0 applies to the TSMC only "
                                 f"(the {self.controller} estimates no disturbance)")
            if (cutoff > 0.0 and self.controller == "tsmc"
                    and not self.discretization.disturbance_prediction):
                raise ValueError(f"parameter 'implicit.{name}' > 0 needs "
                                 "implicit.disturbance_prediction true for the TSMC (the "
                                 "filters act on its prediction)")
            if not cutoff < nyquist:
                raise ValueError(
                    f"parameter 'implicit.{name}' ({cutoff} Hz) must be below half the "
                    f"control rate ({nyquist} Hz): a cutoff above it filters nothing")

    @property
    def control_period(self) -> float:
        """``Ts = 1 / control_rate_hz`` [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def gains(self) -> Any:
        """The running law's gains: ``tsmc``, ``smc`` or ``plugin_gains``."""
        if self.controller == "tsmc":
            return self.tsmc
        if self.controller == "smc":
            return self.smc
        return self.plugin_gains

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Build from a flat mapping (keys of other components ignored, missing keys take
        defaults); a plug-in's own parameters are read too."""
        config = from_parameters(cls, values)
        if config.controller in BUILT_IN:
            return config
        plugin = load_plugin(config.controller)
        config = replace(config, plugin_gains=from_parameters(plugin.config_class, values))
        refuse_options(config, plugin, cls())
        return config

    def to_parameters(self) -> dict[str, ParameterValue]:
        """The flat ``{name: value}`` mapping of this configuration (inverse of from_parameters)."""
        values = to_parameters(self)
        if self.plugin_gains is not None:
            values.update(to_parameters(self.plugin_gains))
        return values

    def with_parameters(self, changes: Mapping[str, Any]) -> ControllerConfig:
        """A copy with some parameters changed, validated like at start (ValueError if refused)."""
        current = self.to_parameters()
        unknown = sorted(set(changes) - set(current))
        if unknown:
            raise ValueError(f"unknown controller parameter(s): {', '.join(unknown)}")
        return ControllerConfig.from_parameters({**current, **changes})


PARAMETER_SPECS: tuple[ParameterSpec, ...] = (*specs_of(ControllerConfig), MODE,
                                              *REALTIME_SPECS)
"""Every controller parameter with default, unit and range (declared by ``tsmc_node``): the
config's and the run-wide ``mode`` and ``realtime.*``, which only the node's process
scheduling reads (pdsr_common.node_main); a plug-in's own: :func:`plugin_parameter_specs`."""

RUNTIME_PARAMETERS = frozenset(spec.name for spec in PARAMETER_SPECS if not spec.read_only)
"""Parameters that may change while the controller runs."""



def plugin_parameter_specs(controller: str) -> tuple[ParameterSpec, ...]:
    """The parameters of plug-in ``controller`` (none for the TSMC and the SMC: theirs are in
    :data:`PARAMETER_SPECS`); ValueError for an unregistered name."""
    if controller in BUILT_IN:
        return ()
    return specs_of(load_plugin(controller).config_class)


__all__ = [
    "PARAMETER_SPECS",
    "RUNTIME_PARAMETERS",
    "ControllerConfig",
    "plugin_parameter_specs",
]
