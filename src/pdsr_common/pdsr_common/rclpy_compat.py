"""The one boundary to rclpy's, rcl's and rmw's private names (docs/architecture.md).

No other module under src/ imports a private rclpy module or reads a private rclpy attribute
(test/test_rclpy_boundary.py scans for them). What is here:

- a version gate, evaluated once at import (:data:`GATE`): the private paths are used only with
  the tested rclpy wheel, RMW implementation and Fast DDS release; any other combination (or
  ``PDSR_RCLPY_PUBLIC=1``) uses the public-API paths, saying so in one line on stderr (where
  none exists the caller refuses with one line: a driver with ``plant.commander`` set and no
  publisher GIDs);
- the typed Protocols through which nodes and the spin loops talk (:class:`EndsRun`,
  :class:`ServesPending`, :class:`CustomTakes`, :class:`Take`);
- the exception classes rclpy raises from its C layer (:data:`RCLError`,
  :data:`RCLInvalidROSArgsError`);
- the parameter overrides a node was given at start (:func:`parameter_overrides`);
- the publisher-GID take (:func:`gid_taker`): ``rcl_take_serialized_message`` through ctypes,
  because rclpy's take drops the publisher GID; self-checked once per node against the graph's
  endpoint GID before it is used (:func:`check_gid_taker`);
- the wait-set loop (:class:`WaitSetLoop`), the executor with custom takes
  (:class:`CustomTakeExecutor`) and the SIGINT guard conditions they share
  (:func:`release_sigint_guards`, :func:`shutdown_executor`), the private side of
  :mod:`pdsr_common.spinning`;
- a subscription's own take and a clock read without rclpy objects (:func:`message_take`,
  :func:`clock_reader`, for the recorder).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.metadata
import math
import os
import sys
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import (
    SignalHandlerGuardCondition,
    SignalHandlerOptions,
    get_current_signal_handlers_options,
    uninstall_signal_handlers,
)
from rclpy.subscription import Subscription
from rclpy.utilities import get_rmw_implementation_identifier

try:
    from rclpy._rclpy_pybind11 import RCLError, RCLInvalidROSArgsError
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
except ImportError:  # another rclpy: both derive from RuntimeError in the tested one
    RCLError = RuntimeError
    RCLInvalidROSArgsError = RuntimeError
    _rclpy = None

TESTED_RCLPY = ("ros-rclpy", "7.1.6")
"""The rclpy wheel (distribution, version) the private paths were written for and tested with."""
TESTED_RMW = "rmw_fastrtps_cpp"
"""The RMW implementation the private paths were tested with."""
TESTED_FASTDDS = ("ros-fastrtps", "2.14")
"""The Fast DDS wheel (distribution, version prefix: major.minor) tested."""
PUBLIC_ENV = "PDSR_RCLPY_PUBLIC"
"""Environment variable: ``1`` uses the public-API paths even on the tested versions."""


# -- the version gate -----------------------------------------------------------------------

@dataclass(frozen=True)
class VersionGate:
    """What the process runs on, and whether the private paths may be used."""

    rclpy: str | None
    rmw: str
    fastdds: str | None
    forced_public: bool = False

    @property
    def problem(self) -> str | None:
        """Why the private paths are off, in words (None: they are on)."""
        return gate_problem(self.rclpy, self.rmw, self.fastdds, self.forced_public)

    @property
    def private_ok(self) -> bool:
        return self.problem is None


def gate_problem(rclpy_version: str | None, rmw: str, fastdds_version: str | None,
                 forced_public: bool = False) -> str | None:
    """Why the private paths must not be used with these versions (None: tested)."""
    if forced_public:
        return f"{PUBLIC_ENV}=1"
    found = []
    if rclpy_version != TESTED_RCLPY[1]:
        found.append(f"{TESTED_RCLPY[0]} {rclpy_version or 'not installed'} "
                     f"(tested: {TESTED_RCLPY[1]})")
    if rmw != TESTED_RMW:
        found.append(f"RMW {rmw} (tested: {TESTED_RMW})")
    elif not _same_release(fastdds_version, TESTED_FASTDDS[1]):
        found.append(f"{TESTED_FASTDDS[0]} {fastdds_version or 'not installed'} "
                     f"(tested: {TESTED_FASTDDS[1]}.x)")
    return "; ".join(found) or None


def _same_release(version: str | None, prefix: str) -> bool:
    """Whether ``version`` is ``prefix`` or ``prefix.<anything>`` (e.g. 2.14.5 of 2.14)."""
    return version is not None and (version == prefix or version.startswith(prefix + "."))


def _distribution_version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def read_gate(environ: Mapping[str, str] = os.environ) -> VersionGate:
    """The versions of this process (installed distributions, the RMW in use)."""
    return VersionGate(_distribution_version(TESTED_RCLPY[0]),
                       get_rmw_implementation_identifier(),
                       _distribution_version(TESTED_FASTDDS[0]),
                       environ.get(PUBLIC_ENV, "") == "1")


GATE = read_gate()
"""The gate of this process, read once at import."""
if not GATE.private_ok:
    print(f"[pdsr_common.rclpy_compat] untested rclpy/RMW: {GATE.problem}; using the public-API "
          "paths: rclpy's executor, no publisher GIDs (one-commander lock off), no check of "
          "unknown parameter keys", file=sys.stderr, flush=True)


# -- Protocols between nodes and spin loops --------------------------------------------------

class Take(Protocol):
    """Takes one queued message of a subscription: ``(message or serialized bytes, info)``,
    or None when nothing is queued (rclpy's ``take_message(msg_type, raw)`` shape)."""

    def __call__(self, msg_type: Any, raw: bool) -> tuple[Any, dict] | None: ...


@runtime_checkable
class EndsRun(Protocol):
    """A node whose ``exit_code`` (None while it runs) ends the spin of its process."""

    exit_code: int | None


@runtime_checkable
class ServesPending(Protocol):
    """A node that wants, from the loop of several nodes of one process, a callable that
    handles at once what is queued for the other nodes (None: no such loop)."""

    def attach_serve_pending(self, serve: Callable[[], None] | None) -> None: ...


@runtime_checkable
class CustomTakes(Protocol):
    """A node that takes some of its subscriptions itself (the driver's GID take)."""

    def custom_take(self, subscription: Any) -> Take | None:
        """The take for ``subscription`` (None: rclpy's own)."""
        ...


# -- parameters -----------------------------------------------------------------------------

def parameter_overrides(node: Any) -> Mapping[str, Any] | None:
    """The ``--params-file``/``-p`` values rclpy gave ``node`` at start ({name: Parameter});
    None where they cannot be read (no public accessor in Jazzy: rclpy keeps them in
    ``Node._parameter_overrides``)."""
    if not GATE.private_ok:
        return None
    overrides = getattr(node, "_parameter_overrides", None)
    return overrides if isinstance(overrides, Mapping) else None


# -- takes and clocks without rclpy's per-message objects ----------------------------------

def message_take(subscription: Any) -> Take | None:
    """rclpy's own take of ``subscription`` (its C handle's ``take_message``), for draining
    a subscription inside its callback; None where the gate is off (no public take)."""
    return subscription.handle.take_message if GATE.private_ok else None


def clock_reader(clock: Any) -> Callable[[], int]:
    """A function returning ``clock``'s time [ns]: through its C handle, no rclpy ``Time``
    object per call (public ``clock.now()`` where the gate is off)."""
    if not GATE.private_ok:
        return lambda: clock.now().nanoseconds
    get_now = clock.handle.get_now
    return lambda: get_now().nanoseconds


# -- the publisher-GID take (ctypes on rcl, rcutils and rmw structs) ------------------------

RMW_GID_STORAGE_SIZE = 16
"""Bytes of an rmw_gid_t in Jazzy (rmw/types.h)."""
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
SERIALIZED_CAPACITY = 256
"""Initial capacity of the serialized-message buffer of a raw take [bytes] (rmw grows it)."""
CANARY_BYTES = 64
"""Bytes after the message-info struct that rmw must leave untouched: a larger struct in
another rmw writes there (checked by :func:`check_gid_taker`), not into other memory."""
CANARY_VALUE = 0xA5
GID_CHECK_TOPIC = "~/_pdsr_gid_check"
"""Hidden topic of the self-check (one message from the node to itself)."""
GID_CHECK_TIMEOUT_S = 5.0
"""Longest wait for the self-check's message [s]."""
GID_CHECK_POLL_S = 0.002
"""Poll period of that wait [s]."""


class _Gid(ctypes.Structure):
    _fields_ = [("implementation_identifier", ctypes.c_char_p),
                ("data", ctypes.c_uint8 * RMW_GID_STORAGE_SIZE)]


class _Allocator(ctypes.Structure):
    """rcutils_allocator_t (rcutils/allocator.h)."""

    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):
    """rcutils_uint8_array_t = rcl_serialized_message_t (rcutils/types/uint8_array.h)."""

    _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _MessageInfo(ctypes.Structure):
    """rmw_message_info_t (rmw/types.h, Jazzy)."""

    _fields_ = [("source_timestamp", ctypes.c_int64),
                ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid),
                ("from_intra_process", ctypes.c_bool)]


class _GuardedMessageInfo(ctypes.Structure):
    """The message info followed by canary bytes (see :data:`CANARY_BYTES`)."""

    _fields_ = [("info", _MessageInfo), ("canary", ctypes.c_uint8 * CANARY_BYTES)]


def _loaded_library(name: str) -> str | None:
    """Path of the shared library ``name`` (e.g. 'librcl.so') already mapped by this process."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return None
    for line in maps.splitlines():
        path = line.rsplit(" ", 1)[-1]
        if Path(path).name == name:
            return path
    return None


def _library(name: str, short: str) -> ctypes.CDLL | None:
    """The shared library ``name`` this process has mapped (else found by ``short``)."""
    path = _loaded_library(name) or ctypes.util.find_library(short)
    if path is None:
        return None
    try:
        return ctypes.CDLL(path)
    except OSError:
        return None


@dataclass(frozen=True)
class _RclFunctions:
    default_allocator: Any
    array_init: Any
    array_fini: Any
    take: Any


def _rcl_functions() -> _RclFunctions | None:
    """The rcl/rcutils functions of the GID take with their C signatures (None: not found)."""
    import rclpy._rclpy_pybind11  # noqa: F401  (maps librcl.so and librcutils.so)

    rcl = _library("librcl.so", "rcl")
    rcutils = _library("librcutils.so", "rcutils")
    if rcl is None or rcutils is None:
        return None
    try:
        functions = _RclFunctions(rcutils.rcutils_get_default_allocator,
                                  rcutils.rcutils_uint8_array_init,
                                  rcutils.rcutils_uint8_array_fini,
                                  rcl.rcl_take_serialized_message)
    except AttributeError:
        return None
    functions.default_allocator.restype = _Allocator
    functions.default_allocator.argtypes = []
    functions.array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                                     ctypes.POINTER(_Allocator)]
    functions.array_init.restype = ctypes.c_int
    functions.array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
    functions.array_fini.restype = ctypes.c_int
    functions.take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                               ctypes.c_void_p, ctypes.c_void_p]
    functions.take.restype = ctypes.c_int
    return functions


class GidTake(Protocol):
    """A :class:`Take` for a raw subscription returning ``(serialized bytes, info)`` with
    ``publisher_gid`` (bytes, as ``TopicEndpointInfo.endpoint_gid``) in the info, and telling
    whether rmw left the bytes after the message info untouched (``canary_intact()``)."""

    canary_intact: Callable[[], bool]

    def __call__(self, msg_type: Any = None, raw: bool = True) -> tuple[bytes, dict] | None: ...


def _make_gid_take(subscription: Any, functions: _RclFunctions) -> GidTake:
    # One buffer and one info struct for every take of this subscription (rcl fills them in
    # place): no allocation per take; the spin loop's sweep takes once more on every pass,
    # mostly finding nothing (hence a closure over locals, no attribute look-ups).
    allocator = functions.default_allocator()
    serialized = _Uint8Array()
    if functions.array_init(ctypes.byref(serialized), SERIALIZED_CAPACITY,
                            ctypes.byref(allocator)) != 0:
        raise MemoryError("could not allocate a serialized-message buffer")
    weakref.finalize(subscription, functions.array_fini, ctypes.byref(serialized))
    guarded = _GuardedMessageInfo()
    ctypes.memset(guarded.canary, CANARY_VALUE, CANARY_BYTES)
    serialized_ref = ctypes.byref(serialized)
    info_ref = ctypes.byref(guarded)
    info = guarded.info
    gid = info.publisher_gid.data
    rcl_take = functions.take
    handle = subscription.handle
    string_at = ctypes.string_at

    def take(_msg_type: Any = None, _raw: bool = True) -> tuple[bytes, dict] | None:
        with handle:
            ret = rcl_take(handle.pointer, serialized_ref, info_ref, None)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            raise RuntimeError(f"rcl_take_serialized_message failed with code {ret}")
        return string_at(serialized.buffer, serialized.buffer_length), {
            "source_timestamp": info.source_timestamp,
            "received_timestamp": info.received_timestamp,
            "publication_sequence_number": info.publication_sequence_number,
            "publisher_gid": bytes(gid),
        }

    def canary_intact() -> bool:
        return all(byte == CANARY_VALUE for byte in guarded.canary)

    take.canary_intact = canary_intact  # type: ignore[attr-defined]
    return take  # type: ignore[return-value]


def gid_taker(subscription: Any) -> GidTake | None:
    """The GID take for the raw ``subscription`` (unchecked: see :func:`checked_gid_taker`);
    None where the gate is off or rcl cannot be reached through ctypes. ValueError for a
    subscription that is not raw."""
    if not getattr(subscription, "raw", False):
        raise ValueError("gid_taker takes serialized messages: create the subscription with "
                         "raw=True")
    if not GATE.private_ok:
        return None
    functions = _rcl_functions()
    return None if functions is None else _make_gid_take(subscription, functions)


def check_gid_taker(node: Any, msg_type: Any) -> str | None:
    """Self-check of the GID take on ``node``: one message of ``msg_type`` from a publisher of
    the node to a raw subscription of it, on :data:`GID_CHECK_TOPIC`, taken with
    :func:`gid_taker`. The bytes must equal ``rclpy.serialization.serialize_message`` of the
    message, the GID the graph's ``endpoint_gid`` of the publisher, and the canary after the
    message info must be intact. Returns None when all hold, else the reason (one line)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message

    # Transient local: a subscription matched after the publish still gets the message.
    check_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subscription = node.create_subscription(msg_type, GID_CHECK_TOPIC, lambda _m: None,
                                            check_qos, raw=True)
    publisher = node.create_publisher(msg_type, GID_CHECK_TOPIC, check_qos)
    try:
        take = gid_taker(subscription)
        if take is None:
            return GATE.problem or "rcl_take_serialized_message not found through ctypes"
        message = msg_type()
        publisher.publish(message)
        deadline = time.monotonic() + GID_CHECK_TIMEOUT_S
        taken = take()
        while taken is None and time.monotonic() < deadline:
            time.sleep(GID_CHECK_POLL_S)
            taken = take()
        if not take.canary_intact():
            return "rmw wrote past rmw_message_info_t as laid out here (another rmw version)"
        if taken is None:
            return f"the self-check message did not arrive within {GID_CHECK_TIMEOUT_S} s"
        data, info = taken
        if data != serialize_message(message):
            return "the serialized bytes taken differ from rclpy.serialization's"
        while info["publisher_gid"] not in _graph_gids(node, publisher.topic_name):
            if time.monotonic() >= deadline:  # the graph may list a new endpoint late
                return "the publisher GID read differs from the graph's endpoint GID"
            time.sleep(GID_CHECK_POLL_S)
        return None
    finally:
        node.destroy_publisher(publisher)
        node.destroy_subscription(subscription)


def _graph_gids(node: Any, topic: str) -> set[bytes]:
    """The endpoint GIDs of the publishers of ``topic`` the graph lists."""
    return {bytes(endpoint.endpoint_gid)
            for endpoint in node.get_publishers_info_by_topic(topic)}


def checked_gid_taker(node: Any, subscription: Any) -> tuple[GidTake | None, str | None]:
    """The GID take for ``subscription`` of ``node`` after :func:`check_gid_taker` passed on
    the node; else ``(None, reason)``."""
    take = gid_taker(subscription)
    if take is None:
        return None, GATE.problem or "rcl_take_serialized_message not found through ctypes"
    problem = check_gid_taker(node, subscription.msg_type)
    return (None, problem) if problem is not None else (take, None)


# -- the wait-set loop and the SIGINT guard conditions (pdsr_common.spinning's private side) --
#
# rclpy's signal thread triggers the registered SIGINT guard conditions with no lock against
# their destruction: destroying one while a signal is handled is a use-after-free (the
# recorder's segfault at stop, docs/reliability.md, "Stopping a node"). So every loop of a
# context shares one guard condition, and it and rclpy executors' own are destroyed only by
# release_sigint_guards, after uninstall_signal_handlers has joined that thread. Processes
# started by run_node install no rclpy handlers: their loops make no guard condition.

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

SERVE_MAX_PASSES = 8
"""Most passes over the subscriptions of one ``serve_pending`` call (a state, its command, and
what they cause in turn)."""

SIGINT_GUARDS_ATTRIBUTE = "_pdsr_sigint_guards"
"""Attribute of an rclpy ``Context``: the SIGINT guard conditions of its loops and executors,
kept for :func:`release_sigint_guards`."""


def release_sigint_guards(context: Context) -> None:
    """Uninstall rclpy's signal handlers (which joins the thread that triggers the SIGINT
    guard conditions), then destroy the guard conditions the loops and executors of
    ``context`` kept; a later loop of the context makes a new one.

    Call once the process is done with signals from rclpy: after the spin (``run_node``), or
    after ``rclpy.try_shutdown`` (which leaves the handlers installed)."""
    uninstall_signal_handlers()
    for guard in context.__dict__.pop(SIGINT_GUARDS_ATTRIBUTE, ()):
        try:
            guard.destroy()
        except (InvalidHandle, ValueError):  # already destroyed, or never registered
            pass


def shutdown_executor(executor: Executor) -> None:
    """``executor.shutdown``, except that its SIGINT guard condition is kept for
    :func:`release_sigint_guards` (docs/reliability.md, "Stopping a node")."""
    if not GATE.private_ok:
        executor.shutdown(timeout_sec=0)
        return
    guard, executor._sigint_gc = executor._sigint_gc, None
    if guard is not None:
        executor.context.__dict__.setdefault(SIGINT_GUARDS_ATTRIBUTE, []).append(guard)
    executor.shutdown(timeout_sec=0)


def _shared_sigint_guard(context: Context) -> SignalHandlerGuardCondition | None:
    """A SIGINT guard condition of ``context`` for the wait-set loops (made once; any of the
    kept ones does, they are all triggered together); None while rclpy's signal handlers are
    not installed (``run_node``'s processes: nothing would trigger it)."""
    if get_current_signal_handlers_options() == SignalHandlerOptions.NO:
        return None
    guards = context.__dict__.setdefault(SIGINT_GUARDS_ATTRIBUTE, [])
    if not guards:
        guards.append(SignalHandlerGuardCondition(context))
    return guards[0]


class CustomTakeExecutor(SingleThreadedExecutor):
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


class WaitSetLoop:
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
        self._sigint = _shared_sigint_guard(self._context)  # None: rclpy's handlers are off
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

    def run(self, done: Callable[[], bool], period_s: float,
            min_round_period_s: float = 0.0) -> None:
        """Rounds of at most ``period_s`` [s] until ``done()`` or the context shuts down."""
        context = self._context
        timeout_ns = int(period_s * 1e9)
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
            if self._sigint is not None:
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
