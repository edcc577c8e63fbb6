"""Terminal sliding mode control with a terminal sliding mode disturbance observer (paper 3.2).

Continuous-time law (paper section 3.2 with the corrections of docs/model-notes.md: ``f``
with the corrected sign, ``s1^(p1/q1)``, ``|f(x1, x2)|``, and the ``+ s`` in ``s2``)::

    s      = z - theta_dot                                      observer sliding variable
    z_dot  = -k s - gamma sign(s) - eps sig(s, p0/q0) - |f| sign(s) + v_r
    s1     = theta - y_d
    s2     = s1_dot + alpha1 s1 + beta1 sig(s1, p1/q1) + s
    D_hat  = -k s - gamma sign(s) - eps sig(s, p0/q0) - |f| sign(s) - f
    v_r    = -f + y_d_ddot - alpha1 s1_dot - beta1 d/dt sig(s1, p1/q1) - D_hat
             - delta s2 - mu sig(s2, p2/q2)
    v      = g (g^2 + tau)^-1 v_r ,   u = sat(v, torque_min, torque_max)

with ``sig(x, p/q) = sign(x) |x|^(p/q)``.

Sampled-time interpretation (what this code computes at sample ``n``, period ``Ts``)
-----------------------------------------------------------------------------------
- ``y_d, y_d_dot, y_d_ddot``: ``theta_e`` and its analytic derivatives from the measured
  ``alpha, alpha_dot, alpha_ddot`` (or the position-hold shaped reference).
- ``s1 = theta_n - y_d``; ``s1_dot = theta_dot_n - y_d_dot`` (measured rate, no differencing).
- ``d/dt sig(s1, p1/q1) = (p1/q1) max(|s1|, eta)^(p1/q1 - 1) s1_dot``
  (docs/model-notes.md#fractional-powers).
- ``s = z_n - theta_dot_n`` with the observer state ``z_n`` *before* this sample's step;
  ``z_0 = theta_dot_0`` on the first sample and after :meth:`TsmcController.reset`.
- ``f, g`` from the controller's model at ``(theta_n, theta_dot_n, alpha_n)``.
- The observer advances by explicit Euler, ``z_{n+1} = z_n + Ts z_dot_n``, using ``v_r`` of
  this sample (not the saturated ``u``: the law does not know the limits; the difference is
  in the compound disturbance). The reported ``observer_z`` is ``z_n``.
- With ``boundary_layer.width > 0`` every ``sign(.)`` above becomes ``sat(. / width)``.

Note (docs/model-notes.md#sampled-loop): substituting ``v_r`` gives ``z_dot`` without the
``k s`` term, but ``u`` contains ``+k s``; in closed loop ``s_{n+1} ~ (1 - k Ts) s_n``, so the
sampled loop is unstable for ``k Ts >= 2`` (500 Hz and slower at ``k = 1000``).

``discretization: implicit`` (option; derivation in docs/implicit-discretization.md), at
sample ``n`` with the period ``Ts`` of :mod:`pdsr_control.sample_period`::

    z_n   += Ts g_{n-1} (u_{n-1} - c_{n-1})   (c_{n-1}: the command of sample n-1; z_n is
             moved to the torque really applied, 0 when it was applied as sent, when not
             reported, on the first sample, after a reset or a missed sample)
    d_hat  = (theta_dot_n - theta_dot_{n-1}) / Ts - f_{n-1} - g_{n-1} u_{n-1}
             (u_{n-1} = Measurement.applied_torque of sample n; 0 on the first sample, after
             a reset or a missed sample, and with implicit.disturbance_prediction false)
    y      = s_n - Ts (f_n + d_hat)        (prediction; y = s_n without it)
    C      = (x - y) / Ts,  x = y - Ts (k x + (gamma + |f|) Sgn(x) + eps sig(x, p0/q0))
    D_hat  = C - f
    R      = (x2 - s2) / Ts,  x2 = s2 - Ts (delta x2 + mu sig(x2, p2/q2))
    v_r    = -f + y_d_ddot - alpha1 s1_dot - beta1 d/dt sig(s1, p1/q1) - D_hat + R
    z_{n+1} = z_n + Ts (C + v_r)

each inclusion solved by :func:`pdsr_control.sliding.implicit_step`.

``implicit.sampled_surface`` (option; docs/implicit-discretization.md, "The sample-consistent
surface") replaces the surface terms: with ``x`` and ``x2`` the implicit next values of ``s``
and ``s2``, ``A`` = :func:`pdsr_control.sliding.sampled_error_acceleration`
``(s1, s1_dot, x, x2)`` and ``v_r = -f + y_d_ddot + A - d_hat``.

``delay_compensation.periods`` (option; docs/delay-compensation.md): with a loop delay of
``d > 0`` periods the law above runs on the state predicted ``d`` periods ahead
(:func:`pdsr_control.delay_compensation.predict_state` with the commands in flight and
``d_hat``); ``d_hat`` itself and the previous sample stay those of the measurements.

Options against sensor noise (both 0 = off, the law above bit for bit; docs/implicit-
discretization.md, "Measurement noise"): ``implicit.velocity_filter_hz = f_v`` replaces the
measured ``theta_dot_n`` everywhere above (``s``, ``s1_dot``, ``f``, ``d_hat``) by the estimate
``v_n = theta_dot_n + a_v (v_{n-1} + Ts (f_{n-1} + g_{n-1} u_{n-1} + d_hat_{n-1}) -
theta_dot_n)`` (:func:`estimate_velocity`); ``implicit.disturbance_filter_hz = f_d`` replaces
``d_hat`` by ``d_f,n = d_hat_n + a_d (d_f,n-1 - d_hat_n)`` (:func:`filter_disturbance`), with
the poles ``a = exp(-2 pi f Ts)`` (:func:`low_pass_coefficient`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar

from pdsr_common.parameter_schema import POSITIVE, check_fields, parameter

from pdsr_control.controller_base import (
    ControlOutput,
    Measurement,
    OutputLimits,
    SlidingModeController,
)
from pdsr_control.controller_model import (
    ControllerModel,
    drift,
    input_gain,
)
from pdsr_control.delay_compensation import (
    MEASURED,
    CommandsInFlight,
    finite_or,
    predict_state,
)
from pdsr_control.position_hold import PositionHoldConfig
from pdsr_control.sliding import (
    check_odd_ratio,
    implicit_step,
    low_pass,
    low_pass_coefficient,
    robust_inverse,
    sampled_error_acceleration,
    saturate,
    sig,
    sig_rate,
    switch,
)

_GAIN = {"read_only": False, **POSITIVE}
"""A design gain: > 0 (the paper's gains are all positive), may change at run time."""
_EXPONENT = {"read_only": False, "min_value": 1}
"""An exponent numerator or denominator: a positive odd integer (checked per pair)."""


@dataclass(frozen=True)
class TsmcGains:
    """Design parameters of the TSMC and its observer (parameters ``tsmc.*``; paper defaults).

    Attributes:
        k: observer linear gain [1/s].
        gamma: observer switching gain [rad/s^2] (paper: ``gamma >= |D|``).
        epsilon: observer fractional gain.
        p0, q0: observer exponent ``p0/q0`` (positive odd integers, ``p0 < q0``).
        alpha1: linear gain of ``s2`` [1/s].
        beta1: fractional gain of ``s2``.
        p1, q1: exponent of ``s1`` in ``s2``.
        p2, q2: exponent of ``s2`` in the reaching law.
        delta: linear reaching gain [1/s].
        mu: fractional reaching gain.
        tau: singularity-robust inverse regularisation [(rad/s^2/(N m))^2].
        eta: floor of ``|s1|`` in ``d/dt sig(s1)`` [rad].
    """

    PARAMETER_PREFIX: ClassVar[str] = "tsmc."

    k: float = parameter(1000.0, "observer linear gain k", "1/s", **_GAIN)
    gamma: float = parameter(10.0, "observer switching gain gamma (>= |D|)", "rad/s^2", **_GAIN)
    epsilon: float = parameter(0.8, "observer fractional gain epsilon", **_GAIN)
    p0: int = parameter(7, "observer exponent numerator p0 (odd, < q0)", **_EXPONENT)
    q0: int = parameter(9, "observer exponent denominator q0 (odd)", **_EXPONENT)
    alpha1: float = parameter(100.0, "s2 linear gain alpha1", "1/s", **_GAIN)
    beta1: float = parameter(0.7, "s2 fractional gain beta1", **_GAIN)
    p1: int = parameter(3, "s1 exponent numerator p1 (odd, < q1)", **_EXPONENT)
    q1: int = parameter(5, "s1 exponent denominator q1 (odd)", **_EXPONENT)
    p2: int = parameter(3, "s2 exponent numerator p2 (odd, < q2)", **_EXPONENT)
    q2: int = parameter(5, "s2 exponent denominator q2 (odd)", **_EXPONENT)
    delta: float = parameter(100.0, "reaching law linear gain delta", "1/s", **_GAIN)
    mu: float = parameter(0.6, "reaching law fractional gain mu", **_GAIN)
    tau: float = parameter(0.01, "singularity-robust inverse regularisation tau",
                           "(rad/s^2/(N m))^2", **_GAIN)
    eta: float = parameter(1e-6, "floor of |s1| in d/dt sig(s1)", "rad", **_GAIN)

    def __post_init__(self) -> None:
        check_fields(self)
        for p_name, q_name in (("p0", "q0"), ("p1", "q1"), ("p2", "q2")):
            check_odd_ratio(
                f"tsmc.{p_name}", getattr(self, p_name), f"tsmc.{q_name}", getattr(self, q_name)
            )


class TsmcController(SlidingModeController):
    """Paper TSMC + observer; one :meth:`update` per control period (see module docstring).

    Built as ``TsmcController(model, gains: TsmcGains, limits, control_period,
    boundary_width, position_hold)`` (:class:`pdsr_control.controller_base.SlidingModeController`).
    """

    name = "tsmc"

    def configure(
        self,
        model: ControllerModel,
        gains: TsmcGains,
        limits: OutputLimits,
        boundary_width: float = 0.0,
        position_hold: PositionHoldConfig | None = None,
    ) -> None:
        """Replace model, gains and limits at run time, keeping the observer state."""
        super().configure(model, gains, limits, boundary_width, position_hold)
        self._e0 = gains.p0 / gains.q0
        self._e1 = gains.p1 / gains.q1
        self._e2 = gains.p2 / gains.q2

    def reset(self) -> None:
        """Forget the observer state, the previous sample and the position-hold state."""
        self._z: float | None = None
        self._previous: tuple | None = None  # theta_dot, f, g, d_hat, valid of sample n-1
        self._sent = math.nan  # implicit: the torque commanded for sample n-1 [N m]
        self._filtered_disturbance = math.nan  # low-pass state of d_hat (NaN: none yet)
        self._seq = -1  # the last sample's seq (counted when the measurements carry none)
        self._delay_estimator.reset()  # forgets the reports, keeps the measured delay
        self._in_flight = CommandsInFlight(self.delay_compensation.history)
        super().reset()

    @property
    def observer_state(self) -> float | None:
        """``z`` for the next sample [rad/s] (None until the first sample after a reset)."""
        return self._z

    def update(self, measurement: Measurement) -> ControlOutput:
        if self.discretization.implicit:
            return self._update_implicit(measurement)
        gains = self.gains
        model = self.model
        theta = measurement.theta
        theta_dot = measurement.theta_dot
        theta_e, reference, reference_dot, reference_ddot = self._reference(measurement)
        observer_reset = self._z is None
        z = theta_dot if observer_reset else self._z

        f = drift(model, theta, theta_dot, measurement.alpha)
        g = input_gain(model, theta)
        (torque, torque_unsaturated, self._z, s, s1, s1_dot, s2, disturbance_estimate,
         virtual_control) = tsmc_law(
            z, theta, theta_dot, reference, reference_dot, reference_ddot, f, g, gains.k,
            gains.gamma, gains.epsilon, self._e0, gains.alpha1, gains.beta1, self._e1,
            gains.delta, gains.mu, self._e2, gains.tau, gains.eta, self.boundary_width,
            self._period, self.limits.torque_min, self.limits.torque_max)

        return ControlOutput(
            torque=torque,
            torque_unsaturated=torque_unsaturated,
            equilibrium=theta_e,
            reference=reference,
            reference_dot=reference_dot,
            reference_ddot=reference_ddot,
            error=s1,
            error_dot=s1_dot,
            s1=s1,
            s2=s2,
            observer_z=z,
            observer_s=s,
            disturbance_estimate=disturbance_estimate,
            drift=f,
            input_gain=g,
            virtual_control=virtual_control,
            observer_reset=observer_reset,
            sample_period=self._period,
        )

    def _update_implicit(self, measurement: Measurement) -> ControlOutput:
        """The ``implicit`` law of the module docstring."""
        gains = self.gains
        model = self.model
        theta = measurement.theta
        theta_e, reference, reference_dot, reference_ddot = self._reference(measurement)
        period = self._sample_period.update(measurement.t)
        previous = self._previous  # theta_dot, f, g, d_hat, d_hat valid of sample n-1
        adjacent = previous is not None and self._sample_period.consecutive
        theta_dot = measurement.theta_dot
        velocity_cutoff = self.discretization.velocity_filter_hz
        if velocity_cutoff > 0.0 and adjacent:
            theta_dot = estimate_velocity(
                measurement.theta_dot, *previous, measurement.applied_torque, period,
                low_pass_coefficient(velocity_cutoff, period))
        observer_reset = self._z is None
        if observer_reset:
            z = theta_dot
        elif adjacent:  # moved to the torque really applied over [t_{n-1}, t_n]
            z = self._z + applied_torque_offset(measurement.applied_torque, self._sent,
                                                previous[2], period)
        else:
            z = self._z

        f = drift(model, theta, theta_dot, measurement.alpha)
        g = input_gain(model, theta)

        predict = self.discretization.disturbance_prediction
        if predict and adjacent:
            d_hat, valid = delayed_disturbance(
                theta_dot, previous[0], previous[1], previous[2], measurement.applied_torque,
                period,
            )
        else:
            d_hat, valid = 0.0, False
        cutoff = self.discretization.disturbance_filter_hz
        if cutoff > 0.0:
            self._filtered_disturbance, d_hat, valid = filter_disturbance(
                self._filtered_disturbance, d_hat, valid, low_pass_coefficient(cutoff, period))
        self._previous = (theta_dot, f, g, d_hat, valid)
        compensated, measured = 0, -1
        if self.delay_compensation.enabled:
            seq = measurement.seq if measurement.seq >= 0 else self._seq + 1
            compensated, measured = self._delay(measurement, seq)
            if compensated > 0:  # the law runs on the state its command will act from
                predicted = predict_state(
                    model, theta, theta_dot, measurement.alpha, measurement.alpha_dot,
                    measurement.alpha_ddot,
                    self._in_flight.torques(seq, compensated, self._held_torque(measurement)),
                    d_hat, period)
                _, reference, reference_dot, reference_ddot = self._reference(
                    replace(measurement, t=measurement.t + predicted.horizon,
                            theta=predicted.theta, theta_dot=predicted.theta_dot,
                            alpha=predicted.alpha, alpha_dot=predicted.alpha_dot))
                theta, theta_dot = predicted.theta, predicted.theta_dot
                f = drift(model, theta, theta_dot, predicted.alpha)
                g = input_gain(model, theta)
                z = theta_dot if observer_reset else self._z
        (torque, torque_unsaturated, self._z, s, s1, s1_dot, s2, disturbance_estimate,
         virtual_control) = tsmc_implicit_law(
            z, theta, theta_dot, reference, reference_dot, reference_ddot, f, g, predict, d_hat,
            gains.k, gains.gamma, gains.epsilon, self._e0, gains.alpha1, gains.beta1, self._e1,
            gains.delta, gains.mu, self._e2, gains.tau, gains.eta, period,
            self.limits.torque_min, self.limits.torque_max,
            self.discretization.sampled_surface)
        self._sent = torque
        if self.delay_compensation.enabled:
            self._in_flight.record(seq, torque)
            self._seq = seq

        return ControlOutput(
            torque=torque,
            torque_unsaturated=torque_unsaturated,
            equilibrium=theta_e,
            reference=reference,
            reference_dot=reference_dot,
            reference_ddot=reference_ddot,
            error=s1,
            error_dot=s1_dot,
            s1=s1,
            s2=s2,
            observer_z=z,
            observer_s=s,
            disturbance_estimate=disturbance_estimate,
            drift=f,
            input_gain=g,
            virtual_control=virtual_control,
            observer_reset=observer_reset,
            sample_period=period,
            disturbance_prediction=d_hat,
            disturbance_prediction_valid=valid,
            compensated_delay=compensated,
            measured_delay=measured,
        )

    def _delay(self, measurement: Measurement, seq: int) -> tuple[int, int]:
        """``(compensated, measured)`` loop delay of this sample [periods]: the fixed
        ``delay_compensation.periods``, or the measured one (:class:`DelayEstimator`) up to
        ``delay_compensation.history``; ``measured`` is -1 when not measured."""
        compensation = self.delay_compensation
        if compensation.periods != MEASURED:
            return compensation.periods, -1
        measured = self._delay_estimator.update(seq, measurement.applied_state_seq)
        return min(measured, compensation.history), measured

    def _held_torque(self, measurement: Measurement) -> float:
        """The torque a period without a known command is predicted with [N m]: the one the
        robot reports it applied last, else the last command, else 0."""
        return finite_or(measurement.applied_torque, finite_or(self._sent, 0.0))


def tsmc_law(z, theta, theta_dot, reference, reference_dot, reference_ddot, f, g, k, gamma,
             epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta, width, period,
             torque_min, torque_max):
    """One sample of the TSMC law and observer (module docstring), on plain numbers.

    Inputs: observer state ``z`` [rad/s]; the measured ``theta``, ``theta_dot``; the reference
    and its derivatives; the model's ``f``, ``g`` at the sample; the gains of
    :class:`TsmcGains` with the exponents ``e0 = p0/q0``, ``e1``, ``e2``; the boundary layer
    ``width``; the control ``period`` [s]; the output limits [N m]. Returns ``(torque,
    torque_unsaturated, z_next, s, s1, s1_dot, s2, disturbance_estimate, virtual_control)``.
    :meth:`TsmcController.update` and the compiled batch law (:mod:`pdsr_control.compiled`)
    both run this code.
    """
    s = z - theta_dot
    switch_s = switch(s, width)
    observer_terms = -k * s - gamma * switch_s - epsilon * sig(s, e0) - abs(f) * switch_s
    disturbance_estimate = observer_terms - f

    s1 = theta - reference
    s1_dot = theta_dot - reference_dot
    s2 = s1_dot + alpha1 * s1 + beta1 * sig(s1, e1) + s
    virtual_control = (
        -f
        + reference_ddot
        - alpha1 * s1_dot
        - beta1 * sig_rate(s1, s1_dot, e1, eta)
        - disturbance_estimate
        - delta * s2
        - mu * sig(s2, e2)
    )
    torque_unsaturated = robust_inverse(g, tau, virtual_control)
    torque = saturate(torque_unsaturated, torque_min, torque_max)
    z_next = z + period * (observer_terms + virtual_control)
    return (torque, torque_unsaturated, z_next, s, s1, s1_dot, s2, disturbance_estimate,
            virtual_control)


def tsmc_implicit_law(z, theta, theta_dot, reference, reference_dot, reference_ddot, f, g,
                      predict, d_hat, k, gamma, epsilon, e0, alpha1, beta1, e1, delta, mu, e2,
                      tau, eta, period, torque_min, torque_max, sampled_surface):
    """One sample of the implicit TSMC law and observer (module docstring), on plain numbers.

    Inputs as :func:`tsmc_law` (no ``width``: the implicit law has no boundary layer), plus
    ``predict`` (``implicit.disturbance_prediction``) and the delayed disturbance estimate
    ``d_hat`` [rad/s^2] to predict with (0 where there is none); ``period`` is the sample's
    period [s]; ``sampled_surface`` (``implicit.sampled_surface``) replaces
    ``-alpha1 s1_dot - beta1 d/dt sig(s1) - D_hat + R`` by the error acceleration of
    :func:`pdsr_control.sliding.sampled_error_acceleration` less ``d_hat``. Returns what
    :func:`tsmc_law` returns. :meth:`TsmcController.update` and the compiled batch law
    (:mod:`pdsr_control.compiled`) both run this code.
    """
    s = z - theta_dot
    y = s - period * (f + d_hat) if predict else s
    x, correction = implicit_step(y, period, k, epsilon, e0, gamma + abs(f))
    disturbance_estimate = correction - f

    s1 = theta - reference
    s1_dot = theta_dot - reference_dot
    s2 = s1_dot + alpha1 * s1 + beta1 * sig(s1, e1) + s
    x2, reaching = implicit_step(s2, period, delta, mu, e2, 0.0)
    if sampled_surface:
        virtual_control = (
            -f
            + reference_ddot
            + sampled_error_acceleration(s1, s1_dot, x, x2, alpha1, beta1, e1, period)
            - d_hat
        )
    else:
        virtual_control = (
            -f
            + reference_ddot
            - alpha1 * s1_dot
            - beta1 * sig_rate(s1, s1_dot, e1, eta)
            - disturbance_estimate
            + reaching
        )
    torque_unsaturated = robust_inverse(g, tau, virtual_control)
    torque = saturate(torque_unsaturated, torque_min, torque_max)
    z_next = z + period * (correction + virtual_control)
    return (torque, torque_unsaturated, z_next, s, s1, s1_dot, s2, disturbance_estimate,
            virtual_control)


def delayed_disturbance(
    theta_dot: float, previous_theta_dot: float, previous_drift: float, previous_gain: float,
    applied_torque: float, period: float,
) -> tuple[float, bool]:
    """One-step-delayed estimate of the lumped disturbance on ``theta_ddot`` [rad/s^2].

    ``d_hat = (theta_dot_n - theta_dot_{n-1}) / Ts - f_{n-1} - g_{n-1} u_{n-1}`` with
    ``u_{n-1}`` the torque applied over ``[t_{n-1}, t_n]`` [N m]. Returns ``(d_hat, True)``,
    or ``(0, False)`` when ``applied_torque`` is not finite (not reported).
    """
    if not math.isfinite(applied_torque):
        return 0.0, False
    return ((theta_dot - previous_theta_dot) / period - previous_drift
            - previous_gain * applied_torque), True


def applied_torque_offset(
    applied_torque: float, commanded_torque: float, previous_gain: float, period: float,
) -> float:
    """What the observer state must add for the torque really applied [rad/s].

    ``z_n`` was advanced from sample ``n-1`` as if the command ``u_{n-1}`` of that sample held
    over ``[t_{n-1}, t_n]``; the plant reports what did (``applied_torque``: an older command
    when the answer came late, the safe torque of a watchdog, its own narrower limits). The
    offset ``Ts g_{n-1} (u_applied - u_{n-1})`` moves ``z_n`` to the applied torque; it is
    exactly 0 when the command was applied as sent, and 0 when ``applied_torque`` is not
    finite (not reported).
    """
    if not math.isfinite(applied_torque):
        return 0.0
    return period * previous_gain * (applied_torque - commanded_torque)


def filter_disturbance(
    state: float, raw: float, raw_valid: bool, coefficient: float,
) -> tuple[float, float, bool]:
    """Low-pass the delayed disturbance estimate ``d_hat`` [rad/s^2] (option
    ``implicit.disturbance_filter_hz``; docs/implicit-discretization.md).

    ``state`` is the filter's output of the previous sample, NaN when it has none (first
    sample, after a reset). A valid ``raw`` estimate starts the filter (the first one is
    taken as it is) or advances it by :func:`low_pass` with the pole ``coefficient``; an
    invalid one (missed sample, torque not reported) leaves the state as it is. Returns
    ``(state, d_hat, valid)``: the new state, the estimate to predict with (the state, or 0
    while there is none) and whether there is one.
    """
    if raw_valid:
        state = raw if math.isnan(state) else low_pass(state, raw, coefficient)
        return state, state, True
    if math.isnan(state):
        return state, 0.0, False
    return state, state, True


def estimate_velocity(
    theta_dot: float, previous_estimate: float, previous_drift: float, previous_gain: float,
    previous_disturbance: float, previous_valid: bool, applied_torque: float, period: float,
    coefficient: float,
) -> float:
    """Model-based estimate of ``theta_dot`` [rad/s] (option ``implicit.velocity_filter_hz``;
    docs/implicit-discretization.md): the previous estimate [rad/s] advanced by the model's
    ``f, g`` of sample ``n - 1``, the torque applied over the period [N m] and the disturbance
    estimate used at ``n - 1`` [rad/s^2] (valid: ``previous_valid``),
    ``v_pred = v_{n-1} + Ts (f_{n-1} + g_{n-1} u_{n-1} + d_hat_{n-1})``, then drawn toward the
    measurement by :func:`low_pass` with the pole ``coefficient``. The measured ``theta_dot``
    itself when there is nothing to predict with (``d_hat_{n-1}`` not valid, ``applied_torque``
    not finite).
    """
    if not (previous_valid and math.isfinite(applied_torque)):
        return theta_dot
    predicted = previous_estimate + period * (previous_drift + previous_gain * applied_torque
                                              + previous_disturbance)
    return low_pass(predicted, theta_dot, coefficient)
