"""pdsr_common.frame_guard: decoding under the guard, plausibility, counting (no ROS)."""

from __future__ import annotations

import math
import struct

import pytest
from pdsr_common.frame_guard import (
    PLANT_STATE_UNITS,
    PLAUSIBLE_MAGNITUDE,
    SLOPE_STATE_UNITS,
    BadFrameError,
    BadFrameLog,
    ValueCheck,
    check_values,
    decode_frame,
    implausible,
)

from pdsr_common import cdr

STATE_VALUES = (1, 2, "", 3, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 2)
"""sec, nanosec, frame_id, seq, theta ... x, applied_torque, applied_state_seq of a valid
PlantState."""


def state(**changes: object) -> tuple:
    names = cdr.PLANT_STATE.names
    values = list(STATE_VALUES)
    for name, value in changes.items():
        values[names.index(name)] = value
    return tuple(values)


def test_a_valid_frame_decodes_to_its_values():
    data = cdr.PLANT_STATE.pack(*STATE_VALUES)
    assert decode_frame(cdr.PLANT_STATE, data) == STATE_VALUES
    assert decode_frame(cdr.PLANT_STATE, memoryview(data)) == STATE_VALUES


@pytest.mark.parametrize("data, reason", [
    (b"", "0 bytes: shorter than the 4-byte"),
    (b"\x00\x01", "2 bytes: shorter than the 4-byte"),
    (b"\x00\x01\x00\x00", "not a serialized pdsr_msgs/msg/PlantState"),
    # frame_id length 0xffffffff: far past the end of the data
    (b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 0xFFFFFFFF) + bytes(100),
     "not a serialized"),
    # frame_id of length 2 without its NUL
    (b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 2) + b"ab" + bytes(100), "without NUL"),
    # invalid UTF-8 in frame_id
    (b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 3) + b"\xff\xfe\x00" + bytes(100),
     "string 'frame_id' is not UTF-8"),
])
def test_frames_that_do_not_decode_raise_the_one_error_with_a_reason(data, reason):
    with pytest.raises(BadFrameError, match=reason):
        decode_frame(cdr.PLANT_STATE, data)


def test_a_truncated_frame_is_refused_at_every_length():
    data = cdr.PLANT_STATE.pack(*STATE_VALUES)
    for length in range(len(data)):
        with pytest.raises(BadFrameError):
            decode_frame(cdr.PLANT_STATE, data[:length])


def test_another_encapsulation_goes_to_the_fallback_and_its_errors_become_bad_frames():
    big_endian = b"\x00\x00\x00\x00" + bytes(60)
    with pytest.raises(BadFrameError, match=r"encapsulation 00 00 00 00 is not little-endian"):
        decode_frame(cdr.PLANT_STATE, big_endian)
    assert decode_frame(cdr.PLANT_STATE, big_endian, lambda data: ("decoded", len(data))) == (
        "decoded", 64)

    def crashing(_data: bytes) -> tuple:
        raise RuntimeError("Fast CDR exception\nsecond line")

    with pytest.raises(BadFrameError, match=r"\(encapsulation 00 00 00 00\): Fast CDR exception$"):
        decode_frame(cdr.PLANT_STATE, big_endian, crashing)


def test_implausible():
    assert not implausible(0.0) and not implausible(-PLAUSIBLE_MAGNITUDE)
    assert implausible(math.nextafter(PLAUSIBLE_MAGNITUDE, math.inf))
    assert implausible(math.inf) and implausible(-math.inf) and implausible(math.nan)
    assert not implausible(math.nan, allow_nan=True)
    assert implausible(math.inf, allow_nan=True)
    assert implausible("1.0") and implausible(None)


def test_the_issue_s_1e308_gets_a_reason_a_user_understands():
    with pytest.raises(BadFrameError) as caught:
        check_values(cdr.PLANT_STATE, state(theta_dot=1e308), PLANT_STATE_UNITS)
    assert str(caught.value) == ("theta_dot = 1e+308 rad/s is not finite/plausible "
                                 "(|theta_dot| <= 1e+06 expected)")


@pytest.mark.parametrize("name", ["theta", "theta_dot", "alpha", "alpha_dot", "alpha_ddot",
                                  "phi", "phi_dot"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e300, -2e6])
def test_every_used_state_value_is_checked(name, value):
    check = ValueCheck(cdr.PLANT_STATE, PLANT_STATE_UNITS)
    with pytest.raises(BadFrameError, match=f"^{name} = "):
        check(state(**{name: value}))


def test_limits_and_the_exceptions_to_them():
    check = ValueCheck(cdr.PLANT_STATE, PLANT_STATE_UNITS)
    check(state(theta=PLAUSIBLE_MAGNITUDE, phi=-PLAUSIBLE_MAGNITUDE))  # the bound is allowed
    check(state(x=1e300))  # x is not used by the controller
    check(state(applied_torque=math.nan))  # NaN: "not known" (docs/driver-contract.md)
    with pytest.raises(BadFrameError, match=r"^applied_torque = inf is not finite"):
        check(state(applied_torque=math.inf))
    check(state(nanosec=999_999_999))
    with pytest.raises(BadFrameError, match=r"^stamp nanosec = 1000000000 is not below 1e9"):
        check(state(nanosec=1_000_000_000))
    with pytest.raises(BadFrameError, match=r"^theta = 'a'"):
        check(state(theta="a"))


def test_slope_and_clock_checks():
    slope = ValueCheck(cdr.SLOPE_STATE, SLOPE_STATE_UNITS)
    slope((0, 0, "", 0.1, 0.0, 0.0))
    with pytest.raises(BadFrameError, match=r"^alpha_ddot = nan rad/s\^2"):
        slope((0, 0, "", 0.1, 0.0, math.nan))
    alpha_only = ValueCheck(cdr.SLOPE_STATE, {"alpha": "rad"})  # one checked field
    alpha_only((0, 0, "", 0.1, math.nan, math.inf))
    with pytest.raises(BadFrameError, match=r"^alpha = inf rad"):
        alpha_only((0, 0, "", math.inf, 0.0, 0.0))
    clock = ValueCheck(cdr.CLOCK, {})
    clock((5, 0))
    with pytest.raises(BadFrameError, match="nanosec"):
        clock((5, 4_000_000_000))


def test_the_log_counts_per_topic_and_publisher_and_throttles_per_topic():
    log = BadFrameLog(throttle_s=1.0)
    first = log.record("plant_state", "/intruder", "too short", 10.0)
    assert first == ("bad frame on plant_state from /intruder ignored (1 from it, 1 in all): "
                     "too short")
    assert log.record("plant_state", "/intruder", "too short", 10.5) is None  # throttled
    assert log.record("plant_state", "", "x", 10.6) is None
    # another topic has its own throttle
    assert log.record("/clock", "/plant_node", "y", 10.7) is not None
    line = log.record("plant_state", "/intruder", "z", 11.0)
    assert line == ("bad frame on plant_state from /intruder ignored (3 from it, 5 in all, "
                    "2 more since the last line): z")
    assert log.total == 5
    assert log.by_source == {("plant_state", "/intruder"): 3,
                             ("plant_state", "(unknown publisher)"): 1,
                             ("/clock", "/plant_node"): 1}
    assert log.take_period() == (5, "/clock from /plant_node: 1, plant_state from "
                                    "(unknown publisher): 1, plant_state from /intruder: 3")
    assert log.take_period() == (0, "")  # a new period
    values = dict(log.values())
    assert values["bad_frames"] == 5 and values["last_bad_frame"] == "plant_state: z"
