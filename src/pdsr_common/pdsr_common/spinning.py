"""Spin a node until its work is done or the process is asked to stop (Ctrl-C, SIGTERM).

Two loops behind one entry, :func:`spin_until_shutdown`:

- ``waitset`` (default): a loop over one ``rclpy`` wait set that is refilled from the node's
  entities on every wake (and re-created only when their number changes). Ready subscriptions
  are drained (every queued message, in arrival order per topic) *before* ready timers run, so a
  realtime plant's tick sees a command that had already arrived. It calls the callbacks directly:
  no Task, coroutine, guard-condition round or timeout timer per callback, which is what made the
  rclpy executor cost about half of each node's CPU (docs/performance.md). Callback groups are
  irrelevant on one thread and ignored; coroutine callbacks are not supported (none exist here).
- ``executor``: rclpy's ``SingleThreadedExecutor`` with ``spin_once`` (the former loop; for
  comparison, or when a node has clients or guard conditions the wait-set loop does not serve).
  Choose it with ``PDSR_SPIN=executor`` in the environment.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition
from rclpy.subscription import Subscription

SPIN_PERIOD_S = 0.1
"""Longest wait of one round: how soon a stop request or ``done()`` is seen [s]."""
DRAIN_LIMIT = 1000
"""Most messages taken from one subscription per wake (the others and the timers get a turn)."""
SPIN_ENV = "PDSR_SPIN"
"""Environment variable choosing the loop: ``waitset`` (default) or ``executor``."""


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
    use_executor = os.environ.get(SPIN_ENV, "waitset") == "executor"
    try:
        if use_executor or list(node.clients) or list(node.guards):
            _spin_executor(node, done)
        else:
            _WaitSetLoop(node).run(done, min_round_period_s)
    except ExternalShutdownException:
        pass
    except (RCLError, InvalidHandle, RuntimeError):
        if node.context.ok():
            raise


def _spin_executor(node: Node, done: Callable[[], bool]) -> None:
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        executor.shutdown(timeout_sec=0)


class _WaitSetLoop:
    """One thread, one wait set, direct callback calls (see the module docstring)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._context = node.context
        self._sigint = SignalHandlerGuardCondition(self._context)
        self._wait_set = None
        self._counts: tuple[int, ...] | None = None

    def run(self, done: Callable[[], bool], min_round_period_s: float = 0.0) -> None:
        context = self._context
        timeout_ns = int(SPIN_PERIOD_S * 1e9)
        try:
            while context.ok() and not done():
                started = time.monotonic()
                self._round(timeout_ns)
                if min_round_period_s > 0.0:
                    rest = started + min_round_period_s - time.monotonic()
                    if rest > 0.0:
                        time.sleep(rest)
        finally:
            self._wait_set = None
            try:
                self._sigint.destroy()
            except Exception:  # already gone at shutdown
                pass

    def _round(self, timeout_ns: int) -> None:
        node = self._node
        subscriptions = list(node.subscriptions)
        timers = list(node.timers)
        services = list(node.services)
        waitables = list(node.waitables)
        counts = (len(subscriptions), len(timers), len(services), len(waitables))
        if counts != self._counts:
            events = sum(w.get_num_entities().num_events for w in waitables)
            extra_subs = sum(w.get_num_entities().num_subscriptions for w in waitables)
            extra_timers = sum(w.get_num_entities().num_timers for w in waitables)
            extra_gcs = sum(w.get_num_entities().num_guard_conditions for w in waitables)
            self._wait_set = _rclpy.WaitSet(counts[0] + extra_subs, 1 + extra_gcs,
                                            counts[1] + extra_timers, 0, counts[2], events,
                                            self._context.handle)
            self._counts = counts
        wait_set = self._wait_set
        wait_set.clear_entities()
        for sub in subscriptions:
            wait_set.add_subscription(sub.handle)
        for timer in timers:
            wait_set.add_timer(timer.handle)
        for service in services:
            wait_set.add_service(service.handle)
        wait_set.add_guard_condition(self._sigint.handle)
        for waitable in waitables:
            waitable.add_to_wait_set(wait_set)
        wait_set.wait(timeout_ns)
        if not self._context.ok():
            raise ExternalShutdownException()

        ready_subs = wait_set.get_ready_entities("subscription")
        ready_timers = wait_set.get_ready_entities("timer")
        ready_services = wait_set.get_ready_entities("service")
        ready_waitables = [w for w in waitables if w.is_ready(wait_set)]
        if ready_subs:
            for sub in subscriptions:
                if sub.handle.pointer in ready_subs:
                    _drain(sub)
        for waitable in ready_waitables:
            _run_coroutine(waitable.execute(waitable.take_data()))
        if ready_timers:
            for timer in timers:
                handle = timer.handle
                if handle.pointer in ready_timers and handle.is_timer_ready():
                    handle.call_timer()
                    timer.callback()
        if ready_services:
            for service in services:
                if service.handle.pointer in ready_services:
                    request, header = service.handle.service_take_request(
                        service.srv_type.Request)
                    if header is not None:
                        service.send_response(
                            service.callback(request, service.srv_type.Response()), header)


def _drain(sub: Subscription) -> None:
    """Take and handle every queued message of ``sub`` (at most ``DRAIN_LIMIT``)."""
    take = sub.handle.take_message
    msg_type, raw, callback = sub.msg_type, sub.raw, sub.callback
    with_info = sub._callback_type is not Subscription.CallbackType.MessageOnly
    for _ in range(DRAIN_LIMIT):
        taken = take(msg_type, raw)
        if taken is None:
            return
        if with_info:
            callback(*taken)
        else:
            callback(taken[0])


def _run_coroutine(coroutine) -> None:
    """Run a waitable's ``execute`` coroutine (QoS event handlers: they await nothing)."""
    try:
        coroutine.send(None)
    except StopIteration:
        return
    coroutine.close()  # it awaited something: not supported on this loop, drop it
