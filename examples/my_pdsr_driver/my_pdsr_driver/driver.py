"""my_driver: a pdsr robot driver, the template to copy (docs/driver-contract.md).

``ros2 run my_pdsr_driver my_driver --ros-args -p mode:=realtime``

:class:`pdsr_driver.driver_node.DriverNode` does the protocol (topics, stamps, seq, the
watchdog, actuator limits, the one-commander lock, lockstep and realtime schedules,
diagnostics). A driver writes ``read_state`` (the sensors) and ``apply_torque`` (the motor).
Here both talk to :class:`FirstOrderPlant`, a stand-in so that the template runs anywhere:
replace it by the robot's encoder reads and motor writes.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

from pdsr_driver.driver_node import DriverNode, run

from my_pdsr_driver.parameters import PARAMETER_SPECS

NODE_NAME = "my_driver"


@dataclass
class Sample:
    """One reading of the sensors (SI units, docs/driver-contract.md)."""

    theta: float
    theta_dot: float
    alpha: float
    alpha_dot: float
    alpha_ddot: float
    phi: float
    phi_dot: float
    x: float


class FirstOrderPlant:
    """Stand-in hardware: ``tau theta_dot = K u - theta`` (exact over a period with ``u``
    held), shell and slope at rest."""

    def __init__(self, period: float, theta: float, gain: float, time_constant: float) -> None:
        self.theta = theta
        self.torque = 0.0
        self._gain, self._tau = gain, time_constant
        self._decay = math.exp(-period / time_constant)

    def read_encoders(self) -> tuple[float, float]:
        """Pendulum angle [rad] and rate [rad/s]."""
        return self.theta, (self._gain * self.torque - self.theta) / self._tau

    def write_motor(self, torque: float) -> None:
        """Hold ``torque`` [N m] for one period."""
        self.torque = torque
        target = self._gain * torque
        self.theta = target + (self.theta - target) * self._decay


class MyDriver(DriverNode):
    """A driver = the node base + "read the sensors" + "apply a torque"."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PARAMETER_SPECS, hardware_id=NODE_NAME)
        values = self.parameter_values
        self.samples = values["my_driver.samples"]
        self.plant = FirstOrderPlant(self.period, values["my_driver.initial_theta"],
                                     values["my_driver.gain"], values["my_driver.time_constant"])
        self.first_torque = math.nan

    def read_state(self, n: int) -> Sample:
        theta, theta_dot = self.plant.read_encoders()
        return Sample(theta, theta_dot, alpha=0.0, alpha_dot=0.0, alpha_ddot=0.0,
                      phi=0.0, phi_dot=0.0, x=0.0)

    def apply_torque(self, torque: float, n: int) -> None:
        if n == 0:
            self.first_torque = torque
        self.plant.write_motor(torque)

    def finished(self, n: int) -> bool:
        return self.samples > 0 and n + 1 >= self.samples

    def summary(self) -> str:
        return (f"first torque {self.first_torque!r} N m, last torque {self.plant.torque!r} "
                f"N m, final theta {self.plant.theta!r} rad, ")


def main(args: list[str] | None = None) -> int:
    return run(MyDriver, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
