"""Fixtures of the pdsr_sim node tests, on the project's harness (pdsr_common.testing): node
processes on a claimed DDS domain, stopped by PID at teardown; an rclpy context on the same
domain is the harness's ``ros_context``."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from pdsr_common.testing import RosProcess, node_command


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@pytest.fixture
def domain_id(ros_domain: int) -> int:
    """The test's own DDS domain (the harness's ``ros_domain``)."""
    return ros_domain


@pytest.fixture
def start_node(ros_processes) -> Callable[[str, dict[str, object], int], RosProcess]:
    """``start_node(name, params, domain)`` -> a pdsr_sim node started with
    ``--ros-args -p name:=value ...``; all are stopped at teardown."""

    def start(name: str, params: dict[str, object], domain: int) -> RosProcess:
        args = [arg for key, value in params.items()
                for arg in ("-p", f"{key}:={_ros_value(value)}")]
        return ros_processes(name, node_command("pdsr_sim", name, *args), domain)

    return start
