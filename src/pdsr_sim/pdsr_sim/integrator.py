"""Fixed-step RK4 over one control period with a zero-order-hold torque.

Within the period ``[t0, t0 + period]`` the motor torque is constant and the slope is the
quadratic ``alpha(t0 + s) = alpha + alpha_dot s + alpha_ddot s^2 / 2`` (so ``alpha_dot(s) =
alpha_dot + alpha_ddot s`` and ``alpha_ddot`` constant) built from the sample at the period
start (docs/architecture.md, lockstep step 5). The disturbance ``d(t)`` is evaluated at every
RK4 stage time.
"""

from __future__ import annotations

from pdsr_sim.disturbances import DisturbanceFunction
from pdsr_sim.plant_model import AccelerationFunction, DisturbanceForceFunction

MechanicalState = tuple[float, float, float, float]
"""(phi [rad], theta [rad], phi_dot [rad/s], theta_dot [rad/s])."""


def rk4_period(accelerations: AccelerationFunction, state: MechanicalState, t0: float,
               period: float, substeps: int, torque: float, alpha: float, alpha_dot: float,
               alpha_ddot: float, disturbance: DisturbanceFunction | None = None,
               disturbance_force: DisturbanceForceFunction | None = None) -> MechanicalState:
    """Integrate one control period with ``substeps`` classical RK4 steps; return the new state.

    ``torque`` [N m] enters as ``Q_phi = Q_theta = torque``; ``disturbance(t)`` [rad/s^2] is
    turned into generalised forces by ``disturbance_force(theta, d)`` (both or neither given).
    """
    h = period / substeps
    half = 0.5 * h
    sixth = h / 6.0
    phi, theta, phi_dot, theta_dot = state

    if disturbance is None or disturbance_force is None:
        def rhs(s: float, ph: float, th: float, ph_d: float, th_d: float) -> tuple[float, float]:
            return accelerations(ph, th, ph_d, th_d,
                                 alpha + (alpha_dot + 0.5 * alpha_ddot * s) * s,
                                 alpha_dot + alpha_ddot * s, alpha_ddot, torque, torque)
    else:
        def rhs(s: float, ph: float, th: float, ph_d: float, th_d: float) -> tuple[float, float]:
            dq_phi, dq_theta = disturbance_force(th, disturbance(t0 + s))
            return accelerations(ph, th, ph_d, th_d,
                                 alpha + (alpha_dot + 0.5 * alpha_ddot * s) * s,
                                 alpha_dot + alpha_ddot * s, alpha_ddot,
                                 torque + dq_phi, torque + dq_theta)

    for i in range(substeps):
        s = i * h
        a1, b1 = rhs(s, phi, theta, phi_dot, theta_dot)
        p2, t2, pd2, td2 = (phi + half * phi_dot, theta + half * theta_dot,
                            phi_dot + half * a1, theta_dot + half * b1)
        a2, b2 = rhs(s + half, p2, t2, pd2, td2)
        p3, t3, pd3, td3 = (phi + half * pd2, theta + half * td2,
                            phi_dot + half * a2, theta_dot + half * b2)
        a3, b3 = rhs(s + half, p3, t3, pd3, td3)
        p4, t4, pd4, td4 = (phi + h * pd3, theta + h * td3,
                            phi_dot + h * a3, theta_dot + h * b3)
        a4, b4 = rhs(s + h, p4, t4, pd4, td4)
        phi += sixth * (phi_dot + 2.0 * pd2 + 2.0 * pd3 + pd4)
        theta += sixth * (theta_dot + 2.0 * td2 + 2.0 * td3 + td4)
        phi_dot += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        theta_dot += sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    return phi, theta, phi_dot, theta_dot
