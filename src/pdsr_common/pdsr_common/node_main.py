"""A node process's ``main()``: one start-up and shut-down sequence and one exit-code policy.

Every pdsr node's ``main`` is ``run_node(NodeClass, NODE_NAME, args)`` (plus, where needed, its
own spin step or clean-up): ``rclpy.init``, construct, spin until done or Ctrl-C/SIGTERM,
destroy, ``rclpy.try_shutdown``. Exit codes (the same for every node):

- :data:`EXIT_OK` (0): finished or stopped by Ctrl-C/SIGTERM;
- :data:`EXIT_FAILURE` (1): the node stopped on an error of the run (``spin`` returned it, or one
  of ``failures`` was raised: logged as one FATAL line);
- :data:`EXIT_BAD_PARAMETER` (2): a parameter was refused at start
  (:class:`pdsr_common.ros_parameters.ParameterError`: one FATAL line "refusing to start: ...").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node

from pdsr_common.ros_parameters import ParameterError
from pdsr_common.spinning import spin_until_shutdown

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_PARAMETER = 2

NodeT = TypeVar("NodeT", bound=Node)


def run_node(
    make_node: Callable[[], NodeT],
    name: str,
    args: list[str] | None = None,
    *,
    spin: Callable[[NodeT], int | None] | None = None,
    failures: tuple[type[Exception], ...] = (),
    cleanup: Callable[[NodeT], None] | None = None,
) -> int:
    """Run one node process and return its exit code (see the module docstring).

    ``make_node`` is called after ``rclpy.init(args=args)``; ``name`` is the logger name of the
    FATAL line when construction fails. ``spin(node)`` replaces the default
    ``spin_until_shutdown(node)`` and may return an exit code (``None``: :data:`EXIT_OK`).
    ``failures``: exception types (besides :class:`ParameterError`) that end the process with
    one FATAL line and :data:`EXIT_FAILURE` instead of a traceback. ``cleanup(node)`` runs
    before ``destroy_node`` whenever the node was constructed, also after an error.
    """
    rclpy.init(args=args)
    node: NodeT | None = None
    code = EXIT_OK
    try:
        node = make_node()
        if spin is None:
            spin_until_shutdown(node)
        else:
            result = spin(node)
            if result is not None:
                code = result
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as error:
        get_logger(name).fatal(f"refusing to start: {error}")
        code = EXIT_BAD_PARAMETER
    except failures as error:
        get_logger(name).fatal(f"error: {error}")
        code = EXIT_FAILURE
    finally:
        if node is not None:
            try:
                if cleanup is not None:
                    cleanup(node)
            finally:
                node.destroy_node()
        rclpy.try_shutdown()
    return code
