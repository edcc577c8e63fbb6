"""Parameter validation names the parameter; derived quantities match docs/model-notes.md."""

from __future__ import annotations

import math

import pytest
from pdsr_sim.disturbances import DisturbanceConfig
from pdsr_sim.robot_parameters import PARAMETER_SPECS, ActuatorLimits, RobotParameters
from pdsr_sim.simulator import PlantConfig


def test_reference_set_derived_values_match_model_notes():
    p = RobotParameters()
    assert math.isclose(p.total_mass, 2.0)
    assert math.isclose(p.mass_centre_radius, 0.068)
    assert math.isclose(p.shell_inertia, 0.002)
    assert math.isclose(math.degrees(p.climb_limit), 42.8, abs_tol=0.05)
    assert math.isclose(p.contact_inertia, 0.002 + 0.3 * 0.01)
    assert math.isclose(p.holding_torque(math.pi / 8), 2.0 * 9.81 * 0.1 * math.sin(math.pi / 8))


@pytest.mark.parametrize("field,value,name", [
    ("shell_mass", 0.0, "robot.shell_mass"),
    ("shell_mass", -1.0, "robot.shell_mass"),
    ("pendulum_mass", -0.1, "robot.pendulum_mass"),
    ("shell_radius", 0.0, "robot.shell_radius"),
    ("pendulum_length", 0.1, "robot.pendulum_length"),  # r == rho
    ("pendulum_length", 0.2, "robot.pendulum_length"),  # r > rho
    ("shell_inertia", 0.0, "robot.shell_inertia"),
    ("gravity", -9.81, "robot.gravity"),
    ("initial_position", math.nan, "robot.initial_position"),
    ("shell_mass", math.inf, "robot.shell_mass"),
])
def test_robot_parameters_refuse_nonsense_naming_the_parameter(field, value, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        RobotParameters(**{field: value})


def test_actuator_limits_refuse_inverted_range():
    with pytest.raises(ValueError, match=r"actuator\.torque_min"):
        ActuatorLimits(torque_min=1.5, torque_max=1.5)
    with pytest.raises(ValueError, match=r"actuator\.torque_max"):
        ActuatorLimits(torque_max=math.inf)
    limits = ActuatorLimits()
    assert limits.clamp(3.0) == 1.5 and limits.clamp(-3.0) == -1.0 and limits.clamp(0.2) == 0.2


def test_theta_equilibrium_refuses_slopes_beyond_climb_limit():
    p = RobotParameters()
    with pytest.raises(ValueError, match="climb limit"):
        p.theta_equilibrium(p.climb_limit + 1e-6)
    assert math.isclose(p.theta_equilibrium(p.climb_limit), math.pi / 2 - p.climb_limit)


def test_from_parameters_validates_through_specs():
    assert [s.name for s in PARAMETER_SPECS] == [
        "robot.shell_mass", "robot.pendulum_mass", "robot.shell_radius", "robot.pendulum_length",
        "robot.shell_inertia", "robot.initial_position", "robot.gravity", "actuator.torque_min",
        "actuator.torque_max"]
    assert RobotParameters.from_parameters({"robot.shell_mass": 1}).shell_mass == 1.0
    with pytest.raises(ValueError, match=r"robot\.shell_mass"):
        RobotParameters.from_parameters({"robot.shell_mass": -2.0})
    with pytest.raises(ValueError, match=r"robot\.gravity"):
        RobotParameters.from_parameters({"robot.gravity": "strong"})


@pytest.mark.parametrize("values,name", [
    ({"plant.model_variant": "exact"}, "plant.model_variant"),
    ({"control_rate_hz": 0.0}, "control_rate_hz"),
    ({"plant.substeps": 0}, "plant.substeps"),
    ({"mode": "fast"}, "mode"),
    ({"disturbance.type": "wind"}, "disturbance.type"),
    ({"disturbance.injection": "phi"}, "disturbance.injection"),
    ({"actuator.torque_min": 2.0}, "actuator.torque_min"),
    ({"robot.pendulum_length": 0.5}, "robot.pendulum_length"),
])
def test_plant_config_from_parameters_names_bad_parameter(values, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        PlantConfig.from_parameters(values)


def test_keys_no_component_declares_are_refused_naming_the_closest_known():
    with pytest.raises(ValueError, match=r"unknown parameter 'plant\.horizon' \(closest known: "
                                         r"'horizon'\)"):
        PlantConfig.from_parameters({"plant.horizon": 3.0})  # it is the run-wide 'horizon'
    with pytest.raises(ValueError, match=r"'robot\.mass' \(closest known: 'robot\.\w+'\)"):
        PlantConfig.from_parameters({"robot.mass": 3.0})
    # Keys of other nodes pass, among them plant_node's own plant.pose_rate_hz.
    config = PlantConfig.from_parameters({"tsmc.k": 1.0, "horizon": 2, "plant.pose_rate_hz": 10})
    assert config.horizon == 2.0


def test_plant_config_defaults_and_overrides():
    config = PlantConfig.from_parameters({"plant.substeps": 4, "disturbance.type": "none",
                                          "robot.initial_position": 2})
    assert config.substeps == 4 and config.disturbance == DisturbanceConfig(type="none")
    assert config.robot.initial_position == 2.0 and config.period == 1e-3
    assert config.horizon_steps == 80000
