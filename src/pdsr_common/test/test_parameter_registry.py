"""The unknown-key check: the union of the registered schemas, ROS's own names, difflib hints."""

from __future__ import annotations

import pytest
from pdsr_common.parameter_spec import ParameterSpec

from pdsr_common import parameter_registry


@pytest.fixture
def registry(monkeypatch):
    """Two made-up components in place of the installed ones."""
    schemas = {
        "controller": (ParameterSpec("tsmc.gamma", 10.0, "g"), ParameterSpec("rate", 1.0, "r")),
        "plant": (ParameterSpec("plant.substeps", 10, "s"), ParameterSpec("rate", 1.0, "r")),
    }
    known = frozenset(spec.name for specs in schemas.values() for spec in specs)
    monkeypatch.setattr(parameter_registry, "registered_schemas", lambda: schemas)
    monkeypatch.setattr(parameter_registry, "known_parameters", lambda: known)


def test_a_key_of_any_component_and_ross_own_keys_pass(registry):
    parameter_registry.check_known({"tsmc.gamma": 1.0, "plant.substeps": 4, "rate": 2.0,
                                    "use_sim_time": True,
                                    "qos_overrides./clock.publisher.depth": 10})


def test_an_unknown_key_is_one_line_with_the_closest_known_name(registry):
    with pytest.raises(parameter_registry.UnknownParameterError) as info:
        parameter_registry.check_known({"tsmc.gama": 1.0, "rate": 2.0})
    message = str(info.value)
    assert message.startswith("unknown parameter 'tsmc.gama' (closest known: 'tsmc.gamma')")
    assert "\n" not in message


def test_several_unknown_keys_are_all_named_and_far_ones_get_no_hint(registry):
    with pytest.raises(ValueError) as info:
        parameter_registry.check_known(["plant.substep", "zzz"])
    message = str(info.value)
    assert message.startswith("unknown parameters ")
    assert "'plant.substep' (closest known: 'plant.substeps')" in message
    assert "'zzz' (no known parameter is close)" in message


def test_also_known_names_pass(registry):
    parameter_registry.check_known(["node.local"], also_known=["node.local"])
    assert parameter_registry.unknown_parameters(["node.local", "rate"]) == ["node.local"]
