"""Spin a node (or several) until the work is done or the process is asked to stop (Ctrl-C,
SIGTERM).

Two entries, :func:`spin_until_shutdown` (one node) and :func:`spin_nodes_until_shutdown`
(several nodes of one context on one thread, the component container of pdsr_bringup), over
one of three loops, chosen with ``PDSR_SPIN`` in the environment:

- ``waitset`` (default): :class:`pdsr_common.rclpy_compat.WaitSetLoop`, a loop over one rclpy
  wait set that is refilled from the nodes' entities on every wake (and re-created only when
  their number changes). Ready subscriptions of all nodes are drained (every queued message, in
  arrival order per topic) *before* ready timers run, so a realtime plant's tick sees a command
  that had already arrived. It calls the callbacks directly: no Task, coroutine,
  guard-condition round or timeout timer per callback, which is what made the rclpy executor
  cost about half of each node's CPU (docs/performance.md). Callback groups are irrelevant on
  one thread and ignored; coroutine callbacks are not supported (none exist here). It uses
  rclpy's private wait-set API, so it runs only where the version gate of rclpy_compat is open;
  elsewhere the executor runs (the gate said so at import).
- ``executor``: rclpy's ``SingleThreadedExecutor`` with ``spin_once`` (for comparison, or when
  a node has clients or guard conditions the wait-set loop does not serve).
- ``events``: ``rclpy.experimental.EventsExecutor``, for measurement (docs/performance.md). It
  takes every message itself and cannot call a callback that takes a message info (in the
  tested rclpy its C++ take raises ``SystemError``), so such callbacks get a stand-in info with
  the receive time only: no publisher GIDs (the driver's one-commander lock cannot tell
  commanders apart), and no ``serve_pending``.
"""

from __future__ import annotations

import inspect
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence

from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from pdsr_common.rclpy_compat import (
    GATE,
    CustomTakeExecutor,
    RCLError,
    WaitSetLoop,
    shutdown_executor,
)

SPIN_PERIOD_S = 0.1
"""Longest wait of one round: how soon a stop request or ``done()`` is seen [s]."""
SPIN_ENV = "PDSR_SPIN"
"""Environment variable choosing the loop: ``waitset`` (default), ``executor`` or ``events``."""
SPIN_LOOPS = ("waitset", "executor", "events")
DRAIN_FALLBACK_ROUNDS = 50
"""Rounds of :func:`drain_nodes` where the wait-set loop is off (the executor cannot tell
whether a round found anything)."""


def chosen_loop(environ: Mapping[str, str] = os.environ) -> str:
    """The loop ``PDSR_SPIN`` names (``waitset`` when unset, or with one line on stderr when it
    names none; ``executor`` where the version gate keeps the wait-set loop off)."""
    loop = environ.get(SPIN_ENV, "") or "waitset"
    if loop not in SPIN_LOOPS:
        print(f"[pdsr_common.spinning] {SPIN_ENV}={loop} is none of {', '.join(SPIN_LOOPS)}: "
              "using waitset", file=sys.stderr, flush=True)
        loop = "waitset"
    return "executor" if loop == "waitset" and not GATE.private_ok else loop


def spin_until_shutdown(node: Node, done: Callable[[], bool] = lambda: False,
                        min_round_period_s: float = 0.0) -> None:
    """Spin ``node`` until ``done()`` or the context shuts down (SIGINT/SIGTERM).

    ``min_round_period_s`` > 0 (wait-set loop only): at most one round per that much wall time;
    messages queue meanwhile and are taken together (fewer wakes, later takes).

    rclpy's signal handler shuts the context down on SIGINT/SIGTERM; a loop that is just
    building its wait set or taking a message then raises ``RCLError`` ("context is not
    valid"), ``InvalidHandle`` or a pybind ``RuntimeError`` instead of
    ``ExternalShutdownException``. All mean "stop" here, so none escapes as a traceback; the
    same errors while the context is still valid are real errors and are raised.
    """
    spin_nodes_until_shutdown([node], done, min_round_period_s)


def spin_nodes_until_shutdown(nodes: Sequence[Node], done: Callable[[], bool] = lambda: False,
                              min_round_period_s: float = 0.0,
                              background: Sequence[Node] = ()) -> None:
    """Spin every node of ``nodes`` (one context) on this thread until ``done()`` or shutdown.

    One wait set holds the entities of all nodes; per wake the ready subscriptions of all nodes
    are drained (in the order of ``nodes``) before any ready timer runs. The subscriptions of
    ``background`` nodes (of ``nodes``; e.g. a recorder) are served after the others took
    nothing more or had their sweep budget: they take in batches and do not stand between a
    state and its command. Otherwise as :func:`spin_until_shutdown`.
    """
    nodes = list(nodes)
    if not nodes:
        raise ValueError("no nodes to spin")
    context = nodes[0].context
    if any(node.context is not context for node in nodes):
        raise ValueError("the nodes spun together must share one context")
    loop = chosen_loop()
    if not context.ok():
        # Stopped before the spin began (a signal during start-up): rclpy could not create the
        # loop's SIGINT guard condition on a shut-down context, and the half-made object's
        # __del__ would print a traceback although the stop is clean.
        return
    try:
        if loop == "events":
            _spin_events(nodes, done)
        elif loop == "executor" or any(list(node.clients) or list(node.guards)
                                       for node in nodes):
            _spin_executor(nodes, done)
        else:
            WaitSetLoop(nodes, background).run(done, SPIN_PERIOD_S, min_round_period_s)
    except ExternalShutdownException:
        pass
    except (RCLError, InvalidHandle, RuntimeError):
        if context.ok():
            raise


def drain_nodes(nodes: Sequence[Node], max_rounds: int = 1000,
                timeout_s: float | None = None) -> int:
    """Handle what is already queued for ``nodes`` without waiting; returns the rounds taken.

    Rounds with a zero timeout until one finds no subscription ready (or ``max_rounds``, or
    ``timeout_s`` [s] of wall time, for publishers that keep sending): after the run-ending
    node stopped, the messages its last publications caused (the answer to the last state, the
    recorder's copies) are still taken and handled. Where the wait-set loop is off:
    ``DRAIN_FALLBACK_ROUNDS`` zero-timeout rounds of rclpy's executor.
    """
    if not GATE.private_ok:
        return _drain_executor(nodes)
    loop = WaitSetLoop(list(nodes))
    deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
    try:
        for rounds in range(1, max_rounds + 1):
            if not loop.round(0) or time.monotonic() >= deadline:
                return rounds
        return max_rounds
    except (ExternalShutdownException, RCLError, InvalidHandle, RuntimeError):
        if nodes and nodes[0].context.ok():
            raise
        return 0
    finally:
        loop.close()


def _new_executor(nodes: Sequence[Node]) -> SingleThreadedExecutor:
    """rclpy's executor for ``nodes``, with their custom takes where the gate allows them."""
    context = nodes[0].context
    if GATE.private_ok:
        return CustomTakeExecutor(nodes, context=context)
    return SingleThreadedExecutor(context=context)


def _spin_executor(nodes: Sequence[Node], done: Callable[[], bool]) -> None:
    context = nodes[0].context
    executor = _new_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        shutdown_executor(executor)


def _drain_executor(nodes: Sequence[Node]) -> int:
    executor = _new_executor(nodes)
    for node in nodes:
        executor.add_node(node)
    try:
        for _ in range(DRAIN_FALLBACK_ROUNDS):
            executor.spin_once(timeout_sec=0)
        return DRAIN_FALLBACK_ROUNDS
    finally:
        shutdown_executor(executor)


def _spin_events(nodes: Sequence[Node], done: Callable[[], bool]) -> None:
    """rclpy's EventsExecutor, with every callback that takes a message info given a stand-in
    (:func:`events_stand_in`) for the spin: its C++ take raises ``SystemError`` for such
    callbacks in the tested rclpy."""
    from rclpy.experimental import EventsExecutor

    context = nodes[0].context
    originals = {sub: sub.callback for node in nodes for sub in node.subscriptions
                 if _takes_info(sub.callback)}
    for sub, callback in originals.items():
        sub.callback = events_stand_in(callback)
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    counts = [_entity_count(node) for node in nodes]
    check_due = time.monotonic() + SPIN_PERIOD_S
    try:
        while context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
            if time.monotonic() < check_due:
                continue
            check_due = time.monotonic() + SPIN_PERIOD_S
            for index, node in enumerate(nodes):
                # Entities made after add_node (the recorder's discovery) are not served by
                # the EventsExecutor of the tested rclpy: add the node again.
                count = _entity_count(node)
                if count != counts[index]:
                    counts[index] = count
                    for sub in node.subscriptions:
                        if sub not in originals and _takes_info(sub.callback):
                            originals[sub] = sub.callback
                            sub.callback = events_stand_in(sub.callback)
                    executor.remove_node(node)
                    executor.add_node(node)
    finally:
        executor.shutdown(timeout_sec=0)
        for sub, callback in originals.items():
            sub.callback = callback


def _entity_count(node: Node) -> int:
    return sum(len(list(entities)) for entities in (node.subscriptions, node.timers,
                                                     node.services, node.waitables))


def _takes_info(callback: Callable) -> bool:
    """Whether ``callback`` takes ``(message, info)`` (rclpy's own test of the signature)."""
    try:
        inspect.signature(callback).bind(object())
    except TypeError:
        return True
    return False


def events_stand_in(callback: Callable[[object, dict], None]) -> Callable[[object], None]:
    """A one-argument callback that calls ``callback(message, info)`` with an info holding
    only ``received_timestamp``: the system clock at the call [ns] (no publisher GID)."""
    def stand_in(message: object) -> None:
        callback(message, {"received_timestamp": time.time_ns()})

    return stand_in
