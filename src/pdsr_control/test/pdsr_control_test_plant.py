"""Test-only plant: the corrected full variable-slope model of docs/model-notes.md.

Written independently of pdsr_control (which must never import pdsr_sim) so the controller
tests have a two-degree-of-freedom robot to act on. Fixed-step RK4, torque held over a
control period (zero-order hold), the paper's matched disturbance ``w = d / g(theta)``.

Equations (docs/model-notes.md#rotating-plane), with ``J = I_C + m_p rho^2``, ``b = m_p r^2``,
``a = m_p rho r cos(theta)``::

    J phi_dd + a th_dd = tau + (J - a) al_dd + m_p rho r sin(th) (th_d + al_d)^2
                         + M rho x al_d^2 - M g rho sin(al)
    a phi_dd + b th_dd = tau - m_p r (r - rho cos(th) + x sin(th)) al_dd
                         - 2 m_p rho r sin(th) phi_d al_d
                         + m_p r (x cos(th) + rho sin(th)) al_d^2 - M g r_G sin(al + th)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

SlopeFunction = Callable[[float], tuple[float, float, float]]
DisturbanceFunction = Callable[[float], float]


@dataclass(frozen=True)
class ReferenceRobot:
    m_s: float = 0.3
    m_p: float = 1.7
    rho: float = 0.10
    r: float = 0.08
    i_a: float = 0.002
    grav: float = 9.81
    x0: float = 1.0


def constant_slope(alpha: float) -> SlopeFunction:
    return lambda t: (alpha, 0.0, 0.0)


def paper_variable_slope(t: float) -> tuple[float, float, float]:
    """alpha(t) = pi/8 + pi/12 sin(pi t / 40) and its derivatives."""
    w = math.pi / 40.0
    amplitude = math.pi / 12.0
    return (
        math.pi / 8.0 + amplitude * math.sin(w * t),
        amplitude * w * math.cos(w * t),
        -amplitude * w * w * math.sin(w * t),
    )


def paper_disturbance(t: float) -> float:
    """d(t) = 3 + 2 sqrt(2) sin(sqrt(3) t / 2 + pi / 6) [rad/s^2 of theta_ddot]."""
    return 3.0 + 2.0 * math.sqrt(2.0) * math.sin(math.sqrt(3.0) * t / 2.0 + math.pi / 6.0)


class ReferencePlant:
    """State ``(phi, theta, phi_dot, theta_dot)``; ``step(u)`` advances one control period."""

    def __init__(
        self,
        robot: ReferenceRobot,
        slope: SlopeFunction,
        disturbance: DisturbanceFunction,
        period: float = 1e-3,
        substeps: int = 2,
        torque_limits: tuple[float, float] | None = (-1.0, 1.5),
        reduced: bool = False,
    ) -> None:
        self.robot = robot
        self.slope = slope
        self.disturbance = disturbance
        self.period = period
        self.substeps = substeps
        self.torque_limits = torque_limits
        self.reduced = reduced
        self.t = 0.0
        self.n = 0
        self.state = [0.0, 0.0, 0.0, 0.0]
        p = robot
        self.M = p.m_s + p.m_p
        self.r_g = p.m_p * p.r / self.M
        self.i_c = p.i_a + p.m_s * p.rho**2
        self.J = self.i_c + p.m_p * p.rho**2
        self.b = p.m_p * p.r**2

    @property
    def x(self) -> float:
        return self.robot.x0 + self.robot.rho * self.state[0]

    def g_of(self, theta: float) -> float:
        p = self.robot
        delta = self.J * self.b - (p.m_p * p.rho * p.r * math.cos(theta)) ** 2
        return (self.J - p.m_p * p.rho * p.r * math.cos(theta)) / delta

    def accelerations(self, t: float, state: list[float], tau: float) -> tuple[float, float]:
        p = self.robot
        phi, th, phi_d, th_d = state
        al, al_d, al_dd = self.slope(t)
        if self.reduced:
            al_d = al_dd = 0.0
        x = p.x0 + p.rho * phi
        s, c = math.sin(th), math.cos(th)
        a = p.m_p * p.rho * p.r * c
        M, grav = self.M, p.grav
        rhs1 = (
            tau
            + (self.J - a) * al_dd
            + p.m_p * p.rho * p.r * s * (th_d + al_d) ** 2
            + M * p.rho * x * al_d**2
            - M * grav * p.rho * math.sin(al)
        )
        rhs2 = (
            tau
            - p.m_p * p.r * (p.r - p.rho * c + x * s) * al_dd
            - 2.0 * p.m_p * p.rho * p.r * s * phi_d * al_d
            + p.m_p * p.r * (x * c + p.rho * s) * al_d**2
            - M * grav * self.r_g * math.sin(al + th)
        )
        det = self.J * self.b - a * a
        phi_dd = (self.b * rhs1 - a * rhs2) / det
        th_dd = (self.J * rhs2 - a * rhs1) / det
        return phi_dd, th_dd

    def step(self, torque: float) -> None:
        if self.torque_limits is not None:
            torque = min(max(torque, self.torque_limits[0]), self.torque_limits[1])
        h = self.period / self.substeps
        t0 = self.n * self.period
        y = self.state
        for k in range(self.substeps):
            t = t0 + k * h

            def deriv(tt: float, yy: list[float]) -> list[float]:
                w = self.disturbance(tt) / self.g_of(yy[1])
                phi_dd, th_dd = self.accelerations(tt, yy, torque + w)
                return [yy[2], yy[3], phi_dd, th_dd]

            k1 = deriv(t, y)
            k2 = deriv(t + h / 2, [y[i] + h / 2 * k1[i] for i in range(4)])
            k3 = deriv(t + h / 2, [y[i] + h / 2 * k2[i] for i in range(4)])
            k4 = deriv(t + h, [y[i] + h * k3[i] for i in range(4)])
            y = [y[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(4)]
        self.state = y
        self.n += 1
        self.t = self.n * self.period
