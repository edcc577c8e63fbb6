"""The plant's arithmetic, written once: equations of motion, disturbance injection, RK4 period.

One source, three derived forms (``BACKENDS``):

``python``
    The functions below as written: ``sin``/``cos`` are this module's globals (``math``), the
    arguments floats. The reference; what every test checks against sympy and energy.
``numpy``
    Copies of the same code objects with ``sin``/``cos`` bound to ``numpy.sin``/``numpy.cos``:
    every state variable and every model constant may be an array over runs (batch mode).
``numba``
    ``numba.njit`` of the same functions (``requirements-python.txt``, installed by
    scripts/setup.sh; optional at run time). Used by
    :class:`pdsr_sim.simulator.PlantSimulator` when numba is importable, unless
    ``PDSR_NUMBA=0`` (``PDSR_NUMBA=1`` makes a missing numba an error).

The constants of a robot are a flat tuple from :func:`model_constants` (arithmetic only, so the
inputs may be arrays); variant and injection are small integers (``VARIANT_CODES``,
``INJECTION_CODES``), branches on them are the same in all three forms. Only ``+ - * /`` and
``sin``/``cos`` are used: numpy's and numba's ``sin``/``cos`` give the same bits as ``math``'s
here (tests check the three forms agree to 1e-12 relative).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

from pdsr_common.rebinding import rebind

sin = math.sin
cos = math.cos

VARIANT_CODES = {"full": 0, "paper": 1, "reduced": 2}
INJECTION_CODES = {"matched": 0, "theta": 1}
BACKENDS = ("python", "numpy", "numba")
NUMBA_ENV = "PDSR_NUMBA"
"""``0``: never use numba; ``1``: require it; unset/``auto``: use it when importable."""


def model_constants(shell_mass: Any, pendulum_mass: Any, shell_radius: Any, pendulum_length: Any,
                    shell_inertia: Any, initial_position: Any, gravity: Any) -> tuple:
    """Derived constants of the equations of motion (floats, or arrays over runs).

    Order: ``(rho, r, x0, i_a, J, b, m_p rho r, m_p r, M rho, M g rho, M g r_G, I_C m_p r^2,
    I_C b)`` with the definitions of :class:`pdsr_sim.robot_parameters.RobotParameters`.
    """
    m_s, m_p, rho, r = shell_mass, pendulum_mass, shell_radius, pendulum_length
    big_m = m_s + m_p
    i_c = shell_inertia + m_s * rho**2
    j_phi = i_c + m_p * rho**2
    b_theta = m_p * r**2
    r_g = m_p * r / big_m
    return (rho, r, initial_position, shell_inertia, j_phi, b_theta, m_p * rho * r, m_p * r,
            big_m * rho, big_m * gravity * rho, big_m * gravity * r_g, i_c * m_p * r * r,
            i_c * b_theta)


def accelerations(variant, c, phi, theta, phi_dot, theta_dot, alpha, alpha_dot, alpha_ddot,
                  q_phi, q_theta):
    """(phi_ddot, theta_ddot) [rad/s^2] of ``variant`` (see :mod:`pdsr_sim.plant_model`)."""
    return _solve(variant, c, sin(theta), cos(theta), phi, theta, phi_dot, theta_dot, alpha,
                  alpha_dot, alpha_ddot, q_phi, q_theta)


def _solve(variant, c, s, co, phi, theta, phi_dot, theta_dot, alpha, alpha_dot, alpha_ddot,
           q_phi, q_theta):
    """``M(q) q_dd = Q - h`` with ``s = sin(theta)``, ``co = cos(theta)`` already computed."""
    (rho, r, x0, i_a, j_phi, b_theta, m_p_rho_r, m_p_r, m_rho, m_g_rho, m_g_rg, i_c_m_p_r2,
     _i_c_b) = c
    a = m_p_rho_r * co
    if variant == 0:  # full (docs/model-notes.md#rotating-plane)
        x = x0 + rho * phi
        w = theta_dot + alpha_dot
        h_phi = (-(j_phi - a) * alpha_ddot - m_p_rho_r * s * w * w
                 - m_rho * x * alpha_dot * alpha_dot + m_g_rho * sin(alpha))
        h_theta = (m_p_r * (r - rho * co + x * s) * alpha_ddot
                   + 2.0 * m_p_rho_r * s * phi_dot * alpha_dot
                   - m_p_r * (x * co + rho * s) * alpha_dot * alpha_dot
                   + m_g_rg * sin(alpha + theta))
    elif variant == 1:  # paper, eqs 12-13 as printed
        x = x0 + rho * phi
        h_phi = (-i_a * alpha_ddot - m_p_rho_r * s * (theta_dot * theta_dot
                                                      + theta_dot * alpha_dot)
                 - m_rho * x * alpha_dot * alpha_dot + m_g_rho * sin(alpha))
        h_theta = (m_p_r * x * s * alpha_ddot + m_p_rho_r * s * phi_dot * alpha_dot
                   + m_g_rg * sin(alpha + theta))
    else:  # reduced, eqs 34-35
        h_phi = -m_p_rho_r * s * theta_dot * theta_dot + m_g_rho * sin(alpha)
        h_theta = m_g_rg * sin(alpha + theta)
    f_phi = q_phi - h_phi
    f_theta = q_theta - h_theta
    ms = m_p_rho_r * s
    delta = i_c_m_p_r2 + ms * ms
    return (b_theta * f_phi - a * f_theta) / delta, (j_phi * f_theta - a * f_phi) / delta


def disturbance_force(injection, c, theta, d):
    """``(delta_q_phi, delta_q_theta)`` [N m] for a disturbance ``d`` [rad/s^2]."""
    return _force(injection, c, sin(theta), cos(theta), d)


def _force(injection, c, s, co, d):
    m_p_rho_r = c[6]
    ms = m_p_rho_r * s
    if injection == 0:  # matched: w = d / g(theta)
        w = d * (c[12] + ms * ms) / (c[4] - m_p_rho_r * co)
        return w, w
    return 0.0 * d, d * (c[12] + ms * ms) / c[4]  # theta-only force d Delta / J


def plant_rhs(ctx, s_time, phi, theta, phi_dot, theta_dot):
    """Accelerations at ``t0 + s_time`` inside a period; ``ctx`` from :func:`plant_context`."""
    (variant, injection, c, t0, torque, alpha, alpha_dot, alpha_ddot, disturbed, d_offset,
     d_amplitude, d_frequency, d_phase) = ctx
    s = sin(theta)
    co = cos(theta)
    q_phi = torque
    q_theta = torque
    if disturbed:
        d = d_offset + d_amplitude * sin(d_frequency * (t0 + s_time) + d_phase)
        dq_phi, dq_theta = _force(injection, c, s, co, d)
        q_phi = torque + dq_phi
        q_theta = torque + dq_theta
    return _solve(variant, c, s, co, phi, theta, phi_dot, theta_dot,
                  alpha + (alpha_dot + 0.5 * alpha_ddot * s_time) * s_time,
                  alpha_dot + alpha_ddot * s_time, alpha_ddot, q_phi, q_theta)


def plant_context(variant, injection, c, t0, torque, alpha, alpha_dot, alpha_ddot, disturbed,
                  d_offset, d_amplitude, d_frequency, d_phase):
    """The ``ctx`` tuple of :func:`plant_rhs` (one period: torque and slope sample held)."""
    return (variant, injection, c, t0, torque, alpha, alpha_dot, alpha_ddot, disturbed,
            d_offset, d_amplitude, d_frequency, d_phase)


def rk4(ctx, phi, theta, phi_dot, theta_dot, period, substeps):
    """``substeps`` classical RK4 steps over one period of ``_rhs(ctx, s, state)``."""
    h = period / substeps
    half = 0.5 * h
    sixth = h / 6.0
    for i in range(substeps):
        s = i * h
        a1, b1 = _rhs(ctx, s, phi, theta, phi_dot, theta_dot)
        p2 = phi + half * phi_dot
        t2 = theta + half * theta_dot
        pd2 = phi_dot + half * a1
        td2 = theta_dot + half * b1
        a2, b2 = _rhs(ctx, s + half, p2, t2, pd2, td2)
        p3 = phi + half * pd2
        t3 = theta + half * td2
        pd3 = phi_dot + half * a2
        td3 = theta_dot + half * b2
        a3, b3 = _rhs(ctx, s + half, p3, t3, pd3, td3)
        p4 = phi + h * pd3
        t4 = theta + h * td3
        pd4 = phi_dot + h * a3
        td4 = theta_dot + h * b3
        a4, b4 = _rhs(ctx, s + h, p4, t4, pd4, td4)
        phi += sixth * (phi_dot + 2.0 * pd2 + 2.0 * pd3 + pd4)
        theta += sixth * (theta_dot + 2.0 * td2 + 2.0 * td3 + td4)
        phi_dot += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        theta_dot += sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return phi, theta, phi_dot, theta_dot


_rhs = plant_rhs  # the python form of rk4 integrates the plant
prange = range


def rk4_runs(variant, injection, constants, t0, torque, alpha, alpha_dot, alpha_ddot, disturbed,
             d_offset, d_amplitude, d_frequency, d_phase, phi, theta, phi_dot, theta_dot, period,
             substeps):
    """:func:`rk4` for each run ``i`` (batch mode), in place on the state arrays.

    ``constants`` is the 2-D array ``(13, runs)`` of :func:`model_constants` per run; torque
    and slope are arrays over runs. The numba form runs the runs in parallel (``prange``).
    """
    for i in prange(phi.shape[0]):
        k = constants[:, i]
        c = (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9], k[10], k[11], k[12])
        ctx = (variant, injection, c, t0, torque[i], alpha[i], alpha_dot[i], alpha_ddot[i],
               disturbed, d_offset, d_amplitude, d_frequency, d_phase)
        phi[i], theta[i], phi_dot[i], theta_dot[i] = _rk4(ctx, phi[i], theta[i], phi_dot[i],
                                                          theta_dot[i], period, substeps)


_rk4 = rk4


def _numpy_forms() -> dict[str, Callable]:
    import numpy as np

    trig = {"sin": np.sin, "cos": np.cos}
    solve = rebind(_solve, "_solve_numpy", **trig)
    force = rebind(_force, "_force_numpy", **trig)
    rhs = rebind(plant_rhs, "plant_rhs_numpy", _solve=solve, _force=force, **trig)
    return {
        "accelerations": rebind(accelerations, "accelerations_numpy", _solve=solve, **trig),
        "disturbance_force": rebind(disturbance_force, "disturbance_force_numpy", _force=force,
                                    **trig),
        "plant_rhs": rhs,
        "rk4": rebind(rk4, "rk4_numpy", _rhs=rhs),
        "rk4_runs": rk4_runs,
    }


_FORMS: dict[str, dict[str, Callable] | None] = {}


def numba_requested() -> bool | None:
    """``PDSR_NUMBA``: False for ``0``/``off``/``no``/``false``, True for ``1``/``on``/...,
    None (auto) when unset or ``auto``."""
    value = os.environ.get(NUMBA_ENV, "auto").strip().lower()
    if value in ("", "auto"):
        return None
    if value in ("0", "off", "no", "false"):
        return False
    if value in ("1", "on", "yes", "true"):
        return True
    raise ValueError(f"environment variable {NUMBA_ENV}={value!r} is not one of 0, 1, auto")


def _numba_forms() -> dict[str, Callable] | None:
    try:
        import numba
    except ImportError:
        return None
    jit = numba.njit(cache=True)
    solve = jit(rebind(_solve, "_solve_numba"))
    force = jit(rebind(_force, "_force_numba"))
    rhs = jit(rebind(plant_rhs, "plant_rhs_numba", _solve=solve, _force=force))
    return {
        "accelerations": jit(rebind(accelerations, "accelerations_numba", _solve=solve)),
        "disturbance_force": jit(rebind(disturbance_force, "disturbance_force_numba",
                                        _force=force)),
        "plant_rhs": rhs,
        "rk4": (rk4_jit := jit(rebind(rk4, "rk4_numba", _rhs=rhs))),
        "rk4_runs": numba.njit(cache=True, parallel=True)(
            rebind(rk4_runs, "rk4_runs_numba", _rk4=rk4_jit, prange=numba.prange)),
    }


def forms(backend: str) -> dict[str, Callable]:
    """``{"accelerations", "disturbance_force", "plant_rhs", "rk4"}`` of ``backend``.

    Raises ``ValueError`` for an unknown backend and ``ImportError`` for ``numba`` without numba.
    """
    if backend not in _FORMS:
        if backend == "python":
            _FORMS[backend] = {"accelerations": accelerations,
                               "disturbance_force": disturbance_force, "plant_rhs": plant_rhs,
                               "rk4": rk4, "rk4_runs": rk4_runs}
        elif backend == "numpy":
            _FORMS[backend] = _numpy_forms()
        elif backend == "numba":
            _FORMS[backend] = _numba_forms()
        else:
            raise ValueError(f"unknown kernel backend {backend!r} (one of {', '.join(BACKENDS)})")
    result = _FORMS[backend]
    if result is None:
        raise ImportError("numba is not installed (scripts/setup.sh installs it)")
    return result


def numba_available() -> bool:
    """True if the numba form can be built (numba importable)."""
    try:
        forms("numba")
    except ImportError:
        return False
    return True


def default_scalar_backend() -> str:
    """``numba`` when importable and not disabled by ``PDSR_NUMBA=0``, else ``python``.

    Raises ``ImportError`` when ``PDSR_NUMBA=1`` and numba is missing.
    """
    wanted = numba_requested()
    if wanted is False:
        return "python"
    if numba_available():
        return "numba"
    if wanted:
        raise ImportError(f"{NUMBA_ENV}=1 but numba is not installed "
                          "(scripts/setup.sh installs it)")
    return "python"
