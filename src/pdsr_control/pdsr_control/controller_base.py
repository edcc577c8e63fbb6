"""Data types shared by every controller: one measurement in, one control output out.

The field names of :class:`ControlOutput` are exactly those of ``pdsr_msgs/ControllerState``
(plus ``torque``/``torque_unsaturated`` of ``pdsr_msgs/TorqueCommand``), so a node copies them
one to one. SI units, angles in radians (REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

from pdsr_common.parameter_schema import check_fields, parameter

from pdsr_control.controller_model import equilibrium_reference
from pdsr_control.delay_compensation import DelayCompensation, DelayEstimator
from pdsr_control.position_hold import PositionHold, PositionHoldConfig
from pdsr_control.sample_period import PeriodRule, SamplePeriod


@dataclass(frozen=True, slots=True)
class Measurement:
    """One sample of the robot as a controller sees it.

    Attributes:
        t: sample time [s] (simulation or measurement time; controllers integrate with their
            own fixed period, not with differences of ``t``).
        theta: pendulum angle from the plane normal [rad].
        theta_dot: [rad/s].
        alpha: slope of the plane [rad].
        alpha_dot: [rad/s].
        alpha_ddot: [rad/s^2].
        phi: shell rotation relative to the plane [rad], > 0 rolls uphill.
        phi_dot: [rad/s].
        applied_torque: the motor torque really applied over the period that ended at this
            sample (``PlantState.applied_torque``) [N m]; NaN = not reported (the implicit
            TSMC then predicts without the delayed disturbance estimate).
        applied_state_seq: the ``state_seq`` of the command whose torque was applied over
            the period that ended at this sample (``PlantState.applied_state_seq``); -1 = the
            safe torque or no command was applied, or not reported.
        seq: the sample counter (``PlantState.seq``); -1 = not known (the controller then
            counts its samples itself).
    """

    t: float
    theta: float
    theta_dot: float
    alpha: float
    alpha_dot: float = 0.0
    alpha_ddot: float = 0.0
    phi: float = 0.0
    phi_dot: float = 0.0
    applied_torque: float = math.nan
    applied_state_seq: int = -1
    seq: int = -1


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """The command for one measurement and the controller internals behind it.

    Attributes:
        torque: motor torque command after the controller's output saturation [N m].
        torque_unsaturated: the control law's output ``v`` before that saturation [N m].
        equilibrium: ``theta_e(alpha)`` of the controller's model [rad]; the tracking metrics
            use ``theta - equilibrium`` (equal to ``error`` unless position hold is on).
        reference: desired theta (theta_e, or the position-hold shaped reference) [rad].
        reference_dot: [rad/s].
        reference_ddot: [rad/s^2].
        error: theta - reference [rad].
        error_dot: theta_dot - reference_dot [rad/s] (with ``implicit.velocity_filter_hz``:
            the law's filtered rate, not the measured one).
        s1: TSMC ``s1`` (= error); SMC: error [rad].
        s2: TSMC ``s2`` (includes the observer's ``s``); SMC: ``s = error_dot + lambda error``.
        observer_z: TSMC observer state ``z`` [rad/s] (SMC: 0).
        observer_s: TSMC observer sliding variable ``s = z - theta_dot`` [rad/s] (SMC: 0).
        disturbance_estimate: estimated compound disturbance ``D_hat`` [rad/s^2] (SMC: 0).
        drift: controller model's ``f(theta, theta_dot, alpha)`` [rad/s^2].
        input_gain: controller model's ``g(theta)`` [rad/s^2 per N m].
        virtual_control: ``v_r`` [rad/s^2].
        observer_reset: true on the sample where the observer was (re)initialised.
        sample_period: the period the law integrated with on this sample [s]
            (``1 / control_rate_hz``, or from the stamps: :mod:`pdsr_control.sample_period`).
        disturbance_prediction: implicit TSMC: the one-step-delayed estimate ``d_hat`` of the
            lumped disturbance used in the prediction (low-passed with
            ``implicit.disturbance_filter_hz``) [rad/s^2]; 0 otherwise.
        disturbance_prediction_valid: implicit TSMC with prediction: false on a sample where
            ``d_hat`` was set to 0 (first sample, after a reset or a missed sample, or
            ``applied_torque`` not reported); false for every other law.
        compensated_delay: the loop delay the law compensated on this sample [periods]
            (``delay_compensation.*``; 0: none).
        measured_delay: the loop delay measured from ``applied_state_seq``
            (``delay_compensation.periods = -1``) [periods]; -1 when not measured.
    """

    torque: float
    torque_unsaturated: float
    equilibrium: float
    reference: float
    reference_dot: float
    reference_ddot: float
    error: float
    error_dot: float
    s1: float
    s2: float
    observer_z: float
    observer_s: float
    disturbance_estimate: float
    drift: float
    input_gain: float
    virtual_control: float
    observer_reset: bool
    sample_period: float = math.nan
    disturbance_prediction: float = 0.0
    disturbance_prediction_valid: bool = False
    compensated_delay: int = 0
    measured_delay: int = -1


DISCRETIZATIONS = ("explicit", "implicit")
"""``explicit``: the laws evaluated at the sample, explicit Euler (the paper as written);
``implicit``: backward Euler of the set-valued and fractional terms (docs)."""


@dataclass(frozen=True)
class Discretization:
    """How the sampled law is computed (parameters ``discretization``, ``implicit.*``).

    Attributes:
        method: ``"explicit"`` (default, the paper) or ``"implicit"``.
        disturbance_prediction: implicit TSMC only: predict the observer variable with the
            drift and the one-step-delayed disturbance estimate (true), or use ``y = s_n``.
        disturbance_filter_hz: implicit TSMC with prediction only: cutoff of the first-order
            low-pass on the delayed disturbance estimate [Hz]; 0 = off (the raw estimate).
        velocity_filter_hz: implicit laws only: cutoff of the filtered ``theta_dot`` the law
            uses instead of the measured one [Hz] (TSMC: model-based estimate; SMC: plain
            low-pass); 0 = off.
        sampled_surface: implicit TSMC only: the sample-consistent surface (false: the
            surface terms at the sample, as before).
    """

    PARAMETER_PREFIX: ClassVar[str] = "implicit."

    method: str = parameter(
        "explicit", "sampled law: 'explicit' (paper, explicit Euler) or 'implicit' (backward "
        "Euler of the sliding-mode terms)", name="discretization", choices=DISCRETIZATIONS)
    disturbance_prediction: bool = parameter(
        True, "implicit TSMC: predict the observer variable with the drift and the "
        "one-step-delayed disturbance estimate (false: y = s_n)")
    disturbance_filter_hz: float = parameter(
        0.0, "implicit TSMC with prediction: cutoff of the first-order low-pass on the "
        "delayed disturbance estimate (0: off, the raw estimate); below control_rate_hz / 2",
        "Hz", min_value=0.0)
    velocity_filter_hz: float = parameter(
        0.0, "implicit laws: the law uses a filtered theta_dot, low-pass toward the "
        "measurement with this cutoff (TSMC with prediction: a model-based estimate that "
        "predicts with f, g, the applied torque and d_hat; SMC: a plain first-order "
        "low-pass; 0: off, the measured theta_dot); below control_rate_hz / 2", "Hz",
        min_value=0.0)

    sampled_surface: bool = parameter(
        False, "implicit TSMC: sample-consistent surface, the error acceleration held over "
        "the period chosen so that the sampled s2 lands on the implicit reaching-law value "
        "(false: the surface terms evaluated at the sample)")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.sampled_surface and not (self.implicit and self.disturbance_prediction):
            raise ValueError("parameter 'implicit.sampled_surface' true needs discretization "
                             "'implicit' with implicit.disturbance_prediction true (the surface "
                             "is solved with the delayed disturbance estimate)")
        for name in ("disturbance_filter_hz", "velocity_filter_hz"):
            if getattr(self, name) > 0.0 and not self.implicit:
                raise ValueError(f"parameter 'implicit.{name}' > 0 needs discretization "
                                 "'implicit' (the explicit law is the paper's, unfiltered)")
        if self.disturbance_filter_hz > 0.0 and not self.disturbance_prediction:
            raise ValueError("parameter 'implicit.disturbance_filter_hz' > 0 needs "
                             "implicit.disturbance_prediction true (it filters the estimate "
                             "of the prediction)")

    @property
    def implicit(self) -> bool:
        """True for ``method == "implicit"``."""
        return self.method == "implicit"


@runtime_checkable
class Controller(Protocol):
    """What the node and the offline runner need from a controller (a plug-in's too:
    :mod:`pdsr_control.plugins`, docs/controllers.md)."""

    name: str
    """``"tsmc"``, ``"smc"`` or a plug-in's name (the ``controller`` field of
    ``ControllerState``)."""

    def update(self, measurement: Measurement) -> ControlOutput:
        """Compute the command for one sample and advance the internal state by one period."""
        ...

    def reset(self) -> None:
        """Forget all internal state; the next ``update`` re-initialises from its measurement."""
        ...


@dataclass(frozen=True)
class OutputLimits:
    """The controller's own output saturation (parameters ``output.torque_min/max``) [N m].

    The control laws never read these: the paper treats the actuator limits as unknown; they
    only clamp the command that leaves the controller.
    """

    PARAMETER_PREFIX: ClassVar[str] = "output."

    torque_min: float = parameter(-1.0, "controller output saturation, lower", "N m",
                                  read_only=False)
    torque_max: float = parameter(1.5, "controller output saturation, upper", "N m",
                                  read_only=False)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.torque_min >= self.torque_max:
            raise ValueError(
                f"output.torque_min ({self.torque_min} N m) must be smaller than "
                f"output.torque_max ({self.torque_max} N m)"
            )


class SlidingModeController:
    """What the TSMC and the SMC share: model, gains, output limits, boundary layer and the
    optional position-hold outer loop, validated at construction and on :meth:`configure`.

    Subclasses add their law in ``update`` and their own state in :meth:`reset` (calling
    ``super().reset()``); ``gains`` is the law's own validated gains dataclass.
    ``discretization`` is fixed at construction.
    """

    def __init__(
        self,
        model: Any,
        gains: Any,
        limits: OutputLimits,
        control_period: float,
        boundary_width: float = 0.0,
        position_hold: PositionHoldConfig | None = None,
        discretization: Discretization | None = None,
        delay_compensation: DelayCompensation | None = None,
    ) -> None:
        if not (math.isfinite(control_period) and control_period > 0.0):
            raise ValueError(f"control period must be > 0 s, got {control_period!r}")
        self._period = control_period
        self.discretization = discretization or Discretization()
        self.delay_compensation = delay_compensation or DelayCompensation()
        self._delay_estimator = DelayEstimator(self.delay_compensation.window)
        self._sample_period = SamplePeriod(PeriodRule(control_period))
        self._hold = PositionHold(position_hold or PositionHoldConfig(), control_period)
        self.configure(model, gains, limits, boundary_width, position_hold)
        self.reset()

    def configure(
        self,
        model: Any,
        gains: Any,
        limits: OutputLimits,
        boundary_width: float = 0.0,
        position_hold: PositionHoldConfig | None = None,
    ) -> None:
        """Replace model, gains and limits at run time, keeping the law's state."""
        if not (math.isfinite(boundary_width) and boundary_width >= 0.0):
            raise ValueError(f"boundary_layer.width must be >= 0, got {boundary_width!r}")
        if boundary_width > 0.0 and self.discretization.implicit:
            raise ValueError("boundary_layer.width > 0 and discretization 'implicit' exclude "
                             "each other (the implicit law replaces sign() by a projection)")
        self.model = model
        self.gains = gains
        self.limits = limits
        self.boundary_width = boundary_width
        if position_hold is not None:
            self._hold.configure(position_hold)

    def reset(self) -> None:
        """Forget the position-hold state and the stamps of the period estimate."""
        self._hold.reset()
        self._sample_period.reset()

    def _reference(self, measurement: Measurement) -> tuple[float, float, float, float]:
        """``(theta_e, reference, reference_dot, reference_ddot)`` for ``measurement``: the
        model's equilibrium [rad] and the reference the law tracks, shaped by the position-hold
        outer loop when it is on [rad, rad/s, rad/s^2]."""
        theta_e, theta_e_dot, theta_e_ddot = equilibrium_reference(
            self.model, measurement.alpha, measurement.alpha_dot, measurement.alpha_ddot
        )
        return (theta_e, *self._hold.shape(
            measurement.phi, measurement.phi_dot, theta_e, theta_e_dot, theta_e_ddot
        ))
