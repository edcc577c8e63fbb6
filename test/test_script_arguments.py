"""Every script's argument handling: --help first, options in any order, one-line errors, an
exported ROS_DOMAIN_ID. No ROS process is started here (each case ends before set-up or right
after parsing); the scripts' real runs are in test_scenario_runs.py."""

from __future__ import annotations

import os
import subprocess

import pytest
from repo_paths import REPO_ROOT

SCRIPTS = {
    "run_scenario": "scripts/run_scenario.sh",
    "demo": "scripts/demo.sh",
    "reproduce_paper": "scripts/reproduce_paper.sh",
    "run_all": "benchmarks/run_all.sh",
    "setup": "scripts/setup.sh",
    "test": "scripts/test.sh",
    "soak": "benchmarks/soak_run_scenario.sh",
}
TIMEOUT_S = 60
SETUP_TIMEOUT_S = 300
"""For a run that gets past scripts/setup.sh (which rebuilds a changed workspace first)."""


def run(script: str, *args: str, domain: str | None = None,
        timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = domain
    return subprocess.run(["bash", str(REPO_ROOT / SCRIPTS[script]), *args], env=env,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def one_line_error(result: subprocess.CompletedProcess, prefix: str) -> str:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(prefix), result.stderr
    return lines[0]


@pytest.mark.parametrize("script", sorted(SCRIPTS))
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_comes_first_and_starts_nothing(script, flag):
    result = run(script, flag)
    assert result.returncode == 0, result.stderr
    assert SCRIPTS[script] in result.stdout  # the usage line names the script
    assert "[setup]" not in result.stdout and "[bench]" not in result.stdout


def test_run_scenario_help_anywhere():
    assert run("run_scenario", "variable_slope", "--help").returncode == 0
    assert run("run_scenario", "--duration", "2", "--help").returncode == 0


@pytest.mark.parametrize("args", [
    ["--out", "OUT", "--duration", "2", "variable_slope"],
    ["--duration=2", "variable_slope", "--out=OUT"],
    ["variable_slope", "--mode", "realtime", "--out", "OUT"],
])
def test_run_scenario_options_in_any_order(tmp_path, args):
    # OUT/bag exists: the script stops right after parsing, naming the parsed --out.
    (tmp_path / "bag").mkdir()
    args = [a.replace("OUT", str(tmp_path)) for a in args]
    line = one_line_error(run("run_scenario", *args), "run_scenario:")
    assert f"{tmp_path}/bag exists already" in line


@pytest.mark.parametrize("args,expected", [
    (["a_scenario", "another"], "one scenario only"),
    (["--duration"], "--duration needs a value"),
    (["--duration", "--mode", "realtime", "variable_slope"], "--duration needs a value"),
    (["--duration=abc", "variable_slope"], "--duration must be a positive number"),
    (["--rt-priority", "100", "variable_slope"], "--rt-priority must be 0..99"),
    (["--rt-priority=-1", "variable_slope"], "--rt-priority must be 0..99"),
    (["--cpu-latency-us=-2", "variable_slope"], "--cpu-latency-us must be a number"),
    (["--cpu-latency-us", "1e3", "variable_slope"], "--cpu-latency-us must be a number"),
    (["--max-late", "two", "variable_slope"], "--max-late must be a percentage"),
    ([], "run_scenario.sh NAME|PATH"),  # the usage
])
def test_run_scenario_argument_errors(args, expected):
    result = run("run_scenario", *args)
    assert result.returncode == 2 and expected in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_run_scenario_checks_an_exported_domain(tmp_path):
    line = one_line_error(run("run_scenario", "variable_slope", domain="999"), "run_scenario:")
    assert "exported ROS_DOMAIN_ID must be 0..232" in line
    # --domain wins over the exported one: the bad exported value is not looked at, and the
    # run stops at the existing OUT/bag instead.
    (tmp_path / "bag").mkdir()
    line = one_line_error(run("run_scenario", "variable_slope", "--domain", "5", "--out",
                              str(tmp_path), domain="999"), "run_scenario:")
    assert "exists already" in line


def test_demo_takes_out_in_either_form(tmp_path):
    for args in (["--out", str(tmp_path)], [str(tmp_path)],
                 ["--duration", "2", f"--out={tmp_path}"]):
        line = one_line_error(run("demo", *args), "demo:")
        assert f"{tmp_path} exists already" in line
    assert "one output folder only" in run("demo", "a", "b").stderr
    assert "unknown option '--bogus'" in run("demo", "--bogus").stderr


def test_reproduce_and_run_all_refuse_unknown_arguments():
    assert "unknown argument '--bogus'" in one_line_error(run("reproduce_paper", "--bogus"),
                                                          "reproduce_paper:")
    assert "unknown argument '--bogus'" in one_line_error(run("run_all", "--bogus"), "run_all:")
    assert "exported ROS_DOMAIN_ID must be 0..232" in one_line_error(
        run("run_all", domain="abc"), "run_all:")
    assert "unknown argument '--bogus'" in one_line_error(run("setup", "--bogus"), "setup:")


def scenario_with(tmp_path, extra: str, name: str = "bad.yaml"):
    """A copy of the variable_slope scenario with ``extra`` lines appended."""
    path = tmp_path / name
    path.write_text((REPO_ROOT / "config/scenarios/variable_slope.yaml").read_text() + extra)
    return path


@pytest.mark.slow  # past setup.sh and env.sh: seconds, more when the workspace is rebuilt
def test_run_scenario_refuses_a_yaml_error_naming_file_and_line(tmp_path):
    path = scenario_with(tmp_path, "    horizon: [2\n    mode: lockstep\n")
    lines = path.read_text().splitlines()
    line = one_line_error(run("run_scenario", str(path), "--out", str(tmp_path / "out"),
                              timeout=SETUP_TIMEOUT_S), "parameter files: error:")
    # The parser stops at the line after the unclosed "[": the last line of the file.
    assert f"{path}:{len(lines)}: not valid YAML" in line
    assert not (tmp_path / "out" / "bag").exists()


@pytest.mark.slow
def test_run_scenario_refuses_a_value_of_the_wrong_type_naming_the_key(tmp_path):
    """The issue's case: the string was ignored by the nodes and the run took 80 s, exit 0."""
    path = scenario_with(tmp_path, '    horizon: "two seconds"\n')
    line = one_line_error(run("run_scenario", str(path), "--out", str(tmp_path / "out"),
                              timeout=SETUP_TIMEOUT_S), "parameter files: error:")
    assert line.endswith(f"{path}: parameter 'horizon' must be a number, got 'two seconds'")
    assert not (tmp_path / "out" / "bag").exists()
