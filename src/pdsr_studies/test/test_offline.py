"""pdsr_offline: layering, outputs, determinism, errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pdsr_studies.offline import main, run

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def test_offline_run_writes_metrics_and_is_deterministic(tmp_path):
    pytest.importorskip("pdsr_control.controllers")
    args = ["--duration", "0.5", "--config-dir", str(CONFIG_DIR)]
    assert main([*args, "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    first = _metrics(tmp_path / "a")
    assert first == _metrics(tmp_path / "b")
    assert first["duration"] == 0.5 and first["u_min"] >= -1.0 and first["u_max"] <= 1.5
    assert (tmp_path / "a" / "parameters.yaml").is_file()


def test_layering_params_file_overrides_and_command_line_wins(tmp_path):
    pytest.importorskip("pdsr_control.controllers")
    extra = tmp_path / "extra.yaml"
    extra.write_text("/**:\n  ros__parameters:\n    horizon: 0.2\n    controller: smc\n")
    assert main(["--config-dir", str(CONFIG_DIR), "--params-file", str(extra),
                 "--out", str(tmp_path / "o")]) == 0
    assert _metrics(tmp_path / "o")["duration"] == 0.2
    assert main(["--config-dir", str(CONFIG_DIR), "--params-file", str(extra), "--duration",
                 "0.3", "--out", str(tmp_path / "p")]) == 0
    assert _metrics(tmp_path / "p")["duration"] == 0.3


def test_samples_follow_the_lockstep_protocol():
    pytest.importorskip("pdsr_control.controllers")
    series = run({"horizon": 0.05, "disturbance.type": "none"})
    assert len(series["t"]) == 51 and series["t"][10] == 10 * (1.0 / 1000.0)
    # applied_torque of sample n+1 is the command answering sample n, after actuator limits
    for n in range(50):
        assert series["applied_torque"][n + 1] == min(max(series["torque"][n], -1.0), 1.5)


def test_errors_exit_2_with_a_message(tmp_path, capsys):
    assert main(["--scenario", "no_such", "--config-dir", str(CONFIG_DIR), "--out",
                 str(tmp_path)]) == 2
    assert "no scenario 'no_such'" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    robot.shell_mass: -1.0\n")
    assert main(["--params-file", str(bad), "--config-dir", str(CONFIG_DIR), "--out",
                 str(tmp_path)]) == 2
    assert "robot.shell_mass" in capsys.readouterr().err
    steep = tmp_path / "steep.yaml"
    steep.write_text("/**:\n  ros__parameters:\n    profile.amplitude: 1.0\n")
    assert main(["--params-file", str(steep), "--config-dir", str(CONFIG_DIR), "--out",
                 str(tmp_path)]) == 2
    assert "climb limit" in capsys.readouterr().err


def test_batch_studies_refuse_the_link_naming_the_parameter(tmp_path, capsys):
    params = tmp_path / "link.yaml"
    params.write_text("/**:\n  ros__parameters:\n    link:\n      jitter: 0.002\n")
    config_dir = Path(__file__).resolve().parents[3] / "config"
    assert main(["--scenario", "variable_slope", "--duration", "0.1", "--config-dir",
                 str(config_dir), "--params-file", str(params), "--batch", "2",
                 "--out", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip()
    assert "parameter 'link.jitter' = 0.002 is not supported by batch studies" in error
    assert "\n" not in error
    assert not (tmp_path / "out" / "batch.json").exists()
