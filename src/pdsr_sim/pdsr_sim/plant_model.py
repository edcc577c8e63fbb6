"""Equations of motion of the PDSR on a variable-slope plane (ROS-free, scalar math).

Generalised coordinates ``q = (phi, theta)``; slope ``alpha(t)`` with its derivatives is an
input. All variants share the mass matrix

    [[J, a], [a, b]],  J = I_C + m_p rho^2,  b = m_p r^2,  a = m_p rho r cos(theta)

with determinant ``Delta = J b - a^2 = I_C m_p r^2 + (m_p rho r sin(theta))^2 > 0``; they differ
in the velocity/slope terms ``h = (h_phi, h_theta)``: ``M(q) q_dd + h = Q``.

Variants (``MODEL_VARIANTS``):

``full`` (default)
    The corrected model of docs/model-notes.md#rotating-plane (the shell centre sits at height
    rho in the rotating plane frame; the pendulum's relative velocity uses theta_dot + alpha_dot).
``paper``
    Eqs 12-13 of the paper exactly as printed (Lagrange equations of the paper's kinematics).
``reduced``
    Eqs 34-35: eqs 12-13 with alpha_dot = alpha_ddot = 0 (the slope rates are ignored).

Units: angles [rad], rates [rad/s], accelerations [rad/s^2], generalised forces [N m].
The motor torque enters as ``Q_phi = Q_theta = tau_m``.

The equations themselves are written once, in :mod:`pdsr_sim.kernels` (scalar ``math``,
numpy arrays over runs, and an optional numba form are derived from that one source); this
module names the variants and wraps the kernels as closures over one robot's constants.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from pdsr_sim import kernels
from pdsr_sim.robot_parameters import RobotParameters

MODEL_VARIANTS: tuple[str, ...] = ("full", "paper", "reduced")
"""Selectable model variants; ``full`` is the default."""
DEFAULT_MODEL_VARIANT = "full"

DISTURBANCE_INJECTIONS: tuple[str, ...] = ("matched", "theta")
"""How the disturbance ``d`` [rad/s^2 of theta_ddot] enters the two-degree-of-freedom plant.

``matched`` (default)
    An additive motor torque ``w = d / g(theta)`` (``Q_phi = Q_theta = tau + w``), with ``g`` the
    reduced model's input gain: the reduced model's theta_ddot then receives exactly ``+d``.
``theta``
    A theta-only generalised force ``Q_theta += d Delta(theta) / J``: with ``Q_phi`` untouched,
    the reduced model's theta_ddot then receives exactly ``+d`` as well (``dtheta_dd/dQ_theta =
    J / Delta``), but phi is driven very differently (``dphi_dd = -a d / J``).
"""
DEFAULT_DISTURBANCE_INJECTION = "matched"

AccelerationFunction = Callable[
    [float, float, float, float, float, float, float, float, float], tuple[float, float]
]
"""``(phi, theta, phi_dot, theta_dot, alpha, alpha_dot, alpha_ddot, q_phi, q_theta)
-> (phi_ddot, theta_ddot)``."""

DisturbanceForceFunction = Callable[[float, float], tuple[float, float]]
"""``(theta, d) -> (delta_q_phi, delta_q_theta)`` [N m] for a disturbance d [rad/s^2]."""


def robot_constants(params: RobotParameters) -> tuple[float, ...]:
    """The constants tuple of :func:`pdsr_sim.kernels.model_constants` for ``params``."""
    return kernels.model_constants(params.shell_mass, params.pendulum_mass, params.shell_radius,
                                   params.pendulum_length, params.shell_inertia,
                                   params.initial_position, params.gravity)


def variant_code(variant: str) -> int:
    """The kernels' integer code of ``variant``; ``ValueError`` naming the parameter if unknown."""
    if variant not in MODEL_VARIANTS:
        raise ValueError(f"parameter 'plant.model_variant' = {variant!r} is not one of "
                         f"{', '.join(MODEL_VARIANTS)}")
    return kernels.VARIANT_CODES[variant]


def injection_code(injection: str) -> int:
    """The kernels' integer code of ``injection``; ``ValueError`` naming the parameter."""
    if injection not in DISTURBANCE_INJECTIONS:
        raise ValueError(
            f"parameter 'disturbance.injection' = {injection!r} is not one of "
            f"{', '.join(DISTURBANCE_INJECTIONS)}"
        )
    return kernels.INJECTION_CODES[injection]


def make_accelerations(params: RobotParameters, variant: str = DEFAULT_MODEL_VARIANT,
                       backend: str = "python") -> AccelerationFunction:
    """Return the acceleration function of ``variant`` for ``params``.

    The equations are :func:`pdsr_sim.kernels.accelerations` (the single source), in the form
    ``backend`` (``python``, ``numpy``, ``numba``). Raises ``ValueError`` for an unknown variant.
    """
    code = variant_code(variant)
    constants = robot_constants(params)
    kernel = kernels.forms(backend)["accelerations"]

    def accelerations(phi: float, theta: float, phi_dot: float, theta_dot: float,
                      alpha: float, alpha_dot: float, alpha_ddot: float,
                      q_phi: float, q_theta: float) -> tuple[float, float]:
        return kernel(code, constants, phi, theta, phi_dot, theta_dot, alpha, alpha_dot,
                      alpha_ddot, q_phi, q_theta)

    return accelerations


def accelerations(params: RobotParameters, variant: str, phi: float, theta: float,
                  phi_dot: float, theta_dot: float, alpha: float, alpha_dot: float,
                  alpha_ddot: float, q_phi: float, q_theta: float) -> tuple[float, float]:
    """(phi_ddot, theta_ddot) [rad/s^2] of ``variant`` (builds the closure on every call)."""
    return make_accelerations(params, variant)(
        phi, theta, phi_dot, theta_dot, alpha, alpha_dot, alpha_ddot, q_phi, q_theta
    )


def mass_matrix_determinant(params: RobotParameters, theta: float) -> float:
    """Delta(theta) = J b - a^2 = I_C m_p r^2 + (m_p rho r sin(theta))^2 [kg^2 m^4], always > 0."""
    ms = params.pendulum_mass * params.shell_radius * params.pendulum_length * math.sin(theta)
    return params.contact_inertia * params.theta_inertia + ms * ms


def input_gain(params: RobotParameters, theta: float) -> float:
    """Reduced-model input gain g(theta) = (J - m_p rho r cos(theta)) / Delta [rad/s^2 per N m].

    Always > 0 because ``r < rho`` (docs/model-notes.md#f-sign: no real control singularity).
    """
    a = params.pendulum_mass * params.shell_radius * params.pendulum_length * math.cos(theta)
    return (params.phi_inertia - a) / mass_matrix_determinant(params, theta)


def drift(params: RobotParameters, theta: float, theta_dot: float, alpha: float) -> float:
    """Corrected reduced-model drift f(theta, theta_dot, alpha) [rad/s^2]
    (docs/model-notes.md#f-sign).

    ``theta_ddot = f + g tau`` for eqs 34-35; the paper prints both gravity terms with the
    wrong sign.
    """
    m_p = params.pendulum_mass
    rho = params.shell_radius
    r = params.pendulum_length
    big_m_g = params.total_mass * params.gravity
    s = math.sin(theta)
    c = math.cos(theta)
    m_p_rho_r = m_p * rho * r
    numerator = (-(m_p_rho_r**2) * s * c * theta_dot**2
                 - big_m_g * params.mass_centre_radius * params.phi_inertia
                 * math.sin(alpha + theta)
                 + big_m_g * m_p * rho**2 * r * math.sin(alpha) * c)
    return numerator / mass_matrix_determinant(params, theta)


def make_disturbance_force(params: RobotParameters,
                           injection: str = DEFAULT_DISTURBANCE_INJECTION,
                           backend: str = "python") -> DisturbanceForceFunction:
    """Return ``(theta, d) -> (delta_q_phi, delta_q_theta)`` for ``injection`` (see
    ``DISTURBANCE_INJECTIONS``); ``d`` is in rad/s^2 of the reduced model's theta_ddot.
    The arithmetic is :func:`pdsr_sim.kernels.disturbance_force`."""
    code = injection_code(injection)
    constants = robot_constants(params)
    kernel = kernels.forms(backend)["disturbance_force"]

    def force(theta: float, d: float) -> tuple[float, float]:
        return kernel(code, constants, theta, d)

    return force


def total_energy(params: RobotParameters, phi: float, theta: float, phi_dot: float,
                 theta_dot: float, alpha: float, alpha_dot: float = 0.0) -> float:
    """Kinetic plus potential energy T + V [J] with the corrected (``full``) kinematics.

    ``V = M g (x sin(alpha) + rho cos(alpha) - r_G cos(alpha + theta))`` (paper eq 9, height
    above the horizontal through the plane's pivot). Conserved by every variant when the slope
    is constant and no torque acts (all variants coincide for alpha_dot = alpha_ddot = 0).
    """
    m_s = params.shell_mass
    m_p = params.pendulum_mass
    rho = params.shell_radius
    r = params.pendulum_length
    x = params.initial_position + rho * phi
    v_a_i = rho * phi_dot - rho * alpha_dot
    v_a_j = x * alpha_dot
    w = theta_dot + alpha_dot
    v_p_i = v_a_i + r * w * math.cos(theta)
    v_p_j = v_a_j + r * w * math.sin(theta)
    kinetic = (0.5 * m_s * (v_a_i**2 + v_a_j**2)
               + 0.5 * params.shell_inertia * (alpha_dot - phi_dot) ** 2
               + 0.5 * m_p * (v_p_i**2 + v_p_j**2))
    height = (x * math.sin(alpha) + rho * math.cos(alpha)
              - params.mass_centre_radius * math.cos(alpha + theta))
    return kinetic + params.total_mass * params.gravity * height
