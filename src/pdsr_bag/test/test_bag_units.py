"""Small parts of bag_io checked by hand: the QoS conversion, the message search path, the
closing CRCs' fallback, the writer's and reader's counts (no ROS processes)."""

from __future__ import annotations

import re
import struct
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
from test_bag_integrity import chunk_layout, small_bag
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


# --------------------------------------------------------------- error paths and bookkeeping
# The facts: rosbag2's metadata.yaml v9 fields, the MCAP layout (files written by mcap's own
# Writer, read back by mcap's reader), CRC-32 by zlib, and hand-picked times and counts.


def mcap_file(path: Path, *, schema_encoding: str = "ros2msg", schema_text: bytes | None = None,
              message_encoding: str = "cdr", with_schema: bool = True,
              stray_channel: int | None = None) -> Path:
    """A bare .mcap of mcap's Writer: /torque_command with two TorqueCommands (CRCs on)."""
    from mcap.writer import Writer as McapWriter

    ts = make_typestore()
    msgdef, _ = ts.generate_msgdef(COMMAND, ros_version=2)
    text = msgdef.encode() if schema_text is None else schema_text
    with path.open("wb") as stream:
        writer = McapWriter(stream, enable_crcs=True, enable_data_crcs=True)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(COMMAND, schema_encoding, text) if with_schema else 0
        channel = writer.register_channel("/torque_command", message_encoding, schema)
        for i in range(2):
            writer.add_message(channel, log_time=100 + i, data=command_bytes(ts, i),
                               publish_time=100 + i)
        if stray_channel is not None:  # messages on a channel id no Channel record defines
            for i in range(3):
                writer.add_message(stray_channel, log_time=200 + i, data=b"x", publish_time=0)
        writer.finish()
    return path


def test_normalize_msgtype_gives_the_long_form_of_a_ros_2_interface_name():
    from pdsr_bag.bag_io import normalize_msgtype

    assert normalize_msgtype("pkg/Type") == "pkg/msg/Type"
    assert normalize_msgtype(" pkg/msg/Type \n") == "pkg/msg/Type"
    assert normalize_msgtype("pkg/srv/Type") == "pkg/srv/Type"
    assert normalize_msgtype("Type") == "Type"


def test_find_msg_text_reads_the_msg_file_of_the_package():
    from pdsr_bag.bag_io import find_msg_text

    source = (REPO_ROOT / "src" / "pdsr_msgs" / "msg" / "TorqueCommand.msg").read_text()
    assert find_msg_text("pdsr_msgs/TorqueCommand") == source
    assert find_msg_text("pdsr_msgs/msg/TorqueCommand") == source
    assert find_msg_text("pdsr_msgs/msg/NoSuchType") is None
    assert find_msg_text("no_such_package/msg/T") is None


def test_referenced_types_are_the_names_of_plain_array_and_sequence_fields():
    from pdsr_bag.bag_io import _referenced_types
    from rosbags.typesys import get_types_from_msg

    text = "other/A a\nother/B[3] b\nother/C[] c\nint32 d\nint32[4] e\nstring f\n"
    (_consts, fields), = get_types_from_msg(text, "pkg/msg/T").values()
    assert list(_referenced_types(fields)) == ["other/msg/A", "other/msg/B", "other/msg/C"]


def test_ensure_type_registers_the_types_a_message_uses_and_nothing_when_unknown():
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    before = set(typestore.fielddefs)
    assert not ensure_type(typestore, "pdsr_msgs/msg/NoSuchType")
    assert set(typestore.fielddefs) == before
    assert ensure_type(typestore, "std_msgs/msg/Header")  # known already: nothing to do
    assert set(typestore.fielddefs) == before
    assert ensure_type(typestore, PLANT)
    assert set(typestore.fielddefs) - before == {PLANT}  # Header and Time: in the store


def test_qos_from_profile_maps_unknown_policies_and_out_of_range_durations():
    from types import SimpleNamespace

    class Policy:
        def __init__(self, name: str) -> None:
            self.name = name

    def nanoseconds(value: int) -> SimpleNamespace:
        return SimpleNamespace(nanoseconds=value)

    profile = SimpleNamespace(history=Policy("weird"), depth="4", reliability=None,
                              durability=Policy("volatile"), deadline=nanoseconds(2**63 - 1),
                              lifespan=nanoseconds(-5), liveliness=Policy("manual_by_topic"),
                              liveliness_lease_duration=nanoseconds(1),
                              avoid_ros_namespace_conventions=1)
    qos = qos_from_profile(profile)
    assert qos.history == QosHistory.UNKNOWN  # no such policy name
    assert qos.reliability == QosReliability.UNKNOWN  # no name at all
    assert qos.durability == QosDurability.VOLATILE  # names are matched without case
    assert qos.liveliness == QosLiveliness.MANUAL_BY_TOPIC
    assert qos.depth == 4
    assert qos.deadline == INFINITE_DURATION  # rclpy's "infinite"
    assert qos.lifespan == INFINITE_DURATION  # negative: unset
    assert qos.liveliness_lease_duration == QosTime(0, 1)
    assert qos.avoid_ros_namespace_conventions is True
    assert INFINITE_DURATION == QosTime(9223372036, 854775807)  # (2**63 - 1) ns


def test_the_running_crc_is_the_crc_of_the_bytes_written_in_order():
    crc = _DataCrc(b"head")
    crc.add(4, b"abc")
    crc.add(7, b"defg")
    assert (crc.valid, crc.end, crc.value) == (True, 11, zlib.crc32(b"headabcdefg"))
    crc.add(12, b"x")  # one byte (offset 11) not seen
    assert crc.valid is False and crc.end == 13


def test_closing_crcs_need_a_data_end_record_before_the_summary(tmp_path):
    from pdsr_bag.mcap_scan import MAGIC

    header = struct.pack("<BQ", 0x01, 8) + struct.pack("<II", 0, 0)
    junk = b"\x00" * 13  # where DataEnd (opcode 0x0f, length 4, CRC) should be
    summary_start = len(MAGIC) + len(header) + len(junk)
    footer = struct.pack("<BQQQI", 0x02, 20, summary_start, 0, 0)
    path = tmp_path / "x.mcap"
    path.write_bytes(MAGIC + header + junk + footer + MAGIC)
    with pytest.raises(BagError, match=rf"{path}: no DataEnd record before the summary"):
        write_closing_crcs(path, _DataCrc(b""))


def test_the_writer_refuses_a_parent_that_is_not_a_directory_and_unknown_types(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagError, match=r"cannot create .*: .*file is not a directory"):
        BagWriter(tmp_path / "file" / "bag").open()
    with BagWriter(tmp_path / "bag", make_typestore()) as writer:
        with pytest.raises(BagError, match=r"unknown message type pdsr_msgs/msg/Nope for topic "
                           r"/x"):
            writer.add_topic("/x", "pdsr_msgs/Nope")
        connection = writer.add_topic("/t", COMMAND, [make_qos()])
        assert writer.connection("/t") is connection
        with pytest.raises(BagError, match=r"cannot add topic /t: "):
            writer.add_topic("/t", COMMAND, [make_qos()])
        assert writer.message_counts() == {"/t": 0}


def test_a_closed_writer_refuses_writes_and_flushes_and_closes_as_no_ops(tmp_path):
    ts = make_typestore()
    writer = BagWriter(tmp_path / "bag", ts)
    writer.open()
    connection = writer.add_topic("/t", COMMAND, [make_qos()])
    writer.write(connection, 5, command_bytes(ts, 0))
    writer.close()
    meta = (tmp_path / "bag" / "metadata.yaml").read_text()
    with pytest.raises(BagError, match="bag is not open"):
        writer.write(connection, 6, command_bytes(ts, 1))
    writer.flush()
    writer.flush_if_due(0.0)
    writer.close()
    assert (tmp_path / "bag" / "metadata.yaml").read_text() == meta
    assert writer.message_counts() == {"/t": 1}


def _metadata(bag: Path) -> dict:
    from ruamel.yaml import YAML

    return YAML(typ="safe").load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]


def test_the_provisional_metadata_is_a_rosbag2_v9_file_marked_incomplete(tmp_path):
    bag = tmp_path / "bag"
    ts = make_typestore()
    writer = BagWriter(bag, ts)
    writer.open()
    info = _metadata(bag)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag.mcap"]
    assert info["topics_with_message_count"] == []
    assert info["custom_data"] == {"pdsr_bag.complete": "false"}
    assert info["ros_distro"] == "jazzy" and info["message_count"] == 0
    assert info["duration"] == {"nanoseconds": 0}
    assert info["starting_time"] == {"nanoseconds_since_epoch": 0}
    connection = writer.add_topic("/t", COMMAND, [make_qos()])
    (entry,) = _metadata(bag)["topics_with_message_count"]
    assert entry["message_count"] == 0
    assert entry["topic_metadata"]["name"] == "/t"
    assert entry["topic_metadata"]["type"] == COMMAND
    assert entry["topic_metadata"]["serialization_format"] == "cdr"
    assert entry["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    writer.set_custom_data("run", 7)
    for time_ns in (500, 300, 900):  # out of order: start 300, end 900
        writer.write(connection, time_ns, command_bytes(ts, 0))
    writer.close()
    info = _metadata(bag)
    assert info["ros_distro"] == "jazzy"
    assert info["custom_data"]["run"] == "7"
    assert info["message_count"] == 3
    assert info["starting_time"] == {"nanoseconds_since_epoch": 300}
    assert info["duration"] == {"nanoseconds": 600}
    assert not list(bag.glob("*.tmp"))


def test_a_chunk_records_the_earliest_and_latest_log_time_of_its_messages(tmp_path):
    from mcap.reader import make_reader

    ts = make_typestore()
    with BagWriter(tmp_path / "bag", ts) as writer:
        connection = writer.add_topic("/t", COMMAND, [make_qos()])
        for time_ns in (50, 20, 70, 40):
            writer.write(connection, time_ns, command_bytes(ts, 0))
        writer.flush()
        for time_ns in (1000, 900):
            writer.write(connection, time_ns, command_bytes(ts, 0))
    with (tmp_path / "bag" / "bag.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert [(c.message_start_time, c.message_end_time) for c in summary.chunk_indexes] == \
        [(20, 70), (900, 1000)]
    assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == \
        (20, 1000)


def test_a_chunk_is_closed_once_its_records_pass_one_mebibyte(tmp_path):
    from mcap.reader import make_reader

    # each Message record: 9 bytes of prefix, 22 of fields, 300 000 of data; three are
    # 900 093 bytes (<= 2**20), the fourth takes the chunk to 1 200 124: it closes after it
    with BagWriter(tmp_path / "bag", make_typestore()) as writer:
        connection = writer.add_topic("/t", COMMAND, [make_qos()])
        for i in range(5):
            writer.write(connection, i, bytes([i]) * 300_000)
    mcap = tmp_path / "bag" / "bag.mcap"
    with mcap.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        sizes = [c.uncompressed_size for c in reader.get_summary().chunk_indexes]
        data = [m.data[:1] for _s, _c, m in reader.iter_messages()]
    assert [count for _start, _end, count in chunk_layout(mcap)] == [4, 1]
    assert sizes[1] == 300_031  # the first chunk also holds the Schema and Channel records
    assert data == [bytes([i]) for i in range(5)]


def test_set_ros_distro_rewrites_only_a_different_distro(tmp_path):
    from pdsr_bag.bag_io import set_ros_distro, write_metadata

    path = tmp_path / "metadata.yaml"
    write_metadata(path, {"version": 9, "ros_distro": "rosbags"})
    set_ros_distro(path)
    assert _metadata(tmp_path) == {"version": 9, "ros_distro": "jazzy"}
    set_ros_distro(path, "humble")
    assert _metadata(tmp_path)["ros_distro"] == "humble"
    inode = path.stat().st_ino  # write_metadata renames a new file over it: a new inode
    set_ros_distro(path, "humble")
    assert path.stat().st_ino == inode


def test_locate_bag_finds_the_files_and_refuses_what_is_not_a_bag(tmp_path):
    from pdsr_bag.bag_io import locate_bag, write_metadata

    with pytest.raises(BagError, match=rf"{tmp_path / 'nope'}: no such bag"):
        locate_bag(tmp_path / "nope")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match=rf"{empty}: not a bag \(no metadata.yaml and no .mcap"):
        locate_bag(empty)
    bare = mcap_file(empty / "a.mcap")
    assert locate_bag(empty).mcap_paths == [bare] and locate_bag(empty).metadata is None
    assert locate_bag(bare).mcap_paths == [bare]
    write_metadata(empty / "metadata.yaml", {"storage_identifier": "sqlite3"})
    with pytest.raises(BagError, match=rf"{empty}: storage 'sqlite3' is not supported"):
        locate_bag(empty)
    write_metadata(empty / "metadata.yaml", {"storage_identifier": "mcap",
                                             "relative_file_paths": [],
                                             "custom_data": {"k": 5}})
    info = locate_bag(empty)
    assert info.mcap_paths == [bare] and info.custom_data == {"k": "5"}
    write_metadata(empty / "metadata.yaml", {"storage_identifier": "mcap",
                                             "relative_file_paths": ["b.mcap"],
                                             "custom_data": "not a mapping"})
    with pytest.raises(BagError, match=rf"{empty}: bag file b.mcap is missing"):
        locate_bag(empty)
    (empty / "b.mcap").write_bytes(bare.read_bytes())
    info = locate_bag(empty)
    assert info.mcap_paths == [empty / "b.mcap"] and info.custom_data == {}
    write_metadata(empty / "metadata.yaml", {"relative_file_paths": ["a.mcap"]})
    with pytest.raises(BagError, match="storage '' is not supported"):
        locate_bag(empty)


@pytest.mark.parametrize(("data", "why"), [
    (b"", "empty file (truncated before the MCAP header)"),
    (b"\x89MCA", "truncated inside the MCAP magic"),
    (b"\x89MCAP0\r\x00", "not an MCAP file (bad magic)"),
    (b"PK\x03\x04 a zip file", "not an MCAP file (bad magic)"),
])
def test_the_reader_names_why_a_file_is_not_mcap(tmp_path, data, why):
    path = tmp_path / "x.mcap"
    path.write_bytes(data)
    with pytest.raises(BagError, match=rf"^{path}: {re.escape(why)}$"):
        BagReader(path)


def test_a_file_cut_inside_the_header_is_refused_and_a_killed_one_on_request(tmp_path):
    good = mcap_file(tmp_path / "good.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good[:8 + 9 + 3])  # magic, Header prefix, 3 bytes of its 14-byte body
    with pytest.raises(BagError, match=rf"^{cut}: truncated inside the MCAP header$"):
        list(BagReader(cut).messages())
    ts = make_typestore()
    bag = tmp_path / "bag"
    writer = BagWriter(bag, ts)
    writer.open()
    connection = writer.add_topic("/t", COMMAND, [make_qos()])
    writer.write(connection, 1, command_bytes(ts, 0))
    writer.flush()  # the recorder is "killed" here: no close
    reader = BagReader(bag)
    assert len(list(reader.messages())) == 1 and reader.truncated
    strict = BagReader(bag, allow_truncated=False)
    with pytest.raises(BagError, match=rf"^{bag / 'bag.mcap'}: truncated MCAP file \(no footer\); "
                       "the recording did not close$"):
        list(strict.messages())
    writer.close()


def test_schemas_that_are_not_ros_2_are_refused_naming_file_and_type(tmp_path):
    path = mcap_file(tmp_path / "proto.mcap", schema_encoding="protobuf")
    with pytest.raises(BagError, match=rf"^{path}: schema encoding 'protobuf' of {COMMAND} is "
                       "not ROS 2$"):
        list(BagReader(path).messages())
    path = mcap_file(tmp_path / "garbled.mcap", schema_text=b"int32 a b c d\n%%%")
    with pytest.raises(BagError, match=rf"^{path}: cannot parse the schema of {COMMAND}: "):
        list(BagReader(path).messages())
    path = mcap_file(tmp_path / "noschema.mcap", with_schema=False)
    with pytest.raises(BagError, match=rf"^{path}: topic /torque_command has no schema \(not a "
                       "ROS 2 bag\\)$"):
        list(BagReader(path).messages())
    path = mcap_file(tmp_path / "cbor.mcap", message_encoding="cbor")
    with pytest.raises(BagError, match=rf"^{path}: topic /torque_command is encoded as 'cbor', "
                       "not ROS 2 cdr$"):
        list(BagReader(path).messages())


def test_an_idl_schema_is_read_as_ros2idl(tmp_path):
    idl = b"""module pdsr_test { module msg {
  struct Pair { int32 a; double b; };
}; };
"""
    from mcap.writer import Writer as McapWriter

    path = tmp_path / "idl.mcap"
    with path.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("pdsr_test/msg/Pair", "ros2idl", idl)
        channel = writer.register_channel("/pair", "cdr", schema)
        # CDR little endian: encapsulation 00 01 00 00, int32 7, 4 bytes padding, double 2.5
        data = b"\x00\x01\x00\x00" + struct.pack("<i4xd", 7, 2.5)
        writer.add_message(channel, log_time=1, data=data, publish_time=1)
        writer.finish()
    (item,) = BagReader(path).messages()
    assert (item.topic, item.msgtype) == ("/pair", "pdsr_test/msg/Pair")
    assert (item.message.a, item.message.b) == (7, 2.5)


def test_messages_on_a_channel_never_defined_are_counted_and_named(tmp_path):
    path = mcap_file(tmp_path / "stray.mcap", stray_channel=9)
    reader = BagReader(path)
    assert [m.log_time_ns for m in reader.messages()] == [100, 101]
    assert reader.skipped_messages == 3
    assert reader.warnings() == [f"{path}: 3 messages on channel 9, which the file never "
                                 "defines: skipped"]
    assert reader.corrupted_chunks == 0 and not reader.truncated


def test_a_second_read_starts_its_counts_afresh_and_filters_by_topic(tmp_path):
    path = mcap_file(tmp_path / "stray.mcap", stray_channel=9)
    reader = BagReader(path)
    list(reader.messages())
    assert list(reader.messages(["/other"])) == []
    assert reader.topics["/torque_command"].count == 2  # counted, though not wanted
    assert reader.skipped_messages == 3 and len(reader.problems) == 1
    raw = list(reader.messages(raw=True))
    assert [m.message for m in raw] == [command_bytes(make_typestore(), i) for i in range(2)]


def test_one_undecodable_message_is_worded_in_the_singular(tmp_path, capsys):
    from pdsr_bag.bag_io import print_warnings

    ts = make_typestore()
    with BagWriter(tmp_path / "bag", ts) as writer:
        connection = writer.add_topic("/t", COMMAND, [make_qos()])
        writer.write(connection, 1, b"\x00\x01")
        writer.write(connection, 2, command_bytes(ts, 0))
    reader = BagReader(tmp_path / "bag")
    assert len(list(reader.messages(raw=True))) == 2  # raw: not decoded, not checked
    assert reader.undecodable == {}
    assert len(list(reader.messages(raw=True, validate=True))) == 1
    assert reader.undecodable == {"/t": 1}
    print_warnings(reader, "tool")
    assert capsys.readouterr().err == (f"tool: warning: {tmp_path / 'bag'}: 1 message on /t do "
                                       f"not decode as {COMMAND}: skipped\n")


def test_message_counts_of_a_bag_count_every_record_per_topic(tmp_path):
    from pdsr_bag.bag_io import message_counts

    mcap = small_bag(tmp_path / "bag", count=5, flush_every=2)
    assert message_counts(mcap.parent) == {"/plant_state": 5, "/torque_command": 5}
    assert message_counts(mcap_file(tmp_path / "x.mcap")) == {"/torque_command": 2}


def test_an_empty_or_unreadable_file_is_one_error_naming_it(tmp_path):
    from pdsr_bag.bag_io import _map_file

    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    buf, close = _map_file(empty)
    assert buf == b""
    close()
    with pytest.raises(BagError, match=rf"^{tmp_path / 'none.mcap'}: cannot read \("):
        _map_file(tmp_path / "none.mcap")


def test_a_flush_with_nothing_pending_writes_no_chunk_and_extra_types_are_registered(tmp_path):
    from mcap.reader import make_reader

    ts = make_typestore(["geometry_msgs/Point"])
    assert "geometry_msgs/msg/Point" in ts.fielddefs
    assert PLANT in ts.fielddefs and COMMAND in ts.fielddefs  # the project's, always
    with BagWriter(tmp_path / "bag", ts) as writer:
        connection = writer.add_topic("/t", COMMAND, [make_qos()])
        writer.write(connection, 1, command_bytes(ts, 0))
        writer.flush()
        writer.flush()  # nothing written since: no empty chunk
    with (tmp_path / "bag" / "bag.mcap").open("rb") as stream:
        assert len(make_reader(stream).get_summary().chunk_indexes) == 1
    reader = BagReader(tmp_path / "bag")
    assert reader.custom_data == {}  # the provisional "pdsr_bag.complete: false" is gone
