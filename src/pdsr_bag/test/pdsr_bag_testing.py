"""Helpers of the pdsr_bag tests: executables, environments, processes stopped by PID."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent


def executable(name: str) -> str:
    """``ros2 run pdsr_bag NAME`` resolution: package prefix + lib/pdsr_bag/NAME."""
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("pdsr_bag")) / "lib" / "pdsr_bag" / name)


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


class Proc:
    """A child process with its output in a log file; stopped by PID."""

    def __init__(self, command: list[str], domain_id: int, log_path: Path) -> None:
        self.command = [str(c) for c in command]
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.process = subprocess.Popen(
            self.command, env=ros_env(domain_id), stdout=self._log, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )

    @property
    def pid(self) -> int:
        return self.process.pid

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.02)
        return False

    def send(self, sig: int) -> None:
        if self.process.poll() is None:
            os.kill(self.pid, sig)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def stop(self) -> None:
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if self.process.poll() is not None:
                    break
                self.send(sig)
                try:
                    self.process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    continue
        finally:
            self._log.close()


def publisher_command(*args: str) -> list[str]:
    return [sys.executable, str(TEST_DIR / "stream_publisher.py"), *args]
