"""Start and stop ROS 2 processes for the integration tests (stopped by PID, never by name)."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path

from ament_index_python.packages import get_package_prefix

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = REPO_ROOT / "config"
STOP_TIMEOUT_S = 10.0


def executable_path(package: str, executable: str) -> Path:
    """Resolve ``EXE`` of ``PKG`` as ``ros2 run PKG EXE`` does: ament prefix, then lib/PKG/EXE."""
    return Path(get_package_prefix(package)) / "lib" / package / executable


def ros_environment(domain_id: int) -> dict[str, str]:
    """The environment of a test process: host-local discovery and a domain of its own."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class RosProcess:
    """A child process with its output kept in a log file; use as a context manager."""

    def __init__(self, command: Sequence[str], domain_id: int, log_path: Path) -> None:
        self.command = [str(part) for part in command]
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.process = subprocess.Popen(
            self.command,
            env=ros_environment(domain_id),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def interrupt(self, timeout: float = STOP_TIMEOUT_S) -> int:
        """Send SIGINT (Ctrl-C) and wait; returns the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        return self.process.wait(timeout=timeout)

    def stop(self) -> int | None:
        """Stop by PID: SIGINT, then SIGTERM, then SIGKILL; always closes the log."""
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if self.process.poll() is not None:
                    break
                self.process.send_signal(sig)
                try:
                    self.process.wait(timeout=STOP_TIMEOUT_S / 2)
                except subprocess.TimeoutExpired:
                    continue
            return self.process.returncode
        finally:
            self._log.close()

    def __enter__(self) -> RosProcess:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def node_command(package: str, executable: str, *ros_args: str) -> list[str]:
    """Command line of a node resolved as ``ros2 run`` does, with ``--ros-args`` if given."""
    command = [str(executable_path(package, executable))]
    if ros_args:
        command += ["--ros-args", *ros_args]
    return command


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
