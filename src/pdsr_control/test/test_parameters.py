"""Controller configuration: paper defaults, validation naming the parameter, config file."""

from pathlib import Path

import pytest
import yaml
from pdsr_common.run_parameters import RUN_PARAMETER_SPECS
from pdsr_control.parameters import PARAMETER_SPECS, RUNTIME_PARAMETERS, ControllerConfig

CONFIG_FILE = Path(__file__).resolve().parents[3] / "config" / "tsmc.yaml"


def test_defaults_are_the_paper_gains_and_reference_robot():
    config = ControllerConfig.from_parameters({})
    t = config.tsmc
    assert (t.k, t.gamma, t.epsilon, t.p0, t.q0) == (1000.0, 10.0, 0.8, 7, 9)
    assert (t.alpha1, t.beta1, t.p1, t.q1, t.p2, t.q2) == (100.0, 0.7, 3, 5, 3, 5)
    assert (t.delta, t.mu, t.tau, t.eta) == (100.0, 0.6, 0.01, 1e-6)
    assert (config.smc.lambda_, config.smc.switching_gain) == (10.0, 10.0)
    assert (config.limits.torque_min, config.limits.torque_max) == (-1.0, 1.5)
    assert config.model.shell_mass == 0.3 and config.model.pendulum_mass == 1.7
    assert config.controller == "tsmc" and config.control_period == pytest.approx(1e-3)
    assert config.boundary_width == 0.0 and config.position_hold.enabled is False


def test_spec_names_cover_every_group():
    names = {spec.name for spec in PARAMETER_SPECS}
    for name in (
        "controller",
        "control_rate_hz",
        "gap_threshold",
        "model.shell_inertia",
        "tsmc.k",
        "tsmc.eta",
        "smc.lambda",
        "smc.switching_gain",
        "boundary_layer.width",
        "position_hold.enabled",
        "position_hold.kp",
        "output.torque_min",
        "output.torque_max",
    ):
        assert name in names
    assert "tsmc.k" in RUNTIME_PARAMETERS and "controller" not in RUNTIME_PARAMETERS


@pytest.mark.parametrize(
    ("values", "name"),
    [
        ({"tsmc.k": -1.0}, "tsmc.k"),
        ({"tsmc.gamma": 0.0}, "tsmc.gamma"),
        ({"smc.lambda": -10.0}, "smc.lambda"),
        ({"tsmc.p1": 4}, "tsmc.p1"),
        ({"tsmc.p2": 7, "tsmc.q2": 5}, "tsmc.p2"),
        ({"controller": "pid"}, "controller"),
        ({"output.torque_min": 2.0}, "output.torque_min"),
        ({"model.pendulum_length": 0.2}, "model.pendulum_length"),
        ({"control_rate_hz": 0.0}, "control_rate_hz"),
        ({"boundary_layer.width": -0.1}, "boundary_layer.width"),
        ({"position_hold.kp": -0.1}, "position_hold.kp"),
        ({"tsmc.k": "fast"}, "tsmc.k"),
    ],
)
def test_bad_values_are_refused_naming_the_parameter(values, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        ControllerConfig.from_parameters(values)


def test_keys_of_other_components_pass_and_integers_are_accepted_for_floats():
    config = ControllerConfig.from_parameters({"robot.shell_mass": 3, "tsmc.k": 800})
    assert config.tsmc.k == 800.0 and isinstance(config.tsmc.k, float)


def test_a_misspelt_gain_is_refused_naming_the_closest_known_one():
    with pytest.raises(ValueError) as info:
        ControllerConfig.from_parameters({"tsmc.gama": 1.0})
    message = str(info.value)
    assert "'tsmc.gama' (closest known: 'tsmc.gamma')" in message and "\n" not in message


def test_round_trip_and_with_parameters():
    config = ControllerConfig.from_parameters({"controller": "smc", "smc.switching_gain": 12.0})
    assert ControllerConfig.from_parameters(config.to_parameters()) == config
    changed = config.with_parameters({"boundary_layer.width": 0.2})
    assert changed.boundary_width == 0.2 and changed.smc.switching_gain == 12.0
    with pytest.raises(ValueError, match="unknown"):
        config.with_parameters({"tsmc.kk": 1.0})


def test_config_file_holds_every_parameter_at_its_default():
    values = yaml.safe_load(CONFIG_FILE.read_text())["/**"]["ros__parameters"]
    # The run-wide keys (control_rate_hz in config/run.yaml, mode, realtime.priority) are the
    # same for every node: not in the controller's file.
    assert set(values) == ({spec.name for spec in PARAMETER_SPECS}
                           - {spec.name for spec in RUN_PARAMETER_SPECS})
    assert ControllerConfig.from_parameters(values) == ControllerConfig()
