"""A fixed corpus of malformed serialized frames per message type, generated here (ROS-free).

:func:`corpus` gives ``(class name, bytes, must_refuse)`` for one codec: the malformations of
issue 24 (empty, truncated, a huge or zero string length, a string without its NUL, invalid
UTF-8, other CDR encapsulations, random bytes, bit flips, non-finite and absurd values, bad
stamps). ``must_refuse`` is True where the receiver's guard (:mod:`pdsr_common.frame_guard`)
must refuse the frame whatever the deserializer; the others may decode (e.g. random bytes
that happen to be a valid /clock) and only must not hurt. Frames that carry a seq carry
:data:`SENTINEL_SEQ` when they must be refused and :data:`OTHER_SEQ` otherwise, so a test can
tell that no answer was ever given to a refused frame. Everything is seeded: the same bytes on
every run.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Iterable, Sequence

from pdsr_common.frame_guard import PLANT_STATE_UNITS, SLOPE_STATE_UNITS

from pdsr_common import cdr

SENTINEL_SEQ = 424_242
"""The seq of every frame that must be refused: no answer may ever carry it."""
OTHER_SEQ = 737_373
"""The seq of the frames that may decode."""
SEED = 24
RANDOM_SIZES = (5, 8, 13, 16, 31, 64, 100, 257, 1024, 4096)
ENCAPSULATIONS = {
    "cdr_be": b"\x00\x00\x00\x00", "pl_cdr_be": b"\x00\x02\x00\x00",
    "pl_cdr_le": b"\x00\x03\x00\x00", "cdr2_be": b"\x00\x06\x00\x00",
    "cdr2_le": b"\x00\x07\x00\x00", "d_cdr2_be": b"\x00\x08\x00\x00",
    "d_cdr2_le": b"\x00\x09\x00\x00", "pl_cdr2_be": b"\x00\x0a\x00\x00",
    "pl_cdr2_le": b"\x00\x0b\x00\x00", "garbage_ffff": b"\xff\xff\x00\x00",
    "options_set": b"\x00\x01\x00\x03",
}
"""Encapsulation headers other than little-endian plain CDR (00 01 00 00)."""
BAD_FLOATS = {"nan": math.nan, "inf": math.inf, "minus_inf": -math.inf, "1e308": 1e308,
              "minus_2e6": -2e6}
UTF8_BREAKERS = {"ff": b"\xff", "lone_continuation": b"\x80", "truncated_multibyte": b"\xc3",
                 "surrogate": b"\xed\xa0\x80", "overlong": b"\xc0\xaf"}

Frame = tuple[str, bytes, bool]


def valid_values(codec: cdr.MessageCodec, seq: int = SENTINEL_SEQ) -> list:
    """Plausible values of every field: stamp 1.000000002 s, empty frame_id, ``seq`` for the
    seq fields, 0.125 for floats."""
    values: list = []
    for name, kind in codec.fields:
        if name == "sec":
            values.append(1)
        elif name == "nanosec":
            values.append(2)
        elif kind == cdr.STRING:
            values.append("" if name == "frame_id" else "tsmc")
        elif kind in ("uint64",) and "seq" in name:
            values.append(seq)
        elif kind == "float64":
            values.append(0.125)
        elif kind == "bool":
            values.append(False)
        else:
            values.append(0)
    return values


def _with(codec: cdr.MessageCodec, changes: dict[str, object], seq: int = SENTINEL_SEQ) -> bytes:
    values = valid_values(codec, seq)
    for name, value in changes.items():
        values[codec.names.index(name)] = value
    return codec.pack(*values)


def _string_offset(codec: cdr.MessageCodec) -> int | None:
    """Byte offset of the first string's uint32 length in a frame (None: no string)."""
    return codec._first_length_offset


def padded(data: bytes) -> bytes:
    """``data`` as a subscriber receives it: DDS pads a serialized payload with zeros to a
    multiple of 4 bytes (measured with Fast DDS: 14 bytes sent, 16 received)."""
    return data + bytes(-len(data) % 4)


def _decodes(codec: cdr.MessageCodec, data: bytes) -> bool:
    try:
        return codec.unpack(data) is not None
    except cdr.DecodeError:
        return False


def _truncations(codec: cdr.MessageCodec, data: bytes) -> Iterable[Frame]:
    """Cut copies of a valid frame (``OTHER_SEQ``): must-refuse unless the padding a
    subscriber adds makes them whole again (a cut inside the last 4-byte word)."""
    cuts = sorted({4, 5, 7, 8, 11, len(data) // 2, len(data) - 8, len(data) - 4,
                   len(data) - 1})
    for cut in cuts:
        if 4 <= cut < len(data):
            yield f"truncated_to_{cut}", data[:cut], not _decodes(codec, padded(data[:cut]))


def _strings(codec: cdr.MessageCodec) -> Iterable[Frame]:
    offset = _string_offset(codec)
    if offset is None:
        return
    data = bytearray(codec.pack(*valid_values(codec)))
    for name, length in (("huge", 0xFFFFFFFF), ("2_gib", 0x7FFFFFFF), ("past_end", len(data)),
                         ("zero", 0)):
        frame = bytearray(data)
        struct.pack_into("<I", frame, offset, length)
        yield f"string_length_{name}", bytes(frame), True
    # frame_id "ab" declared as 2 bytes (without its NUL), the rest of the frame after it
    head = data[:offset]
    tail = bytes(32)
    yield "string_without_nul", bytes(head) + struct.pack("<I", 2) + b"ab" + tail, True
    for name, raw in UTF8_BREAKERS.items():
        text = raw + b"\x00"
        frame = bytes(head) + struct.pack("<I", len(text)) + text + bytes(64)
        yield f"invalid_utf8_{name}", frame, True


def _values(codec: cdr.MessageCodec, checked: Sequence[str],
            check_stamp: bool) -> Iterable[Frame]:
    for field in checked:
        for label, value in BAD_FLOATS.items():
            if field == "applied_torque" and label == "nan":
                continue  # NaN means "not known" there (docs/driver-contract.md)
            yield f"{field}_{label}", _with(codec, {field: value}), True
    if "nanosec" in codec.names:
        for value in (1_000_000_000, 0xFFFFFFFF):
            seq = SENTINEL_SEQ if check_stamp else OTHER_SEQ
            yield f"nanosec_{value}", _with(codec, {"nanosec": value}, seq), check_stamp


def corpus(codec: cdr.MessageCodec, checked: Sequence[str] = (),
           check_stamp: bool = True) -> list[Frame]:
    """The fixed corpus of ``codec``'s message type; ``checked``: the float fields whose bad
    values the receiver's guard refuses (the others' bad values are the receiver's rule, e.g.
    a NaN torque is a rejected command, or no rule at all); ``check_stamp``: whether it
    refuses a stamp's nanoseconds >= 1e9."""
    rng = random.Random(f"{SEED}:{codec.type_name}")
    valid = codec.pack(*valid_values(codec))
    other = codec.pack(*valid_values(codec, OTHER_SEQ))
    frames: list[Frame] = [("empty", b"", True), ("one_byte", b"\x00", True),
                           ("two_bytes", b"\x00\x01", True), ("three_bytes", b"\x00\x01\x00", True),
                           ("header_only", cdr.ENCAPSULATION_CDR_LE, True)]
    frames += _truncations(codec, other)
    frames += _strings(codec)
    frames += _values(codec, checked, check_stamp)
    for name, header in ENCAPSULATIONS.items():
        frames.append((f"encapsulation_{name}", header + other[4:], False))
        frames.append((f"encapsulation_{name}_truncated", header + valid[4:6], True))
    for size in RANDOM_SIZES:
        frames.append((f"random_{size}_bytes", rng.randbytes(size), False))
        frames.append((f"cdr_le_random_{size}_bytes",
                       cdr.ENCAPSULATION_CDR_LE + rng.randbytes(size), False))
    for _ in range(16):  # single bit flips at seeded positions of a valid frame
        frame = bytearray(other)
        bit = rng.randrange(8 * len(frame))
        frame[bit // 8] ^= 1 << (bit % 8)
        frames.append((f"bit_flip_{bit}", bytes(frame), False))
    frames.append(("huge_frame_1_mib", other + bytes(1 << 20), False))
    names = [name for name, _data, _refuse in frames]
    assert len(names) == len(set(names)), "corpus class names must be unique"
    return frames


RECEIVER_CHECKS: dict[str, tuple[cdr.MessageCodec, tuple[str, ...], bool]] = {
    "plant_state": (cdr.PLANT_STATE, (*PLANT_STATE_UNITS, "applied_torque"), True),
    "torque_command": (cdr.TORQUE_COMMAND, (), False),
    "slope_state": (cdr.SLOPE_STATE, tuple(SLOPE_STATE_UNITS), True),
    "/clock": (cdr.CLOCK, (), True),
}
"""Per topic: its codec, the float fields its receiver's guard checks and whether it checks
stamps (tsmc_node; the driver base, which leaves a command's values to the driver core; the
plant; the slope scheduler)."""


def topic_corpus(topic: str) -> list[Frame]:
    """The corpus of the message type of ``topic`` (a key of :data:`RECEIVER_CHECKS`)."""
    codec, fields, check_stamp = RECEIVER_CHECKS[topic]
    return corpus(codec, fields, check_stamp)
