"""Conventional sliding mode control: the paper's comparison baseline (Figs 11-13).

The paper does not print its SMC; this is the textbook law on the same reduced model::

    e     = theta - y_d ,            e_dot = theta_dot - y_d_dot
    s     = e_dot + lambda e
    v_r   = -f + y_d_ddot - lambda e_dot - K sign(s)
    v     = g (g^2 + tau)^-1 v_r ,   u = sat(v, torque_min, torque_max)

With ``g v ~ v_r`` and ``theta_ddot = f + g u + d``: ``s_dot = -K sign(s) + d``, so ``s``
reaches zero for ``K > |d|`` (unsaturated), then ``e`` decays as ``exp(-lambda t)``. There is
no observer: the disturbance is rejected by the switching term only. With
``boundary_layer.width > 0``, ``sign(s)`` becomes ``sat(s / width)``. All quantities are
evaluated at the sample, as in :mod:`pdsr_control.tsmc`; SMC has no internal state except
the position-hold outer loop.

``discretization: implicit`` (option): the switching term is evaluated at the next value of
``s``, ``x = s_n - Ts K Sgn(x)`` (:func:`pdsr_control.sliding.implicit_step`), i.e.
``-K Sgn(s)`` becomes ``-K sat(s_n / (Ts K))`` with ``Ts`` from
:mod:`pdsr_control.sample_period`; no disturbance estimate, by design (it stays the baseline).
With ``implicit.velocity_filter_hz = f_v > 0`` the law uses ``theta_dot`` through the
first-order low-pass ``v_n = theta_dot_n + a (v_{n-1} - theta_dot_n)``, ``a = exp(-2 pi f_v
Ts)`` (the measurement filtering of the TSMC's option, without its model-based prediction:
the SMC has no disturbance estimate to predict with; restarted after a missed sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pdsr_common.parameter_schema import POSITIVE, check_fields, parameter

from pdsr_control.controller_base import (
    ControlOutput,
    Measurement,
    SlidingModeController,
)
from pdsr_control.controller_model import (
    drift,
    input_gain,
)
from pdsr_control.sliding import (
    implicit_step,
    low_pass,
    low_pass_coefficient,
    robust_inverse,
    saturate,
    switch,
)


@dataclass(frozen=True)
class SmcGains:
    """Parameters ``smc.*``.

    Attributes:
        lambda_: sliding surface slope ``lambda`` [1/s] (parameter ``smc.lambda``), > 0.
        switching_gain: ``K`` [rad/s^2] (parameter ``smc.switching_gain``), > 0.
        tau: singularity-robust inverse regularisation (as ``tsmc.tau``), > 0.
    """

    PARAMETER_PREFIX: ClassVar[str] = "smc."

    lambda_: float = parameter(10.0, "SMC surface slope lambda (s = e_dot + lambda e)", "1/s",
                               name="smc.lambda", read_only=False, **POSITIVE)
    switching_gain: float = parameter(10.0, "SMC switching gain K", "rad/s^2", read_only=False,
                                      **POSITIVE)
    tau: float = parameter(0.01, "SMC singularity-robust inverse regularisation tau",
                           "(rad/s^2/(N m))^2", read_only=False, **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)


class SmcController(SlidingModeController):
    """Baseline SMC; one :meth:`update` per control period (see module docstring).

    Built as ``SmcController(model, gains: SmcGains, limits, control_period, boundary_width,
    position_hold)`` (:class:`pdsr_control.controller_base.SlidingModeController`).
    """

    name = "smc"

    def reset(self) -> None:
        """Forget the position-hold state and the velocity filter; the next output reports
        ``observer_reset``."""
        self._fresh = True
        self._velocity = None  # implicit.velocity_filter_hz: the filtered theta_dot of n-1
        super().reset()

    def update(self, measurement: Measurement) -> ControlOutput:
        gains = self.gains
        model = self.model
        theta = measurement.theta
        theta_dot = measurement.theta_dot
        theta_e, reference, reference_dot, reference_ddot = self._reference(measurement)
        fresh = self._fresh
        self._fresh = False
        implicit = self.discretization.implicit
        if implicit:
            period = self._sample_period.update(measurement.t)
            cutoff = self.discretization.velocity_filter_hz
            if cutoff > 0.0:
                if self._velocity is not None and self._sample_period.consecutive:
                    theta_dot = low_pass(self._velocity, theta_dot,
                                         low_pass_coefficient(cutoff, period))
                self._velocity = theta_dot

        f = drift(model, theta, theta_dot, measurement.alpha)
        g = input_gain(model, theta)
        if implicit:
            torque, torque_unsaturated, error, error_dot, surface, virtual_control = (
                smc_implicit_law(theta, theta_dot, reference, reference_dot, reference_ddot, f,
                                 g, gains.lambda_, gains.switching_gain, gains.tau, period,
                                 self.limits.torque_min, self.limits.torque_max))
        else:
            period = self._period
            torque, torque_unsaturated, error, error_dot, surface, virtual_control = smc_law(
                theta, theta_dot, reference, reference_dot, reference_ddot, f, g, gains.lambda_,
                gains.switching_gain, gains.tau, self.boundary_width, self.limits.torque_min,
                self.limits.torque_max)
        return ControlOutput(
            torque=torque,
            torque_unsaturated=torque_unsaturated,
            equilibrium=theta_e,
            reference=reference,
            reference_dot=reference_dot,
            reference_ddot=reference_ddot,
            error=error,
            error_dot=error_dot,
            s1=error,
            s2=surface,
            observer_z=0.0,
            observer_s=0.0,
            disturbance_estimate=0.0,
            drift=f,
            input_gain=g,
            virtual_control=virtual_control,
            observer_reset=fresh,
            sample_period=period,
        )


def smc_law(theta, theta_dot, reference, reference_dot, reference_ddot, f, g, lambda_,
            switching_gain, tau, width, torque_min, torque_max):
    """One sample of the SMC law (module docstring), on plain numbers: the measured ``theta``,
    ``theta_dot``, the reference and its derivatives, the model's ``f``, ``g``, the gains of
    :class:`SmcGains`, the boundary layer ``width`` and the output limits [N m]. Returns
    ``(torque, torque_unsaturated, error, error_dot, surface, virtual_control)``; the
    controller and the compiled batch law (:mod:`pdsr_control.compiled`) both run it."""
    error = theta - reference
    error_dot = theta_dot - reference_dot
    surface = error_dot + lambda_ * error
    virtual_control = (
        -f
        + reference_ddot
        - lambda_ * error_dot
        - switching_gain * switch(surface, width)
    )
    torque_unsaturated = robust_inverse(g, tau, virtual_control)
    torque = saturate(torque_unsaturated, torque_min, torque_max)
    return torque, torque_unsaturated, error, error_dot, surface, virtual_control


def smc_implicit_law(theta, theta_dot, reference, reference_dot, reference_ddot, f, g, lambda_,
                     switching_gain, tau, period, torque_min, torque_max):
    """:func:`smc_law` with ``-K sign(s)`` replaced by its implicit step over ``period`` [s]
    (``-K sat(s / (Ts K))``, module docstring); same inputs and outputs, no ``width``."""
    error = theta - reference
    error_dot = theta_dot - reference_dot
    surface = error_dot + lambda_ * error
    _, switching = implicit_step(surface, period, 0.0, 0.0, 0.5, switching_gain)
    virtual_control = -f + reference_ddot - lambda_ * error_dot + switching
    torque_unsaturated = robust_inverse(g, tau, virtual_control)
    torque = saturate(torque_unsaturated, torque_min, torque_max)
    return torque, torque_unsaturated, error, error_dot, surface, virtual_control
