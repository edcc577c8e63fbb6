"""Equations of motion of the PDSR on a variable-slope plane (ROS-free, scalar math).

Generalised coordinates ``q = (phi, theta)``; slope ``alpha(t)`` with its derivatives is an
input. All variants share the mass matrix

    [[J, a], [a, b]],  J = I_C + m_p rho^2,  b = m_p r^2,  a = m_p rho r cos(theta)

with determinant ``Delta = J b - a^2 = I_C m_p r^2 + (m_p rho r sin(theta))^2 > 0``; they differ
in the velocity/slope terms ``h = (h_phi, h_theta)``: ``M(q) q_dd + h = Q``.

Variants (``MODEL_VARIANTS``):

``full`` (default)
    The corrected model of shared/design/model-notes.md item 3 (the shell centre sits at height
    rho in the rotating plane frame; the pendulum's relative velocity uses theta_dot + alpha_dot).
``paper``
    Eqs 12-13 of the paper exactly as printed (Lagrange equations of the paper's kinematics).
``reduced``
    Eqs 34-35: eqs 12-13 with alpha_dot = alpha_ddot = 0 (the slope rates are ignored).

Units: angles [rad], rates [rad/s], accelerations [rad/s^2], generalised forces [N m].
The motor torque enters as ``Q_phi = Q_theta = tau_m``.

The functions are built once per (parameters, variant) as closures over precomputed constants:
an 80 s run at 1 kHz with 10 RK4 substeps evaluates them 3.2 million times, and scalar ``math``
is about an order of magnitude faster than numpy for a 2x2 system.
"""

from __future__ import annotations

import math
from collections.abc import Callable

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


def make_accelerations(params: RobotParameters, variant: str = DEFAULT_MODEL_VARIANT
                       ) -> AccelerationFunction:
    """Return the acceleration function of ``variant`` for ``params``.

    Raises ``ValueError`` for an unknown variant.
    """
    if variant not in MODEL_VARIANTS:
        raise ValueError(f"parameter 'plant.model_variant' = {variant!r} is not one of "
                         f"{', '.join(MODEL_VARIANTS)}")
    m_p = params.pendulum_mass
    rho = params.shell_radius
    r = params.pendulum_length
    x0 = params.initial_position
    big_m = params.total_mass
    i_a = params.shell_inertia
    i_c = params.contact_inertia
    j_phi = params.phi_inertia
    b_theta = params.theta_inertia
    m_p_rho_r = m_p * rho * r
    m_p_r = m_p * r
    m_rho = big_m * rho
    m_g_rho = big_m * params.gravity * rho
    m_g_rg = big_m * params.gravity * params.mass_centre_radius
    i_c_m_p_r2 = i_c * m_p * r * r
    sin = math.sin
    cos = math.cos

    if variant == "full":
        def accelerations(phi: float, theta: float, phi_dot: float, theta_dot: float,
                          alpha: float, alpha_dot: float, alpha_ddot: float,
                          q_phi: float, q_theta: float) -> tuple[float, float]:
            s = sin(theta)
            c = cos(theta)
            a = m_p_rho_r * c
            x = x0 + rho * phi
            w = theta_dot + alpha_dot
            h_phi = (-(j_phi - a) * alpha_ddot - m_p_rho_r * s * w * w
                     - m_rho * x * alpha_dot * alpha_dot + m_g_rho * sin(alpha))
            h_theta = (m_p_r * (r - rho * c + x * s) * alpha_ddot
                       + 2.0 * m_p_rho_r * s * phi_dot * alpha_dot
                       - m_p_r * (x * c + rho * s) * alpha_dot * alpha_dot
                       + m_g_rg * sin(alpha + theta))
            f_phi = q_phi - h_phi
            f_theta = q_theta - h_theta
            ms = m_p_rho_r * s
            delta = i_c_m_p_r2 + ms * ms
            return ((b_theta * f_phi - a * f_theta) / delta,
                    (j_phi * f_theta - a * f_phi) / delta)
    elif variant == "paper":
        def accelerations(phi: float, theta: float, phi_dot: float, theta_dot: float,
                          alpha: float, alpha_dot: float, alpha_ddot: float,
                          q_phi: float, q_theta: float) -> tuple[float, float]:
            s = sin(theta)
            c = cos(theta)
            a = m_p_rho_r * c
            x = x0 + rho * phi
            h_phi = (-i_a * alpha_ddot - m_p_rho_r * s * (theta_dot * theta_dot
                                                          + theta_dot * alpha_dot)
                     - m_rho * x * alpha_dot * alpha_dot + m_g_rho * sin(alpha))
            h_theta = (m_p_r * x * s * alpha_ddot + m_p_rho_r * s * phi_dot * alpha_dot
                       + m_g_rg * sin(alpha + theta))
            f_phi = q_phi - h_phi
            f_theta = q_theta - h_theta
            ms = m_p_rho_r * s
            delta = i_c_m_p_r2 + ms * ms
            return ((b_theta * f_phi - a * f_theta) / delta,
                    (j_phi * f_theta - a * f_phi) / delta)
    else:  # reduced
        def accelerations(phi: float, theta: float, phi_dot: float, theta_dot: float,
                          alpha: float, alpha_dot: float, alpha_ddot: float,
                          q_phi: float, q_theta: float) -> tuple[float, float]:
            s = sin(theta)
            c = cos(theta)
            a = m_p_rho_r * c
            h_phi = -m_p_rho_r * s * theta_dot * theta_dot + m_g_rho * sin(alpha)
            h_theta = m_g_rg * sin(alpha + theta)
            f_phi = q_phi - h_phi
            f_theta = q_theta - h_theta
            ms = m_p_rho_r * s
            delta = i_c_m_p_r2 + ms * ms
            return ((b_theta * f_phi - a * f_theta) / delta,
                    (j_phi * f_theta - a * f_phi) / delta)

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

    Always > 0 because ``r < rho`` (model-notes item 2: no real control singularity).
    """
    a = params.pendulum_mass * params.shell_radius * params.pendulum_length * math.cos(theta)
    return (params.phi_inertia - a) / mass_matrix_determinant(params, theta)


def drift(params: RobotParameters, theta: float, theta_dot: float, alpha: float) -> float:
    """Corrected reduced-model drift f(theta, theta_dot, alpha) [rad/s^2] (model-notes item 2).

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
                           injection: str = DEFAULT_DISTURBANCE_INJECTION
                           ) -> DisturbanceForceFunction:
    """Return ``(theta, d) -> (delta_q_phi, delta_q_theta)`` for ``injection`` (see
    ``DISTURBANCE_INJECTIONS``); ``d`` is in rad/s^2 of the reduced model's theta_ddot."""
    if injection not in DISTURBANCE_INJECTIONS:
        raise ValueError(
            f"parameter 'disturbance.injection' = {injection!r} is not one of "
            f"{', '.join(DISTURBANCE_INJECTIONS)}"
        )
    m_p_rho_r = params.pendulum_mass * params.shell_radius * params.pendulum_length
    j_phi = params.phi_inertia
    i_c_b = params.contact_inertia * params.theta_inertia
    sin = math.sin
    cos = math.cos

    if injection == "matched":
        def force(theta: float, d: float) -> tuple[float, float]:
            ms = m_p_rho_r * sin(theta)
            w = d * (i_c_b + ms * ms) / (j_phi - m_p_rho_r * cos(theta))
            return w, w
    else:
        def force(theta: float, d: float) -> tuple[float, float]:
            ms = m_p_rho_r * sin(theta)
            return 0.0, d * (i_c_b + ms * ms) / j_phi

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
