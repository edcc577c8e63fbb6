"""Helpers of the pdsr_cli tests: run the ``ros2`` command (processes: pdsr_common.testing)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from pdsr_common.testing import ros_environment

TEST_DIR = Path(__file__).resolve().parent
REPO_ROOT = TEST_DIR.parents[2]
CONFIG_DIR = REPO_ROOT / "config"
COMMAND_TIMEOUT_S = 60.0
"""Generous bound for one CLI call on a loaded machine (a hang fails the test, no more)."""


def ros2_executable() -> str:
    """pdsr_cli's ``ros2``, resolved as ``ros2 run`` resolves executables."""
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("pdsr_cli")) / "lib" / "pdsr_cli" / "ros2")


def ros2(domain_id: int, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ros2 ARGS`` in ``domain_id``; with ``check`` a non-zero exit fails with its output."""
    result = subprocess.run([ros2_executable(), *args], env=ros_environment(domain_id),
                            capture_output=True, text=True, timeout=COMMAND_TIMEOUT_S,
                            stdin=subprocess.DEVNULL)
    if check:
        assert_exited_0(result, args)
    return result


def assert_exited_0(result: subprocess.CompletedProcess, args: tuple[str, ...]) -> None:
    """Fail with the output of ``ros2 ARGS`` unless it exited 0."""
    if result.returncode != 0:
        raise AssertionError(f"ros2 {' '.join(args)} exited {result.returncode}:\n"
                             f"{result.stdout}\n{result.stderr}")


def ros2_until(domain_id: int, predicate, *args: str, attempts: int = 10) -> str:
    """stdout of ``ros2 ARGS`` once it exits 0 and ``predicate(stdout)`` holds: discovery may
    take several calls on a loaded machine (each call waits for a stable graph, not for a given
    node or topic, so a call may also exit 1 with "Unknown topic")."""
    result = None
    for _ in range(attempts):
        result = ros2(domain_id, *args, check=False)
        if result.returncode == 0 and predicate(result.stdout):
            return result.stdout
    raise AssertionError(f"ros2 {' '.join(args)} never matched after {attempts} calls; the last"
                         f" exited {result.returncode}:\n{result.stdout}\n{result.stderr}")


SERVICE_DISCOVERY_FAILURES = ("Wait for service timed out", "no answer from")
"""How a param verb fails when the node is known but its parameter services are not matched yet
(the CLI waits 5 s for them, as ros2cli does): a fresh CLI process on a loaded machine."""
PARAM_ATTEMPTS = 5


def ros2_param(domain_id: int, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """``ros2 param ARGS``, called again (up to PARAM_ATTEMPTS times) only while it fails
    because the node's parameter services were not reachable yet. For idempotent calls only
    (a get, a list, a dump, a set to the same value)."""
    for _ in range(PARAM_ATTEMPTS):
        result = ros2(domain_id, "param", *args, check=False)
        if not any(failure in result.stderr for failure in SERVICE_DISCOVERY_FAILURES):
            break
    if check:
        assert_exited_0(result, ("param", *args))
    return result


def python_script(name: str) -> list[str]:
    return [sys.executable, str(TEST_DIR / name)]
