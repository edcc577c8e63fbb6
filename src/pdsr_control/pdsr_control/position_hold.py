"""Position-hold outer loop: shape the theta reference around ``theta_e`` so the robot stops.

Not in the paper (docs/model-notes.md#standing-still: with ``theta = theta_e`` the robot keeps
the speed the transient left it and rolls away). Off by default.

Sign derivation
---------------
Hold ``theta`` fixed (``theta_ddot = 0``, plane rotation neglected) and subtract the reduced
equations 34 and 35: the motor torque cancels and

    (J - m_p rho r cos theta) phi_ddot = M g (r_G sin(alpha + theta) - rho sin(alpha)).

The factor on the left is > 0, and ``alpha + theta`` stays below 90 deg, so a pendulum tilted
*more* than ``theta_e`` (``theta > theta_e``) accelerates the robot *uphill* (``phi_ddot > 0``).
Linearised about ``theta_e``: ``phi_ddot = c (theta - theta_e)`` with

    c = M g r_G cos(alpha + theta_e) / (J - m_p rho r cos theta_e) > 0

(about 127 s^-2 for the reference robot on ``alpha = pi/8``). To brake a robot that is uphill
of its start or moving uphill the pendulum must tilt *less*, hence the minus sign::

    offset_cmd = -clamp(kp (phi - phi_ref) + kd phi_dot, -max_offset, max_offset)

which, with perfect inner tracking, gives ``e_ddot + c kd e_dot + c kp e = 0`` for
``e = phi - phi_ref``: stable for ``kp, kd > 0``. ``phi_ref`` is the shell angle at the first
sample after a reset (the robot holds where the controller took over).

Consistent derivatives
----------------------
The inner controllers need ``reference_dot`` and ``reference_ddot``. ``phi_ddot`` is not
measured, so the commanded offset is passed through a critically damped second-order filter
(natural frequency ``filter_bandwidth`` [rad/s]) whose states *are* the offset and its
derivatives::

    offset_ddot = wn^2 (offset_cmd - offset) - 2 wn offset_dot

integrated with semi-implicit Euler at the control period. The reference is then
``theta_e + offset``, ``theta_e_dot + offset_dot``, ``theta_e_ddot + offset_ddot`` (the values
before the step are reported, so the three are the filter's state at the sample time).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pdsr_common.parameter_schema import POSITIVE, check_fields, parameter

from pdsr_control.sliding import saturate


@dataclass(frozen=True)
class PositionHoldConfig:
    """Gains of the outer loop (parameters ``position_hold.*``).

    Attributes:
        enabled: shape the reference (false: reference = theta_e, as in the paper).
        kp: offset per shell angle error [rad of theta / rad of phi], >= 0.
        kd: offset per shell speed [rad / (rad/s)], >= 0.
        max_offset: bound of the commanded offset [rad], > 0.
        filter_bandwidth: natural frequency of the reference filter [rad/s], > 0; keep it well
            below ``1 / (2 * control period)`` and well above the outer loop's bandwidth.
    """

    PARAMETER_PREFIX: ClassVar[str] = "position_hold."

    enabled: bool = parameter(False, "shape the reference so the robot holds its position",
                              read_only=False)
    kp: float = parameter(0.07, "theta offset per rad of shell angle error", "rad/rad",
                          read_only=False, min_value=0.0)
    kd: float = parameter(0.05, "theta offset per rad/s of shell speed", "rad s/rad",
                          read_only=False, min_value=0.0)
    max_offset: float = parameter(0.15, "bound of the theta offset", "rad", read_only=False,
                                  **POSITIVE)
    filter_bandwidth: float = parameter(30.0, "natural frequency of the reference filter",
                                        "rad/s", read_only=False, **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)


class PositionHold:
    """Outer loop state (filter and latched ``phi_ref``); see the module docstring."""

    def __init__(self, config: PositionHoldConfig, control_period: float) -> None:
        self._config = config
        self._period = control_period
        self.reset()

    @property
    def config(self) -> PositionHoldConfig:
        return self._config

    def configure(self, config: PositionHoldConfig) -> None:
        """New gains, keeping the filter state and ``phi_ref``."""
        self._config = config

    def reset(self) -> None:
        """Forget ``phi_ref`` and the filter state (the next sample latches ``phi_ref``)."""
        self._phi_ref: float | None = None
        self._offset = 0.0
        self._offset_dot = 0.0

    @property
    def phi_ref(self) -> float | None:
        """The latched shell angle to hold [rad] (None before the first sample)."""
        return self._phi_ref

    def shape(
        self, phi: float, phi_dot: float, theta_e: float, theta_e_dot: float, theta_e_ddot: float
    ) -> tuple[float, float, float]:
        """Return the shaped ``(reference, reference_dot, reference_ddot)`` and step the filter.

        Args:
            phi: shell angle [rad]; phi_dot: [rad/s].
            theta_e, theta_e_dot, theta_e_ddot: the equilibrium reference and its derivatives.
        """
        config = self._config
        if not config.enabled:
            return theta_e, theta_e_dot, theta_e_ddot
        if self._phi_ref is None:
            self._phi_ref = phi
        command = -saturate(
            config.kp * (phi - self._phi_ref) + config.kd * phi_dot,
            -config.max_offset,
            config.max_offset,
        )
        wn = config.filter_bandwidth
        offset = self._offset
        offset_dot = self._offset_dot
        offset_ddot = wn * wn * (command - offset) - 2.0 * wn * offset_dot
        # semi-implicit Euler: velocity first, then position with the new velocity
        self._offset_dot = offset_dot + self._period * offset_ddot
        self._offset = offset + self._period * self._offset_dot
        return theta_e + offset, theta_e_dot + offset_dot, theta_e_ddot + offset_ddot
