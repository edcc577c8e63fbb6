"""Fixed-step RK4 over one control period with a zero-order-hold torque.

Within the period ``[t0, t0 + period]`` the motor torque is constant and the slope is the
quadratic ``alpha(t0 + s) = alpha + alpha_dot s + alpha_ddot s^2 / 2`` (so ``alpha_dot(s) =
alpha_dot + alpha_ddot s`` and ``alpha_ddot`` constant) built from the sample at the period
start (docs/architecture.md, lockstep step 5). The disturbance ``d(t)`` is evaluated at every
RK4 stage time.

The RK4 step is written once, :func:`pdsr_sim.kernels.rk4`; the plant simulator runs it on the
kernels' own equations (python, numpy or numba form). :func:`rk4_period` here runs the same
code on any acceleration callable (e.g. a deliberately wrong model in a test).
"""

from __future__ import annotations

from pdsr_common.rebinding import rebind

from pdsr_sim import kernels
from pdsr_sim.disturbances import DisturbanceFunction
from pdsr_sim.plant_model import AccelerationFunction, DisturbanceForceFunction

MechanicalState = tuple[float, float, float, float]
"""(phi [rad], theta [rad], phi_dot [rad/s], theta_dot [rad/s])."""


def _callable_rhs(ctx, s, ph, th, ph_d, th_d):
    accelerations, disturbance, force, t0, torque, alpha, alpha_dot, alpha_ddot = ctx
    q_phi = q_theta = torque
    if disturbance is not None and force is not None:
        dq_phi, dq_theta = force(th, disturbance(t0 + s))
        q_phi = torque + dq_phi
        q_theta = torque + dq_theta
    return accelerations(ph, th, ph_d, th_d, alpha + (alpha_dot + 0.5 * alpha_ddot * s) * s,
                         alpha_dot + alpha_ddot * s, alpha_ddot, q_phi, q_theta)


_rk4_callable = rebind(kernels.rk4, "rk4_callable", _rhs=_callable_rhs)


def rk4_period(accelerations: AccelerationFunction, state: MechanicalState, t0: float,
               period: float, substeps: int, torque: float, alpha: float, alpha_dot: float,
               alpha_ddot: float, disturbance: DisturbanceFunction | None = None,
               disturbance_force: DisturbanceForceFunction | None = None) -> MechanicalState:
    """Integrate one control period with ``substeps`` classical RK4 steps; return the new state.

    ``torque`` [N m] enters as ``Q_phi = Q_theta = torque``; ``disturbance(t)`` [rad/s^2] is
    turned into generalised forces by ``disturbance_force(theta, d)`` (both or neither given).
    """
    ctx = (accelerations, disturbance, disturbance_force, t0, torque, alpha, alpha_dot,
           alpha_ddot)
    return _rk4_callable(ctx, *state, period, substeps)
