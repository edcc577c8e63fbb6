"""PD control with gravity compensation on the controller's reduced model (ROS-free).

With the model's ``theta_ddot = f(theta, theta_dot, alpha) + g(theta) u`` (drift and input
gain of :mod:`pdsr_control.controller_model`) and the equilibrium reference ``theta_e(alpha)``
and its derivatives::

    e = theta - theta_e ,   e_dot = theta_dot - theta_e_dot
    theta_ddot_desired = theta_e_ddot - kp e - kd e_dot
    u = sat((theta_ddot_desired - f) / g, output.torque_min, output.torque_max)

Without disturbance and saturation the error obeys ``e_ddot + kd e_dot + kp e = 0``. No
observer: a model error or a disturbance leaves a steady error ``d / kp``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from pdsr_common.parameter_schema import POSITIVE, check_fields, parameter, specs_of
from pdsr_control.controller_base import ControlOutput, Measurement
from pdsr_control.controller_model import drift, equilibrium_reference, input_gain
from pdsr_control.plugins import ControllerPlugin

NAME = "pd_example"


@dataclass(frozen=True)
class PdGains:
    """Parameters ``pd_example.*``."""

    PARAMETER_PREFIX: ClassVar[str] = NAME + "."

    kp: float = parameter(100.0, "PD example: proportional gain kp", "1/s^2", read_only=False,
                          **POSITIVE)
    kd: float = parameter(20.0, "PD example: derivative gain kd", "1/s", read_only=False,
                          **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)


def pd_law(theta: float, theta_dot: float, reference: float, reference_dot: float,
           reference_ddot: float, f: float, g: float, kp: float,
           kd: float) -> tuple[float, float]:
    """``(theta_ddot_desired [rad/s^2], u [N m])`` before saturation."""
    desired = reference_ddot - kp * (theta - reference) - kd * (theta_dot - reference_dot)
    return desired, (desired - f) / g


class PdController:
    """PD with gravity compensation; one :meth:`update` per control period."""

    name = NAME

    def __init__(self, config: Any, gains: PdGains) -> None:
        self._period = config.control_period
        self.configure(config, gains)
        self.reset()

    def configure(self, config: Any, gains: PdGains) -> None:
        """New model, gains and output limits at run time (the law has no state to keep)."""
        self.model, self.gains, self.limits = config.model, gains, config.limits

    def reset(self) -> None:
        """The next output reports ``observer_reset`` (the law itself has no state)."""
        self._fresh = True

    def update(self, measurement: Measurement) -> ControlOutput:
        """The command for one sample (ValueError beyond the model's climb limit)."""
        theta, theta_dot = measurement.theta, measurement.theta_dot
        reference, reference_dot, reference_ddot = equilibrium_reference(
            self.model, measurement.alpha, measurement.alpha_dot, measurement.alpha_ddot)
        f = drift(self.model, theta, theta_dot, measurement.alpha)
        g = input_gain(self.model, theta)
        desired, u = pd_law(theta, theta_dot, reference, reference_dot, reference_ddot, f, g,
                            self.gains.kp, self.gains.kd)
        torque = min(max(u, self.limits.torque_min), self.limits.torque_max)
        fresh, self._fresh = self._fresh, False
        error, error_dot = theta - reference, theta_dot - reference_dot
        return ControlOutput(
            torque=torque, torque_unsaturated=u, equilibrium=reference, reference=reference,
            reference_dot=reference_dot, reference_ddot=reference_ddot, error=error,
            error_dot=error_dot, s1=error, s2=error_dot, observer_z=0.0, observer_s=0.0,
            disturbance_estimate=0.0, drift=f, input_gain=g, virtual_control=desired,
            observer_reset=fresh, sample_period=self._period)


PLUGIN = ControllerPlugin(name=NAME, config_class=PdGains, make=PdController)
"""The entry point of ``pdsr_control.controllers`` (no vector form: a batch runs one scalar
controller per run)."""
PARAMETER_SPECS = specs_of(PdGains)
"""The entry point of ``pdsr.parameters``."""

__all__ = ["NAME", "PARAMETER_SPECS", "PLUGIN", "PdController", "PdGains"]
