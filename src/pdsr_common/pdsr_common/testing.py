"""The project's test harness: node processes stopped by PID, DDS domains claimed by lock.

A pytest plugin (the repository's conftest.py loads it with ``pytest_plugins``) and the helpers
behind it, shared by src/*/test and test/:

- :class:`RosProcess`: a child process with its output in a log file, stopped by its PID
  (SIGINT, then SIGTERM, then SIGKILL), never by name.
- :func:`claim_domain`: a ROS domain id of the caller's own, collision-free across concurrent
  pytest runs of any checkout: domain ``N`` belongs to whoever holds an ``flock`` on
  ``/tmp/pdsr-domain-N.lock`` (released when the holder closes it or dies). Only the ids Fast
  DDS can use are handed out (:data:`DOMAIN_POOL`).
- Fixtures: ``ros_domain`` (a claimed domain for the test), ``ros_domains`` (claim more),
  ``ros_processes`` (start processes; every one is stopped at teardown, also when the test
  fails), ``ros_context`` (an rclpy context on ``ros_domain``). A test that uses one of them is
  marked ``ros`` automatically; ``-m "not ros"`` runs the unit tests only
  (``scripts/test.sh --fast``).
"""

from __future__ import annotations

import fcntl
import os
import random
import signal
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

DOMAIN_POOL: tuple[int, ...] = tuple(d for d in (*range(0, 102), *range(215, 233))
                                     if d != 42 and not 30 <= d <= 59)
"""Domain ids the harness hands out: those Fast DDS can use (0-101, 215-232; its ports for
102-214 fall into Linux's ephemeral range), without 42 (scripts/env.sh's default for runs by
hand) and 30-59 (the benchmarks')."""
LOCK_DIR = Path(os.environ.get("PDSR_DOMAIN_LOCK_DIR", "/tmp"))
STOP_TIMEOUT_S = 10.0
"""Per signal: how long a process gets to exit before the next, harder signal."""
ROS_FIXTURES = frozenset({"ros_domain", "ros_domains", "ros_processes", "ros_context"})


# -- domains ------------------------------------------------------------------------------------
class DomainLease:
    """Domain ``domain_id`` held through an ``flock`` until :meth:`release` (or process exit)."""

    def __init__(self, domain_id: int, handle) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()  # closing the file drops the lock
            self._handle = None

    def __enter__(self) -> int:
        return self.domain_id

    def __exit__(self, *exc_info: object) -> None:
        self.release()


def claim_domain(pool: Sequence[int] = DOMAIN_POOL, lock_dir: Path | None = None) -> DomainLease:
    """Claim a free domain of ``pool`` (tried from a random start); ``RuntimeError`` if none."""
    lock_dir = LOCK_DIR if lock_dir is None else lock_dir
    start = random.randrange(len(pool))
    for offset in range(len(pool)):
        domain = pool[(start + offset) % len(pool)]
        handle = open(lock_dir / f"pdsr-domain-{domain}.lock", "a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return DomainLease(domain, handle)
    raise RuntimeError(f"no free ROS domain among {len(pool)} (all locked in {lock_dir})")


# -- processes ----------------------------------------------------------------------------------
def executable_path(package: str, executable: str) -> Path:
    """``EXE`` of ``PKG`` resolved as ``ros2 run PKG EXE`` does: package prefix + lib/PKG/EXE.

    Skips the test when the workspace is not built."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        pytest.skip(f"{package} is not built: run scripts/setup.sh and source scripts/env.sh")
    return Path(prefix) / "lib" / package / executable


def node_command(package: str, executable: str, *ros_args: str) -> list[str]:
    """Command line of a node resolved as ``ros2 run`` does, with ``--ros-args`` if given."""
    command = [str(executable_path(package, executable))]
    if ros_args:
        command += ["--ros-args", *ros_args]
    return command


def ros_environment(domain_id: int) -> dict[str, str]:
    """The environment of a test process: host-local discovery and the given domain."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1")


def wait_until(predicate: Callable[[], object], timeout: float, interval: float = 0.05) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` seconds have passed."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


class RosProcess:
    """A child process with its output kept in a log file; use as a context manager."""

    def __init__(self, command: Sequence[str], domain_id: int, log_path: Path,
                 prefix: Sequence[str] = ()) -> None:
        self.command = [str(part) for part in (*prefix, *command)]
        self.log_path = Path(log_path)
        self._log = open(self.log_path, "w")
        self.process = subprocess.Popen(self.command, env=ros_environment(domain_id),
                                        stdout=self._log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)

    @property
    def pid(self) -> int:
        return self.process.pid

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """True once ``text`` is in the output (False after ``timeout`` or when it exited)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.02)
        return False

    def send(self, sig: int) -> None:
        """Send ``sig`` to this PID if it still runs."""
        if self.process.poll() is None:
            self.process.send_signal(sig)

    def wait(self, timeout: float) -> int:
        return self.process.wait(timeout=timeout)

    def interrupt(self, timeout: float = STOP_TIMEOUT_S) -> int:
        """Send SIGINT (Ctrl-C) and wait; returns the exit code."""
        self.send(signal.SIGINT)
        return self.process.wait(timeout=timeout)

    def stop(self, grace_s: float = STOP_TIMEOUT_S / 2) -> int | None:
        """Stop by PID: SIGINT, then SIGTERM, then SIGKILL, each given ``grace_s`` to work;
        always closes the log. Returns the exit code."""
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if self.process.poll() is not None:
                    break
                self.send(sig)
                try:
                    self.process.wait(timeout=grace_s)
                except subprocess.TimeoutExpired:
                    continue
            return self.process.returncode
        finally:
            self._log.close()

    def __enter__(self) -> RosProcess:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


# -- pytest plugin ------------------------------------------------------------------------------
def pytest_configure(config: pytest.Config) -> None:
    """Give SIGINT back its default disposition when the test run inherited it ignored.

    A shell without job control starts a background command (``.ci/run ... &``, nohup) with
    SIGINT ignored, and every process the tests start would inherit that: a node or
    ``pdsr_offline`` signalled during its imports would never see the signal (Python installs
    its KeyboardInterrupt handler only where SIGINT was not ignored). Here SIGINT is what a
    terminal's Ctrl-C delivers, the case the tests are about."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark ``ros`` every test that uses a fixture of this harness or is ``realtime`` (the
    markers are registered in pyproject.toml)."""
    for item in items:
        if ROS_FIXTURES & set(getattr(item, "fixturenames", ())) or \
                item.get_closest_marker("realtime"):
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros_domains() -> Iterator[Callable[[], int]]:
    """``claim()`` -> a further domain of this test's own; all released at teardown."""
    leases: list[DomainLease] = []

    def claim() -> int:
        lease = claim_domain()
        leases.append(lease)
        return lease.domain_id

    yield claim
    for lease in leases:
        lease.release()


@pytest.fixture
def ros_domain(ros_domains: Callable[[], int]) -> int:
    """A ROS domain id that no other test of any concurrent run uses while this test runs."""
    return ros_domains()


@pytest.fixture
def ros_processes(tmp_path: Path, ros_domain: int) -> Iterator[Callable[..., RosProcess]]:
    """``start(name, command, domain_id=None, prefix=())`` -> :class:`RosProcess` (default
    domain: ``ros_domain``; log ``tmp_path/NAME.log``). Every process started is stopped by its
    PID at teardown, in reverse order, also when the test failed."""
    started: list[RosProcess] = []

    def start(name: str, command: Sequence[str], domain_id: int | None = None,
              prefix: Sequence[str] = ()) -> RosProcess:
        process = RosProcess(command, ros_domain if domain_id is None else domain_id,
                             tmp_path / f"{name}.log", prefix)
        started.append(process)
        return process

    yield start
    for process in reversed(started):
        process.stop()


@pytest.fixture
def ros_context(ros_domain: int):
    """An rclpy context on ``ros_domain`` (host-local discovery) for a test-side node."""
    rclpy = pytest.importorskip("rclpy")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
