"""The driver template against tsmc_node (lockstep): every state is answered and the answer is
applied. The run is replayed in-process (the same controller core on the template's stand-in
plant): the driver's first and last applied torques and final angle must be exactly the
replay's. Once with the TSMC, once with the PD example plug-in and a ``-p`` gain."""

from __future__ import annotations

import re

import pytest
from my_pdsr_driver.driver import FirstOrderPlant
from pdsr_common.testing import node_command
from pdsr_control.controller_base import Measurement
from pdsr_control.controllers import make_controller
from pdsr_control.parameters import ControllerConfig
from pdsr_driver.timing import NANOSECONDS, step_stamp_ns

RATE_HZ = 100.0
SAMPLES = 100
THETA0, GAIN, TAU = 0.1, 0.5, 0.2
RUN_TIMEOUT_S = 120.0
"""Generous bound for 100 lockstep samples (not a timing figure)."""
SUMMARY = re.compile(r"first torque (\S+) N m, last torque (\S+) N m, final theta (\S+) rad, "
                     r"after (\d+) steps")


def replay(parameters: dict) -> tuple[float, float, float]:
    """(first torque, last applied torque, final theta) of the lockstep loop, in-process."""
    controller = make_controller(ControllerConfig.from_parameters(
        {"control_rate_hz": RATE_HZ, **parameters}))
    plant = FirstOrderPlant(1.0 / RATE_HZ, THETA0, GAIN, TAU)
    applied, first = 0.0, None
    for n in range(SAMPLES):
        theta, theta_dot = plant.read_encoders()
        out = controller.update(Measurement(step_stamp_ns(n, RATE_HZ) / NANOSECONDS, theta,
                                            theta_dot, 0.0, 0.0, 0.0, 0.0, 0.0, applied, n - 1,
                                            n))
        if n == SAMPLES - 1:  # the last state is published, its answer not applied
            break
        applied = min(max(out.torque, -1.0), 1.5)  # the actuator limits (defaults)
        first = applied if first is None else first
        plant.write_motor(applied)
    return first, plant.torque, plant.theta


@pytest.mark.parametrize("controller_args,parameters", [
    ((), {}),
    (("-p", "controller:=pd_example", "-p", "pd_example.kp:=50.0"),
     {"controller": "pd_example", "pd_example.kp": 50.0}),
], ids=["tsmc", "pd_example"])
def test_template_driver_runs_against_tsmc_node(ros_processes, controller_args, parameters):
    rate = f"control_rate_hz:={RATE_HZ}"
    controller = ros_processes("tsmc_node", node_command(
        "pdsr_control", "tsmc_node", "-p", rate, *controller_args))
    driver = ros_processes("my_driver", node_command(
        "my_pdsr_driver", "my_driver", "-p", rate, "-p", f"my_driver.samples:={SAMPLES}",
        "-p", f"my_driver.initial_theta:={THETA0}"))
    assert driver.wait(RUN_TIMEOUT_S) == 0, driver.output() + controller.output()
    match = SUMMARY.search(driver.output())
    assert match, driver.output()
    first, last, theta = (float(match.group(i)) for i in (1, 2, 3))
    assert int(match.group(4)) == SAMPLES - 1
    assert (first, last, theta) == replay(parameters), driver.output()
    assert "rejected commands: 0" in driver.output()
    assert controller.process.poll() is None  # the controller still runs: stopped by PID
