"""Position hold on the paper's variable slope, disturbance and limits (full 2-DOF test plant)."""

import math

import pytest
from pdsr_control.controller_base import Measurement
from pdsr_control.controllers import make_controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.position_hold import PositionHold, PositionHoldConfig
from pdsr_control_test_plant import (
    ReferencePlant,
    ReferenceRobot,
    paper_disturbance,
    paper_variable_slope,
)


def run(parameters, duration):
    """Lockstep loop as in docs/architecture.md: sample, command, hold it one period."""
    controller = make_controller(ControllerConfig.from_parameters(parameters))
    plant = ReferencePlant(ReferenceRobot(), paper_variable_slope, paper_disturbance)
    x0 = plant.x
    positions, errors = [], []
    for n in range(round(duration / plant.period) + 1):
        t = n * plant.period
        alpha, alpha_dot, alpha_ddot = paper_variable_slope(t)
        phi, theta, phi_dot, theta_dot = plant.state
        out = controller.update(
            Measurement(t, theta, theta_dot, alpha, alpha_dot, alpha_ddot, phi, phi_dot)
        )
        positions.append(plant.x - x0)
        errors.append(out.error)
        plant.step(out.torque)
    return positions, errors


@pytest.mark.parametrize("controller", ["tsmc", "smc"])
def test_position_hold_keeps_the_robot_within_5_cm_over_80_s(controller):
    positions, errors = run({"controller": controller, "position_hold.enabled": True}, 80.0)
    assert abs(positions[-1]) < 0.05  # the requirement
    assert max(abs(x) for x in positions[5000:]) < 0.05  # and it stays there after 5 s
    assert max(abs(e) for e in errors[2000:]) < 2e-3  # inner loop still tracks


def test_without_position_hold_the_robot_rolls_away():
    positions, _ = run({"controller": "tsmc"}, 10.0)
    assert abs(positions[-1]) > 1.0  # docs/model-notes.md#standing-still


def test_offset_sign_brakes_a_robot_that_rolls_uphill():
    hold = PositionHold(PositionHoldConfig(enabled=True, kp=0.1, kd=0.0), 1e-3)
    hold.shape(0.0, 0.0, 0.2, 0.0, 0.0)  # latches phi_ref = 0
    for _ in range(2000):  # 2 s: the filter has settled
        reference, reference_dot, _ = hold.shape(1.0, 0.0, 0.2, 0.0, 0.0)
    # 1 rad uphill of the start: tilt less than theta_e by kp * 1 rad = 0.1 rad
    assert reference == pytest.approx(0.1, abs=1e-6)
    assert reference_dot == pytest.approx(0.0, abs=1e-6)


def test_offset_is_bounded_and_derivatives_are_consistent():
    config = PositionHoldConfig(enabled=True, kp=1.0, kd=0.0, max_offset=0.15)
    hold = PositionHold(config, 1e-3)
    hold.shape(0.0, 0.0, 0.0, 0.0, 0.0)
    references = [hold.shape(-5.0, 0.0, 0.0, 0.0, 0.0) for _ in range(3000)]
    assert references[-1][0] == pytest.approx(0.15, abs=1e-6)  # clamped
    assert max(r[0] for r in references) <= 0.15 + 1e-9  # critically damped: no overshoot
    # reference_dot is the derivative of reference (finite difference, 1 ms)
    for k in (10, 50, 200):
        numeric = (references[k + 1][0] - references[k - 1][0]) / 2e-3
        assert references[k][1] == pytest.approx(numeric, rel=0.05, abs=1e-6)  # O(Ts) lag


def test_disabled_hold_passes_theta_e_through():
    hold = PositionHold(PositionHoldConfig(), 1e-3)
    assert hold.shape(3.0, 1.0, 0.2, 0.01, 0.001) == (0.2, 0.01, 0.001)


def test_position_hold_validation():
    with pytest.raises(ValueError, match=r"position_hold\.kd"):
        PositionHoldConfig(kd=-1.0)
    with pytest.raises(ValueError, match=r"position_hold\.max_offset"):
        PositionHoldConfig(max_offset=0.0)
    assert math.isfinite(PositionHoldConfig().kp)


@pytest.mark.parametrize("controller", ["tsmc", "smc"])
def test_reset_forgets_the_latched_position_and_the_filter(controller):
    """After reset() the controller answers as a new one: the next sample latches phi_ref
    afresh (here 2 rad instead of the 0 rad of the first run), the filter starts at rest."""
    parameters = {"controller": controller, "position_hold.enabled": True}
    used = make_controller(ControllerConfig.from_parameters(parameters))
    alpha = math.pi / 8
    for n in range(50):  # latch phi_ref = 0, then roll away from it: the offset builds up
        used.update(Measurement(n * 1e-3, 0.1, 0.0, alpha, 0.0, 0.0, 0.01 * n, 0.5))
    used.reset()
    fresh = make_controller(ControllerConfig.from_parameters(parameters))
    for n in range(3):
        sample = Measurement((60 + n) * 1e-3, 0.1, 0.0, alpha, 0.0, 0.0, 2.0 + 0.01 * n, 0.5)
        assert used.update(sample) == fresh.update(sample), n
