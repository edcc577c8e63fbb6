"""Batch studies on Dask: a real scheduler and two workers on this machine give the numbers of
the local pool; a LocalCluster too (no ROS; the processes are stopped by PID)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
from pdsr_sim.config_files import load_parameter_files
from pdsr_studies.offline import main, parameter_files, resolve_scenario

from pdsr_studies import batch

pytestmark = pytest.mark.slow  # scheduler and worker processes (seconds each)

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
DURATION = 0.3
START_TIMEOUT = 180.0
"""[s] generous: the scheduler and workers import numpy/numba on a loaded machine."""
STOP_TIMEOUT = 30.0


def _parameters() -> dict:
    files = parameter_files(CONFIG_DIR, resolve_scenario("variable_slope", CONFIG_DIR), [])
    return dict(load_parameter_files(files), horizon=DURATION)


def _dask_cli() -> str:
    return str(Path(sys.executable).with_name("dask"))


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)  # dask's clean shutdown
        try:
            process.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """``dask scheduler`` + two ``dask worker`` processes on 127.0.0.1; yields the address."""
    from distributed import Client

    scheduler_file = tmp_path / "scheduler.json"
    processes = []
    log = (tmp_path / "dask.log").open("w")
    try:
        processes.append(subprocess.Popen(
            [_dask_cli(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(scheduler_file)], stdout=log, stderr=log, env=os.environ))
        for _ in range(2):
            processes.append(subprocess.Popen(
                [_dask_cli(), "worker", "--scheduler-file", str(scheduler_file), "--host",
                 "127.0.0.1", "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                stdout=log, stderr=log, env=os.environ))
        with Client(scheduler_file=str(scheduler_file), timeout=f"{START_TIMEOUT}s") as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT)
            address = client.scheduler.address
        yield address
    finally:
        for process in reversed(processes):
            _stop(process)
        log.close()


def test_study_on_a_dask_cluster_equals_the_local_pool(dask_cluster):
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 6, seed=11)
    pool = batch.run_study(parameters, variants, workers=2, chunk_runs=2, keep_series=[3])
    dask = batch.run_study(parameters, variants, workers=2, chunk_runs=2,
                           scheduler=dask_cluster, keep_series=[3])
    assert pool.engine == "pool" and dask.engine == "dask"
    assert not dask.interrupted and dask.completed == 6
    assert dask.metrics == pool.metrics  # the same bits, run by run, in order
    assert len({m["final_position_offset"] for m in dask.metrics}) == 6  # the runs differ
    assert list(dask.series) == [3]
    assert (dask.series[3]["torque"] == pool.series[3]["torque"]).all()


def test_scheduler_local_on_the_command_line(tmp_path):
    args = ["--scenario", "variable_slope", "--duration", str(DURATION), "--config-dir",
            str(CONFIG_DIR), "--batch", "4", "--seed", "2", "--workers", "2"]
    assert main([*args, "--out", str(tmp_path / "pool")]) == 0
    assert main([*args, "--scheduler", "local", "--out", str(tmp_path / "local")]) == 0
    pool = json.loads((tmp_path / "pool" / "batch.json").read_text())
    local = json.loads((tmp_path / "local" / "batch.json").read_text())
    assert local["engine"] == "dask" and pool["engine"] == "pool"
    assert local["per_run"] == pool["per_run"]


def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    args = ["--scenario", "variable_slope", "--duration", str(DURATION), "--config-dir",
            str(CONFIG_DIR), "--batch", "2", "--out", str(tmp_path)]
    assert main([*args, "--scheduler", "nonsense"]) == 2
    assert "--scheduler must be 'local' or an address" in capsys.readouterr().err
