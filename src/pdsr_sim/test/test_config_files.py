"""ros__parameters YAML loading and layering."""

from __future__ import annotations

from pathlib import Path

import pytest
from pdsr_common.parameter_registry import check_known
from pdsr_sim.config_files import base_config_files, load_parameter_file, load_parameter_files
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
    with pytest.raises(ValueError, match=r"bad\.yaml:3: not valid YAML") as info:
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
    flat = load_parameter_files(base_config_files(CONFIG_DIR))
    assert PlantConfig.from_parameters(flat) == PlantConfig()
    assert SlopeProfileConfig.from_parameters(flat) == SlopeProfileConfig()


def test_the_layering_list_names_every_base_file_once_in_order():
    files = base_config_files(CONFIG_DIR)
    names = [path.name for path in files]
    assert names[0] == "run.yaml"  # the run-wide keys first: the others never set them
    assert sorted(names) == sorted(p.name for p in CONFIG_DIR.glob("*.yaml"))
    assert len(set(names)) == len(names)


def test_a_listed_file_that_is_missing_is_named(tmp_path):
    (tmp_path / "layers.txt").write_text("# base files\nrun.yaml  # run-wide\n\nnope.yaml\n")
    (tmp_path / "run.yaml").write_text("/**:\n  ros__parameters:\n    horizon: 1.0\n")
    with pytest.raises(FileNotFoundError, match=r"nope\.yaml"):
        base_config_files(tmp_path)
    (tmp_path / "layers.txt").write_text("run.yaml  # run-wide\n")
    assert base_config_files(tmp_path) == [tmp_path / "run.yaml"]


def test_run_wide_keys_are_set_in_one_file_only():
    for path in base_config_files(CONFIG_DIR):
        keys = set(load_parameter_file(path))
        if path.name != "run.yaml":
            assert not keys & {"control_rate_hz", "mode", "horizon", "min_subscribers"}, path


def test_every_key_of_every_config_and_scenario_file_is_known():
    for path in [*base_config_files(CONFIG_DIR), *sorted((CONFIG_DIR / "scenarios").glob("*"))]:
        check_known(load_parameter_file(path))  # raises naming the key


def test_check_refuses_a_wrong_type_in_any_file_naming_file_and_key(tmp_path):
    from pdsr_common.config_files import check_parameter_files
    good = tmp_path / "good.yaml"
    good.write_text("/**:\n  ros__parameters:\n    horizon: 2.0\n")
    bad = tmp_path / "bad.yaml"
    bad.write_text('/**:\n  ros__parameters:\n    horizon: "two seconds"\n')
    merged, warnings = check_parameter_files([good])
    assert merged == {"horizon": 2.0} and warnings == []
    # Later or earlier in the layering: refused, never replaced by the other file's value.
    for files in ([good, bad], [bad, good]):
        with pytest.raises(ValueError) as info:
            check_parameter_files(files)
        assert str(info.value) == (f"{bad}: parameter 'horizon' must be a number, got "
                                   "'two seconds'")
    bad.write_text("/**:\n  ros__parameters:\n    plant:\n      substeps: 2.5\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: parameter 'plant\.substeps' must be an "
                                         r"integer, got 2\.5"):
        check_parameter_files([good, bad])
    bad.write_text("/**:\n  ros__parameters:\n    tsmc.gama: 1.0\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: unknown parameter 'tsmc\.gama'"):
        check_parameter_files([bad])


def test_check_warns_about_an_empty_file_and_names_a_yaml_error_s_line(tmp_path):
    from pdsr_common.config_files import check_parameter_files
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing here\n")
    merged, warnings = check_parameter_files([empty])
    assert merged == {} and warnings == [f"{empty}: empty parameter file (no parameters in it)"]
    broken = tmp_path / "broken.yaml"
    broken.write_text("/**:\n  ros__parameters:\n    a: 1\n   b: 2\n")  # line 4 mis-indented
    with pytest.raises(ValueError) as info:
        check_parameter_files([broken])
    assert str(info.value).startswith(f"{broken}:4: not valid YAML: ")
    assert "\n" not in str(info.value)


def test_the_check_command_exits_2_or_warns(tmp_path, capsys):
    from pdsr_common.config_files import main
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert main([str(CONFIG_DIR / "run.yaml"), str(empty)]) == 0
    assert capsys.readouterr().err == (f"parameter files: warning: {empty}: empty parameter "
                                       "file (no parameters in it)\n")
    assert main([str(tmp_path / "missing.yaml")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
