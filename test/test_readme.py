"""Paste every README command block marked ``<!-- runnable -->`` into bash, as a user would.

The marker is an HTML comment on the line before a fenced ``bash`` block. Each block runs from
the repository root with ``bash -euo pipefail`` and must exit 0; the blocks check their own
results (the replay block asserts that the fresh controller reproduced the commands). Starts
ROS processes (a short scenario run): run under the ROS lock. No timing is asserted."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time

import pytest
from pdsr_common.testing import claim_domain
from repo_paths import REPO_ROOT

MARKER = "<!-- runnable -->"
BLOCK = re.compile(re.escape(MARKER) + r"\s*\n```bash\n(.*?)\n```", re.S)
_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = pytest.mark.ros  # runs the node graph (its domain claimed from the harness)
BLOCK_TIMEOUT_S = 600.0


def runnable_blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def test_marker_finds_blocks():
    text = f"x\n{MARKER}\n```bash\necho one\n```\n```bash\necho unmarked\n```\n{MARKER}\n" \
           "```bash\necho two\necho three\n```\n"
    assert runnable_blocks(text) == ["echo one", "echo two\necho three"]


BLOCKS = runnable_blocks((REPO_ROOT / "README.md").read_text())


def test_readme_has_runnable_blocks():
    assert BLOCKS, f"no {MARKER} block in README.md"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index):
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # Its own session: whatever the block leaves running (a failed step before its `kill`) is
    # stopped through the block's process group, by id.
    block = subprocess.Popen(["bash", "-euo", "pipefail", "-c", BLOCKS[index]], cwd=REPO_ROOT,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        stdout, stderr = block.communicate(timeout=BLOCK_TIMEOUT_S)
    finally:
        _stop_group(block.pid)
        shutil.rmtree(REPO_ROOT / "runs" / "readme", ignore_errors=True)
    assert block.returncode == 0, (f"README block {index} failed:\n{BLOCKS[index]}\n"
                                   f"--- stdout\n{stdout[-3000:]}\n--- stderr\n{stderr[-3000:]}")


def _stop_group(pgid: int) -> None:
    for sig, wait_s in ((signal.SIGINT, 5.0), (signal.SIGKILL, 0.0)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            try:
                os.killpg(pgid, 0)
            except ProcessLookupError:
                return
            time.sleep(0.1)
