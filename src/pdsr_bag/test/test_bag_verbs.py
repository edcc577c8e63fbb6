"""The bag verbs' logic without DDS: ros2 bag convert by time range and topics against
hand-picked message lists, the player's window and topic selection, the recorder's topic
filter and parameter checks."""

from __future__ import annotations

import pytest
from pdsr_bag.bag_convert import load_output_options, main
from pdsr_bag.bag_io import BagError, BagMessage, BagReader, BagWriter, make_qos, make_typestore
from pdsr_bag.bag_player import playback_window, select_topics
from pdsr_bag.recorder_config import RecorderConfig, TopicFilter
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

STRING = "std_msgs/msg/String"
BASE_NS = 1_700_000_000 * 10**9
"""Log times since the epoch, as a recorder writes them [ns]."""
STEP_NS = 100_000_000
"""/a message i at BASE + i * 0.1 s, /b message i 0.05 s later."""
COUNT = 20


def source_bag(path):
    ts = make_typestore()
    with BagWriter(path, ts) as writer:
        writer.set_custom_data("pdsr_bag.parameters", '{"plant.torque_limit": 2.0}')
        a = writer.add_topic("/a", STRING, [make_qos(depth=7)])
        b = writer.add_topic("/b", STRING, [make_qos(reliable=False)])
        for i in range(COUNT):
            t = BASE_NS + i * STEP_NS
            writer.write(a, t, bytes(ts.serialize_cdr(ts.types[STRING](data=f"a{i}"), STRING)))
            writer.write(b, t + STEP_NS // 2,
                         bytes(ts.serialize_cdr(ts.types[STRING](data=f"b{i}"), STRING)))
    return path


def texts(bag) -> list[tuple[str, str]]:
    return [(m.topic, m.message.data) for m in BagReader(bag).messages()]


def write_options(path, bags: list[dict]) -> str:
    with path.open("w") as stream:
        YAML(typ="safe").dump({"output_bags": bags}, stream)
    return str(path)


def test_convert_cuts_by_time_and_topic(tmp_path):
    source = source_bag(tmp_path / "in")
    options = write_options(tmp_path / "out.yaml", [
        {"uri": str(tmp_path / "a_window"), "topics": ["/a"],
         "start_time_ns": BASE_NS + 5 * STEP_NS, "end_time_ns": BASE_NS + 10 * STEP_NS},
        {"uri": str(tmp_path / "tail"), "all_topics": True,
         "start_time_ns": BASE_NS + 17 * STEP_NS},
        {"uri": str(tmp_path / "b_head"), "regex": "b$", "end_time_ns": BASE_NS + STEP_NS},
    ])
    assert main(["-i", str(source), "-o", options]) == 0
    # Both ends included: a5 at 0.5 s ... a10 at 1.0 s.
    assert texts(tmp_path / "a_window") == [("/a", f"a{i}") for i in range(5, 11)]
    assert texts(tmp_path / "tail") == [item for i in (17, 18, 19)
                                        for item in (("/a", f"a{i}"), ("/b", f"b{i}"))]
    assert texts(tmp_path / "b_head") == [("/b", "b0")]  # b1 is at 0.15 s
    with Reader(tmp_path / "tail") as reader:  # rosbags reads the output, QoS kept
        assert reader.message_count == 6
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        assert qos["/a"].depth == 7 and qos["/b"].reliability.name == "BEST_EFFORT"
    assert BagReader(tmp_path / "a_window").custom_data["pdsr_bag.parameters"] == (
        '{"plant.torque_limit": 2.0}')


def test_convert_merges_inputs_in_time_order(tmp_path):
    first = source_bag(tmp_path / "one")
    ts = make_typestore()
    with BagWriter(tmp_path / "two", ts) as writer:
        c = writer.add_topic("/c", STRING, [make_qos()])
        writer.write(c, BASE_NS + STEP_NS // 4, bytes(ts.serialize_cdr(
            ts.types[STRING](data="c0"), STRING)))
    options = write_options(tmp_path / "o.yaml", [
        {"uri": str(tmp_path / "merged"), "all": True, "end_time_ns": BASE_NS + STEP_NS}])
    assert main(["-i", str(first), "-i", str(tmp_path / "two"), "mcap", "-o", options]) == 0
    assert texts(tmp_path / "merged") == [("/a", "a0"), ("/c", "c0"), ("/b", "b0"), ("/a", "a1")]


@pytest.mark.parametrize(("entry", "words"), [
    ({"uri": "x", "topics": ["/a"], "max_cache_size": 3}, "option 'max_cache_size' is not "
     "supported"),
    ({"topics": ["/a"]}, "uri (the output bag) is required"),
    ({"uri": "x"}, "no topic selected"),
    ({"uri": "x", "all_topics": True, "start_time_ns": 5, "end_time_ns": 4}, "is before"),
    ({"uri": "x", "all_topics": True, "storage_id": "sqlite3"}, "only mcap"),
    ({"uri": "x", "regex": "[a"}, "regex: bad regular expression"),
    ({"uri": "x", "all_topics": True, "max_bagfile_size": -1}, "must be >= 0"),
])
def test_bad_output_options_are_one_line(tmp_path, entry, words):
    path = write_options(tmp_path / "o.yaml", [entry])
    with pytest.raises(BagError) as error:
        load_output_options(tmp_path / "o.yaml", base=tmp_path)
    assert words in str(error.value) and "output_bags[0]" in str(error.value)
    assert "\n" not in str(error.value)
    source = source_bag(tmp_path / "in")
    assert main(["-i", str(source), "-o", path]) == 1


def test_convert_refuses_an_existing_output(tmp_path, capsys):
    source = source_bag(tmp_path / "in")
    options = write_options(tmp_path / "o.yaml", [{"uri": str(source), "all_topics": True}])
    assert main(["-i", str(source), "-o", options]) == 1
    assert "exists already" in capsys.readouterr().err


def message(t_ns: int, topic: str = "/a") -> BagMessage:
    return BagMessage(topic, STRING, t_ns, b"")


def test_playback_window_by_hand():
    items = [message(1000 + 10 * i) for i in range(10)]  # 1000, 1010, ..., 1090 ns
    times = [m.log_time_ns for m in playback_window(items, 20e-9, 30e-9)]
    assert times == [1020, 1030, 1040, 1050]
    assert [m.log_time_ns for m in playback_window(items, 85e-9)] == [1090]
    assert playback_window(items, 0.0, -1.0) == items
    # The window starts at the bag's start, not at the first message of the chosen topics.
    assert [m.log_time_ns for m in playback_window(items, 30e-9, 0.0, origin_ns=990)] == [1020]


def test_select_topics_by_hand():
    topics = ["/plant_state", "/rosout", "/slope_state", "/torque_command"]
    assert select_topics(topics, "state") == ["/plant_state", "/slope_state"]
    assert select_topics(topics, "", "^/(rosout|plant)") == ["/slope_state", "/torque_command"]
    assert select_topics(topics, "_state", "slope") == ["/plant_state"]


def test_recorder_topic_filter_by_hand():
    every = TopicFilter()
    assert every.wanted("/plant_state") and not every.wanted("/_hidden/x")
    chosen = TopicFilter(frozenset({"/a"}), regex="state$")
    assert chosen.wanted("/a") and chosen.wanted("/plant_state") and not chosen.wanted("/b")
    assert not chosen.wanted("/_private_state")  # hidden, though it matches
    minus = TopicFilter(exclude="rosout|parameter")
    assert minus.wanted("/plant_state") and not minus.wanted("/rosout")
    assert not minus.wanted("/parameter_events")
    assert TopicFilter(regex="^/a$").wanted("/a") and not TopicFilter(regex="^/a$").wanted("/ab")


@pytest.mark.parametrize(("values", "words"), [
    ({"regex": "(unclosed"}, "parameter 'bag.regex': bad regular expression"),
    ({"exclude_regex": "[z"}, "parameter 'bag.exclude_regex'"),
    ({"max_bag_size": -1}, "bag.max_bag_size"),
    ({"max_bag_duration": -0.5}, "bag.max_bag_duration"),
])
def test_recorder_config_refuses_bad_values(values, words):
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace("[", r"\[")):
        RecorderConfig(**values)
