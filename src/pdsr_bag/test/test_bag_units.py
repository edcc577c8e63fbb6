"""Small parts of bag_io checked by hand: the QoS conversion, the message search path, the
closing CRCs' fallback, the writer's and reader's counts (no ROS processes)."""

from __future__ import annotations

import zlib
from pathlib import Path

import pytest
from pdsr_bag.bag_io import (
    INFINITE_DURATION,
    BagError,
    BagReader,
    BagWriter,
    _DataCrc,
    _share_directories,
    ensure_type,
    make_qos,
    make_typestore,
    qos_from_profile,
    write_closing_crcs,
)
from rosbags.interfaces import (
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from test_bag_integrity import small_bag
from test_bag_io import COMMAND, PLANT, command_bytes, plant_bytes

REPO_ROOT = Path(__file__).resolve().parents[3]


def test_qos_from_profile_converts_durations_and_policies():
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=2, nanoseconds=250_000_000))
    qos = qos_from_profile(profile)
    assert qos.depth == 7 and qos.history == QosHistory.KEEP_LAST
    assert qos.reliability == QosReliability.BEST_EFFORT
    assert qos.durability == QosDurability.TRANSIENT_LOCAL
    assert qos.deadline == QosTime(2, 250_000_000)  # 2.25 s
    assert qos.lifespan == INFINITE_DURATION  # unset (0) is rosbag2's infinite


def test_make_qos_is_an_ordinary_ros_publisher_s_offer():
    from rclpy.qos import QoSProfile

    # rclpy's default: a ROS publisher follows the ROS naming conventions (the DDS topic
    # "rt/<name>"); rosbag2 replays a topic with True under its bare DDS name
    assert QoSProfile(depth=1).avoid_ros_namespace_conventions is False
    qos = make_qos(reliable=False, transient_local=True, depth=3)
    assert qos.avoid_ros_namespace_conventions is False
    assert qos.reliability == QosReliability.BEST_EFFORT
    assert qos.durability == QosDurability.TRANSIENT_LOCAL
    assert qos.depth == 3 and qos.history == QosHistory.KEEP_LAST
    assert make_qos(keep_all=True).history == QosHistory.KEEP_ALL
    # what Fast DDS resolves the system default liveliness to, with no deadline, lifespan or
    # lease (infinite)
    assert qos.liveliness == QosLiveliness.AUTOMATIC
    assert qos.deadline == qos.lifespan == qos.liveliness_lease_duration == INFINITE_DURATION
    defaults = make_qos()
    assert defaults.reliability == QosReliability.RELIABLE
    assert defaults.durability == QosDurability.VOLATILE


def test_message_definitions_are_also_found_in_this_source_tree():
    assert _share_directories("pdsr_msgs")[-1] == REPO_ROOT / "src" / "pdsr_msgs"
    assert _share_directories("no_such_package_here") == []


def test_closing_crcs_are_recomputed_from_the_file_when_the_running_crc_is_off(tmp_path):
    mcap = small_bag(tmp_path / "bag")
    data = mcap.read_bytes()
    footer_at = len(data) - 8 - 29
    summary_start = int.from_bytes(data[footer_at + 9:footer_at + 17], "little")
    zeroed = bytearray(data)  # both closing CRCs 0, as rosbags writes them
    zeroed[summary_start - 4:summary_start] = bytes(4)
    zeroed[footer_at + 25:footer_at + 29] = bytes(4)
    Path(mcap).write_bytes(bytes(zeroed))
    stale = _DataCrc(b"not this file")
    stale.add(1000, b"a write the running CRC did not see")
    assert not stale.valid
    write_closing_crcs(mcap, stale)
    fixed = mcap.read_bytes()
    assert fixed[summary_start - 4:summary_start] == \
        zlib.crc32(data[:summary_start - 13]).to_bytes(4, "little")
    assert fixed == data


def test_read_messages_yields_topic_type_time_and_message(tmp_path):
    from pdsr_bag.bag_io import read_messages

    mcap = small_bag(tmp_path / "bag", count=3, flush_every=2)
    items = list(read_messages(mcap.parent))
    # small_bag: step i writes /plant_state at i ms and /torque_command 1 ns later
    assert [(topic, time) for topic, _type, time, _m in items] == [
        ("/plant_state", 0), ("/torque_command", 1), ("/plant_state", 10**6),
        ("/torque_command", 10**6 + 1), ("/plant_state", 2 * 10**6),
        ("/torque_command", 2 * 10**6 + 1)]
    assert [m.seq for topic, _t, _time, m in items if topic == "/plant_state"] == [0, 1, 2]
    assert {kind for _topic, kind, _t, _m in items} == {"pdsr_msgs/msg/PlantState",
                                                        "pdsr_msgs/msg/TorqueCommand"}
    commands = list(read_messages(mcap.parent, ["/torque_command"]))
    assert [m.state_seq for _topic, _type, _time, m in commands] == [0, 1, 2]


def test_ensure_type_takes_the_short_type_name():
    from pdsr_bag.bag_io import ensure_type
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    assert ensure_type(typestore, "pdsr_msgs/TorqueCommand")
    assert "pdsr_msgs/msg/TorqueCommand" in typestore.fielddefs
    assert "pdsr_msgs/TorqueCommand" not in typestore.fielddefs
    assert not ensure_type(typestore, "pdsr_msgs/NoSuchType")


def test_metadata_yaml_is_written_in_block_style_as_rosbag2_writes_it(tmp_path):
    mcap = small_bag(tmp_path / "bag", count=3)
    text = (mcap.parent / "metadata.yaml").read_text()
    assert "duration:\n" in text and "nanoseconds:" in text
    assert "{" not in text.split("offered_qos_profiles")[0]  # no flow mappings


def test_read_all_groups_by_topic(tmp_path):
    from pdsr_bag.bag_io import BagReader

    mcap = small_bag(tmp_path / "bag", count=4, flush_every=3)
    grouped = BagReader(mcap).read_all()
    assert sorted(grouped) == ["/plant_state", "/torque_command"]
    assert [m.message.seq for m in grouped["/plant_state"]] == [0, 1, 2, 3]
    assert [m.message.state_seq for m in grouped["/torque_command"]] == [0, 1, 2, 3]


def test_a_writer_that_was_never_opened_is_not_open_and_refuses_topics(tmp_path):
    writer = BagWriter(tmp_path / "bag", make_typestore())
    assert writer.is_open is False
    with pytest.raises(BagError, match="not open"):
        writer.add_topic("/plant_state", PLANT, [make_qos()])
    assert not (tmp_path / "bag").exists()  # nothing written before open()


def test_the_writer_counts_each_topic_s_messages_while_open_and_after_close(tmp_path):
    ts = make_typestore()
    writer = BagWriter(tmp_path / "bag", ts)
    assert writer.message_counts() == {}
    with writer:
        plant = writer.add_topic("/plant_state", PLANT, [make_qos()])
        command = writer.add_topic("/torque_command", COMMAND, [make_qos()])
        assert writer.message_counts() == {"/plant_state": 0, "/torque_command": 0}
        for i in range(3):
            writer.write(plant, 10**6 * i, plant_bytes(ts, i))
        writer.write(command, 1, command_bytes(ts, 0))
        assert writer.message_counts() == {"/plant_state": 3, "/torque_command": 1}
    assert not writer.is_open
    assert writer.message_counts() == {"/plant_state": 3, "/torque_command": 1}


def test_undecodable_messages_are_counted_per_topic(tmp_path):
    # 4 good PlantStates, then the 3 shortest frames that cannot hold one (no header, a bare
    # encapsulation header, 20 bytes cutting the frame_id string), and 2 good TorqueCommands
    ts = make_typestore()
    good = plant_bytes(ts, 1)
    with BagWriter(tmp_path / "bag", ts) as writer:
        plant = writer.add_topic("/plant_state", PLANT, [make_qos()])
        command = writer.add_topic("/torque_command", COMMAND, [make_qos()])
        for i in range(4):
            writer.write(plant, 10**6 * i, plant_bytes(ts, i))
        for j, frame in enumerate((b"", b"\x00\x01\x00\x00", good[:20])):
            writer.write(plant, 10**7 + j, frame)
        for i in range(2):
            writer.write(command, 2 * 10**7 + i, command_bytes(ts, i))
    reader = BagReader(tmp_path / "bag")
    topics = [message.topic for message in reader.messages()]
    assert topics == ["/plant_state"] * 4 + ["/torque_command"] * 2
    assert reader.undecodable == {"/plant_state": 3}
    assert reader.warnings() == [f"{tmp_path / 'bag'}: 3 messages on /plant_state do not decode "
                                 "as pdsr_msgs/msg/PlantState: skipped"]
    assert reader.topics["/plant_state"].count == 7  # every record on the topic was read


def test_has_topic_and_flush_if_due_on_a_fresh_writer(tmp_path):
    ts = make_typestore()
    with BagWriter(tmp_path / "bag", ts) as writer:
        assert writer.has_topic("/plant_state") is False
        plant = writer.add_topic("/plant_state", PLANT, [make_qos()])
        assert writer.has_topic("/plant_state") is True
        assert writer.has_topic("/torque_command") is False
        for i in range(3):
            writer.write(plant, 10**6 * i, plant_bytes(ts, i))
        # not due an hour after the writer was made (it never flushed): the messages are still
        # in the open chunk, so a reader of the file (a killed recording) finds none
        writer.flush_if_due(3600.0)
        assert list(BagReader(tmp_path / "bag").messages()) == []
        writer.flush_if_due(0.0)  # due: the chunk is written and readable
        assert [m.topic for m in BagReader(tmp_path / "bag").messages()] == ["/plant_state"] * 3


def test_a_reader_before_its_first_read_has_nothing_to_report(tmp_path):
    reader = BagReader(small_bag(tmp_path / "bag", count=4, flush_every=2).parent)
    assert reader.topics == {} and reader.problems == [] and reader.undecodable == {}
    assert reader.warnings() == [] and reader.skipped_messages == 0
    assert sum(1 for _ in reader.messages()) == 8
    assert sorted(reader.topics) == ["/plant_state", "/torque_command"]


def test_ensure_type_takes_the_short_name_of_a_message_type():
    from rosbags.typesys import Stores, get_typestore

    # ROS 2 names an interface "pkg/Type" or "pkg/msg/Type"; the typestore keys the long form
    typestore = get_typestore(Stores.ROS2_JAZZY)
    assert "pdsr_msgs/msg/PlantState" not in typestore.fielddefs
    assert ensure_type(typestore, "pdsr_msgs/PlantState")
    assert "pdsr_msgs/msg/PlantState" in typestore.fielddefs
    assert not ensure_type(typestore, "pdsr_msgs/NoSuchType")


def test_a_metadata_yaml_that_is_not_rosbag2_s_is_refused_naming_it(tmp_path):
    for text in ("rosbag2_bagfile_information: 3\n", "other_tool: {version: 1}\n", "- a\n"):
        bag = tmp_path / f"bag{len(list(tmp_path.iterdir()))}"
        bag.mkdir()
        (bag / "metadata.yaml").write_text(text)
        with pytest.raises(BagError, match=f"{bag / 'metadata.yaml'}: not a rosbag2 metadata"):
            BagReader(bag)
