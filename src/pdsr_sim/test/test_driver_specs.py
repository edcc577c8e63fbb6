"""plant_node declares the plant's specs and the driver base its own: where the names meet they
must be the same parameter (default, range, read-only), so the two cannot drift apart."""

from __future__ import annotations

from pdsr_driver.config import DRIVER_PARAMETER_SPECS, DriverConfig
from pdsr_sim.simulator import PLANT_NODE_SPECS, PlantConfig


def test_shared_parameter_names_have_the_same_spec():
    plant = {spec.name: spec for spec in PLANT_NODE_SPECS}  # what plant_node declares
    shared = [spec for spec in DRIVER_PARAMETER_SPECS if spec.name in plant]
    # Every driver parameter is a plant parameter too (plant_node is a driver).
    assert [spec.name for spec in shared] == [spec.name for spec in DRIVER_PARAMETER_SPECS]
    for spec in shared:
        other = plant[spec.name]
        assert (spec.default, spec.min_value, spec.max_value, spec.min_exclusive,
                spec.choices, spec.read_only) == (
            other.default, other.min_value, other.max_value, other.min_exclusive,
            other.choices, other.read_only), spec.name


def test_driver_and_plant_configs_read_the_same_values():
    values = {"plant.max_command_age": 7, "plant.commander": "tsmc_node",
              "plant.command_timeout": 0.25, "plant.safe_torque": 0.5,
              "actuator.torque_min": -0.5, "actuator.torque_max": 0.75, "mode": "realtime"}
    driver = DriverConfig.from_parameters(values)
    plant = PlantConfig.from_parameters(values)
    assert (driver.max_command_age, driver.commander, driver.command_timeout,
            driver.safe_torque, driver.torque_min, driver.torque_max, driver.mode) == (
        plant.max_command_age, plant.commander, plant.command_timeout, plant.safe_torque,
        plant.actuator.torque_min, plant.actuator.torque_max, plant.mode)
