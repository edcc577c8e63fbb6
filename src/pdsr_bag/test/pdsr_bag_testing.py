"""Helpers of the pdsr_bag tests: executables and the test-side scripts (processes and
domains come from the project's harness, pdsr_common.testing)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from pdsr_common.testing import executable_path

TEST_DIR = Path(__file__).resolve().parent


def executable(name: str) -> str:
    """``ros2 run pdsr_bag NAME`` resolution: package prefix + lib/pdsr_bag/NAME."""
    return str(executable_path("pdsr_bag", name))


def tool_env() -> dict[str, str]:
    """The environment of a command-line tool that joins no DDS graph (pdsr_plot, the
    player's argument errors)."""
    return dict(os.environ, PYTHONUNBUFFERED="1")


def publisher_command(*args: str) -> list[str]:
    return [sys.executable, str(TEST_DIR / "stream_publisher.py"), *args]
