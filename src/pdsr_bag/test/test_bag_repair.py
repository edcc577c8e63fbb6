"""bag_reindex, bag_info and chunk compression on bags written here (no ROS processes).

A killed recording is simulated exactly: the bag directory is copied while the writer is still
open (after a flush), as a SIGKILL would leave it, optionally with a record cut short."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader
from pdsr_bag.bag_info import format_seconds, format_size, format_summary, summarize
from pdsr_bag.bag_io import BagError, BagReader, BagWriter, make_qos, make_typestore
from pdsr_bag.bag_reindex import reindex
from pdsr_bag.bag_reindex import run as reindex_cli
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML
from test_bag_io import PLANT, plant_bytes

PERIOD_NS = 1_000_000  # 1 kHz log times


def killed_copy(tmp_path: Path, flushed: int, unflushed: int, compression: str = "none",
                cut_bytes: int = 0) -> Path:
    """A copy of a bag as a SIGKILL after ``flushed`` flushed messages leaves it.

    ``unflushed`` more messages are written into the pending chunk (never on disk); with
    ``cut_bytes`` > 0 a further flushed chunk is copied only up to that many of its bytes (a
    kill in the middle of writing it)."""
    ts = make_typestore()
    source = tmp_path / "recording"
    writer = BagWriter(source, ts, compression=compression)
    writer.open()
    connection = writer.add_topic("/plant_state", PLANT, [make_qos(depth=1000)])
    for i in range(flushed):
        writer.write(connection, PERIOD_NS * i, plant_bytes(ts, i))
        if i % 97 == 96:
            writer.flush()
    writer.flush()
    copy = tmp_path / "killed"
    shutil.copytree(source, copy)
    for i in range(flushed, flushed + unflushed):
        writer.write(connection, PERIOD_NS * i, plant_bytes(ts, i))
    if cut_bytes:
        before = writer.mcap_path.stat().st_size
        writer.flush()
        with writer.mcap_path.open("rb") as stream:
            stream.seek(before)
            tail = stream.read(cut_bytes)
        assert len(tail) == cut_bytes  # the cut is inside the new chunk
        with (copy / "recording.mcap").open("ab") as out:
            out.write(tail)
    writer.close()
    return copy


@pytest.fixture
def killed(tmp_path):
    return killed_copy(tmp_path, flushed=500, unflushed=40)


def seqs_and_times(path: Path) -> tuple[list[int], list[int]]:
    reader = BagReader(path, allow_truncated=False)
    items = list(reader.messages())
    return [m.message.seq for m in items], [m.log_time_ns for m in items]


def test_killed_bag_is_unindexed_before_reindex(killed):
    with pytest.raises(BagError, match="truncated"):
        seqs_and_times(killed)
    with (killed / "recording.mcap").open("rb") as stream, pytest.raises(Exception):  # noqa: B017
        list(make_reader(stream).iter_messages())  # no footer/summary: the indexed read fails


def test_reindex_keeps_every_flushed_message_and_indexes_the_file(killed):
    result = reindex(killed)
    assert not result.had_footer
    assert result.message_count == 500 and result.counts == {"/plant_state": 500}
    seqs, times = seqs_and_times(killed)  # now closed: allow_truncated=False passes
    assert seqs == list(range(500))  # nothing lost, nothing duplicated, in order
    assert times == [PERIOD_NS * i for i in range(500)]

    with (killed / "recording.mcap").open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == 500
        assert summary.chunk_indexes  # indexed
        indexed = [(m.log_time, channel.topic) for _s, channel, m in reader.iter_messages()]
    assert len(indexed) == 500 and indexed[-1] == (499 * PERIOD_NS, "/plant_state")

    with Reader(killed) as bag:
        assert bag.message_count == 500
        assert sum(1 for _ in bag.messages()) == 500
        assert bag.duration == 499 * PERIOD_NS + 1  # rosbags: end - start + 1

    info = YAML(typ="safe").load((killed / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["message_count"] == 500 and info["ros_distro"] == "jazzy"
    assert info["duration"] == {"nanoseconds": 499 * PERIOD_NS}
    assert info["files"][0]["message_count"] == 500
    topic = info["topics_with_message_count"][0]
    assert topic["message_count"] == 500 and topic["topic_metadata"]["type"] == PLANT
    assert topic["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert info["custom_data"]["pdsr_bag.complete"] == "false"  # the recording did not close
    assert info["custom_data"]["pdsr_bag.reindexed"] == "true"


def test_reindex_stops_at_a_chunk_cut_short(tmp_path):
    bag = killed_copy(tmp_path, flushed=300, unflushed=50, cut_bytes=100)
    assert reindex(bag).message_count == 300
    assert seqs_and_times(bag)[0] == list(range(300))


def test_reindex_twice_changes_nothing(killed):
    reindex(killed)
    again = reindex(killed)
    assert again.had_footer and again.message_count == 500
    assert seqs_and_times(killed)[0] == list(range(500))


def test_zstd_chunks_are_read_by_every_reader(tmp_path):
    bag = tmp_path / "zstd"
    ts = make_typestore()
    with BagWriter(bag, ts, compression="zstd") as writer:
        connection = writer.add_topic("/plant_state", PLANT, [make_qos()])
        for i in range(300):
            writer.write(connection, PERIOD_NS * i, plant_bytes(ts, i))
            if i % 100 == 99:
                writer.flush()
    with (bag / "zstd.mcap").open("rb") as stream:
        reader = make_reader(stream)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == {"zstd"}
        assert sum(1 for _ in reader.iter_messages()) == 300
    with Reader(bag) as rosbag:
        assert sum(1 for _ in rosbag.messages()) == 300
    assert seqs_and_times(bag)[0] == list(range(300))
    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    assert info["rosbag2_bagfile_information"]["ros_distro"] == "jazzy"


def test_reindex_keeps_or_changes_compression(tmp_path):
    bag = killed_copy(tmp_path, flushed=200, unflushed=0, compression="zstd")
    assert reindex(bag).compression == "zstd"
    with (bag / "recording.mcap").open("rb") as stream:
        assert {c.compression for c in make_reader(stream).get_summary().chunk_indexes} == \
            {"zstd"}
    assert reindex(bag, compression="none").compression == "none"
    assert seqs_and_times(bag)[0] == list(range(200))


def test_bad_compression_and_missing_bag_are_one_line_errors(tmp_path, capsys):
    with pytest.raises(BagError, match="compression must be"):
        BagWriter(tmp_path / "b", compression="lz4")
    assert reindex_cli([str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such bag" in err


def test_info_of_a_killed_and_a_reindexed_bag(killed):
    before = summarize(killed)
    assert not before.closed and before.message_count == 500
    assert "not closed" in format_summary(before) and "ros2 bag reindex" in format_summary(before)
    reindex(killed)
    after = summarize(killed)
    assert after.closed and after.ros_distro == "jazzy"
    text = format_summary(after)
    # 500 messages 1 ms apart: 499 ms, 499 intervals over 0.499 s = 1000 Hz.
    assert "Duration:          0.499000000s" in text
    assert "Messages:          500" in text
    assert ("Topic information: Topic: /plant_state | Type: pdsr_msgs/msg/PlantState | "
            "Count: 500 | Rate: 1000.00 Hz | Serialization Format: cdr") in text


def test_info_formatting_by_hand():
    assert format_size(1023) == "1023 B"
    assert format_size(1536) == "1.5 KiB"  # 1536 / 1024
    assert format_size(3 * 1024 * 1024) == "3.0 MiB"
    assert format_seconds(3_000_000_001) == "3.000000001"
