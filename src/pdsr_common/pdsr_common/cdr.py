"""Serialized (CDR) forms of the graph's messages, packed and unpacked with ``struct``.

The nodes on the lockstep path publish the bytes of :attr:`MessageCodec.encode` and take with
``raw=True`` subscriptions, read with :attr:`MessageCodec.unpack` (why: docs/architecture.md,
"Serialized messages"). A codec is generated at import from the message class's own
description (:func:`codec_for`, ``get_fields_and_field_types()``, nested messages such as
``std_msgs/Header`` flattened to their fields), so a change of a ``.msg`` file changes it.

The bytes are those of ``rclpy.serialization.serialize_message`` (test_cdr checks every codec
against it for every string length mod 8): the 4-byte encapsulation header of little-endian
plain CDR (XCDR1, what Fast DDS sends) and the fields in declaration order, each aligned to its
size relative to the end of that header, strings as a uint32 length (with the terminating NUL)
and their bytes; the padding is zero. Data in any other encapsulation is not decoded here:
:attr:`MessageCodec.unpack` returns None and the caller deserializes it with rclpy.

ROS-free: the message classes are plain Python (rosidl's generated modules), no rclpy.
"""

from __future__ import annotations

import importlib
import keyword
import struct
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from rosgraph_msgs.msg import Clock

from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
"""Encapsulation header of little-endian plain CDR (XCDR1), the first 4 bytes of the data."""
HEADER_BYTES = len(ENCAPSULATION_CDR_LE)
STRING = "string"
"""Field kind of a string (uint32 length including the NUL, then the bytes)."""
PRIMITIVES = {"int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
              "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d",
              "bool": "?"}
"""Field kinds of primitives -> ``struct`` codes (size = alignment)."""
ROS_KINDS = {"double": "float64", "float": "float32", "boolean": "bool"}
"""Type names of ``get_fields_and_field_types()`` that differ from the ``.msg`` kind."""
PYTHON_TYPES = {STRING: str, "float32": float, "float64": float, "bool": bool}
"""Python type of a field kind's values (others: int)."""
MAX_CACHED_LAYOUTS = 64
"""Most distinct string-length combinations whose compiled ``struct`` is kept per codec."""
_LENGTH = struct.Struct("<I")
_ENCODE_HEAD = "<xB2x"
"""The encapsulation header when encoding: 00, the item 1, 00 00."""
_DECODE_HEAD = "<4x"
"""The encapsulation header when decoding the rest (checked before)."""


class DecodeError(ValueError):
    """Data that is little-endian plain CDR but does not hold the codec's message (the one
    error :attr:`MessageCodec.unpack` raises)."""


def _align(position: int, size: int) -> int:
    return (position + size - 1) // size * size


def type_name_of(msg_class: type) -> str:
    """``pkg/msg/Name`` of a generated message class."""
    return f"{msg_class.__module__.split('.')[0]}/msg/{msg_class.__name__}"


def message_class(ros_type: str) -> type:
    """The generated class of ``pkg/Name`` (a nested field's type)."""
    package, _, name = ros_type.partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def flat_fields(msg_class: type,
                prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, str, tuple[str, ...]]]:
    """(name, kind, attribute path) of every primitive or string field of ``msg_class`` in
    declaration order, nested messages flattened (``header.stamp.sec`` -> ``sec``).
    ValueError for what a codec cannot hold (arrays, sequences, bounded or wide strings)."""
    for name, ros_type in msg_class.get_fields_and_field_types().items():
        path = (*prefix, name)
        kind = ROS_KINDS.get(ros_type, ros_type)
        if kind == STRING or kind in PRIMITIVES:
            yield name, kind, path
        elif "/" in ros_type and not any(mark in ros_type for mark in "<[]"):
            yield from flat_fields(message_class(ros_type), path)
        else:
            raise ValueError(f"{type_name_of(msg_class)}.{name}: field type {ros_type!r} is "
                             "not supported by pdsr_common.cdr")


def _layout(fields: Sequence[tuple[str, str]], lengths: Sequence[int], head: str) -> struct.Struct:
    """The ``struct`` of the whole data for strings of ``lengths`` bytes (with their NUL),
    after the encapsulation header's format ``head``. Encoding (:data:`_ENCODE_HEAD`): each
    string's length and bytes are items; decoding (:data:`_DECODE_HEAD`, the header and the
    lengths read before): each string is one item."""
    parts = [head]
    position = 0  # relative to the end of the encapsulation header
    strings = iter(lengths)
    for _name, kind in fields:
        if kind == STRING:
            size = next(strings)
            aligned = _align(position, 4)
            length = "4x" if head == _DECODE_HEAD else "I"
            parts.append(f"{aligned - position}x{length}{size}s")
            position = aligned + 4 + size
        else:
            code = PRIMITIVES[kind]
            size = struct.calcsize(code)
            aligned = _align(position, size)
            parts.append(f"{aligned - position}x{code}")
            position = aligned + size
    return struct.Struct("".join(parts))


def _encoder_source(name: str, fields: Sequence[tuple[str, str]], keywords: bool) -> str:
    """Source of the encoder of ``fields``: a function of one parameter per field (keyword-only
    or positional-only) that packs them with the layout of its string lengths. Generated, as
    ``collections.namedtuple`` generates its ``__new__``: Python binds the names, no dict is
    built and no sequence sliced (half the time of a generic function)."""
    names = [field_name for field_name, _kind in fields]
    signature = f"*, {', '.join(names)}" if keywords else f"{', '.join(names)}, /"
    lines = [f"def {name}({signature}):"]
    args = ["1"]  # the encapsulation's second byte (CDR_LE)
    lengths = []
    for index, (field_name, kind) in enumerate(fields):
        if kind == STRING:  # uint32 length with the NUL, the bytes (struct adds the NUL)
            lines.append(f"    _b{index} = {field_name}.encode()")
            lines.append(f"    _n{index} = len(_b{index}) + 1")
            args += [f"_n{index}", f"_b{index}"]
            lengths.append(f"_n{index}")
        else:
            args.append(field_name)
    if not lengths:
        lines.append(f"    return _fixed({', '.join(args)})")
    else:
        lines += [f"    _lengths = ({', '.join(lengths)},)",
                  "    _struct = _encoders.get(_lengths)",
                  "    if _struct is None:",
                  "        _struct = _compiled(_lengths)",
                  f"    return _struct.pack({', '.join(args)})"]
    return "\n".join(lines) + "\n"


def _fixed_unpacker(type_name: str, fixed: Callable[[bytes | memoryview], tuple],
                    record: type) -> Callable:
    """``unpack`` of a message without strings: ``fixed`` reads every field in one call into
    the named tuple ``record`` (bound as defaults: the hot path looks nothing up)."""
    def unpack(data: bytes | memoryview, _fixed=fixed, _new=tuple.__new__, _record=record,
               _header=ENCAPSULATION_CDR_LE) -> tuple | None:
        if data[:HEADER_BYTES] != _header:
            return None
        try:
            return _new(_record, _fixed(data))
        except struct.error as error:
            raise DecodeError(f"not a serialized {type_name}: {error}") from None
    return unpack


def _string_unpacker(codec: MessageCodec) -> Callable:
    """``unpack`` of a message with strings: the string lengths first (the first one read
    directly when only fixed-size fields come before it), then everything in one ``struct``
    call with the layout of those lengths."""
    type_name, indices, record = codec.type_name, codec._string_indices, codec.Fields
    first = codec._first_length_offset
    single = len(indices) == 1
    decoders, compiled, walk = codec._decoders, codec._compiled, codec._lengths
    names = codec.names
    read_length = _LENGTH.unpack_from

    def unpack(data: bytes | memoryview) -> tuple | None:
        if data[:HEADER_BYTES] != ENCAPSULATION_CDR_LE:
            return None
        try:
            lengths = read_length(data, first) if single else walk(data)
            if first + 4 + sum(lengths) > len(data):
                raise struct.error(f"string length {' + '.join(map(str, lengths))} past the "
                                   f"end of the {len(data)} bytes")
            layout = decoders.get(lengths) or compiled(lengths, True)
            raw = layout.unpack_from(data)
        except struct.error as error:
            raise DecodeError(f"not a serialized {type_name}: {error}") from None
        values = list(raw)
        for index in indices:
            text = raw[index]
            if not text or text[-1] != 0:
                raise DecodeError(f"not a serialized {type_name}: string without NUL")
            try:
                values[index] = text[:-1].decode()
            except UnicodeDecodeError as error:
                raise DecodeError(f"not a serialized {type_name}: string '{names[index]}' is "
                                  f"not UTF-8 ({error.reason} at byte {error.start})") from None
        return tuple.__new__(record, values)
    return unpack


def _first_string_offset(fields: Sequence[tuple[str, str]]) -> int | None:
    """Byte offset of the first string's uint32 length in the data when only fixed-size
    fields come before it (None: no string)."""
    position = 0
    for _name, kind in fields:
        if kind == STRING:
            return HEADER_BYTES + _align(position, 4)
        size = struct.calcsize(PRIMITIVES[kind])
        position = _align(position, size) + size
    return None


@dataclass(frozen=True)
class MessageCodec:
    """One message type's CDR layout: ``fields`` = (name, kind) in declaration order, nested
    messages flattened (``kind``: a key of :data:`PRIMITIVES` or :data:`STRING`). Decoded
    values are a :attr:`Fields` named tuple. :func:`codec_for` builds one from a message
    class."""

    type_name: str
    fields: tuple[tuple[str, str], ...]
    paths: tuple[tuple[str, ...], ...] = ()
    """Attribute path of each field in the message object (:meth:`values_of`); default: the
    field's name."""
    message_class: type | None = None
    """The generated message class (rclpy deserializes other encapsulations into it)."""
    Fields: type = field(init=False, repr=False, compare=False)
    """The named tuple of the field values (what :attr:`unpack` returns)."""
    encode: Callable[..., bytes] = field(init=False, repr=False, compare=False)
    """``encode(sec=..., nanosec=..., frame_id=..., ...) -> bytes``: the serialized message
    of the named field values (every field by keyword, strings as ``str``)."""
    pack: Callable[..., bytes] = field(init=False, repr=False, compare=False)
    """``pack(*values) -> bytes``: :attr:`encode` with the values in declaration order
    (``pack(*fields)`` of a :attr:`Fields`; for generic code such as the fuzz corpus)."""
    unpack: Callable[[bytes | memoryview], tuple | None] = field(init=False, repr=False,
                                                                compare=False)
    """``unpack(data)``: the field values of serialized ``data`` as a :attr:`Fields`
    (strings as ``str``), or None when ``data`` is not little-endian plain CDR (deserialize
    it with rclpy then). :class:`DecodeError` if it is but does not hold this message (too
    short, a string length past the end, a string without its NUL or not UTF-8)."""

    def __post_init__(self) -> None:
        self._check_fields()
        if not self.paths:
            self._set("paths", tuple((name,) for name in self.names))
        if len(self.paths) != len(self.fields):
            raise ValueError(f"{self.type_name}: one path per field")
        record = NamedTuple(f"{self.type_name.rsplit('/', 1)[-1]}Fields",
                            [(name, PYTHON_TYPES.get(kind, int)) for name, kind in self.fields])
        strings = tuple(i for i, (_name, kind) in enumerate(self.fields) if kind == STRING)
        first = _first_string_offset(self.fields)
        self._set("Fields", record)
        self._set("_encoders", {})
        self._set("_decoders", {})
        self._set("_string_indices", strings)
        self._set("_first_length_offset", first)
        if strings:
            self._set("unpack", _string_unpacker(self))
        else:
            self._set("unpack", _fixed_unpacker(
                self.type_name, self._compiled((), True).unpack_from, record))
        for keywords in (True, False):
            name = "encode" if keywords else "pack"
            namespace = {"_encoders": self._encoders, "_compiled": self._compiled,
                         "_fixed": None if strings else self._compiled(()).pack}
            exec(_encoder_source(name, self.fields, keywords), namespace)
            function = namespace[name]
            function.__qualname__ = f"{record.__name__}.{name}"
            self._set(name, function)

    def _set(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value)  # frozen: set once, here

    def _check_fields(self) -> None:
        names = self.names
        if not names:
            raise ValueError(f"{self.type_name}: a message without fields")
        for name, kind in self.fields:
            if not name.isidentifier() or keyword.iskeyword(name) or name.startswith("_"):
                raise ValueError(f"{self.type_name}: field name {name!r} is not a Python "
                                 "parameter name")
            if kind != STRING and kind not in PRIMITIVES:
                raise ValueError(f"{self.type_name}.{name}: unknown field kind {kind!r}")
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise ValueError(f"{self.type_name}: flattened field names repeat: "
                             f"{', '.join(repeated)}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _kind in self.fields)

    def _compiled(self, lengths: tuple[int, ...], for_decode: bool = False) -> struct.Struct:
        """:func:`_layout` for ``lengths``, cached (at most :data:`MAX_CACHED_LAYOUTS`)."""
        cache: dict[tuple[int, ...], struct.Struct] = (
            self._decoders if for_decode else self._encoders)
        compiled = cache.get(lengths)
        if compiled is None:
            compiled = _layout(self.fields, lengths,
                               _DECODE_HEAD if for_decode else _ENCODE_HEAD)
            if len(cache) < MAX_CACHED_LAYOUTS:
                cache[lengths] = compiled
        return compiled

    def values_of(self, message: object) -> tuple:
        """The field values of a message object as a :attr:`Fields` (what :attr:`unpack`
        returns for its data)."""
        values = []
        for path in self.paths:
            value = message
            for name in path:
                value = getattr(value, name)
            values.append(value)
        return tuple.__new__(self.Fields, values)

    def _lengths(self, data: bytes | memoryview) -> tuple[int, ...]:
        """The string lengths of ``data``, walking the layout (several strings)."""
        lengths = []
        position = 0
        for _name, kind in self.fields:
            if kind == STRING:
                position = _align(position, 4)
                (size,) = _LENGTH.unpack_from(data, HEADER_BYTES + position)
                lengths.append(size)
                position += 4 + size
            else:
                size = struct.calcsize(PRIMITIVES[kind])
                position = _align(position, size) + size
        return tuple(lengths)


def codec_for(msg_class: type) -> MessageCodec:
    """The codec of a generated message class, from its ``get_fields_and_field_types()``."""
    flat = tuple(flat_fields(msg_class))
    return MessageCodec(type_name_of(msg_class), tuple((name, kind) for name, kind, _ in flat),
                        tuple(path for _name, _kind, path in flat), msg_class)


PLANT_STATE = codec_for(PlantState)
TORQUE_COMMAND = codec_for(TorqueCommand)
SLOPE_STATE = codec_for(SlopeState)
CONTROLLER_STATE = codec_for(ControllerState)
CLOCK = codec_for(Clock)
CODECS: tuple[MessageCodec, ...] = (PLANT_STATE, TORQUE_COMMAND, SLOPE_STATE,
                                    CONTROLLER_STATE, CLOCK)
"""Every message type the nodes publish or take as serialized bytes."""
