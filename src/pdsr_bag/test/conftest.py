"""Fixtures of the pdsr_bag tests (helpers in pdsr_bag_testing.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TEST_DIR = Path(__file__).resolve().parent
if str(TEST_DIR) not in sys.path:
    sys.path.insert(0, str(TEST_DIR))

from pdsr_bag_testing import Proc  # noqa: E402


@pytest.fixture
def processes(tmp_path):
    """Start processes with ``start(name, command, domain)``; all are stopped at teardown."""
    started: list[Proc] = []

    def start(name: str, command: list[str], domain_id: int) -> Proc:
        proc = Proc(command, domain_id, tmp_path / f"{name}.log")
        started.append(proc)
        return proc

    yield start
    for proc in reversed(started):
        proc.stop()
