"""Take a serialized message together with its publisher's GID (rclpy glue; Linux).

rclpy (Jazzy, the PyPI wheels) hands a subscription callback a message-info dict without the
publisher GID that rcl fills in. :func:`gid_taker` builds a replacement for
``Subscription.handle.take_message`` of a raw subscription (``raw=True``) that calls
``rcl_take_serialized_message`` through ctypes on the same subscription: it returns the
serialized bytes, as rclpy's raw take does (the driver base reads them with pdsr_common.cdr),
and an info that carries ``publisher_gid`` (bytes, equal to ``TopicEndpointInfo.endpoint_gid``
of the graph).

The spin loop (``pdsr_common.spinning``) uses a subscription's ``TAKE_ATTRIBUTE`` (set by
the driver node base) in place of its handle's ``take_message``. If the libraries cannot be
found, :func:`gid_taker` returns None and the node runs without publisher identities (the
one-commander lock then cannot tell publishers apart; the node says so in its log and on
/diagnostics).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

RMW_GID_STORAGE_SIZE = 16
"""Bytes of an rmw_gid_t in Jazzy (rmw/types.h)."""
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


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


SERIALIZED_CAPACITY = 256
"""Initial capacity of the serialized-message buffer of a raw take [bytes] (rmw grows it)."""


class _MessageInfo(ctypes.Structure):
    """rmw_message_info_t (rmw/types.h, Jazzy)."""

    _fields_ = [("source_timestamp", ctypes.c_int64),
                ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid),
                ("from_intra_process", ctypes.c_bool)]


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


def gid_taker(subscription: Any) -> Callable[..., tuple[bytes, dict] | None] | None:
    """A ``take_message(msg_type, raw)`` for the raw ``subscription``, returning
    ``(serialized bytes, info)`` with ``publisher_gid`` in the info (None when nothing is
    queued); None where rcl cannot be reached through ctypes. ValueError for a subscription
    that is not raw."""
    if not getattr(subscription, "raw", False):
        raise ValueError("gid_taker takes serialized messages: create the subscription with "
                         "raw=True")
    import rclpy._rclpy_pybind11  # noqa: F401  (maps librcl.so and librcutils.so)

    rcl = _library("librcl.so", "rcl")
    rcutils = _library("librcutils.so", "rcutils")
    if rcl is None or rcutils is None:
        return None
    try:
        default_allocator = rcutils.rcutils_get_default_allocator
        array_init = rcutils.rcutils_uint8_array_init
        array_fini = rcutils.rcutils_uint8_array_fini
        rcl_take = rcl.rcl_take_serialized_message
    except AttributeError:
        return None
    default_allocator.restype = _Allocator
    default_allocator.argtypes = []
    array_init.argtypes = [ctypes.POINTER(_Uint8Array), ctypes.c_size_t,
                           ctypes.POINTER(_Allocator)]
    array_init.restype = ctypes.c_int
    array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
    array_fini.restype = ctypes.c_int
    rcl_take.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Uint8Array),
                         ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
    rcl_take.restype = ctypes.c_int
    # One buffer and one info struct for every take of this subscription (rcl fills them in
    # place): no allocation per take, and the spin loop's sweep takes once more on every
    # pass, mostly finding nothing.
    allocator = default_allocator()
    serialized = _Uint8Array()
    if array_init(ctypes.byref(serialized), SERIALIZED_CAPACITY, ctypes.byref(allocator)) != 0:
        raise MemoryError("could not allocate a serialized-message buffer")
    weakref.finalize(subscription, array_fini, ctypes.byref(serialized))
    serialized_ref = ctypes.byref(serialized)
    info = _MessageInfo()
    info_ref = ctypes.byref(info)
    gid = info.publisher_gid.data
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

    return take
