"""pdsr_common.cdr against rclpy's own serializer (the oracle): layouts, both directions."""

from __future__ import annotations

import math
import random
import struct

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from pdsr_common import cdr, raw_messages
from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand

CODECS = [(cdr.PLANT_STATE, PlantState), (cdr.TORQUE_COMMAND, TorqueCommand),
          (cdr.SLOPE_STATE, SlopeState), (cdr.CONTROLLER_STATE, ControllerState),
          (cdr.CLOCK, Clock)]
STAMP_FIELDS = ("sec", "nanosec")
FRAME_IDS = ["", "a", "ab", "abc", "abcd", "world", "base_link7", "ünï"]  # every length mod 8


def flat_fields(msg_class) -> list[tuple[str, str]]:
    """(name, ROS type) of the message's fields in declaration order, nested ones flattened:
    the generated class's own description, independent of cdr's hand-written layouts."""
    fields = []
    for name, kind in msg_class.get_fields_and_field_types().items():
        if kind in ("std_msgs/Header", "builtin_interfaces/Time"):
            fields.append(("sec", "int32"))
            fields.append(("nanosec", "uint32"))
            if kind == "std_msgs/Header":
                fields.append(("frame_id", "string"))
        else:
            fields.append((name, {"double": "float64", "boolean": "bool"}.get(kind, kind)))
    return fields


def random_values(codec: cdr.MessageCodec, rng: random.Random, frame_id: str) -> list:
    values = []
    for name, kind in codec.fields:
        if kind == cdr.STRING:
            values.append(frame_id if name == "frame_id" else rng.choice(["tsmc", "smc", "x"]))
        elif kind == "float64":
            values.append(rng.choice([rng.uniform(-1e3, 1e3), -0.0, 1e-300, math.inf]))
        elif kind == "bool":
            values.append(rng.random() < 0.5)
        elif kind == "int32":
            values.append(rng.randint(-2**31, 2**31 - 1))
        elif kind == "uint32":
            values.append(rng.randint(0, 999_999_999))
        elif kind == "int64":
            values.append(rng.choice([-1, rng.randint(-2**63, 2**63 - 1)]))
        else:
            values.append(rng.randint(0, 2**64 - 1))
    return values


def to_message(msg_class, codec: cdr.MessageCodec, values: list):
    msg = msg_class()
    for (name, _kind), value in zip(codec.fields, values, strict=True):
        if name in STAMP_FIELDS:
            stamp = msg.clock if msg_class is Clock else msg.header.stamp
            setattr(stamp, name, value)
        elif name == "frame_id":
            msg.header.frame_id = value
        else:
            setattr(msg, name, value)
    return msg


@pytest.mark.parametrize(("codec", "msg_class"), CODECS, ids=lambda c: getattr(c, "type_name", ""))
def test_layout_is_the_generated_message_s(codec, msg_class):
    assert list(codec.fields) == flat_fields(msg_class)


@pytest.mark.parametrize(("codec", "msg_class"), CODECS, ids=lambda c: getattr(c, "type_name", ""))
def test_pack_and_unpack_agree_with_rclpy(codec, msg_class):
    rng = random.Random(7)
    for frame_id in FRAME_IDS:
        for _ in range(20):
            values = random_values(codec, rng, frame_id)
            msg = to_message(msg_class, codec, values)
            reference = serialize_message(msg)
            packed = codec.pack(*values)
            # Same length and the same message for rclpy; the bytes may differ only in padding,
            # which Fast CDR leaves uninitialised (pack writes zeros).
            assert len(packed) == len(reference)
            assert deserialize_message(packed, msg_class) == msg
            assert codec.unpack(reference) == tuple(values)
            assert codec.unpack(packed) == tuple(values)
            assert packed[:4] == cdr.ENCAPSULATION_CDR_LE
            assert codec.pack(*codec.unpack(reference)) == packed  # zero padding: deterministic
            assert codec.values_of(msg) == tuple(values)


def test_padding_is_zero_and_only_where_the_alignment_needs_it():
    # PlantState with frame_id "": encapsulation(4) sec(4) nanosec(4) len(4)=1 "\0"(1), then
    # seq (uint64) aligned to 8 from the end of the encapsulation: 4+4+4+1 = 13 -> 3 padding
    # bytes, seq at payload offset 16, nine float64 at 24..96, applied_state_seq (int64) at
    # 96..104: 4 + 104 = 108 bytes.
    data = cdr.PLANT_STATE.pack(1, 2, "", 3, *range(9), -1)
    assert len(data) == 108
    assert data[4 + 13:4 + 16] == b"\0\0\0"
    assert struct.unpack_from("<Q", data, 4 + 16) == (3,)
    assert struct.unpack_from("<9d", data, 4 + 24) == tuple(float(i) for i in range(9))
    assert struct.unpack_from("<q", data, 4 + 96) == (-1,)
    # frame_id "abc": 4+4+4+4 = 16 bytes, no padding before seq.
    assert len(cdr.PLANT_STATE.pack(1, 2, "abc", 3, *range(9), 7)) == 108


def test_other_encapsulations_are_left_to_rclpy():
    data = bytearray(cdr.TORQUE_COMMAND.pack(1, 2, "", 3, 0.5, 0.25))
    data[1] = 0x00  # CDR big endian
    assert cdr.TORQUE_COMMAND.unpack(bytes(data)) is None
    # raw_messages.unpack hands it to rclpy: big endian, byte-swapped by hand here
    # (Header: int32, uint32, string length; uint64 at payload offset 16, two float64 after).
    big = (b"\x00\x00\x00\x00" + struct.pack(">iiI", 1, 2, 1) + b"\0" + b"\0" * 3
           + struct.pack(">Qdd", 3, 0.5, 0.25))
    assert raw_messages.unpack(cdr.TORQUE_COMMAND, TorqueCommand, big) == (1, 2, "", 3, 0.5,
                                                                           0.25)
    data[:4] = b"\x00\x07\x00\x00"  # XCDR2 little endian (delimited)
    assert cdr.TORQUE_COMMAND.unpack(bytes(data)) is None


def test_bad_data_and_arguments_are_errors():
    data = cdr.PLANT_STATE.pack(1, 2, "", 3, *range(9), -1)
    with pytest.raises(ValueError, match="PlantState"):
        cdr.PLANT_STATE.unpack(data[:60])  # cut short
    with pytest.raises(ValueError, match="PlantState"):
        cdr.PLANT_STATE.unpack(data[:12] + struct.pack("<I", 10**6) + data[16:])
    with pytest.raises(TypeError, match="14 values expected, got 13"):
        cdr.PLANT_STATE.pack(1, 2, "", 3, *range(9))
    with pytest.raises(ValueError, match="unknown field kind"):
        cdr.MessageCodec("x/msg/Y", (("a", "float32"),))


def test_a_codec_needs_one_attribute_path_per_field():
    fields = (("a", "int32"), ("b", "float64"))
    with pytest.raises(ValueError, match="one path per field"):
        cdr.MessageCodec("x/msg/Y", fields, (("a",),))
    with pytest.raises(ValueError, match="one path per field"):
        cdr.MessageCodec("x/msg/Y", fields, (("a",), ("b",), ("c",)))
    codec = cdr.MessageCodec("x/msg/Y", fields, (("inner", "a"), ("b",)))
    message = type("M", (), {"inner": type("I", (), {"a": 4})(), "b": 0.5})()
    assert codec.values_of(message) == (4, 0.5)


def test_a_string_without_its_nul_is_an_error():
    data = bytearray(cdr.TORQUE_COMMAND.pack(1, 2, "ab", 3, 0.5, 0.25))
    # encapsulation (4), sec and nanosec (8), then frame_id: uint32 length 3, b"ab\0"
    assert data[12:16] == struct.pack("<I", 3) and data[16:19] == b"ab\0"
    data[18] = ord("c")
    with pytest.raises(ValueError, match="string without NUL"):
        cdr.TORQUE_COMMAND.unpack(bytes(data))


def test_the_layout_cache_is_bounded():
    codec = cdr.MessageCodec("x/msg/Y", (("a", cdr.STRING), ("b", "float64")))
    for length in range(200):  # 200 string lengths: 200 layouts
        text = "x" * length
        assert codec.unpack(codec.pack(text, 1.5)) == (text, 1.5)
    assert len(codec._cache) == 64  # the documented bound, MAX_CACHED_LAYOUTS


def test_a_string_after_a_string_is_aligned_to_4():
    codec = cdr.MessageCodec("x/msg/Y", (("a", cdr.STRING), ("b", cdr.STRING)))
    # CDR: uint32 length 3, b"ab\0" (7 bytes so far), 1 byte of padding, uint32 length 2, b"c\0"
    data = codec.pack("ab", "c")
    assert data == b"\x00\x01\x00\x00" + struct.pack("<I", 3) + b"ab\0" + b"\0" \
        + struct.pack("<I", 2) + b"c\0"
    assert codec.unpack(data) == ("ab", "c")
