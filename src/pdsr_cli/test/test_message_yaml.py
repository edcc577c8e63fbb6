"""ros2 topic echo's text and ros2 topic hz's numbers, without processes."""

from __future__ import annotations

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from pdsr_cli.message_yaml import format_echo, get_field, message_to_yaml
from pdsr_cli.rate import RateWindow

from pdsr_msgs.msg import PlantState


def test_flat_message_is_yaml_in_declaration_order():
    # builtin_interfaces/Time declares sec, then nanosec.
    assert message_to_yaml(Time(sec=3, nanosec=7)) == "sec: 3\nnanosec: 7\n"


def test_nested_message_round_trips_through_yaml():
    state = PlantState(seq=12, theta=0.25, x=-1.5)
    state.header.stamp = Time(sec=1, nanosec=500)
    state.header.frame_id = "plane"
    text = message_to_yaml(state)
    loaded = yaml.safe_load(text)
    assert loaded["header"] == {"stamp": {"sec": 1, "nanosec": 500}, "frame_id": "plane"}
    assert loaded["seq"] == 12 and loaded["theta"] == 0.25 and loaded["x"] == -1.5
    # The first keys appear in the .msg's order: header before seq before theta.
    assert text.index("header:") < text.index("seq:") < text.index("theta:")


def test_sequences_of_messages_become_block_lists():
    array = DiagnosticArray(status=[DiagnosticStatus(name="a", values=[KeyValue(key="k",
                                                                              value="v")])])
    loaded = yaml.safe_load(message_to_yaml(array))
    assert loaded["status"][0]["name"] == "a"
    assert loaded["status"][0]["values"] == [{"key": "k", "value": "v"}]


def test_echo_record_ends_in_separator_and_field_is_raw():
    state = PlantState(seq=51)
    assert format_echo(state, ["seq"]) == "51\n---\n"
    assert format_echo(state, ["header", "stamp"]) == "sec: 0\nnanosec: 0\n---\n"
    assert format_echo(Time(sec=2)).endswith("\n---\n")


def test_unknown_field_names_the_fields_that_exist():
    with pytest.raises(ValueError, match=r"has no field 'nope'.*seq"):
        get_field(PlantState(), ["nope"])
    with pytest.raises(ValueError, match="not a message"):
        get_field(PlantState(), ["seq", "deeper"])


def test_rate_window_statistics_by_hand():
    window = RateWindow()
    for t in (10.0, 10.1, 10.3):  # intervals 0.1 and 0.2 s
        window.add(t)
    stats = window.stats()
    # mean 0.15 s -> 6.667 Hz; population std of (0.1, 0.2) about 0.15 is 0.05 s
    assert stats.rate_hz == pytest.approx(1 / 0.15)
    assert stats.min_s == pytest.approx(0.1) and stats.max_s == pytest.approx(0.2)
    assert stats.std_dev_s == pytest.approx(0.05)
    assert stats.window == 2
    assert stats.format() == ("average rate: 6.667\n\tmin: 0.100s max: 0.200s std dev: "
                              "0.05000s window: 2")
    assert window.stats() is None  # nothing new since


def test_rate_window_keeps_only_the_last_intervals():
    window = RateWindow(window=2)
    for t in (0.0, 1.0, 1.5, 2.0):  # intervals 1.0, 0.5, 0.5: the window keeps 0.5, 0.5
        window.add(t)
    assert window.stats().rate_hz == pytest.approx(2.0)
    with pytest.raises(ValueError):
        RateWindow(window=0)


def test_rate_window_restarts_when_time_goes_back():
    window = RateWindow()
    for t in (5.0, 6.0, 1.0, 1.25):  # back to 1.0: only the 0.25 s interval counts
        window.add(t)
    assert window.stats().rate_hz == pytest.approx(4.0)
    assert window.stats() is None


def test_pub_values_fill_nested_fields_and_arrays():
    from pdsr_cli.message_yaml import set_message_fields

    state = PlantState()
    set_message_fields(state, yaml.safe_load(
        "{seq: 7, theta: 1, header: {frame_id: plane, stamp: {sec: 4}}}"))
    assert (state.seq, state.theta, state.header.frame_id, state.header.stamp.sec) == (
        7, 1.0, "plane", 4)
    assert isinstance(state.theta, float)  # a YAML integer for a double
    array = DiagnosticArray()
    set_message_fields(array, {"status": [{"name": "a", "values": [{"key": "k", "value": "v"}]},
                                          {"name": "b", "level": b"\x02"[0]}]})
    assert [s.name for s in array.status] == ["a", "b"]
    assert array.status[0].values[0].key == "k" and array.status[1].level == b"\x02"


@pytest.mark.parametrize(("values", "words"), [
    ({"nope": 1}, "has no field 'nope'"),
    ({"seq": "a"}, "'seq' (uint64): 'a' is not an integer"),
    ({"seq": -1}, "-1 is outside [0, 18446744073709551615]"),
    ({"theta": "x"}, "'theta' (double): 'x' is not a number"),
    ({"theta": [1.0]}, "is a list, not one value"),
    ({"header": 3}, "field 'header' must be a mapping"),
    ({"header": {"frame_id": 5}}, "'header.frame_id' (string): 5 is not a string"),
    ({"header": {"stamp": {"sec": 2**31}}}, "'header.stamp.sec' (int32): 2147483648 is outside"),
])
def test_pub_values_refused_name_the_field(values, words):
    from pdsr_cli.message_yaml import set_message_fields

    with pytest.raises(ValueError) as error:
        set_message_fields(PlantState(), values)
    assert words in str(error.value) and "\n" not in str(error.value)


def test_truncation_keeps_the_first_elements_and_characters_as_ros2cli():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
    from pdsr_cli.message_yaml import to_plain
    from std_msgs.msg import Float64MultiArray

    status = DiagnosticStatus(name="abcdefgh", message="ab",
                              values=[KeyValue(key=f"k{i}", value="v") for i in range(5)])
    assert to_plain(status, 3) == {
        "level": [0], "name": "abc...", "message": "ab",
        "hardware_id": "", "values": [{"key": "k0", "value": "v"}, {"key": "k1", "value": "v"},
                                      {"key": "k2", "value": "v"}, "..."]}
    array = Float64MultiArray(data=[float(i) for i in range(10)])
    assert to_plain(array, 4)["data"] == [0.0, 1.0, 2.0, 3.0, "..."]
    assert to_plain(array, 10)["data"] == [float(i) for i in range(10)]  # not longer: whole
    assert to_plain(array)["data"] == [float(i) for i in range(10)]  # None: everything


def test_truncated_formatting_work_does_not_grow_with_the_message(monkeypatch):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from pdsr_cli import message_yaml

    calls = {"n": 0}
    original = message_yaml.to_plain

    def counting(value, truncate_length=None):
        calls["n"] += 1
        return original(value, truncate_length)

    monkeypatch.setattr(message_yaml, "to_plain", counting)

    def conversions(statuses: int) -> int:
        calls["n"] = 0
        message = DiagnosticArray(status=[DiagnosticStatus(name="x" * 10 * statuses)
                                          for _ in range(statuses)])
        message_yaml.format_echo(message, truncate_length=5)
        return calls["n"]

    assert conversions(10) == conversions(10000) > 0


def test_rate_window_holds_at_most_its_window_however_many_samples_came():
    window = RateWindow(window=100)
    times = [0.001 * k + (0.0004 if k % 3 == 0 else 0.0) for k in range(100_000)]
    for t in times:
        window.add(t)
    assert len(window._intervals) == 100  # the bound: memory, and the statistics' work
    last = [b - a for a, b in zip(times[-101:-1], times[-100:], strict=True)]
    stats = window.stats()
    assert stats.window == 100
    assert stats.rate_hz == pytest.approx(100 / sum(last))
    assert (stats.min_s, stats.max_s) == (pytest.approx(min(last)), pytest.approx(max(last)))
