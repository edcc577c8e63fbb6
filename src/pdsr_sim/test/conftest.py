"""Fixtures of the pdsr_sim node tests: node processes on a private DDS domain, an in-process
rclpy context on the same domain, and clean teardown by PID."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

DOMAIN_FIRST = 120
DOMAIN_COUNT = 50
"""pdsr_sim tests use DDS domains 120-169 (other packages' tests use other ranges)."""
DOMAINS_PER_RUN = 10
STOP_TIMEOUT_S = 5.0

_domain_counter = itertools.count()


def _next_domain() -> int:
    # Concurrent pytest runs (different PIDs) start at different points of the range.
    base = (os.getpid() % (DOMAIN_COUNT // DOMAINS_PER_RUN)) * DOMAINS_PER_RUN
    return DOMAIN_FIRST + (base + next(_domain_counter)) % DOMAIN_COUNT


def node_executable(name: str) -> str:
    """Path of a pdsr_sim executable, found like ``ros2 run`` does (skip if not built)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        pytest.skip("ament_index_python not available: source scripts/env.sh")
    try:
        prefix = get_package_prefix("pdsr_sim")
    except PackageNotFoundError:
        pytest.skip("pdsr_sim is not built: run scripts/setup.sh and source scripts/env.sh")
    path = Path(prefix) / "lib" / "pdsr_sim" / name
    if not path.exists():
        pytest.skip(f"{path} not installed: rebuild the workspace (scripts/setup.sh)")
    return str(path)


class NodeProcess:
    """A node started with ``--ros-args -p name:=value ...``; output captured to a file."""

    def __init__(self, name: str, params: dict[str, object], domain: int) -> None:
        args = [node_executable(name), "--ros-args"]
        for key, value in params.items():
            args += ["-p", f"{key}:={_ros_value(value)}"]
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        self.name = name
        self._log = tempfile.TemporaryFile(mode="w+")
        self.process = subprocess.Popen(args, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT, text=True)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def output(self) -> str:
        self._log.seek(0)
        return self._log.read()

    def stop(self) -> None:
        """SIGINT (clean rclpy shutdown), then SIGKILL after a timeout; only this PID."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=STOP_TIMEOUT_S)


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


@pytest.fixture
def domain_id() -> int:
    """A DDS domain of this test's own."""
    return _next_domain()


@pytest.fixture
def start_node() -> Iterator:
    """``start_node(name, params, domain)`` -> NodeProcess; all stopped at teardown."""
    started: list[NodeProcess] = []

    def start(name: str, params: dict[str, object], domain: int) -> NodeProcess:
        node = NodeProcess(name, params, domain)
        started.append(node)
        return node

    yield start
    for node in started:
        node.stop()


@pytest.fixture
def ros_context(domain_id: int):
    """An rclpy context on ``domain_id`` (host-local discovery) for a test-side node."""
    rclpy = pytest.importorskip("rclpy")
    pytest.importorskip("pdsr_msgs.msg")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
