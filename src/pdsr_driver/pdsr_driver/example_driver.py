"""example_driver: the complete minimal driver of docs/driver-contract.md, on the node base.

``ros2 run pdsr_driver example_driver --ros-args -p mode:=realtime``

A real driver keeps this file's shape and replaces :class:`BenchRig` (a stand-in for the
hardware: a free rotor on a level plane, so that the example runs anywhere) by its encoder
reads and motor writes. Everything else (topics, stamps, commands, watchdog, limits, the
one-commander lock, diagnostics) is :class:`pdsr_driver.driver_node.DriverNode`'s.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from pdsr_driver.driver_node import DriverNode, run

NODE_NAME = "example_driver"
RIG_INERTIA = 0.01
"""Moment of inertia of the bench rig's rotor about the motor shaft [kg m^2]."""
SHELL_RADIUS = 0.10
"""Shell radius rho of the robot the rig stands in for [m]: x = rho * phi."""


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


class BenchRig:
    """Stand-in hardware: the pendulum as a free rotor (``I theta_ddot = torque``, explicit
    Euler per control period), shell and slope at rest. Replace with the robot's I/O."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.theta = 0.0
        self.theta_dot = 0.0
        self.torque = 0.0

    def read_encoders(self) -> tuple[float, float]:
        """Pendulum angle [rad] and rate [rad/s]."""
        return self.theta, self.theta_dot

    def write_motor(self, torque: float) -> None:
        """Hold ``torque`` [N m] for one period."""
        self.torque = torque
        self.theta += self.theta_dot * self.period
        self.theta_dot += torque / RIG_INERTIA * self.period


class ExampleDriver(DriverNode):
    """A driver = the node base + "read the sensors" + "apply a torque"."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.rig = BenchRig(self.period)

    def read_state(self, n: int) -> Sample:
        theta, theta_dot = self.rig.read_encoders()
        phi = 0.0  # the bench rig has no shell; a robot reads its shell encoder here
        return Sample(theta, theta_dot, alpha=0.0, alpha_dot=0.0, alpha_ddot=0.0,
                      phi=phi, phi_dot=0.0, x=SHELL_RADIUS * phi)

    def apply_torque(self, torque: float, n: int) -> None:
        self.rig.write_motor(torque)


def main(args: list[str] | None = None) -> int:
    return run(ExampleDriver, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
