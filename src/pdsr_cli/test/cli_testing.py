"""Helpers of the pdsr_cli tests: run the ``ros2`` command, start processes stopped by PID."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

TEST_DIR = Path(__file__).resolve().parent
REPO_ROOT = TEST_DIR.parents[2]
CONFIG_DIR = REPO_ROOT / "config"
COMMAND_TIMEOUT_S = 60.0
"""Generous bound for one CLI call on a loaded machine (a hang fails the test, no more)."""


def ros2_executable() -> str:
    """pdsr_cli's ``ros2``, resolved as ``ros2 run`` resolves executables."""
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("pdsr_cli")) / "lib" / "pdsr_cli" / "ros2")


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def ros2(domain_id: int, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ros2 ARGS`` in ``domain_id``; with ``check`` a non-zero exit fails with its output."""
    result = subprocess.run([ros2_executable(), *args], env=ros_env(domain_id),
                            capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                            stdin=subprocess.DEVNULL)
    if check and result.returncode != 0:
        raise AssertionError(f"ros2 {' '.join(args)} exited {result.returncode}:\n"
                             f"{result.stdout}\n{result.stderr}")
    return result


def ros2_until(domain_id: int, predicate, *args: str, attempts: int = 10) -> str:
    """stdout of ``ros2 ARGS`` once ``predicate(stdout)`` holds: discovery may take several
    calls on a loaded machine (each call waits for a stable graph, not for a given node)."""
    out = ""
    for _ in range(attempts):
        out = ros2(domain_id, *args).stdout
        if predicate(out):
            return out
    raise AssertionError(f"ros2 {' '.join(args)} never matched after {attempts} calls:\n{out}")


class Proc:
    """A child process with its output in a log file; stopped by PID (INT, TERM, KILL)."""

    def __init__(self, command: list[str], domain_id: int, log_path: Path) -> None:
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.process = subprocess.Popen([str(c) for c in command], env=ros_env(domain_id),
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def send(self, sig: int) -> None:
        if self.process.poll() is None:
            os.kill(self.process.pid, sig)

    def stop(self) -> int | None:
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if self.process.poll() is not None:
                    break
                self.send(sig)
                try:
                    self.process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    continue
            return self.process.returncode
        finally:
            self._log.close()


def python_script(name: str) -> list[str]:
    return [sys.executable, str(TEST_DIR / name)]
