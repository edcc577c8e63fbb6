"""The loops' SIGINT guard conditions outlive every loop until rclpy's signal thread is gone.

rclpy's signal thread triggers the registered SIGINT guard conditions with no lock against
their destruction; a loop that destroyed its own as soon as a SIGINT ended it was a
use-after-free (the recorder's rare segfault at stop: docs/reliability.md, "Stopping a node").
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from pdsr_common.rclpy_compat import SIGINT_GUARDS_ATTRIBUTE, release_sigint_guards  # noqa: E402
from pdsr_common.spinning import SPIN_ENV, drain_nodes, spin_until_shutdown  # noqa: E402
from rclpy.exceptions import InvalidHandle  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.signals import install_signal_handlers  # noqa: E402

STRESS_SCRIPT = Path(__file__).with_name("sigint_stress.py")
STRESS_STOPS = 100
"""Before the fix a stop crashed within 1-25 stops (5 of 5 runs of 300)."""
STRESS_TIMEOUT_S = 240.0


def is_alive(guard) -> bool:
    try:
        return guard.handle.pointer != 0
    except InvalidHandle:
        return False


@pytest.fixture
def node(ros_context):
    """A node, with rclpy's signal handlers installed (as in the container; a non-default
    context's ``rclpy.init`` installs none)."""
    install_signal_handlers()
    node = Node("sigint_guard_test", context=ros_context)
    yield node
    node.destroy_node()
    release_sigint_guards(ros_context)  # uninstalls the handlers


def test_without_rclpys_signal_handlers_a_loop_makes_no_guard(ros_context) -> None:
    """run_node's processes: nothing would trigger a SIGINT guard condition."""
    node = Node("no_sigint_guard_test", context=ros_context)
    try:
        spin_until_shutdown(node, done=lambda: True)
        drain_nodes([node])
        assert SIGINT_GUARDS_ATTRIBUTE not in ros_context.__dict__
    finally:
        node.destroy_node()


def test_loops_share_one_guard_that_outlives_them_until_released(node, ros_context) -> None:
    spin_until_shutdown(node, done=lambda: True)
    drain_nodes([node])
    spin_until_shutdown(node, done=lambda: True)
    guards = ros_context.__dict__[SIGINT_GUARDS_ATTRIBUTE]
    assert len(guards) == 1
    assert is_alive(guards[0])
    release_sigint_guards(ros_context)
    assert not is_alive(guards[0])
    assert SIGINT_GUARDS_ATTRIBUTE not in ros_context.__dict__


def test_the_executor_loop_keeps_the_executors_guard(node, ros_context, monkeypatch) -> None:
    monkeypatch.setenv(SPIN_ENV, "executor")
    spin_until_shutdown(node, done=lambda: True)
    guards = ros_context.__dict__[SIGINT_GUARDS_ATTRIBUTE]
    assert len(guards) == 1 and is_alive(guards[0])
    release_sigint_guards(ros_context)
    assert not is_alive(guards[0])


def test_many_sigint_stops_in_one_process_are_clean(ros_processes) -> None:
    """run_node stopped by SIGINT again and again, each clean-up allocating while rclpy's
    signal thread may still be handling the signal: no crash, every exit code 0."""
    stress = ros_processes("stress", [sys.executable, str(STRESS_SCRIPT), str(STRESS_STOPS)])
    assert stress.wait(timeout=STRESS_TIMEOUT_S) == 0, stress.output()
    assert f"{STRESS_STOPS} clean stops" in stress.output()
