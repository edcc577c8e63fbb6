"""External disturbance models ``d(t)`` [rad/s^2 of the reduced model's theta_ddot].

How ``d`` enters the two-degree-of-freedom plant (matched motor torque or theta-only force) is
chosen separately: :data:`pdsr_sim.plant_model.DISTURBANCE_INJECTIONS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from pdsr_common.parameter_schema import check_fields, from_parameters, parameter, specs_of
from pdsr_common.parameter_spec import ParameterSpec

from pdsr_sim.plant_model import DEFAULT_DISTURBANCE_INJECTION, DISTURBANCE_INJECTIONS

DISTURBANCE_TYPES: tuple[str, ...] = ("paper", "none", "constant", "sinusoid")
"""``paper``: 3 + 2 sqrt(2) sin(sqrt(3) t / 2 + pi / 6); ``none``: 0; ``constant``: offset;
``sinusoid``: offset + amplitude sin(angular_frequency t + phase)."""

PAPER_OFFSET = 3.0
"""Offset of the paper's d(t) [rad/s^2]."""
PAPER_AMPLITUDE = 2.0 * math.sqrt(2.0)
"""Amplitude of the paper's d(t) [rad/s^2]."""
PAPER_ANGULAR_FREQUENCY = math.sqrt(3.0) / 2.0
"""Angular frequency of the paper's d(t) [rad/s]."""
PAPER_PHASE = math.pi / 6.0
"""Phase of the paper's d(t) [rad]."""

DisturbanceFunction = Callable[[float], float]
"""``t [s] -> d [rad/s^2]``."""


@dataclass(frozen=True)
class DisturbanceConfig:
    """Disturbance model and its injection; the sinusoid defaults are the paper's values."""

    PARAMETER_PREFIX: ClassVar[str] = "disturbance."

    type: str = parameter("paper", "external disturbance model", choices=DISTURBANCE_TYPES)
    injection: str = parameter(
        DEFAULT_DISTURBANCE_INJECTION,
        "matched: motor torque d/g(theta); theta: theta-only generalised force",
        choices=DISTURBANCE_INJECTIONS)
    offset: float = parameter(PAPER_OFFSET, "constant / sinusoid offset of d", "rad/s^2")
    amplitude: float = parameter(PAPER_AMPLITUDE, "sinusoid amplitude of d", "rad/s^2")
    angular_frequency: float = parameter(PAPER_ANGULAR_FREQUENCY,
                                         "sinusoid angular frequency of d", "rad/s")
    phase: float = parameter(PAPER_PHASE, "sinusoid phase of d", "rad")

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> DisturbanceConfig:
        """Build from a flat ``{"disturbance.type": ..., ...}`` mapping (missing -> defaults)."""
        return from_parameters(cls, values)


def sinusoid(offset: float, amplitude: float, angular_frequency: float,
             phase: float) -> DisturbanceFunction:
    """d(t) = offset + amplitude sin(angular_frequency t + phase)."""
    sin = math.sin

    def disturbance(t: float) -> float:
        return offset + amplitude * sin(angular_frequency * t + phase)

    return disturbance


def paper_disturbance() -> DisturbanceFunction:
    """The paper's d(t) = 3 + 2 sqrt(2) sin(sqrt(3) t / 2 + pi / 6)."""
    return sinusoid(PAPER_OFFSET, PAPER_AMPLITUDE, PAPER_ANGULAR_FREQUENCY, PAPER_PHASE)


def sinusoid_parameters(config: DisturbanceConfig) -> tuple[bool, float, float, float, float]:
    """``(disturbed, offset, amplitude, angular_frequency, phase)`` of ``config``: every type
    is ``offset + amplitude sin(angular_frequency t + phase)`` (``constant``: amplitude 0;
    ``none``: not disturbed). What the kernels evaluate (:func:`pdsr_sim.kernels.plant_rhs`)."""
    if config.type == "none":
        return False, 0.0, 0.0, 0.0, 0.0
    if config.type == "paper":
        return True, PAPER_OFFSET, PAPER_AMPLITUDE, PAPER_ANGULAR_FREQUENCY, PAPER_PHASE
    if config.type == "constant":
        return True, float(config.offset), 0.0, 0.0, 0.0
    return (True, float(config.offset), float(config.amplitude),
            float(config.angular_frequency), float(config.phase))


def make_disturbance(config: DisturbanceConfig) -> DisturbanceFunction | None:
    """The d(t) of ``config``, or ``None`` for ``none`` (so the integrator can skip it)."""
    if config.type == "none":
        return None
    if config.type == "paper":
        return paper_disturbance()
    if config.type == "constant":
        value = config.offset
        return lambda t: value
    return sinusoid(config.offset, config.amplitude, config.angular_frequency, config.phase)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(DisturbanceConfig)
"""Specs of the ``disturbance.*`` parameters (config/plant.yaml)."""
