"""The harness's domain allocator and process handling (no DDS: plain child processes)."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
from pdsr_common.testing import DOMAIN_POOL, RosProcess, claim_domain

HOLD_SCRIPT = """
import sys, time
sys.path[:0] = [{path!r}]
from pathlib import Path
from pdsr_common.testing import claim_domain
lease = claim_domain(pool={pool!r}, lock_dir=Path({lock_dir!r}))
print(lease.domain_id, flush=True)
time.sleep(60)
"""


def test_the_pool_holds_only_ids_fast_dds_can_use():
    assert all(0 <= d <= 101 or 215 <= d <= 232 for d in DOMAIN_POOL)
    assert 42 not in DOMAIN_POOL and not set(range(30, 60)) & set(DOMAIN_POOL)
    assert len(set(DOMAIN_POOL)) == len(DOMAIN_POOL)


def test_claims_are_exclusive_across_processes_and_released(tmp_path):
    pool = (7, 8)
    package_dir = str(__import__("pdsr_common").__path__[0].rsplit("/", 1)[0])
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_SCRIPT.format(path=package_dir, pool=pool,
                                                  lock_dir=str(tmp_path))],
        stdout=subprocess.PIPE, text=True)
    try:
        held_elsewhere = int(holder.stdout.readline())
        with claim_domain(pool, tmp_path) as mine:
            assert {mine, held_elsewhere} == {7, 8}
            with pytest.raises(RuntimeError, match="no free ROS domain"):
                claim_domain(pool, tmp_path)
        again = claim_domain(pool, tmp_path)  # released by the with block
        assert again.domain_id == mine
        again.release()
    finally:
        holder.kill()
        holder.wait(timeout=10)
    # The holder died: its lock went with it.
    leases = [claim_domain(pool, tmp_path) for _ in pool]
    assert sorted(lease.domain_id for lease in leases) == [7, 8]
    for lease in leases:
        lease.release()


def test_stop_escalates_to_sigkill_for_a_process_that_ignores_sigint_and_sigterm(tmp_path):
    stubborn = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('up', flush=True); "
                "time.sleep(60)")
    process = RosProcess([sys.executable, "-c", stubborn], 7, tmp_path / "stubborn.log")
    assert process.wait_for_output("up", timeout=20)
    assert process.stop(grace_s=0.5) == -signal.SIGKILL
    assert process.process.poll() is not None
