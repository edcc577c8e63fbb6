"""The controller's own model of the robot: reduced dynamics ``f``, ``g`` and the reference.

These are the controller's *beliefs* about the robot (parameters ``model.*``); they may differ
from the plant's to study model mismatch. Conventions and corrections follow
docs/model-notes.md:

- ``M = m_s + m_p``, ``r_G = m_p r / M``, ``I_C = I_A + m_s rho^2``, ``J = I_C + m_p rho^2``,
  ``Delta(theta) = I_C m_p r^2 + (m_p rho r sin theta)^2``.
- Reduced model (paper eq 36, plane rotation neglected), ``theta_ddot = f + g u + d`` with the
  **corrected** sign of the gravity terms of ``f`` (docs/model-notes.md#f-sign)::

      f = [-(m_p rho r)^2 sin(th) cos(th) th_dot^2 - M g r_G J sin(alpha + th)
           + M g m_p rho^2 r sin(alpha) cos(th)] / Delta
      g = (J - m_p rho r cos(th)) / Delta        (> 0 for every theta)

- Equilibrium (eq 14-15): ``r_G sin(alpha + theta_e) = rho sin(alpha)``, so
  ``theta_e = asin(rho / r_G sin(alpha)) - alpha``, defined while
  ``sin(alpha) <= r_G / rho`` (the climb limit: pendulum horizontal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from pdsr_common.parameter_schema import POSITIVE, check_fields, parameter

CLIMB_LIMIT_MARGIN = 1e-12
"""Smallest allowed ``1 - (rho/r_G sin(alpha))^2`` for the reference derivatives (they diverge
at the climb limit, where the pendulum is horizontal)."""


@dataclass(frozen=True)
class ControllerModel:
    """Robot parameters as the controller knows them (defaults: docs/model-notes.md's reference
    set).

    Attributes:
        shell_mass: ``m_s`` [kg], > 0.
        pendulum_mass: ``m_p`` [kg], > 0.
        shell_radius: ``rho`` [m], > 0.
        pendulum_length: ``r`` [m], 0 < r < rho (the pendulum turns inside the shell).
        shell_inertia: ``I_A``, shell about its centre [kg m^2], > 0.
        gravity: ``g`` [m/s^2], > 0.
    """

    PARAMETER_PREFIX: ClassVar[str] = "model."

    shell_mass: float = parameter(0.3, "controller model: shell mass m_s", "kg",
                                  read_only=False, **POSITIVE)
    pendulum_mass: float = parameter(1.7, "controller model: pendulum mass m_p", "kg",
                                     read_only=False, **POSITIVE)
    shell_radius: float = parameter(0.10, "controller model: shell radius rho", "m",
                                    read_only=False, **POSITIVE)
    pendulum_length: float = parameter(0.08, "controller model: pendulum radius r (< rho)", "m",
                                       read_only=False, **POSITIVE)
    shell_inertia: float = parameter(0.002,
                                     "controller model: shell inertia about its centre I_A",
                                     "kg m^2", read_only=False, **POSITIVE)
    gravity: float = parameter(9.81, "controller model: gravitational acceleration", "m/s^2",
                               read_only=False, **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.pendulum_length >= self.shell_radius:
            raise ValueError(
                f"model.pendulum_length ({self.pendulum_length} m) must be smaller than "
                f"model.shell_radius ({self.shell_radius} m)"
            )
        # Derived constants, cached once (object.__setattr__: the dataclass is frozen).
        total_mass = self.shell_mass + self.pendulum_mass
        inertia_contact = self.shell_inertia + self.shell_mass * self.shell_radius**2
        coupling = self.pendulum_mass * self.shell_radius * self.pendulum_length
        derived = {
            "total_mass": total_mass,
            "mass_centre_radius": self.pendulum_mass * self.pendulum_length / total_mass,
            "inertia_contact": inertia_contact,
            "inertia_j": inertia_contact + self.pendulum_mass * self.shell_radius**2,
            "coupling": coupling,
            "delta_base": inertia_contact * self.pendulum_mass * self.pendulum_length**2,
        }
        for key, value in derived.items():
            object.__setattr__(self, key, value)

    # Derived constants, set in __post_init__ (not constructor arguments).
    total_mass: float = field(init=False, repr=False, compare=False)  # M [kg]
    mass_centre_radius: float = field(init=False, repr=False, compare=False)  # r_G [m]
    inertia_contact: float = field(init=False, repr=False, compare=False)  # I_C [kg m^2]
    inertia_j: float = field(init=False, repr=False, compare=False)  # J [kg m^2]
    coupling: float = field(init=False, repr=False, compare=False)  # m_p rho r [kg m^2]
    delta_base: float = field(init=False, repr=False, compare=False)  # I_C m_p r^2 [kg^2 m^4]

    @property
    def climb_limit(self) -> float:
        """Steepest slope the robot can hold [rad]: ``asin(r_G / rho)``."""
        return math.asin(self.mass_centre_radius / self.shell_radius)

    def holding_torque(self, alpha: float) -> float:
        """Motor torque that holds the robot at rest on slope ``alpha``: ``M g rho sin(alpha)``."""
        return self.total_mass * self.gravity * self.shell_radius * math.sin(alpha)


def _any_below(value: float, limit: float) -> bool:
    """``value < limit`` (the array form of this module, :mod:`pdsr_control.vector`, asks
    whether any element is)."""
    return value < limit


def delta(model: ControllerModel, theta: float) -> float:
    """``Delta(theta) = I_C m_p r^2 + (m_p rho r sin theta)^2`` [kg^2 m^4], always > 0."""
    coupling_sin = model.coupling * math.sin(theta)
    return model.delta_base + coupling_sin * coupling_sin


def drift(model: ControllerModel, theta: float, theta_dot: float, alpha: float) -> float:
    """Reduced-model drift ``f(theta, theta_dot; alpha)`` [rad/s^2], corrected sign.

    Args:
        model: the controller's robot parameters.
        theta: pendulum angle from the plane normal [rad].
        theta_dot: [rad/s].
        alpha: slope [rad].
    """
    sin_th = math.sin(theta)
    cos_th = math.cos(theta)
    coupling_sin = model.coupling * sin_th
    denominator = model.delta_base + coupling_sin * coupling_sin
    weight = model.total_mass * model.gravity
    numerator = (
        -model.coupling * coupling_sin * cos_th * theta_dot * theta_dot
        - weight * model.mass_centre_radius * model.inertia_j * math.sin(alpha + theta)
        + weight * model.coupling * model.shell_radius * math.sin(alpha) * cos_th
    )
    return numerator / denominator


def input_gain(model: ControllerModel, theta: float) -> float:
    """Reduced-model input gain ``g(theta) = (J - m_p rho r cos theta) / Delta`` [rad/s^2/(N m)].

    Positive for every theta because ``J > m_p rho^2 > m_p rho r``.
    """
    coupling_sin = model.coupling * math.sin(theta)
    return (model.inertia_j - model.coupling * math.cos(theta)) / (
        model.delta_base + coupling_sin * coupling_sin
    )


def equilibrium_angle(model: ControllerModel, alpha: float) -> float:
    """``theta_e(alpha) = asin(rho / r_G sin(alpha)) - alpha`` [rad] (paper eq 15).

    Raises:
        ValueError: when ``|rho / r_G sin(alpha)| > 1`` (slope beyond the climb limit).
    """
    ratio = model.shell_radius / model.mass_centre_radius * math.sin(alpha)
    if abs(ratio) > 1.0:
        raise ValueError(
            f"slope alpha = {alpha:.6g} rad ({math.degrees(alpha):.3f} deg) is beyond the climb "
            f"limit of the controller's model ({math.degrees(model.climb_limit):.3f} deg): "
            "no equilibrium angle exists"
        )
    return math.asin(ratio) - alpha


def equilibrium_reference(
    model: ControllerModel, alpha: float, alpha_dot: float, alpha_ddot: float
) -> tuple[float, float, float]:
    """``theta_e`` and its first two time derivatives from the slope and its derivatives.

    With ``c = rho / r_G``, ``w = c sin(alpha)``, ``h(alpha) = c cos(alpha) / sqrt(1 - w^2)``
    (so ``d asin(w) / d alpha = h``)::

        theta_e       = asin(w) - alpha
        theta_e_dot   = (h - 1) alpha_dot
        theta_e_ddot  = h' alpha_dot^2 + (h - 1) alpha_ddot,
        h'            = c (c^2 - 1) sin(alpha) / (1 - w^2)^(3/2)

    (``h' = [-c sin(alpha)(1 - w^2) + c^2 cos^2(alpha) w] / (1 - w^2)^(3/2)``, simplified with
    ``w = c sin(alpha)``.)

    Returns:
        ``(theta_e [rad], theta_e_dot [rad/s], theta_e_ddot [rad/s^2])``.

    Raises:
        ValueError: at or beyond the climb limit (the derivatives diverge there).
    """
    ratio_c = model.shell_radius / model.mass_centre_radius
    w = ratio_c * math.sin(alpha)
    if _any_below(1.0 - w * w, CLIMB_LIMIT_MARGIN):
        raise ValueError(
            f"slope alpha = {alpha:.6g} rad ({math.degrees(alpha):.3f} deg) is at or beyond the "
            f"climb limit of the controller's model ({math.degrees(model.climb_limit):.3f} deg)"
        )
    return equilibrium_terms(ratio_c, alpha, alpha_dot, alpha_ddot)


def equilibrium_terms(
    ratio_c: float, alpha: float, alpha_dot: float, alpha_ddot: float
) -> tuple[float, float, float]:
    """The arithmetic of :func:`equilibrium_reference` for ``c = rho / r_G = ratio_c``, without
    its climb-limit check (plain floats: the compiled batch law calls it too)."""
    sin_a = math.sin(alpha)
    w = ratio_c * sin_a
    one_minus_w2 = 1.0 - w * w
    root = math.sqrt(one_minus_w2)
    h = ratio_c * math.cos(alpha) / root
    h_prime = ratio_c * (ratio_c * ratio_c - 1.0) * sin_a / (one_minus_w2 * root)
    theta_e = math.asin(w) - alpha
    theta_e_dot = (h - 1.0) * alpha_dot
    theta_e_ddot = h_prime * alpha_dot * alpha_dot + (h - 1.0) * alpha_ddot
    return theta_e, theta_e_dot, theta_e_ddot
