"""Physical parameters of the pendulum-driven spherical robot (PDSR); its actuator limits are
the driver's :class:`pdsr_driver.config.ActuatorLimits` (``actuator.*``), imported here.

Conventions (docs/driver-contract.md, docs/model-notes.md#conventions): SI units, angles in
radians. The plane axis ``i`` points uphill, ``j`` is the plane normal; ``x = x0 + rho*phi``
is the position along the plane; ``theta`` is the pendulum angle from the plane normal, so the
pendulum's angle from the vertical is ``alpha + theta``.

The defaults are the reference set of docs/model-notes.md#reference-parameters (the paper gives
none): a small robot with most of its mass in the pendulum, ``M = 2 kg``, ``r_G = 0.068 m``,
climb limit 42.8 deg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from pdsr_common.parameter_schema import (
    POSITIVE,
    check_fields,
    from_parameters,
    parameter,
    specs_of,
)
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_driver.config import ActuatorLimits

DEFAULT_SHELL_MASS = 0.3
"""m_s [kg]."""
DEFAULT_PENDULUM_MASS = 1.7
"""m_p [kg]."""
DEFAULT_SHELL_RADIUS = 0.10
"""rho [m]."""
DEFAULT_PENDULUM_LENGTH = 0.08
"""r [m], distance from the shell centre to the pendulum mass."""
THIN_SHELL_INERTIA_FACTOR = 2.0 / 3.0
"""I_A = (2/3) m_s rho^2 for a thin spherical shell."""
DEFAULT_SHELL_INERTIA = THIN_SHELL_INERTIA_FACTOR * DEFAULT_SHELL_MASS * DEFAULT_SHELL_RADIUS**2
"""I_A about the shell centre [kg m^2] (0.002)."""
DEFAULT_INITIAL_POSITION = 1.0
"""x0 [m]."""
STANDARD_GRAVITY = 9.81
"""g [m/s^2]."""


@dataclass(frozen=True)
class RobotParameters:
    """Mechanical parameters of the PDSR (``robot.*``); validated once on construction.

    Raises ``ValueError`` naming the parameter (its ROS name, e.g. ``robot.shell_mass``) for
    nonpositive masses, radius, length, inertia or gravity, ``r >= rho``, or a non-finite value.
    """

    PARAMETER_PREFIX: ClassVar[str] = "robot."

    shell_mass: float = parameter(DEFAULT_SHELL_MASS, "shell mass m_s", "kg", **POSITIVE)
    pendulum_mass: float = parameter(DEFAULT_PENDULUM_MASS, "pendulum mass m_p", "kg",
                                     **POSITIVE)
    shell_radius: float = parameter(DEFAULT_SHELL_RADIUS, "shell radius rho", "m", **POSITIVE)
    pendulum_length: float = parameter(
        DEFAULT_PENDULUM_LENGTH, "pendulum length r (shell centre to pendulum mass), must be "
        "< rho", "m", **POSITIVE)
    shell_inertia: float = parameter(DEFAULT_SHELL_INERTIA,
                                     "shell moment of inertia I_A about its centre", "kg m^2",
                                     **POSITIVE)
    initial_position: float = parameter(DEFAULT_INITIAL_POSITION,
                                        "initial position x0 along the plane (x = x0 + rho phi)",
                                        "m")
    gravity: float = parameter(STANDARD_GRAVITY, "gravitational acceleration g", "m/s^2",
                               **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.pendulum_length >= self.shell_radius:
            raise ValueError(
                f"parameter 'robot.pendulum_length' (r = {self.pendulum_length!r} m) must be "
                f"smaller than robot.shell_radius (rho = {self.shell_radius!r} m): the pendulum "
                "is inside the shell"
            )

    @property
    def total_mass(self) -> float:
        """M = m_s + m_p [kg]."""
        return self.shell_mass + self.pendulum_mass

    @property
    def mass_centre_radius(self) -> float:
        """r_G = m_p r / M [m], distance of the robot's mass centre from the shell centre."""
        return self.pendulum_mass * self.pendulum_length / self.total_mass

    @property
    def contact_inertia(self) -> float:
        """I_C = I_A + m_s rho^2 [kg m^2], the shell about the contact point."""
        return self.shell_inertia + self.shell_mass * self.shell_radius**2

    @property
    def phi_inertia(self) -> float:
        """J = I_C + m_p rho^2 [kg m^2], the phi-phi entry of the mass matrix."""
        return self.contact_inertia + self.pendulum_mass * self.shell_radius**2

    @property
    def theta_inertia(self) -> float:
        """b = m_p r^2 [kg m^2], the theta-theta entry of the mass matrix."""
        return self.pendulum_mass * self.pendulum_length**2

    @property
    def climb_limit(self) -> float:
        """Steepest climbable slope asin(r_G / rho) [rad] (pendulum horizontal at equilibrium)."""
        return math.asin(self.mass_centre_radius / self.shell_radius)

    def theta_equilibrium(self, alpha: float) -> float:
        """theta_e = asin(rho / r_G sin(alpha)) - alpha [rad] (paper eq 15).

        Raises ``ValueError`` naming the slope and the climb limit when ``|alpha|`` exceeds it.
        """
        ratio = self.shell_radius / self.mass_centre_radius * math.sin(alpha)
        if abs(ratio) > 1.0:
            raise ValueError(
                f"slope alpha = {alpha!r} rad ({math.degrees(alpha):.2f} deg) is beyond the climb "
                f"limit {self.climb_limit:.6f} rad ({math.degrees(self.climb_limit):.2f} deg) of "
                "the robot: no equilibrium exists"
            )
        return math.asin(ratio) - alpha

    def holding_torque(self, alpha: float) -> float:
        """Torque holding the robot at rest on slope ``alpha``: M g rho sin(alpha) [N m]."""
        return self.total_mass * self.gravity * self.shell_radius * math.sin(alpha)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> RobotParameters:
        """Build from a flat ``{"robot.shell_mass": ..., ...}`` mapping (missing -> defaults)."""
        return from_parameters(cls, values)


ROBOT_PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(RobotParameters)
"""Specs of the ``robot.*`` parameters (config/robot.yaml)."""

ACTUATOR_PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(ActuatorLimits)
"""Specs of the ``actuator.*`` parameters (config/robot.yaml)."""

PARAMETER_SPECS: tuple[ParameterSpec, ...] = ROBOT_PARAMETER_SPECS + ACTUATOR_PARAMETER_SPECS
"""All parameters of this module."""
