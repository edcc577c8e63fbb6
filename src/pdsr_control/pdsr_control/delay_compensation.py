"""Input-delay compensation by state prediction (parameters ``delay_compensation.*``).

A command computed from state ``n`` that first acts over period ``n + d`` is computed from the
state predicted at ``t_{n+d}``: the controller's model ``theta_ddot = f + g u + d_hat`` is
integrated over the ``d`` periods with the torques that will act in them (the commands in
flight). ``d`` is fixed (``periods > 0``) or measured from ``PlantState.applied_state_seq``
(``periods = -1``). Derivation, rules and figures: docs/delay-compensation.md. ROS-free.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from typing import ClassVar

from pdsr_common.parameter_schema import check_fields, parameter

from pdsr_control.controller_model import ControllerModel, drift, input_gain

MEASURED = -1
"""``delay_compensation.periods`` value: measure the loop delay from ``applied_state_seq``."""
PREDICTION_SUBSTEPS = 4
"""RK4 steps per control period of the prediction."""


@dataclass(frozen=True)
class DelayCompensation:
    """Parameters ``delay_compensation.*`` (fixed at start).

    Attributes:
        periods: whole control periods between a state and the period its command first acts
            in, beyond the next one: 0 = off (the law as without it, bit for bit), ``N > 0`` =
            fixed, -1 = measured from ``PlantState.applied_state_seq``.
        history: commands kept in flight and the largest delay compensated [periods].
        window: samples over which a measured delay is the most frequent value [samples].
    """

    PARAMETER_PREFIX: ClassVar[str] = "delay_compensation."

    periods: int = parameter(
        0, "implicit TSMC: loop delay to compensate by predicting the state with the model "
        "(0: off; N: N periods; -1: measured from PlantState.applied_state_seq)", "periods",
        min_value=MEASURED)
    history: int = parameter(
        16, "commands kept in flight: the largest delay compensated (periods must not "
        "exceed it)", "periods", min_value=1)
    window: int = parameter(
        15, "measured delay: the most frequent value over this many samples (robust to a "
        "single late or lost command)", "samples", min_value=1)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.periods > self.history:
            raise ValueError(f"parameter 'delay_compensation.periods' ({self.periods}) exceeds "
                             f"delay_compensation.history ({self.history}): the controller keeps "
                             "only that many commands in flight")

    @property
    def enabled(self) -> bool:
        """True unless ``periods == 0``."""
        return self.periods != 0


def loop_delay(state_seq: int, applied_state_seq: int) -> int | None:
    """The delay ``d`` [periods] shown by one sample: ``state_seq - 1 - applied_state_seq``
    (state ``state_seq`` reports the command applied over the period that ended at it; the
    command answering state ``k`` acts over ``[t_{k+d}, t_{k+d+1}]``). None when nothing is
    known (either seq negative: safe torque, none applied, not reported) or the report is
    impossible (the command of a future state)."""
    if state_seq < 0 or applied_state_seq < 0:
        return None
    delay = state_seq - 1 - applied_state_seq
    return delay if delay >= 0 else None


class DelayEstimator:
    """The loop delay as the most frequent :func:`loop_delay` over the last ``window`` samples
    (ties: the larger); 0 before the first report."""

    def __init__(self, window: int) -> None:
        self._recent: deque[int] = deque(maxlen=window)
        self.delay = 0

    def reset(self) -> None:
        """Forget the reports (the delay is kept: the link did not change with a reset)."""
        self._recent.clear()

    def update(self, state_seq: int, applied_state_seq: int) -> int:
        """Take one sample's report; return the current estimate [periods]."""
        observed = loop_delay(state_seq, applied_state_seq)
        if observed is not None:
            self._recent.append(observed)
            counts = Counter(self._recent)
            self.delay = max(counts, key=lambda d: (counts[d], d))
        return self.delay


class CommandsInFlight:
    """The torques the controller sent, by the ``state_seq`` they answer, for the last
    ``history`` states [N m]."""

    def __init__(self, history: int) -> None:
        self._history = history
        self._sent: dict[int, float] = {}

    def reset(self) -> None:
        """Forget every command."""
        self._sent.clear()

    def record(self, state_seq: int, torque: float) -> None:
        """Remember the command answering ``state_seq``."""
        self._sent[state_seq] = torque
        stale = state_seq - self._history
        for seq in [s for s in self._sent if s <= stale]:
            del self._sent[seq]

    def torques(self, state_seq: int, delay: int, held: float) -> list[float]:
        """The torques that act over the ``delay`` periods from the sample ``state_seq`` on:
        period ``state_seq + j`` gets the command of state ``state_seq - delay + j``; one that
        was not sent (start, reset, a state never answered) is ``held`` (the torque the robot
        reports it applied last)."""
        torques = []
        for j in range(delay):
            torques.append(self._sent.get(state_seq - delay + j, held))
            held = torques[-1]
        return torques


@dataclass(frozen=True)
class PredictedState:
    """The state predicted ``horizon`` seconds ahead (slope moving with constant
    ``alpha_ddot``). Angles [rad], rates [rad/s], ``alpha_ddot`` [rad/s^2]."""

    theta: float
    theta_dot: float
    alpha: float
    alpha_dot: float
    alpha_ddot: float
    horizon: float


def predict_state(
    model: ControllerModel, theta: float, theta_dot: float, alpha: float, alpha_dot: float,
    alpha_ddot: float, torques: list[float], disturbance: float, period: float,
) -> PredictedState:
    """Integrate ``theta_ddot = f(theta, theta_dot, alpha(t)) + g(theta) u + disturbance`` over
    one period per torque in ``torques`` [N m] (RK4, :data:`PREDICTION_SUBSTEPS` per period),
    with ``alpha(t) = alpha + alpha_dot t + alpha_ddot t^2 / 2``. ``disturbance`` [rad/s^2]
    is held constant; ``period`` [s]."""
    h = period / PREDICTION_SUBSTEPS
    t = 0.0

    def acceleration(angle: float, rate: float, time: float, torque: float) -> float:
        slope = alpha + alpha_dot * time + 0.5 * alpha_ddot * time * time
        return (drift(model, angle, rate, slope) + input_gain(model, angle) * torque
                + disturbance)

    for torque in torques:
        for _ in range(PREDICTION_SUBSTEPS):
            k1 = acceleration(theta, theta_dot, t, torque)
            k2 = acceleration(theta + 0.5 * h * theta_dot, theta_dot + 0.5 * h * k1,
                              t + 0.5 * h, torque)
            k3 = acceleration(theta + 0.5 * h * (theta_dot + 0.5 * h * k1),
                              theta_dot + 0.5 * h * k2, t + 0.5 * h, torque)
            k4 = acceleration(theta + h * (theta_dot + 0.5 * h * k2), theta_dot + h * k3,
                              t + h, torque)
            theta, theta_dot = (
                theta + h * theta_dot + h * h / 6.0 * (k1 + k2 + k3),
                theta_dot + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
            )
            t += h
    return PredictedState(theta, theta_dot, alpha + alpha_dot * t + 0.5 * alpha_ddot * t * t,
                          alpha_dot + alpha_ddot * t, alpha_ddot, t)


def finite_or(value: float, fallback: float) -> float:
    """``value`` if it is finite, else ``fallback``."""
    return value if math.isfinite(value) else fallback
