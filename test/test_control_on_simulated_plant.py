"""pdsr_control's controllers on pdsr_sim's plant (the real simulator core, in one process).

The controller package must never import pdsr_sim, so this cross-package check lives here:
the paper's variable slope, the paper's disturbance and the [-1, 1.5] N m actuator limits, the
full corrected model at the default 1 kHz / RK4 substeps, exactly the lockstep order of
docs/architecture.md (sample at t_n, command, step).
"""

from __future__ import annotations

import pytest

pdsr_sim_simulator = pytest.importorskip("pdsr_sim.simulator")
pdsr_sim_slopes = pytest.importorskip("pdsr_sim.slope_profiles")

from pdsr_control.controller_base import Measurement  # noqa: E402
from pdsr_control.controllers import make_controller  # noqa: E402
from pdsr_control.parameters import ControllerConfig  # noqa: E402

POSITION_TOLERANCE_M = 0.05
"""Issue 4: final position within 5 cm of the start with position hold on."""


def run(parameters: dict, duration: float) -> tuple[list[float], list[float]]:
    plant_config = pdsr_sim_simulator.PlantConfig.from_parameters({"horizon": duration})
    plant = pdsr_sim_simulator.PlantSimulator(plant_config)
    profile = pdsr_sim_slopes.make_slope_profile(pdsr_sim_slopes.SlopeProfileConfig())
    controller = make_controller(ControllerConfig.from_parameters(parameters))
    x0 = plant.x
    offsets, errors = [], []
    while True:
        slope = profile(plant.t)
        sample = plant.sample(slope)
        out = controller.update(
            Measurement(
                sample.t,
                sample.theta,
                sample.theta_dot,
                sample.alpha,
                sample.alpha_dot,
                sample.alpha_ddot,
                sample.phi,
                sample.phi_dot,
            )
        )
        offsets.append(sample.x - x0)
        errors.append(out.error)
        if plant.finished:
            return offsets, errors
        plant.step(out.torque, slope)


@pytest.mark.slow  # 80 s of simulated time, 80 001 control periods
@pytest.mark.parametrize("controller", ["tsmc", "smc"])
def test_position_hold_on_the_simulated_variable_slope(controller):
    offsets, errors = run({"controller": controller, "position_hold.enabled": True}, 80.0)
    assert len(offsets) == 80_001
    assert abs(offsets[-1]) < POSITION_TOLERANCE_M
    assert max(abs(e) for e in errors[2000:]) < 2e-3


def test_without_position_hold_the_simulated_robot_rolls_away():
    offsets, errors = run({"controller": "tsmc"}, 5.0)
    assert abs(offsets[-1]) > 0.5
    assert max(abs(e) for e in errors[2000:]) < 2e-3  # although theta tracks theta_e
