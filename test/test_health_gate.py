"""The health gate of scripts/run_scenario.sh on a run made to be degraded.

A realtime run (250 Hz) whose controller is stopped (SIGSTOP, by PID) for 0.5 s after its first
command and then continued: the plant's watchdog must trip (0.5 s >> plant.command_timeout
0.1 s) and 125 periods go without an answer, so the run is degraded whatever the load: it exits
3, says so with the late share, and still writes figures and metrics.json with the summary.
The pass condition depends on no timing beyond "a 0.5 s stall of a 250 Hz loop is late".
Starts ROS processes: run under the ROS lock."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from pdsr_common.testing import claim_domain
from repo_paths import REPO_ROOT

_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = [pytest.mark.ros, pytest.mark.realtime]
SCENARIO = "variable_slope_implicit_250hz"
DURATION_S = 10.0
"""Long enough that the stall falls inside the run even when the test process is slow."""
STALL_S = 0.5
START_TIMEOUT_S = 300.0
RUN_TIMEOUT_S = 600.0
FIRST_COMMAND = "first torque command received"
HORIZON_REACHED = "reached after"


def children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc/*/stat's parent ids)."""
    parents: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        parents.setdefault(ppid, []).append(int(entry.name))
    found, todo = [], [pid]
    while todo:
        for child in parents.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def process_named(root: int, name: str) -> int | None:
    """A descendant of ``root`` whose command line names the executable ``name``."""
    for pid in children(root):
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if any(Path(arg.decode(errors="replace")).name == name for arg in argv[:2]):
            return pid
    return None


def wait_for(predicate, timeout: float, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    return None


def test_a_stalled_controller_makes_a_degraded_run_exit_3(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID))
    out = tmp_path / "run"
    plant_log = out / "logs" / "plant_node.log"
    run = subprocess.Popen(
        ["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), SCENARIO, "--mode",
         "realtime", "--duration", str(DURATION_S), "--out", str(out)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL)
    try:
        def log_says(text: str) -> bool:
            return plant_log.exists() and text in plant_log.read_text(errors="replace")

        assert wait_for(lambda: log_says(FIRST_COMMAND), START_TIMEOUT_S), \
            "the plant logged no first command"
        controller = process_named(run.pid, "tsmc_node")
        assert controller is not None, "no tsmc_node below run_scenario.sh"
        assert not log_says(HORIZON_REACHED), "the run ended before the stall"
        os.kill(controller, signal.SIGSTOP)
        try:
            time.sleep(STALL_S)
        finally:
            os.kill(controller, signal.SIGCONT)
        stdout, stderr = run.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if run.poll() is None:
            run.send_signal(signal.SIGINT)  # run_scenario.sh stops its nodes by PID
            run.communicate(timeout=60)
    assert run.returncode == 3, f"{stdout}\n{stderr}"
    assert "completed, degraded" in stderr
    assert "[run] realtime: late " in stdout  # the summary line, with the late share
    metrics = json.loads((out / "metrics.json").read_text())
    summary = metrics["realtime"]
    assert summary["degraded"] is True and summary["degraded_reasons"]
    # The stall is after the first command: its trip is one the gate counts (the plant
    # itself was not stopped, so its watchdog saw the silence).
    assert summary["watchdog_trips_after_first_command"] >= 1
    assert "rms_error_after_1s" in metrics  # pdsr_plot's metrics are there too
    assert (out / "plots" / "output.png").stat().st_size > 0
