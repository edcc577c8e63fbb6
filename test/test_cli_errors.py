"""Command-line tools refuse bad input with one error line, a non-zero exit and no traceback.

pdsr_plot and bag_player on missing, foreign, corrupt and truncated bags:
src/pdsr_bag/test/test_bag_io.py (test_cli_one_line_errors, test_player_argument_errors_*).
"""

from __future__ import annotations

import subprocess

import pytest
from pdsr_common.testing import node_command
from repo_paths import REPO_ROOT


def _one_line_error(result: subprocess.CompletedProcess, prefix: str) -> str:
    assert result.returncode != 0, result.stdout
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert lines[0].startswith(prefix), lines
    return lines[0]


@pytest.mark.parametrize("args,expected", [
    (["--scenario", "no_such_scenario"], "no scenario 'no_such_scenario'"),
    (["--scenario", "constant_slope", "--controller", "pid"], "--controller"),
    (["--scenario", "constant_slope", "--duration", "abc"], "--duration"),
    (["--scenario", "constant_slope", "--duration", "-1"], "--duration"),
    (["--scenario", "constant_slope", "--params-file", "/nonexistent.yaml"], "not found"),
    (["--scenario", "CORRUPT"], "malformed parameter file"),
    (["--scenario", "BAD_VALUE"], "plant.max_command_magnitude"),
    (["--scenario", "TYPO"], "unknown parameter 'tsmc.gama' (closest known: 'tsmc.gamma')"),
    (["--scenario", "TYPO", "--batch", "2"], "unknown parameter 'tsmc.gama'"),
    (["--scenario", "constant_slope", "--duration", "0.01", "--out", "/proc/no/such/dir"],
     "cannot write"),
])
@pytest.mark.slow  # a pdsr_offline process each (imports numpy/numba)
def test_pdsr_offline(tmp_path, args, expected):
    corrupt = tmp_path / "corrupt.yaml"
    corrupt.write_bytes(b"\x89MCAP0\r\n- not a parameter file\n")
    bad_value = tmp_path / "bad_value.yaml"
    bad_value.write_text("/**:\n  ros__parameters:\n    plant:\n      max_command_magnitude: 1.0\n")
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**:\n  ros__parameters:\n    tsmc.gama: 1.0\n")
    args = [{"CORRUPT": str(corrupt), "BAD_VALUE": str(bad_value), "TYPO": str(typo)}.get(a, a)
            for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "out")]
    result = subprocess.run([*node_command("pdsr_studies", "pdsr_offline"), *args],
                            capture_output=True, text=True, timeout=60)
    assert expected in _one_line_error(result, "pdsr_offline: error:")


@pytest.mark.parametrize("args,expected", [
    (["no_such_scenario"], "no scenario 'no_such_scenario'"),
    (["constant_slope", "--controller", "pid"], "--controller"),
    (["constant_slope", "--mode", "fast"], "--mode"),
    (["constant_slope", "--duration", "-1"], "--duration"),
    (["constant_slope", "--domain", "999"], "--domain"),
    (["constant_slope", "--bogus"], "unknown argument"),
])
def test_run_scenario(args, expected):
    result = subprocess.run(["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), *args],
                            capture_output=True, text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    assert expected in _one_line_error(result, "run_scenario:")
