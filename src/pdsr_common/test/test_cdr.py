"""pdsr_common.cdr against rclpy's own serializer (the oracle): layouts, both directions, every
string length mod 8."""

from __future__ import annotations

import importlib
import math
import random
import struct

import pytest
import std_msgs.msg as std_msgs
from rcl_interfaces.msg import Log
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from pdsr_common import cdr, raw_messages
from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand

CODECS = [(cdr.PLANT_STATE, PlantState), (cdr.TORQUE_COMMAND, TorqueCommand),
          (cdr.SLOPE_STATE, SlopeState), (cdr.CONTROLLER_STATE, ControllerState),
          (cdr.CLOCK, Clock)]
OTHER_MESSAGES = [std_msgs.Bool, std_msgs.Int8, std_msgs.UInt8, std_msgs.Int16,
                  std_msgs.UInt16, std_msgs.Int32, std_msgs.UInt32, std_msgs.Int64,
                  std_msgs.UInt64, std_msgs.Float32, std_msgs.Float64, std_msgs.String, Log]
"""One message per field kind the codecs support (std_msgs' single-field messages), and
rcl_interfaces/Log: four strings, the first after a uint8 (aligned from offset 9 to 12)."""
STRING_LENGTHS = range(17)
"""String lengths 0..16: every length mod 8, twice (the alignment after a string repeats)."""
CDR_SIZES = {"boolean": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2, "int32": 4,
             "uint32": 4, "int64": 8, "uint64": 8, "float": 4, "double": 8}
"""Size = alignment of each primitive in plain CDR (the OMG CDR rules, written out here)."""
KINDS = {"boolean": "bool", "double": "float64", "float": "float32"}


def leaves(msg_class, prefix=()) -> list[tuple[str, str, tuple[str, ...]]]:
    """(name, ROS type, attribute path) of the message's primitive and string fields in
    declaration order, nested messages walked (the test's own walk of the generated class)."""
    found = []
    for name, kind in msg_class.get_fields_and_field_types().items():
        if "/" in kind:
            package, _, type_name = kind.partition("/")
            nested = getattr(importlib.import_module(f"{package}.msg"), type_name)
            found += leaves(nested, (*prefix, name))
        else:
            found.append((name, kind, (*prefix, name)))
    return found


def padding_positions(msg) -> set[int]:
    """Byte positions of the alignment padding in the serialized ``msg``: each primitive
    aligned to its size and a string's uint32 length to 4, relative to the end of the 4-byte
    encapsulation header."""
    padding: set[int] = set()
    position = 0
    for _name, kind, path in leaves(type(msg)):
        value = msg
        for attribute in path:
            value = getattr(value, attribute)
        alignment = 4 if kind == "string" else CDR_SIZES[kind]
        aligned = -(-position // alignment) * alignment
        padding.update(range(4 + position, 4 + aligned))
        position = aligned + (4 + len(value.encode()) + 1 if kind == "string"
                              else CDR_SIZES[kind])
    return padding


def random_value(kind: str, rng: random.Random):
    if kind == "float64":
        return rng.choice([rng.uniform(-1e3, 1e3), -0.0, 1e-300, math.inf])
    if kind == "float32":
        return rng.choice([0.5, -1.25, 2.0**100, 2.0**-20])  # exact in float32
    if kind == "bool":
        return rng.random() < 0.5
    if kind == cdr.STRING:
        return rng.choice(["tsmc", "smc", "x", "ünï"])
    bits = {"int8": 8, "uint8": 8, "int16": 16, "uint16": 16, "int32": 32, "uint32": 32,
            "int64": 64, "uint64": 64}[kind]
    if kind.startswith("u"):
        return rng.randint(0, 2**bits - 1)
    return rng.randint(-2**(bits - 1), 2**(bits - 1) - 1)


def random_message(msg_class, rng: random.Random, strings: dict[str, str]):
    """A message of random field values (``strings``: the value of these string fields) and
    its fields by name."""
    msg = msg_class()
    values = {}
    for name, kind, path in leaves(msg_class):
        kind = KINDS.get(kind, kind)
        value = strings.get(name, random_value(kind, rng))
        if kind == "uint32" and name == "nanosec":
            value = rng.randint(0, 999_999_999)
        target = msg
        for attribute in path[:-1]:
            target = getattr(target, attribute)
        setattr(target, path[-1], value)
        values[name] = value
    return msg, values


def string_cases(msg_class) -> list[dict[str, str]]:
    """Values of the message's string fields: each of them at every length of
    :data:`STRING_LENGTHS`, with the other (ControllerState's two) at every length too."""
    names = [name for name, kind, _path in leaves(msg_class) if kind == "string"]
    if not names:
        return [{}]
    cases = [{name: "a" * n for name in names} for n in STRING_LENGTHS]
    if len(names) == 2:
        cases += [{names[0]: "f" * i, names[1]: "c" * j}
                  for i in STRING_LENGTHS[:9] for j in STRING_LENGTHS[:9]]
    cases.append({name: "ünï" for name in names})  # 3 characters, 5 bytes
    return cases


def assert_same_bytes(ours: bytes, reference: bytes, msg) -> None:
    """``ours`` is rclpy's serialization byte for byte, except that its alignment padding,
    which Fast CDR leaves uninitialised, is zero in ``ours``. Fast CDR also pads a message of
    bounded size to a multiple of 4 bytes (std_msgs/Bool: 8 bytes, not 5; String: not
    padded), as a subscriber receives any message: that tail only for the std_msgs samples
    (the graph's messages are multiples of 4 bytes)."""
    tail = len(reference) - len(ours)
    if type(msg).__module__.startswith("std_msgs."):
        assert 0 <= tail < 4 and (tail == 0 or len(reference) % 4 == 0)
    else:
        assert tail == 0
    padding = padding_positions(msg)
    assert all(ours[i] == 0 for i in padding)
    differing = [i for i in range(len(ours)) if ours[i] != reference[i]]
    assert set(differing) <= padding, f"bytes {differing} differ outside the padding"


@pytest.mark.parametrize(("codec", "msg_class"), CODECS, ids=lambda c: getattr(c, "type_name", ""))
def test_layout_is_the_generated_message_s(codec, msg_class):
    assert codec.message_class is msg_class
    assert codec.type_name == f"{msg_class.__module__.split('.')[0]}/msg/{msg_class.__name__}"
    assert codec.fields == tuple((name, KINDS.get(kind, kind))
                                 for name, kind, _path in leaves(msg_class))
    assert codec.paths == tuple(path for _name, _kind, path in leaves(msg_class))
    assert codec.Fields._fields == codec.names


def test_the_layouts_flatten_header_and_stamp_as_the_msg_files_say():
    # TorqueCommand.msg: std_msgs/Header header, uint64 state_seq, float64 torque, float64
    # torque_unsaturated; Header: builtin_interfaces/Time stamp (int32 sec, uint32 nanosec),
    # string frame_id. Clock: builtin_interfaces/Time clock.
    assert cdr.TORQUE_COMMAND.fields == (
        ("sec", "int32"), ("nanosec", "uint32"), ("frame_id", "string"),
        ("state_seq", "uint64"), ("torque", "float64"), ("torque_unsaturated", "float64"))
    assert cdr.TORQUE_COMMAND.paths[:3] == (("header", "stamp", "sec"),
                                            ("header", "stamp", "nanosec"),
                                            ("header", "frame_id"))
    assert cdr.CLOCK.paths == (("clock", "sec"), ("clock", "nanosec"))
    assert cdr.CODECS == tuple(codec for codec, _cls in CODECS)


@pytest.mark.parametrize(("codec", "msg_class"),
                         [*CODECS, *((cdr.codec_for(cls), cls) for cls in OTHER_MESSAGES)],
                         ids=lambda c: getattr(c, "type_name", ""))
def test_encode_and_decode_agree_with_rclpy_at_every_string_length(codec, msg_class):
    rng = random.Random(7)
    for strings in string_cases(msg_class):
        for _ in range(3):
            msg, values = random_message(msg_class, rng, strings)
            reference = serialize_message(msg)
            ours = codec.encode(**values)
            assert_same_bytes(ours, reference, msg)
            assert codec.pack(*values.values()) == ours
            assert ours[:4] == cdr.ENCAPSULATION_CDR_LE
            assert deserialize_message(ours, msg_class) == msg
            decoded = codec.unpack(reference)
            assert decoded._asdict() == values
            assert codec.unpack(ours) == decoded
            assert codec.values_of(msg) == decoded
            assert codec.pack(*decoded) == ours  # zero padding: deterministic


def test_what_a_codec_cannot_hold_is_refused_at_generation():
    with pytest.raises(ValueError, match=r"std_msgs/msg/Byte\.data: field type 'octet'"):
        cdr.codec_for(std_msgs.Byte)
    with pytest.raises(ValueError, match=r"MultiArrayLayout\.dim: field type 'sequence<"):
        cdr.codec_for(std_msgs.Int32MultiArray)
    with pytest.raises(ValueError, match="without fields"):
        cdr.codec_for(std_msgs.Empty)
    with pytest.raises(ValueError, match="names repeat: sec"):
        cdr.MessageCodec("x/msg/Y", (("sec", "int32"), ("sec", "int32")))
    with pytest.raises(ValueError, match="'from' is not a Python parameter name"):
        cdr.MessageCodec("x/msg/Y", (("from", "int32"),))


def test_encode_names_every_field():
    with pytest.raises(TypeError, match="missing 1 required keyword-only argument: 'torque'"):
        cdr.TORQUE_COMMAND.encode(sec=1, nanosec=2, frame_id="", state_seq=3,
                                  torque_unsaturated=0.5)
    with pytest.raises(TypeError, match="unexpected keyword argument 'torq'"):
        cdr.TORQUE_COMMAND.encode(sec=1, nanosec=2, frame_id="", state_seq=3, torque=0.5,
                                  torque_unsaturated=0.5, torq=1.0)
    with pytest.raises(TypeError, match="positional"):
        cdr.CLOCK.encode(1, 2)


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
    assert raw_messages.unpack(cdr.TORQUE_COMMAND, big) == (1, 2, "", 3, 0.5, 0.25)
    data[:4] = b"\x00\x07\x00\x00"  # XCDR2 little endian (delimited)
    assert cdr.TORQUE_COMMAND.unpack(bytes(data)) is None


def test_bad_data_and_arguments_are_errors():
    data = cdr.PLANT_STATE.pack(1, 2, "", 3, *range(9), -1)
    with pytest.raises(ValueError, match="PlantState"):
        cdr.PLANT_STATE.unpack(data[:60])  # cut short
    with pytest.raises(ValueError, match="PlantState"):
        cdr.PLANT_STATE.unpack(data[:12] + struct.pack("<I", 10**6) + data[16:])
    with pytest.raises(TypeError, match="missing 1 required positional argument"):
        cdr.PLANT_STATE.pack(1, 2, "", 3, *range(9))
    with pytest.raises(ValueError, match="unknown field kind"):
        cdr.MessageCodec("x/msg/Y", (("a", "wstring"),))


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
    # the documented bound, MAX_CACHED_LAYOUTS, for each direction
    assert len(codec._encoders) == len(codec._decoders) == 64


def test_a_string_after_a_string_is_aligned_to_4():
    codec = cdr.MessageCodec("x/msg/Y", (("a", cdr.STRING), ("b", cdr.STRING)))
    # CDR: uint32 length 3, b"ab\0" (7 bytes so far), 1 byte of padding, uint32 length 2, b"c\0"
    data = codec.pack("ab", "c")
    assert data == b"\x00\x01\x00\x00" + struct.pack("<I", 3) + b"ab\0" + b"\0" \
        + struct.pack("<I", 2) + b"c\0"
    assert codec.unpack(data) == ("ab", "c")


def test_a_string_after_a_byte_is_aligned_to_4():
    codec = cdr.MessageCodec("x/msg/Y", (("a", "uint8"), ("b", cdr.STRING), ("c", "uint16")))
    # CDR: uint8 7, 3 bytes of padding, uint32 length 3, b"ab\0", uint16 aligned to 2 (offset
    # 11 -> 12)
    data = codec.encode(a=7, b="ab", c=513)
    assert data == b"\x00\x01\x00\x00" + b"\x07" + b"\0" * 3 + struct.pack("<I", 3) + b"ab\0" \
        + b"\0" + struct.pack("<H", 513)
    assert codec.unpack(data) == (7, "ab", 513)
