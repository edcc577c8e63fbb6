"""Fixtures of the pdsr_bag tests: the project's harness (pdsr_common.testing) and the
helpers in pdsr_bag_testing.py."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

TEST_DIR = Path(__file__).resolve().parent
if str(TEST_DIR) not in sys.path:
    sys.path.insert(0, str(TEST_DIR))


@pytest.fixture
def processes(ros_processes):
    """``processes(name, command)`` -> a process on the test's own domain, stopped by PID at
    teardown (the harness's ``ros_processes``)."""
    return ros_processes
