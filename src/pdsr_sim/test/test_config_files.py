"""ros__parameters YAML loading and layering."""

from __future__ import annotations

from pathlib import Path

import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_sim.simulator import PlantConfig
from pdsr_sim.slope_profiles import SlopeProfileConfig

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"


def test_layering_and_flattening(tmp_path):
    first = tmp_path / "a.yaml"
    first.write_text("/**:\n  ros__parameters:\n    robot:\n      shell_mass: 0.5\n"
                     "      gravity: 9.0\n    plant:\n      mode: realtime\n")
    second = tmp_path / "b.yaml"
    second.write_text("plant_node:\n  ros__parameters:\n    robot.shell_mass: 0.7\n"
                      "/ns/other:\n  ros__parameters:\n    profile:\n      type: step\n")
    flat = load_parameter_files([first, second])
    assert flat == {"robot.shell_mass": 0.7, "robot.gravity": 9.0, "plant.mode": "realtime",
                    "profile.type": "step"}


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.yaml"):
        load_parameter_files([tmp_path / "nope.yaml"])
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: [1, 2\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: not valid YAML") as info:
        load_parameter_files([bad])
    assert "\n" not in str(info.value)
    flat = tmp_path / "flat.yaml"
    flat.write_text("robot:\n  shell_mass: 0.3\n")
    with pytest.raises(ValueError, match=r"flat\.yaml: no 'ros__parameters'"):
        load_parameter_files([flat])
    listing = tmp_path / "list.yaml"
    listing.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match=r"list\.yaml: malformed"):
        load_parameter_files([listing])


def test_repository_config_files_equal_the_core_defaults():
    """config/*.yaml and the dataclass defaults must not drift apart."""
    flat = load_parameter_files([CONFIG_DIR / n for n in ("robot.yaml", "plant.yaml",
                                                          "slope.yaml")])
    assert PlantConfig.from_parameters(flat) == PlantConfig()
    assert SlopeProfileConfig.from_parameters(flat) == SlopeProfileConfig()
