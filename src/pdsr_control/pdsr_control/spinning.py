"""Spin a node until its work is done or the process is asked to stop (Ctrl-C, SIGTERM)."""

from __future__ import annotations

from collections.abc import Callable

from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

SPIN_PERIOD_S = 0.1
"""Longest wait of one ``spin_once``: how soon a stop request or ``done()`` is seen [s]."""


def spin_until_shutdown(node: Node, done: Callable[[], bool] = lambda: False) -> None:
    """Spin ``node`` on a single-threaded executor until ``done()`` or the context shuts down.

    rclpy's signal handler shuts the context down on SIGINT/SIGTERM; an executor that is just
    building its wait set then raises ``RCLError`` ("context is not valid") instead of
    ``ExternalShutdownException``. Both mean "stop" here, so neither escapes as a traceback;
    an ``RCLError`` while the context is still valid is a real error and is raised.
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    except ExternalShutdownException:
        pass
    except RCLError:
        if node.context.ok():
            raise
    finally:
        executor.shutdown(timeout_sec=0)
