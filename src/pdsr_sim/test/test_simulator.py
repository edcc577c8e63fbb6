"""PlantSimulator: time base, actuator limits, non-finite commands, disturbance, pose."""

from __future__ import annotations

import math

import pytest
from pdsr_driver.config import ActuatorLimits, CommandRules, DriverConfig
from pdsr_sim.disturbances import DisturbanceConfig, make_disturbance
from pdsr_sim.integrator import rk4_period
from pdsr_sim.plant_model import make_accelerations
from pdsr_sim.pose import shell_pose
from pdsr_sim.robot_parameters import RobotParameters
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeProfileConfig, SlopeSample, make_slope_profile

SLOPE = make_slope_profile(SlopeProfileConfig())


def test_time_is_computed_from_the_step_index():
    sim = PlantSimulator(PlantConfig(control_rate_hz=1000.0, substeps=1,
                                     disturbance=DisturbanceConfig(type="none")))
    for _ in range(1234):
        sim.step(0.0, SLOPE(sim.t))
    assert sim.seq == 1234 and sim.t == 1234 * (1.0 / 1000.0)
    assert sim.sample(SLOPE(sim.t)).t == sim.t


def test_actuator_limits_are_applied_before_reporting():
    sim = PlantSimulator(PlantConfig())
    assert sim.sample(SLOPE(0.0)).applied_torque == 0.0
    assert sim.step(5.0, SLOPE(0.0)) == 1.5
    assert sim.sample(SLOPE(sim.t)).applied_torque == 1.5
    assert sim.step(-5.0, SLOPE(sim.t)) == -1.0
    assert sim.step(0.25, SLOPE(sim.t)) == 0.25
    assert sim.saturated_commands == 2


def test_non_finite_commands_are_never_applied():
    sim = PlantSimulator(PlantConfig(commands=CommandRules(safe_torque=0.2)))
    reference = PlantSimulator(PlantConfig(commands=CommandRules(safe_torque=0.2)))
    for bad in (math.nan, math.inf, -math.inf):
        assert sim.step(bad, SLOPE(sim.t)) == 0.2
        reference.step(0.2, SLOPE(reference.t))
    assert sim.rejected_commands == 3
    assert sim.state == reference.state and all(math.isfinite(v) for v in sim.state)


def test_step_is_rk4_with_torque_and_matched_disturbance():
    """The simulator integrates exactly the documented model: torque held, slope from the
    period-start sample, a constant d entering as the motor torque w = d / g(theta)."""
    params = RobotParameters()
    d = 2.5
    sim = PlantSimulator(PlantConfig(initial_theta=0.1, disturbance=DisturbanceConfig(
        type="constant", offset=d)))
    accel = make_accelerations(params, "full")

    def by_hand(phi, theta, phi_d, theta_d, alpha, alpha_d, alpha_dd, q_phi, q_theta):
        a = params.pendulum_mass * params.shell_radius * params.pendulum_length * math.cos(theta)
        delta = params.phi_inertia * params.theta_inertia - a * a
        w = d * delta / (params.phi_inertia - a)
        return accel(phi, theta, phi_d, theta_d, alpha, alpha_d, alpha_dd, q_phi + w, q_theta + w)

    slope = SLOPE(0.0)
    expected = rk4_period(by_hand, sim.state, 0.0, 1e-3, 10, 0.7, slope.alpha, slope.alpha_dot,
                          slope.alpha_ddot)
    sim.step(0.7, slope)
    assert max(abs(a - b) for a, b in zip(sim.state, expected, strict=True)) < 1e-15
    # The paper's d(t) at t = 0 is close to, but not the same as, holding d(0) constant.
    paper = PlantSimulator(PlantConfig(initial_theta=0.1))
    d0 = make_disturbance(paper.config.disturbance)(0.0)
    held = PlantSimulator(PlantConfig(initial_theta=0.1, disturbance=DisturbanceConfig(
        type="constant", offset=d0)))
    paper.step(0.7, slope)
    held.step(0.7, slope)
    assert 0.0 < max(abs(a - b) for a, b in zip(paper.state, held.state, strict=True)) < 1e-5


def test_reset_and_finished():
    sim = PlantSimulator(PlantConfig(horizon=0.005))
    while not sim.finished:
        sim.step(math.nan, SLOPE(sim.t))
    assert sim.seq == 5 and sim.rejected_commands == 5
    sim.reset()
    assert sim.seq == 0 and sim.rejected_commands == 0 and not sim.finished


def test_pose_on_tilted_plane():
    rho = RobotParameters().shell_radius
    (px, py, pz), (qx, qy, qz, qw) = shell_pose(2.0, math.pi / 6, 0.0, rho)
    # centre = x i + rho j with i = (cos a, sin a), j = (-sin a, cos a)
    assert math.isclose(px, 2.0 * math.cos(math.pi / 6) - rho * 0.5)
    assert math.isclose(py, 2.0 * 0.5 + rho * math.cos(math.pi / 6)) and pz == 0.0
    assert math.isclose(qz, math.sin(math.pi / 12)) and math.isclose(qw, math.cos(math.pi / 12))
    # rolling uphill by phi turns the shell clockwise (negative about z) at alpha = 0
    _, (_, _, qz2, qw2) = shell_pose(1.0, 0.0, 0.5, rho)
    assert math.isclose(2 * math.atan2(qz2, qw2), -0.5) and qx == qy == 0.0


def test_the_plausibility_bound_must_cover_the_actuator_range():
    """Actuator [-2, 3] N m: the largest magnitude it can apply is 3 N m, so a bound of exactly
    3 N m is the smallest accepted and anything below it is refused, naming the parameter."""
    limits = ActuatorLimits(torque_min=-2.0, torque_max=3.0)
    bound = CommandRules(max_command_magnitude=3.0)
    assert PlantConfig(actuator=limits, commands=bound).commands.max_command_magnitude == 3.0
    with pytest.raises(ValueError, match=r"plant.max_command_magnitude.*\[3.0, inf\)"):
        PlantConfig(actuator=limits, commands=CommandRules(max_command_magnitude=2.9))
    # the safe torque must be one the actuator can apply: -2 and 3 are, 3.5 is not
    for safe in (-2.0, 3.0):
        rules = CommandRules(safe_torque=safe)
        assert PlantConfig(actuator=limits, commands=rules).commands.safe_torque == safe
    with pytest.raises(ValueError, match=r"plant\.safe_torque"):
        PlantConfig(actuator=limits, commands=CommandRules(safe_torque=3.5))


def test_the_plant_reads_the_driver_rules_from_the_same_parameters():
    """plant_node is a driver: the plant's actuator and command rules are the driver's schema
    groups, bound to the same flat names (values picked by hand, none a default)."""
    values = {"plant.max_command_age": 7, "plant.commander": "tsmc_node",
              "plant.command_timeout": 0.25, "plant.safe_torque": 0.5,
              "plant.max_command_magnitude": 40.0, "actuator.torque_min": -0.5,
              "actuator.torque_max": 0.75, "mode": "realtime"}
    plant = PlantConfig.from_parameters(values)
    assert plant.commands == CommandRules(command_timeout=0.25, max_command_age=7,
                                          safe_torque=0.5, max_command_magnitude=40.0,
                                          commander="tsmc_node")
    assert plant.actuator == ActuatorLimits(-0.5, 0.75) and plant.mode == "realtime"
    driver = DriverConfig.from_parameters(values)
    assert (driver.commands, driver.actuator, driver.mode) == (plant.commands, plant.actuator,
                                                               plant.mode)


def test_the_slope_is_held_as_a_quadratic_over_the_period():
    """A sample with a large alpha_ddot (5 rad/s^2): the plant's step equals the generic
    RK4 of pdsr_sim.integrator (its own quadratic hold alpha + alpha_dot s + alpha_ddot s^2/2)
    on the same equations, and differs from holding only the linear part."""
    config = PlantConfig(disturbance=DisturbanceConfig(type="none"), initial_theta=0.2,
                         initial_phi_dot=0.5)
    sim = PlantSimulator(config, backend="python")
    accel = make_accelerations(config.robot, config.model_variant)
    start = sim.state
    slope = SlopeSample(0.0, 0.3, 0.2, 5.0)
    expected = rk4_period(accel, start, 0.0, 1e-3, config.substeps, 0.4, 0.3, 0.2, 5.0)
    sim.step(0.4, slope)
    assert max(abs(a - b) for a, b in zip(sim.state, expected, strict=True)) < 1e-15
    linear = rk4_period(accel, start, 0.0, 1e-3, config.substeps, 0.4, 0.3, 0.2, 0.0)
    assert max(abs(a - b) for a, b in zip(sim.state, linear, strict=True)) > 1e-9


