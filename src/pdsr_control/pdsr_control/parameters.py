"""Controller configuration: one frozen dataclass, built from flat ``{name: value}`` mappings.

Parameter names (the keys of ``config/tsmc.yaml`` under ``/**: ros__parameters``) are listed in
:data:`PARAMETER_SPECS`; their defaults are the dataclass defaults (one place), i.e. the paper's
gains and the model-notes reference robot. ``ControllerConfig.from_parameters`` validates once
(ranges per spec, then the cross-field checks of the dataclasses) and raises ``ValueError``
naming the parameter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from pdsr_common.parameter_spec import ParameterSpec, ParameterValue, resolve_parameters

from pdsr_control.controller_base import DISCRETIZATIONS, Discretization, OutputLimits
from pdsr_control.controller_model import MODEL_FIELDS, ControllerModel
from pdsr_control.position_hold import PositionHoldConfig
from pdsr_control.smc import SmcGains
from pdsr_control.tsmc import TsmcGains

CONTROLLER_CHOICES = ("tsmc", "smc")
DEFAULT_CONTROL_RATE_HZ = 1000.0
DEFAULT_GAP_THRESHOLD = 10
"""Missing samples tolerated before the node treats the stream as interrupted."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a controller and the controller node need (see :data:`PARAMETER_SPECS`).

    Attributes:
        controller: ``"tsmc"`` (paper) or ``"smc"`` (baseline).
        control_rate_hz: control rate [Hz]; the observer and the position-hold filter integrate
            with ``1 / control_rate_hz``.
        model: the controller's robot model (``model.*``).
        tsmc: TSMC gains (``tsmc.*``).
        smc: SMC gains (``smc.*``).
        boundary_width: ``boundary_layer.width``; 0 = the paper's discontinuous ``sign``.
        position_hold: outer loop (``position_hold.*``), off by default.
        limits: output saturation (``output.torque_min/max``) [N m].
        gap_threshold: missing samples (seq) tolerated before an observer reset (node only).
        discretization: ``discretization`` (explicit = the paper) and
            ``implicit.disturbance_prediction``; fixed at start.
    """

    controller: str = "tsmc"
    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    model: ControllerModel = field(default_factory=ControllerModel)
    tsmc: TsmcGains = field(default_factory=TsmcGains)
    smc: SmcGains = field(default_factory=SmcGains)
    boundary_width: float = 0.0
    position_hold: PositionHoldConfig = field(default_factory=PositionHoldConfig)
    limits: OutputLimits = field(default_factory=OutputLimits)
    gap_threshold: int = DEFAULT_GAP_THRESHOLD
    discretization: Discretization = field(default_factory=Discretization)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLER_CHOICES:
            raise ValueError(
                f"parameter 'controller' = {self.controller!r} is not one of {CONTROLLER_CHOICES}"
            )
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0.0):
            raise ValueError(f"parameter 'control_rate_hz' must be > 0, got {self.control_rate_hz}")
        if not (math.isfinite(self.boundary_width) and self.boundary_width >= 0.0):
            raise ValueError(
                f"parameter 'boundary_layer.width' must be >= 0, got {self.boundary_width}"
            )
        if self.gap_threshold < 0:
            raise ValueError(f"parameter 'gap_threshold' must be >= 0, got {self.gap_threshold}")
        if self.boundary_width > 0.0 and self.discretization.implicit:
            raise ValueError("parameter 'boundary_layer.width' must be 0 with discretization "
                             "'implicit' (the implicit law replaces sign() by a projection)")

    @property
    def control_period(self) -> float:
        """``Ts = 1 / control_rate_hz`` [s]."""
        return 1.0 / self.control_rate_hz

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> ControllerConfig:
        """Build from a flat mapping (unknown keys ignored, missing keys take defaults)."""
        resolved = resolve_parameters(PARAMETER_SPECS, values)
        return _build(resolved)

    def to_parameters(self) -> dict[str, ParameterValue]:
        """The flat ``{name: value}`` mapping of this configuration (inverse of from_parameters)."""
        out: dict[str, ParameterValue] = {}
        for name, (group, attribute) in _BINDINGS.items():
            owner = self if group is None else getattr(self, group)
            out[name] = getattr(owner, attribute)
        return out

    def with_parameters(self, changes: Mapping[str, Any]) -> ControllerConfig:
        """A copy with some parameters changed, validated like at start (ValueError if refused)."""
        unknown = sorted(set(changes) - set(_BINDINGS))
        if unknown:
            raise ValueError(f"unknown controller parameter(s): {', '.join(unknown)}")
        return ControllerConfig.from_parameters({**self.to_parameters(), **changes})


# parameter name -> (attribute of ControllerConfig holding the sub-config or None, attribute)
_BINDINGS: dict[str, tuple[str | None, str]] = {
    "controller": (None, "controller"),
    "control_rate_hz": (None, "control_rate_hz"),
    "gap_threshold": (None, "gap_threshold"),
    "boundary_layer.width": (None, "boundary_width"),
    "discretization": ("discretization", "method"),
    "implicit.disturbance_prediction": ("discretization", "disturbance_prediction"),
    **{f"model.{name}": ("model", name) for name in MODEL_FIELDS},
    **{f"tsmc.{f.name}": ("tsmc", f.name) for f in fields(TsmcGains)},
    "smc.lambda": ("smc", "lambda_"),
    "smc.switching_gain": ("smc", "switching_gain"),
    "smc.tau": ("smc", "tau"),
    **{f"position_hold.{f.name}": ("position_hold", f.name) for f in fields(PositionHoldConfig)},
    "output.torque_min": ("limits", "torque_min"),
    "output.torque_max": ("limits", "torque_max"),
}


def _build(values: Mapping[str, ParameterValue]) -> ControllerConfig:
    groups: dict[str | None, dict[str, Any]] = {}
    for name, (group, attribute) in _BINDINGS.items():
        groups.setdefault(group, {})[attribute] = values[name]
    return ControllerConfig(
        model=ControllerModel(**groups["model"]),
        tsmc=TsmcGains(**groups["tsmc"]),
        smc=SmcGains(**groups["smc"]),
        position_hold=PositionHoldConfig(**groups["position_hold"]),
        limits=OutputLimits(**groups["limits"]),
        discretization=Discretization(**groups["discretization"]),
        **groups[None],
    )


_DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "controller": ("control law: 'tsmc' (paper) or 'smc' (baseline)", ""),
    "control_rate_hz": ("control rate; the observer integrates with 1/control_rate_hz", "Hz"),
    "gap_threshold": ("missing samples tolerated before the observer is reset", "samples"),
    "boundary_layer.width": ("boundary layer of sign(): sat(x/width); 0 = off (paper)", ""),
    "discretization": ("sampled law: 'explicit' (paper, explicit Euler) or 'implicit' "
                       "(backward Euler of the sliding-mode terms)", ""),
    "implicit.disturbance_prediction": ("implicit TSMC: predict the observer variable with the "
                                        "drift and the one-step-delayed disturbance estimate "
                                        "(false: y = s_n)", ""),
    "model.shell_mass": ("controller model: shell mass m_s", "kg"),
    "model.pendulum_mass": ("controller model: pendulum mass m_p", "kg"),
    "model.shell_radius": ("controller model: shell radius rho", "m"),
    "model.pendulum_length": ("controller model: pendulum radius r (< rho)", "m"),
    "model.shell_inertia": ("controller model: shell inertia about its centre I_A", "kg m^2"),
    "model.gravity": ("controller model: gravitational acceleration", "m/s^2"),
    "tsmc.k": ("observer linear gain k", "1/s"),
    "tsmc.gamma": ("observer switching gain gamma (>= |D|)", "rad/s^2"),
    "tsmc.epsilon": ("observer fractional gain epsilon", ""),
    "tsmc.p0": ("observer exponent numerator p0 (odd, < q0)", ""),
    "tsmc.q0": ("observer exponent denominator q0 (odd)", ""),
    "tsmc.alpha1": ("s2 linear gain alpha1", "1/s"),
    "tsmc.beta1": ("s2 fractional gain beta1", ""),
    "tsmc.p1": ("s1 exponent numerator p1 (odd, < q1)", ""),
    "tsmc.q1": ("s1 exponent denominator q1 (odd)", ""),
    "tsmc.p2": ("s2 exponent numerator p2 (odd, < q2)", ""),
    "tsmc.q2": ("s2 exponent denominator q2 (odd)", ""),
    "tsmc.delta": ("reaching law linear gain delta", "1/s"),
    "tsmc.mu": ("reaching law fractional gain mu", ""),
    "tsmc.tau": ("singularity-robust inverse regularisation tau", "(rad/s^2/(N m))^2"),
    "tsmc.eta": ("floor of |s1| in d/dt sig(s1)", "rad"),
    "smc.lambda": ("SMC surface slope lambda (s = e_dot + lambda e)", "1/s"),
    "smc.switching_gain": ("SMC switching gain K", "rad/s^2"),
    "smc.tau": ("SMC singularity-robust inverse regularisation tau", "(rad/s^2/(N m))^2"),
    "position_hold.enabled": ("shape the reference so the robot holds its position", ""),
    "position_hold.kp": ("theta offset per rad of shell angle error", "rad/rad"),
    "position_hold.kd": ("theta offset per rad/s of shell speed", "rad s/rad"),
    "position_hold.max_offset": ("bound of the theta offset", "rad"),
    "position_hold.filter_bandwidth": ("natural frequency of the reference filter", "rad/s"),
    "output.torque_min": ("controller output saturation, lower", "N m"),
    "output.torque_max": ("controller output saturation, upper", "N m"),
}

_READ_ONLY = frozenset(
    {"controller", "control_rate_hz", "discretization", "implicit.disturbance_prediction"}
)
_NON_NEGATIVE = frozenset(
    {"gap_threshold", "boundary_layer.width", "position_hold.kp", "position_hold.kd"}
)
_UNBOUNDED = frozenset(
    {"controller", "discretization", "implicit.disturbance_prediction", "position_hold.enabled",
     "output.torque_min", "output.torque_max"}
)


def _make_specs() -> tuple[ParameterSpec, ...]:
    defaults = ControllerConfig().to_parameters()
    specs = []
    for name in _BINDINGS:
        description, unit = _DESCRIPTIONS[name]
        default = defaults[name]
        kwargs: dict[str, Any] = {}
        if name == "controller":
            kwargs["choices"] = CONTROLLER_CHOICES
        elif name == "discretization":
            kwargs["choices"] = DISCRETIZATIONS
        elif name in _UNBOUNDED:
            pass
        elif name in _NON_NEGATIVE:
            kwargs["min_value"] = 0
        elif isinstance(default, int) and not isinstance(default, bool):
            kwargs["min_value"] = 1  # the odd exponents p_i, q_i
        else:
            kwargs.update(min_value=0.0, min_exclusive=True)
        specs.append(
            ParameterSpec(
                name=name,
                default=default,
                description=description,
                unit=unit,
                read_only=name in _READ_ONLY,
                **kwargs,
            )
        )
    return tuple(specs)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = _make_specs()
"""Every controller parameter with default, unit and range (declared by ``tsmc_node``)."""

RUNTIME_PARAMETERS = frozenset(spec.name for spec in PARAMETER_SPECS if not spec.read_only)
"""Parameters that may change while the controller runs."""

__all__ = [
    "PARAMETER_SPECS",
    "RUNTIME_PARAMETERS",
    "ControllerConfig",
]
