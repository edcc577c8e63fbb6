"""The one boundary to rclpy's, rcl's and rmw's private names (docs/architecture.md).

No other module under src/ imports a private rclpy module or reads a private rclpy attribute
(test/test_rclpy_boundary.py scans for them). What is here:

- a version gate, evaluated once at import (:data:`GATE`): the private paths are used only with
  the tested rclpy wheel, RMW implementation and Fast DDS release; any other combination (or
  ``PDSR_RCLPY_PUBLIC=1``) uses the public-API path where one exists, saying so in one line
  on stderr, and refuses with one line where none exists;
- the typed Protocols through which nodes and the spin loops talk (:class:`EndsRun`,
  :class:`ServesPending`, :class:`CustomTakes`, :class:`Take`);
- the exception classes rclpy raises from its C layer (:data:`RCLError`,
  :data:`RCLInvalidROSArgsError`);
- the parameter overrides a node was given at start (:func:`parameter_overrides`);
- the publisher-GID take (:func:`gid_taker`): ``rcl_take_serialized_message`` through ctypes,
  because rclpy's take drops the publisher GID; self-checked once per node against the graph's
  endpoint GID before it is used (:func:`check_gid_taker`).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import importlib.metadata
import os
import sys
import time
import weakref
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from rclpy.utilities import get_rmw_implementation_identifier

try:
    from rclpy._rclpy_pybind11 import RCLError, RCLInvalidROSArgsError
except ImportError:  # another rclpy: both derive from RuntimeError in the tested one
    RCLError = RuntimeError
    RCLInvalidROSArgsError = RuntimeError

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


class UntestedRclpyError(RuntimeError):
    """A private path was asked for explicitly where the gate keeps it off."""


def require_private(what: str) -> None:
    """Raise :class:`UntestedRclpyError` (one line naming ``what``) if the gate is off."""
    if not GATE.private_ok:
        raise UntestedRclpyError(f"{what} needs the tested rclpy/RMW ({GATE.problem})")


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
        graph = {bytes(endpoint.endpoint_gid) for endpoint in
                 node.get_publishers_info_by_topic(publisher.topic_name)}
        if info["publisher_gid"] not in graph:
            return "the publisher GID read differs from the graph's endpoint GID"
        return None
    finally:
        node.destroy_publisher(publisher)
        node.destroy_subscription(subscription)


def checked_gid_taker(node: Any, subscription: Any) -> tuple[GidTake | None, str | None]:
    """The GID take for ``subscription`` of ``node`` after :func:`check_gid_taker` passed on
    the node; else ``(None, reason)``."""
    take = gid_taker(subscription)
    if take is None:
        return None, GATE.problem or "rcl_take_serialized_message not found through ctypes"
    problem = check_gid_taker(node, subscription.msg_type)
    return (None, problem) if problem is not None else (take, None)
