"""Serialized (CDR) forms of the graph's messages, packed and unpacked with ``struct``.

rclpy converts every published message from its Python object into C and every taken message
back into a new Python object (``PlantState()`` alone costs ~8 us here); on the lockstep path
that conversion, not DDS, was most of each publish (~20 us against ~2 us for the same message
as bytes) and of each take (~30 us against ~2 us raw; docs/performance.md). The nodes on that
path publish the bytes of :meth:`MessageCodec.pack` (``Publisher.publish`` accepts ``bytes``)
and take with ``raw=True`` subscriptions, read with :meth:`MessageCodec.unpack`.

The bytes are those of ``rclpy.serialization.serialize_message`` (test_cdr checks every codec
against it, and :meth:`MessageCodec.unpack` against ``deserialize_message``): the 4-byte
encapsulation header of little-endian plain CDR (XCDR1, what Fast DDS sends) and the fields in
declaration order, each aligned to its size relative to the end of that header, strings as a
uint32 length (with the terminating NUL) and their bytes. Data in any other encapsulation
(big endian, XCDR2 from another DDS) is not decoded here: :meth:`MessageCodec.unpack` returns
None and the caller deserializes it with rclpy.

ROS-free (the layouts are written out here from the ``.msg`` files; test_cdr checks them).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
"""Encapsulation header of little-endian plain CDR (XCDR1), the first 4 bytes of the data."""
HEADER_BYTES = len(ENCAPSULATION_CDR_LE)
STRING = "string"
"""Field kind of a string (uint32 length including the NUL, then the bytes)."""
PRIMITIVES = {"int32": "i", "uint32": "I", "int64": "q", "uint64": "Q", "float64": "d", "bool": "?"}
"""Field kinds of primitives -> ``struct`` codes (size = alignment)."""
MAX_CACHED_LAYOUTS = 64
"""Most distinct string-length combinations whose compiled ``struct`` is kept per codec."""

HEADER_FIELDS = (("sec", "int32"), ("nanosec", "uint32"), ("frame_id", STRING))
"""std_msgs/Header (builtin_interfaces/Time stamp, then frame_id), flattened."""
_HEADER_PATHS = {"sec": ("header", "stamp", "sec"), "nanosec": ("header", "stamp", "nanosec"),
                 "frame_id": ("header", "frame_id")}


class DecodeError(ValueError):
    """Data that is little-endian plain CDR but does not hold the codec's message (the one
    error :meth:`MessageCodec.unpack` raises)."""


def _align(position: int, size: int) -> int:
    return (position + size - 1) // size * size


@dataclass(frozen=True)
class MessageCodec:
    """One message type's CDR layout: ``fields`` = (name, kind) in declaration order, nested
    messages flattened (``kind``: a key of :data:`PRIMITIVES` or :data:`STRING`)."""

    type_name: str
    fields: tuple[tuple[str, str], ...]
    paths: tuple[tuple[str, ...], ...] = ()
    """Attribute path of each field in the message object (:meth:`values_of`); default: the
    header's ``header.stamp.sec``, ``header.stamp.nanosec``, ``header.frame_id``, else the
    field's name."""

    def __post_init__(self) -> None:
        if not self.paths:
            object.__setattr__(self, "paths", tuple(
                _HEADER_PATHS.get(name, (name,)) for name, _kind in self.fields))
        if len(self.paths) != len(self.fields):
            raise ValueError(f"{self.type_name}: one path per field")
        for name, kind in self.fields:
            if kind != STRING and kind not in PRIMITIVES:
                raise ValueError(f"{self.type_name}.{name}: unknown field kind {kind!r}")
        object.__setattr__(self, "_cache", {})
        strings = [i for i, (_name, kind) in enumerate(self.fields) if kind == STRING]
        object.__setattr__(self, "_string_indices", tuple(strings))
        # Where the first string's length is when only fixed-size fields come before it.
        first = None
        if strings:
            position = 0
            for _name, kind in self.fields[:strings[0]]:
                size = struct.calcsize(PRIMITIVES[kind])
                position = _align(position, size) + size
            first = HEADER_BYTES + _align(position, 4)
        object.__setattr__(self, "_first_length_offset", first)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _kind in self.fields)

    def _compiled(self, lengths: tuple[int, ...]) -> struct.Struct:
        """The ``struct`` of the whole data for strings of ``lengths`` bytes (with their NUL)."""
        compiled = self._cache.get(lengths)
        if compiled is not None:
            return compiled
        parts = ["<xB2x"]  # the encapsulation header: 00 01 00 00
        position = 0  # relative to the end of the encapsulation header
        strings = iter(lengths)
        for _name, kind in self.fields:
            if kind == STRING:
                size = next(strings)
                aligned = _align(position, 4)
                parts.append(f"{aligned - position}xI{size}s")
                position = aligned + 4 + size
            else:
                code = PRIMITIVES[kind]
                size = struct.calcsize(code)
                aligned = _align(position, size)
                parts.append(f"{aligned - position}x{code}")
                position = aligned + size
        compiled = struct.Struct("".join(parts))
        if len(self._cache) < MAX_CACHED_LAYOUTS:
            self._cache[lengths] = compiled
        return compiled

    def pack(self, *values: object) -> bytes:
        """The serialized message of ``values`` (one per field, in order; strings as ``str``)."""
        if len(values) != len(self.fields):
            raise TypeError(f"{self.type_name}: {len(self.fields)} values expected, "
                            f"got {len(values)}")
        indices = self._string_indices
        if not indices:
            return self._compiled(()).pack(1, *values)
        args: list[object] = [1]
        lengths = []
        start = 0
        for index in indices:
            encoded = values[index].encode()
            args.extend(values[start:index])
            args.append(len(encoded) + 1)
            args.append(encoded)  # struct pads it with the NUL
            lengths.append(len(encoded) + 1)
            start = index + 1
        args.extend(values[start:])
        return self._compiled(tuple(lengths)).pack(*args)

    def unpack(self, data: bytes | memoryview) -> tuple | None:
        """The field values of serialized ``data`` (strings as ``str``), or None when ``data``
        is not little-endian plain CDR (deserialize it with rclpy then). :class:`DecodeError` if
        it is but does not hold this message (too short, a string length past the end, a
        string without its NUL or not UTF-8)."""
        if data[:HEADER_BYTES] != ENCAPSULATION_CDR_LE:
            return None
        indices = self._string_indices
        try:
            if not indices:
                return self._compiled(()).unpack_from(data)[1:]
            if len(indices) == 1:
                (length,) = struct.unpack_from("<I", data, self._first_length_offset)
                raw = self._compiled((length,)).unpack_from(data)
            else:
                raw = self._compiled(self._lengths(data)).unpack_from(data)
        except struct.error as error:
            raise DecodeError(f"not a serialized {self.type_name}: {error}") from None
        values = []
        item = 1  # after the encapsulation marker
        for _name, kind in self.fields:
            if kind == STRING:
                text = raw[item + 1]
                if not text or text[-1] != 0:
                    raise DecodeError(f"not a serialized {self.type_name}: string without NUL")
                try:
                    values.append(text[:-1].decode())
                except UnicodeDecodeError as error:
                    raise DecodeError(f"not a serialized {self.type_name}: string "
                                      f"'{_name}' is not UTF-8 ({error.reason} at byte "
                                      f"{error.start})") from None
                item += 2
            else:
                values.append(raw[item])
                item += 1
        return tuple(values)

    def values_of(self, message: object) -> tuple:
        """The field values of a message object (what :meth:`unpack` returns for its data)."""
        values = []
        for path in self.paths:
            value = message
            for name in path:
                value = getattr(value, name)
            values.append(value)
        return tuple(values)

    def _lengths(self, data: bytes | memoryview) -> tuple[int, ...]:
        """The string lengths of ``data``, walking the layout (several strings)."""
        lengths = []
        position = 0
        for _name, kind in self.fields:
            if kind == STRING:
                position = _align(position, 4)
                (size,) = struct.unpack_from("<I", data, HEADER_BYTES + position)
                lengths.append(size)
                position += 4 + size
            else:
                size = struct.calcsize(PRIMITIVES[kind])
                position = _align(position, size) + size
        return tuple(lengths)


def _codec(type_name: str, fields: Sequence[tuple[str, str]],
           paths: Sequence[tuple[str, ...]] = ()) -> MessageCodec:
    return MessageCodec(type_name, tuple(fields), tuple(paths))


PLANT_STATE = _codec("pdsr_msgs/msg/PlantState", (
    *HEADER_FIELDS, ("seq", "uint64"),
    *((name, "float64") for name in ("theta", "theta_dot", "alpha", "alpha_dot", "alpha_ddot",
                                     "phi", "phi_dot", "x", "applied_torque")),
    ("applied_state_seq", "int64")))
TORQUE_COMMAND = _codec("pdsr_msgs/msg/TorqueCommand", (
    *HEADER_FIELDS, ("state_seq", "uint64"), ("torque", "float64"),
    ("torque_unsaturated", "float64")))
SLOPE_STATE = _codec("pdsr_msgs/msg/SlopeState", (
    *HEADER_FIELDS, ("alpha", "float64"), ("alpha_dot", "float64"), ("alpha_ddot", "float64")))
CONTROLLER_STATE = _codec("pdsr_msgs/msg/ControllerState", (
    *HEADER_FIELDS, ("state_seq", "uint64"), ("controller", STRING),
    *((name, "float64") for name in ("equilibrium", "reference", "reference_dot",
                                     "reference_ddot", "error", "error_dot", "s1", "s2",
                                     "observer_z", "observer_s", "disturbance_estimate", "drift",
                                     "input_gain", "virtual_control")),
    ("observer_reset", "bool"), ("sample_period", "float64"),
    ("disturbance_prediction", "float64"), ("disturbance_prediction_valid", "bool"),
    ("compensated_delay", "int32"), ("measured_delay", "int32")))
CLOCK = _codec("rosgraph_msgs/msg/Clock", (("sec", "int32"), ("nanosec", "uint32")),
               (("clock", "sec"), ("clock", "nanosec")))
