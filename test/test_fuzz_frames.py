"""The fuzz corpus and random frames through the CDR codecs and the guard (no DDS).

The node side (the same corpus over DDS to every node) is test_fuzz_nodes.py. Here: the corpus
has >= 50 classes per message type and every frame it marks must-refuse is refused by the
receiver's guard (with and without rclpy's deserializer for other encapsulations); and a
property test (hypothesis, seeded) over >= 10 000 random frames per type: the codec raises
nothing but its one DecodeError, the guard nothing but BadFrameError.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from malformed_frames import SENTINEL_SEQ, padded, topic_corpus, valid_values
from pdsr_common.frame_guard import (
    PLANT_STATE_UNITS,
    SLOPE_STATE_UNITS,
    BadFrameError,
    ValueCheck,
    decode_frame,
)

from pdsr_common import cdr

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from rosgraph_msgs.msg import Clock  # noqa: E402

from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand  # noqa: E402

MIN_CLASSES = 50
RANDOM_FRAMES = 10_000
"""Random frames per message type in the property test (the issue's target)."""
FRAMES_PER_EXAMPLE = 10
"""Frames per hypothesis example: its per-example overhead, not the codec, was most of the
time with one frame each (100 s for the five types here, 2-core machine under load)."""
RECEIVERS = {
    # topic: (codec, message class, the units its receiver checks, checks stamps)
    "plant_state": (cdr.PLANT_STATE, PlantState, PLANT_STATE_UNITS, True),
    "torque_command": (cdr.TORQUE_COMMAND, TorqueCommand, {}, False),
    "slope_state": (cdr.SLOPE_STATE, SlopeState, SLOPE_STATE_UNITS, True),
    "/clock": (cdr.CLOCK, Clock, {}, True),
}
CODECS = [(cdr.PLANT_STATE, PlantState), (cdr.TORQUE_COMMAND, TorqueCommand),
          (cdr.SLOPE_STATE, SlopeState), (cdr.CONTROLLER_STATE, ControllerState),
          (cdr.CLOCK, Clock)]


def guard(topic: str, data: bytes, fallback: bool) -> tuple:
    """What the receiving node does with a frame of ``topic`` before using it."""
    codec, cls, units, check_stamp = RECEIVERS[topic]
    decoder = None
    if fallback:
        def decoder(raw: bytes) -> tuple:
            return codec.values_of(rclpy_serialization.deserialize_message(raw, cls))
    values = decode_frame(codec, data, decoder)
    if units or check_stamp:
        ValueCheck(codec, units)(values)
    return values


@pytest.mark.parametrize("topic", sorted(RECEIVERS))
def test_the_corpus_has_50_classes_and_every_must_refuse_frame_is_refused(topic):
    frames = topic_corpus(topic)
    assert len(frames) >= MIN_CLASSES
    refused = [(name, data) for name, data, must in frames if must]
    assert len(refused) >= 15  # the deterministic malformations, not only random bytes
    for name, data in refused:
        for fallback in (False, True):
            for received in (data, padded(data)):  # as sent, and as DDS delivers it
                with pytest.raises(BadFrameError):
                    guard(topic, received, fallback)
                    pytest.fail(f"{topic}: class {name} was not refused (fallback "
                                f"{fallback}, {len(received)} bytes)")
    # The corpus is fixed: generated twice, the same bytes.
    assert topic_corpus(topic) == frames


@pytest.mark.parametrize("topic", sorted(RECEIVERS))
def test_a_frame_that_may_decode_never_carries_the_sentinel_seq(topic):
    """So a node test can assert that no answer ever names SENTINEL_SEQ."""
    codec = RECEIVERS[topic][0]
    seq_fields = [i for i, name in enumerate(codec.names) if name.endswith("seq")]
    for name, data, must in topic_corpus(topic):
        if must or not seq_fields:
            continue
        for received in (data, padded(data)):
            try:
                values = guard(topic, received, fallback=True)
            except BadFrameError:
                continue
            assert all(values[i] != SENTINEL_SEQ for i in seq_fields), name


def frames_for(codec: cdr.MessageCodec):
    """Random frames: any bytes; the CDR header and random bytes; a valid frame with random
    bytes overwritten, cut or appended (most land on the codec's own path)."""
    valid = codec.pack(*valid_values(codec))
    mutated = st.tuples(st.integers(0, len(valid)), st.binary(max_size=16),
                        st.integers(0, len(valid))).map(
        lambda t: (valid[:t[0]] + t[1] + valid[t[0] + len(t[1]):])[:max(t[2], 4)])
    return st.one_of(st.binary(max_size=200),
                     st.binary(max_size=200).map(lambda b: cdr.ENCAPSULATION_CDR_LE + b),
                     mutated)


@pytest.mark.parametrize("codec, cls", CODECS, ids=[c.type_name for c, _ in CODECS])
def test_random_frames_raise_only_the_one_decode_error(codec, cls):
    seen = {"frames": 0, "decoded": 0}

    @settings(max_examples=RANDOM_FRAMES // FRAMES_PER_EXAMPLE, derandomize=True,
              deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(st.lists(frames_for(codec), min_size=FRAMES_PER_EXAMPLE,
                    max_size=FRAMES_PER_EXAMPLE))
    def check(frames: list[bytes]) -> None:
        for data in frames:
            one(data)

    def one(data: bytes) -> None:
        seen["frames"] += 1
        try:
            values = codec.unpack(data)
        except cdr.DecodeError:
            values = None
        if values is not None:
            seen["decoded"] += 1
            assert len(values) == len(codec.fields)
        try:
            decode_frame(codec, data, lambda raw: codec.values_of(
                rclpy_serialization.deserialize_message(raw, cls)))
        except BadFrameError:
            pass

    check()
    assert seen["frames"] >= RANDOM_FRAMES
    assert seen["decoded"] > 0  # the valid-frame mutations reach the decoding path
