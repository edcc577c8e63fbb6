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


def run(script: str, *args: str, domain: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("ROS_DOMAIN_ID", None)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = domain
    return subprocess.run(["bash", str(REPO_ROOT / SCRIPTS[script]), *args], env=env,
                          capture_output=True, text=True, timeout=TIMEOUT_S,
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
