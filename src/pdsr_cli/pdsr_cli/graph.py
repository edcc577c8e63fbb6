"""The short-lived rclpy node behind the graph verbs, and discovery waits.

ros2cli asks a daemon that has been listening all along; without it (``--no-daemon``) it starts
a node and spins it for a moment so DDS discovery can fill the graph. This does the latter: spin
until the graph has not changed for ``STABLE_S`` (at most ``spin_time`` seconds).
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from pdsr_common.rclpy_compat import release_sigint_guards, shutdown_executor
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import get_default_context

DEFAULT_SPIN_TIME_S = 3.0
"""Longest wait for discovery before a graph verb answers [s]."""
STABLE_S = 1.0
"""The graph counts as discovered once it has not changed for this long [s] (DDS discovery
brings participants in one by one, seconds apart on a loaded machine)."""
SPIN_STEP_S = 0.05
"""One spin of the executor while waiting [s]."""


class CliError(Exception):
    """A user-facing failure: printed as one line, exit code 1."""


@contextmanager
def cli_node(name: str = "ros2cli") -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """An initialised context with one hidden node (``_NAME_PID``) and its executor."""
    rclpy.init(args=[])
    context = get_default_context()
    node = None
    executor = None
    try:
        node = Node(f"_{name}_{os.getpid()}", start_parameter_services=False)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        yield node, executor
    finally:
        if executor is not None:
            shutdown_executor(executor)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        release_sigint_guards(context)


def graph_snapshot(node: Node) -> tuple:
    """What discovery has found so far (nodes, topics with types, services)."""
    return (tuple(sorted(node.get_node_names_and_namespaces())),
            tuple(sorted((n, tuple(t)) for n, t in node.get_topic_names_and_types())),
            tuple(sorted((n, tuple(t)) for n, t in node.get_service_names_and_types())))


def wait_for_discovery(node: Node, executor: SingleThreadedExecutor, spin_time_s: float,
                       until: Callable[[], bool] | None = None) -> None:
    """Spin until ``until()`` holds, or ``spin_time_s`` has passed, or (without ``until``) the
    graph has another node and has not changed for STABLE_S."""
    deadline = time.monotonic() + spin_time_s
    last = graph_snapshot(node)
    changed = time.monotonic()
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=SPIN_STEP_S)
        if until is not None:
            if until():
                return
            continue
        snapshot = graph_snapshot(node)
        now = time.monotonic()
        if snapshot != last:
            last, changed = snapshot, now
        elif now - changed >= STABLE_S and node_names(node, include_hidden=True):
            return


def message_class(msgtype: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``); CliError if not importable."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise CliError(f"the passed message type is invalid: {msgtype!r}")
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise CliError(f"the message type '{msgtype}' cannot be imported (is its package "
                       "built and sourced?)") from None


def absolute_name(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def is_hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/"))


def node_names(node: Node, include_hidden: bool = False) -> list[str]:
    """Fully qualified names of the graph's nodes, sorted (this CLI's own node left out)."""
    names = []
    for name, namespace in node.get_node_names_and_namespaces():
        full = (namespace.rstrip("/") + "/" + name) if namespace != "/" else "/" + name
        if full == node.get_fully_qualified_name():
            continue
        if include_hidden or not is_hidden(full):
            names.append(full)
    return sorted(set(names))
