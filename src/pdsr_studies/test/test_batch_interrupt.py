"""Ctrl-C (SIGINT) stops a pdsr_offline study cleanly and writes the runs that finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_studies.offline import EXIT_INTERRUPTED, parameter_files, resolve_scenario

from pdsr_studies import batch

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
RUNS = 5000
DURATION = 5.0
"""[s] RUNS one-run chunks of DURATION: about 100 s of work even with the compiled batch loop
(~20 ms per run here), far more than can finish between the first progress line (a few seconds
in) and the signal (2000 runs of 0.5 s finished before a loaded CI run's signal arrived)."""
EXIT_TIMEOUT = 180.0
"""[s] generous: the pool stops its workers, then the results are written."""


@pytest.mark.slow  # a pdsr_offline process with a worker pool
def test_sigint_stops_the_study_and_writes_what_finished(tmp_path):
    out = tmp_path / "study"
    command = [sys.executable, "-m", "pdsr_studies.offline", "--scenario", "variable_slope",
               "--duration", str(DURATION), "--config-dir", str(CONFIG_DIR), "--batch",
               str(RUNS), "--seed", "5", "--workers", "2", "--chunk-runs", "1", "--out",
               str(out)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, env=os.environ)
    lines = []
    try:
        for line in process.stderr:  # wait for the first finished chunk
            lines.append(line)
            if "runs done" in line:
                break
        assert lines and "runs done" in lines[-1], "".join(lines)
        assert f"/{RUNS} runs done" in lines[-1]
        process.send_signal(signal.SIGINT)
        rest = process.stderr.read()
        code = process.wait(EXIT_TIMEOUT)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert code == EXIT_INTERRUPTED, rest
    assert "interrupted" in rest and "Traceback" not in rest
    document = json.loads((out / "batch.json").read_text())
    assert document["interrupted"] is True and document["runs"] == RUNS
    finished = document["per_run"]
    assert 0 < document["completed_runs"] == len(finished) < RUNS
    assert document["summary"]["u_max"]["runs_with_value"] == len(finished)
    csv_rows = (out / "batch.csv").read_text().splitlines()
    assert len(csv_rows) == 1 + len(finished)
    # the finished runs are real results: the first one equals its run without interruption
    files = parameter_files(CONFIG_DIR, resolve_scenario("variable_slope", CONFIG_DIR), [])
    parameters = dict(load_parameter_files(files), horizon=DURATION)
    variants = batch.sample_variants(parameters, RUNS, seed=5)
    first = finished[0]
    assert first["parameters"] == variants[first["run"]]
    assert batch.run_study(parameters, [variants[first["run"]]]).metrics[0] == first["metrics"]
