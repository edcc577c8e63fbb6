"""Spin a node (or several) until the work is done or the process is asked to stop (Ctrl-C,
SIGTERM).

Two loops behind two entries, :func:`spin_until_shutdown` (one node) and
:func:`spin_nodes_until_shutdown` (several nodes of one context on one thread, the component
container of pdsr_bringup):

- ``waitset`` (default): a loop over one ``rclpy`` wait set that is refilled from the nodes'
  entities on every wake (and re-created only when their number changes). Ready subscriptions
  of all nodes are drained (every queued message, in arrival order per topic) *before* ready
  timers run, so a realtime plant's tick sees a command that had already arrived. It calls the
  callbacks directly: no Task, coroutine, guard-condition round or timeout timer per callback,
  which is what made the rclpy executor cost about half of each node's CPU
  (docs/performance.md). Callback groups are irrelevant on one thread and ignored; coroutine
  callbacks are not supported (none exist here).
- ``executor``: rclpy's ``SingleThreadedExecutor`` with ``spin_once`` (the former loop; for
  comparison, or when a node has clients or guard conditions the wait-set loop does not serve).
  Choose it with ``PDSR_SPIN=executor`` in the environment.

The SIGINT guard condition that wakes a loop on Ctrl-C is triggered by rclpy's signal thread,
which walks the registered guard conditions with no lock against their destruction: destroying
one while a signal is being handled is a use-after-free (the recorder's segfault at stop,
docs/reliability.md, "Stopping a node"). So every loop of a context shares one guard
condition, and it and rclpy executors' own are destroyed only by
:func:`release_sigint_guards`, after ``uninstall_signal_handlers`` has joined that thread.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence

from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerGuardCondition
from rclpy.subscription import Subscription

from pdsr_common.rclpy_compat import CustomTakes, RCLError, ServesPending, Take

SPIN_PERIOD_S = 0.1
"""Longest wait of one round: how soon a stop request or ``done()`` is seen [s]."""
DRAIN_LIMIT = 1000
"""Most messages taken from one subscription per wake (the others and the timers get a turn)."""
ENTITY_REFRESH_PERIOD_S = 0.1
"""Longest time before entities created outside a timer or service callback are waited on [s]."""
ENTITY_REFRESH_AFTER_CALLBACK_S = 0.01
"""Longest time before entities created in a timer or service callback are waited on [s] (a
realtime plant's timer runs every period: collecting the entities after each would cost more
than the period's other work)."""
SWEEP_BUDGET_S = 0.005
"""Longest time one round keeps sweeping the subscriptions before the timers get a turn [s]."""
EVENT_PERIOD_S = 0.05
"""Shortest time between two rounds that wait on the QoS event handlers [s]."""
SPIN_ENV = "PDSR_SPIN"
"""Environment variable choosing the loop: ``waitset`` (default) or ``executor``."""
SERVE_MAX_PASSES = 8
"""Most passes over the subscriptions of one ``serve_pending`` call (a state, its command, and
what they cause in turn)."""
SIGINT_GUARDS_ATTRIBUTE = "_pdsr_sigint_guards"
"""Attribute of an rclpy ``Context``: the SIGINT guard conditions of its loops and executors,
kept for :func:`release_sigint_guards`."""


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
    use_executor = os.environ.get(SPIN_ENV, "waitset") == "executor"
    if not context.ok():
        # Stopped before the spin began (a signal during start-up): rclpy could not create the
        # loop's SIGINT guard condition on a shut-down context, and the half-made object's
        # __del__ would print a traceback although the stop is clean.
        return
    try:
        if use_executor or any(list(node.clients) or list(node.guards) for node in nodes):
            _spin_executor(nodes, done)
        else:
            _WaitSetLoop(nodes, background).run(done, min_round_period_s)
    except ExternalShutdownException:
        pass
    except (RCLError, InvalidHandle, RuntimeError):
        if context.ok():
            raise


def release_sigint_guards(context: Context) -> None:
    """Uninstall rclpy's signal handlers (which joins the thread that triggers the SIGINT
    guard conditions), then destroy the guard conditions the loops and executors of
    ``context`` kept; a later loop of the context makes a new one.

    Call once the process is done with signals from rclpy: after the spin (``run_node``), or
    after ``rclpy.try_shutdown`` (which leaves the handlers installed)."""
    from rclpy.signals import uninstall_signal_handlers

    uninstall_signal_handlers()
    for guard in context.__dict__.pop(SIGINT_GUARDS_ATTRIBUTE, ()):
        try:
            guard.destroy()
        except (InvalidHandle, ValueError):  # already destroyed, or never registered
            pass


def shutdown_executor(executor: Executor) -> None:
    """``executor.shutdown``, except that its SIGINT guard condition is kept for
    :func:`release_sigint_guards` (see the module docstring)."""
    guard, executor._sigint_gc = executor._sigint_gc, None
    if guard is not None:
        executor.context.__dict__.setdefault(SIGINT_GUARDS_ATTRIBUTE, []).append(guard)
    executor.shutdown(timeout_sec=0)


def _shared_sigint_guard(context: Context) -> SignalHandlerGuardCondition:
    """A SIGINT guard condition of ``context`` for the wait-set loops (made once; any of the
    kept ones does, they are all triggered together)."""
    guards = context.__dict__.setdefault(SIGINT_GUARDS_ATTRIBUTE, [])
    if not guards:
        guards.append(SignalHandlerGuardCondition(context))
    return guards[0]


def drain_nodes(nodes: Sequence[Node], max_rounds: int = 1000) -> int:
    """Handle what is already queued for ``nodes`` without waiting; returns the rounds taken.

    Rounds with a zero timeout until one finds no subscription ready (or ``max_rounds``): after
    the run-ending node stopped, the messages its last publications caused (the answer to the
    last state, the recorder's copies) are still taken and handled. Wait-set loop only.
    """
    loop = _WaitSetLoop(list(nodes))
    try:
        for rounds in range(1, max_rounds + 1):
            if not loop.round(0):
                return rounds
        return max_rounds
    except (ExternalShutdownException, RCLError, InvalidHandle, RuntimeError):
        if nodes and nodes[0].context.ok():
            raise
        return 0
    finally:
        loop.close()


class _Executor(SingleThreadedExecutor):
    """rclpy's executor, taking a subscription through its node's ``custom_take`` (a
    :class:`~pdsr_common.rclpy_compat.CustomTakes` node) where that gives one."""

    def __init__(self, nodes: Sequence[Node], **kwargs) -> None:
        super().__init__(**kwargs)
        self._custom = [node for node in nodes if isinstance(node, CustomTakes)]
        self._takes: dict[Subscription, Take | None] = {}

    def _take_subscription(self, sub):
        take = self._takes.get(sub, self)
        if take is self:
            take = self._takes[sub] = custom_take_of(self._custom, sub)
        if take is None:
            return super()._take_subscription(sub)
        try:
            taken = take(sub.msg_type, sub.raw)
        except InvalidHandle:
            return None
        if taken is None:
            return None

        async def _execute():
            sub.callback(*taken)

        return _execute


def custom_take_of(nodes: Sequence[CustomTakes], subscription: Subscription) -> Take | None:
    """The take the first of ``nodes`` gives for ``subscription`` (None: rclpy's own)."""
    for node in nodes:
        take = node.custom_take(subscription)
        if take is not None:
            return take
    return None


def _spin_executor(nodes: Sequence[Node], done: Callable[[], bool]) -> None:
    context = nodes[0].context
    executor = _Executor(nodes, context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok() and not done():
            executor.spin_once(timeout_sec=SPIN_PERIOD_S)
    finally:
        shutdown_executor(executor)


class _WaitSetLoop:
    """One thread, one wait set over the entities of all nodes, direct callback calls (see the
    module docstring).

    Per round the loop only refills the wait set from cached entity lists; the lists are
    collected again within ``ENTITY_REFRESH_AFTER_CALLBACK_S`` after a round that ran a timer,
    service or waitable (where nodes create entities, e.g. the recorder's discovery), at least
    every ``ENTITY_REFRESH_PERIOD_S`` and after an entity was destroyed. The QoS event handlers
    (waitables: message-lost and incompatible-QoS events, two or three per publisher and
    subscription) are waited on at most every ``EVENT_PERIOD_S``; their counts accumulate
    meanwhile, so nothing is lost.
    """

    def __init__(self, nodes: Sequence[Node], background: Sequence[Node] = ()) -> None:
        self._nodes = list(nodes)
        self._background = [node for node in self._nodes if node in background]
        self._foreground_subs: list[tuple] = []
        self._background_subs: list[tuple] = []
        self._context = self._nodes[0].context
        self._sigint = _shared_sigint_guard(self._context)
        self._wait_set = None
        self._counts: tuple[int, ...] | None = None
        self._refresh_due = -math.inf
        self._refreshed_at = -math.inf
        self._events_due = -math.inf
        self._subscriptions: list[tuple] = []
        self._timers: list = []
        self._services: list = []
        self._waitables: list = []
        self._custom = [node for node in self._nodes if isinstance(node, CustomTakes)]
        # Alone in its process, a node has nobody to wait for.
        self._served = ([node for node in self._nodes if isinstance(node, ServesPending)]
                        if len(self._nodes) > 1 else [])
        for node in self._served:
            node.attach_serve_pending(self.serve_pending)

    def serve_pending(self) -> None:
        """Take and handle what is queued for the foreground subscriptions, without waiting,
        until a pass takes nothing (at most ``SERVE_MAX_PASSES``)."""
        if not self._foreground_subs and not self._background_subs:
            self._refresh(time.monotonic())
        for _ in range(SERVE_MAX_PASSES):
            taken = 0
            for _handle, _pointer, take, msg_type, raw, callback, with_info in \
                    self._foreground_subs:
                taken += _drain_take(take, msg_type, raw, callback, with_info)
            if not taken:
                return

    def run(self, done: Callable[[], bool], min_round_period_s: float = 0.0) -> None:
        context = self._context
        timeout_ns = int(SPIN_PERIOD_S * 1e9)
        try:
            while context.ok() and not done():
                started = time.monotonic()
                self.round(timeout_ns, done)
                if min_round_period_s > 0.0:
                    rest = started + min_round_period_s - time.monotonic()
                    if rest > 0.0:
                        time.sleep(rest)
        finally:
            self.close()

    def close(self) -> None:
        for node in self._served:
            node.attach_serve_pending(None)
        self._served = []
        self._wait_set = None  # the SIGINT guard stays: release_sigint_guards destroys it

    def _refresh(self, now: float) -> None:
        """Collect the nodes' entities; a new wait set when their numbers changed."""
        subscriptions: list[Subscription] = []
        timers = []
        services = []
        waitables = []
        for node in self._nodes:
            subscriptions.extend(node.subscriptions)
            timers.extend(node.timers)
            services.extend(node.services)
            waitables.extend(node.waitables)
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
        self._subscriptions = [
            (sub.handle, sub.handle.pointer,
             custom_take_of(self._custom, sub) or sub.handle.take_message, sub.msg_type, sub.raw,
             sub.callback, sub._callback_type is not Subscription.CallbackType.MessageOnly)
            for sub in subscriptions]
        background = {id(sub) for node in self._background for sub in node.subscriptions}
        self._foreground_subs = [entry for entry, sub in zip(self._subscriptions, subscriptions,
                                                               strict=True)
                                 if id(sub) not in background]
        self._background_subs = [entry for entry, sub in zip(self._subscriptions, subscriptions,
                                                               strict=True)
                                 if id(sub) in background]
        self._timers = [(timer.handle, timer.handle.pointer, timer) for timer in timers]
        self._services = [(service.handle, service.handle.pointer, service)
                          for service in services]
        self._waitables = waitables
        self._refreshed_at = now
        self._refresh_due = now + ENTITY_REFRESH_PERIOD_S

    def _sweep(self, deadline: float, done: Callable[[], bool]) -> None:
        """Take what callbacks sent to subscriptions of this process (other nodes of a
        container: queued already at the publish) without another wait, which costs ~0.1 ms
        here even when something is ready: sweep every subscription until one sweep takes
        nothing, or until ``deadline`` (monotonic [s]) so that timers still run, or until
        ``done()``: checked after every subscription that took something, so that a node that
        ended the run (a plant at its horizon) gets no further message."""
        foreground, background = self._foreground_subs, self._background_subs
        monotonic = time.monotonic
        while True:
            taken = 0
            for _handle, _pointer, take, msg_type, raw, callback, with_info in foreground:
                if _drain_take(take, msg_type, raw, callback, with_info):
                    if done():
                        return
                    taken += 1
            if taken and monotonic() < deadline:
                continue
            # The others are quiet (or out of budget): the background nodes catch up.
            for _handle, _pointer, take, msg_type, raw, callback, with_info in background:
                taken += _drain_take(take, msg_type, raw, callback, with_info)
            if not taken or monotonic() >= deadline:
                return

    def round(self, timeout_ns: int, done: Callable[[], bool] = lambda: False) -> bool:
        """Wait up to ``timeout_ns`` and handle what is ready; True if a subscription was.

        Stops handling subscriptions as soon as ``done()`` (see :meth:`_sweep`)."""
        now = time.monotonic()
        if now >= self._refresh_due:
            self._refresh(now)
        with_events = now >= self._events_due
        if not with_events:
            timeout_ns = min(timeout_ns, max(0, int((self._events_due - now) * 1e9)))
        wait_set = self._wait_set
        wait_set.clear_entities()
        try:
            for handle, *_rest in self._subscriptions:
                wait_set.add_subscription(handle)
            for handle, _pointer, _timer in self._timers:
                wait_set.add_timer(handle)
            for handle, _pointer, _service in self._services:
                wait_set.add_service(handle)
            wait_set.add_guard_condition(self._sigint.handle)
            waitables = self._waitables if with_events else ()
            for waitable in waitables:
                waitable.add_to_wait_set(wait_set)
        except InvalidHandle:  # an entity was destroyed: collect them again next round
            if not self._context.ok():
                raise ExternalShutdownException() from None
            self._refresh_due = -math.inf
            return False
        wait_set.wait(timeout_ns)
        if not self._context.ok():
            raise ExternalShutdownException()

        ready_subs = wait_set.get_ready_entities("subscription")
        if ready_subs:
            foreground = self._foreground_subs
            for _handle, pointer, take, msg_type, raw, callback, with_info in foreground:
                if pointer in ready_subs and _drain_take(take, msg_type, raw, callback,
                                                         with_info) and done():
                    return True
            self._sweep(now + SWEEP_BUDGET_S, done)  # then the background subscriptions
        ran_other = False
        if with_events:
            self._events_due = time.monotonic() + EVENT_PERIOD_S
            for waitable in [w for w in waitables if w.is_ready(wait_set)]:
                _run_coroutine(waitable.execute(waitable.take_data()))
                ran_other = True
        if self._timers:
            ready_timers = wait_set.get_ready_entities("timer")
            if ready_timers:
                for handle, pointer, timer in self._timers:
                    if pointer in ready_timers and handle.is_timer_ready():
                        handle.call_timer()
                        timer.callback()
                        ran_other = True
                if ran_other:  # what a timer published in this process (a realtime state)
                    self._sweep(time.monotonic() + SWEEP_BUDGET_S, done)
        if self._services:
            ready_services = wait_set.get_ready_entities("service")
            if ready_services:
                for handle, pointer, service in self._services:
                    if pointer in ready_services:
                        request, header = handle.service_take_request(service.srv_type.Request)
                        if header is not None:
                            service.send_response(
                                service.callback(request, service.srv_type.Response()), header)
                        ran_other = True
        if ran_other:  # timers and services are where nodes create entities
            self._refresh_due = min(self._refresh_due,
                                    self._refreshed_at + ENTITY_REFRESH_AFTER_CALLBACK_S)
        return bool(ready_subs)


def _drain_take(take, msg_type, raw: bool, callback, with_info: bool) -> int:
    """Take and handle every queued message of one subscription (at most ``DRAIN_LIMIT``);
    returns how many."""
    for count in range(DRAIN_LIMIT):
        taken = take(msg_type, raw)
        if taken is None:
            return count
        if with_info:
            callback(*taken)
        else:
            callback(taken[0])
    return DRAIN_LIMIT


def _run_coroutine(coroutine) -> None:
    """Run a waitable's ``execute`` coroutine (QoS event handlers: they await nothing)."""
    try:
        coroutine.send(None)
    except StopIteration:
        return
    coroutine.close()  # it awaited something: not supported on this loop, drop it
