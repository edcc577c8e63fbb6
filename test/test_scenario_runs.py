"""Consecutive short realtime runs of scripts/run_scenario.sh: each completes with its figures.

The first run takes its options before the scenario name and its domain from an exported
ROS_DOMAIN_ID; every run's bag has the realtime slope on the plant's clock (stamps within the
run's horizon). benchmarks/soak_run_scenario.sh does the same 20 times. Starts ROS processes:
run under the ROS lock. No timing is asserted."""

from __future__ import annotations

import os
import subprocess

import pytest
from pdsr_bag.bag_io import BagReader
from pdsr_common.testing import claim_domain
from repo_paths import REPO_ROOT

_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = [pytest.mark.ros, pytest.mark.realtime]  # the node graph
RUNS = 2
DURATION_S = 2.0
SLOPE_RATE_HZ = 100.0
"""slope.realtime_rate_hz default: a stamp is at most one period past the latest /clock."""
FIGURES = ("output", "tracking_error", "control_input", "disturbance", "position",
           "control_zoom")


def test_consecutive_realtime_runs(tmp_path):
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    for run in range(RUNS):
        out = tmp_path / f"run{run}"
        args = (["--mode", "realtime", "--duration", str(DURATION_S), "--out", str(out),
                 "variable_slope"] if run == 0 else
                ["variable_slope", "--duration", str(DURATION_S), "--mode=realtime",
                 f"--out={out}"])
        result = subprocess.run(["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), *args],
                                env=env, capture_output=True, text=True, timeout=600,
                                stdin=subprocess.DEVNULL)
        # 3: completed but degraded by the machine's load (late commands, a watchdog trip):
        # the run is complete all the same, and timing is not asserted here.
        assert result.returncode in (0, 3), f"run {run}:\n{result.stdout}\n{result.stderr}"
        assert f"(domain {DOMAIN_ID})" in result.stdout
        assert (f"export ROS_DOMAIN_ID={DOMAIN_ID}; ros2 topic echo /plant_state"
                in result.stdout)
        for name in FIGURES:
            assert (out / "plots" / f"{name}.png").stat().st_size > 0
        assert (out / "metrics.json").stat().st_size > 0

        stamps = [m.message.header.stamp.sec + 1e-9 * m.message.header.stamp.nanosec
                  for m in BagReader(out / "bag").messages(["/slope_state"])]
        assert stamps
        # On the plant's clock: nothing before t = 0 and nothing beyond the horizon (the
        # scheduler's own clock ran seconds ahead and kept publishing after the run).
        assert min(stamps) >= 0.0
        # (+ 1e-9: the stamp's nanosecond rounding)
        assert max(stamps) <= DURATION_S + 1.0 / SLOPE_RATE_HZ + 1e-9
