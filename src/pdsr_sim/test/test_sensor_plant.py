"""The sensor model in the plant (no ROS); through pdsr_offline, its bag and the batch:
pdsr_studies/test/test_sensor_studies.py."""

from __future__ import annotations

import numpy as np
import pytest
from pdsr_sim.sensors import Sensor, SensorConfig
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeSample

SLOPE = SlopeSample(0.0, 0.3, 0.01, 0.0)
NOISE = {"sensor.seed": 5, "sensor.theta_noise_std": 2e-4, "sensor.theta_dot_noise_std": 5e-3,
         "sensor.phi_noise_std": 1e-3, "sensor.phi_dot_noise_std": 1e-2,
         "sensor.quantization_step": 2.0 ** -12, "sensor.delay_periods": 2}


def _open_loop(sim: PlantSimulator, steps: int) -> tuple[list, list]:
    """(samples, true samples) of ``steps`` periods of a fixed torque sequence."""
    samples, truths = [], []
    for n in range(steps):
        samples.append(sim.sample(SLOPE))
        truths.append(sim.true_sample(SLOPE))
        sim.step(0.5 * np.sin(0.1 * n), SLOPE)
    return samples, truths


def test_plant_reports_the_sensor_reading_of_the_true_state():
    config = PlantConfig.from_parameters(NOISE)
    sim = PlantSimulator(config, backend="python")
    samples, truths = _open_loop(sim, 50)
    # The truth does not depend on the sensors (same torques): equal to a plant without them.
    plain_samples, plain_truths = _open_loop(PlantSimulator(PlantConfig(), backend="python"), 50)
    assert truths == plain_truths == plain_samples
    # The reading is Sensor's reading of the true sample, taken once per step in seq order.
    sensor = Sensor(config.sensor)
    rho, x0 = config.robot.shell_radius, config.robot.initial_position
    for sample, truth in zip(samples, truths, strict=True):
        theta, theta_dot, phi, phi_dot = sensor.read(truth.theta, truth.theta_dot, truth.phi,
                                                     truth.phi_dot)
        assert (sample.theta, sample.theta_dot, sample.phi, sample.phi_dot) == (
            theta, theta_dot, phi, phi_dot)
        assert sample.x == x0 + rho * phi  # position from the reported shell angle
        # Not sensed: seq, t, slope and the applied torque (the actuator's true value).
        assert (sample.seq, sample.t, sample.alpha, sample.alpha_dot, sample.alpha_ddot,
                sample.applied_torque) == (truth.seq, truth.t, truth.alpha, truth.alpha_dot,
                                           truth.alpha_ddot, truth.applied_torque)
    assert samples[10].theta != truths[10].theta


def test_a_resent_state_reports_the_same_reading():
    sim = PlantSimulator(PlantConfig.from_parameters(NOISE), backend="python")
    sim.step(0.1, SLOPE)
    first = sim.sample(SLOPE)
    assert sim.sample(SLOPE) == first  # no second draw (lockstep re-publishes the state)
    sim.reset()
    assert sim.seq == 0
    replay, _ = _open_loop(sim, 2)
    sim2 = PlantSimulator(PlantConfig.from_parameters(NOISE), backend="python")
    assert replay == _open_loop(sim2, 2)[0]


def test_default_plant_has_no_sensor_model():
    sim = PlantSimulator(PlantConfig(), backend="python")
    assert not sim.sensors_enabled
    assert PlantSimulator(PlantConfig.from_parameters(NOISE), backend="python").sensors_enabled


def test_unknown_sensor_parameter_is_refused():
    with pytest.raises(ValueError, match=r"sensor\.theta_std"):
        PlantConfig.from_parameters({"sensor.theta_std": 1e-3})


def test_sensor_config_reaches_the_plant_config():
    config = PlantConfig.from_parameters(NOISE)
    assert config.sensor == SensorConfig(seed=5, theta_noise_std=2e-4, theta_dot_noise_std=5e-3,
                                         phi_noise_std=1e-3, phi_dot_noise_std=1e-2,
                                         quantization_step=2.0 ** -12, delay_periods=2)
