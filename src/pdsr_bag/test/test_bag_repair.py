"""bag_reindex, bag_info and chunk compression on bags written here (no ROS processes).

A killed recording is simulated exactly: the bag directory is copied while the writer is still
open (after a flush), as a SIGKILL would leave it, optionally with a record cut short. Damaged
files are made from intact ones; what was readable is taken from the intact file's own layout
(mcap's chunk and message indexes), not from pdsr_bag's walk."""

from __future__ import annotations

import hashlib
import shutil
import zlib
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from pdsr_bag.bag_info import format_seconds, format_size, format_summary, summarize
from pdsr_bag.bag_io import BagError, BagReader, BagWriter, make_qos, make_typestore
from pdsr_bag.bag_reindex import main as reindex_main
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


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_reindex_keeps_every_flushed_message_and_indexes_the_file(killed):
    original = digest(killed / "recording.mcap")
    result = reindex(killed)
    assert digest(killed / "recording.mcap") == original  # written beside, never in place
    assert result.mcap_path == killed / "recording.reindexed.mcap"
    assert not result.had_footer
    assert result.message_count == 500 and result.counts == {"/plant_state": 500}
    seqs, times = seqs_and_times(killed)  # now closed: allow_truncated=False passes
    assert seqs == list(range(500))  # nothing lost, nothing duplicated, in order
    assert times == [PERIOD_NS * i for i in range(500)]

    with (killed / "recording.reindexed.mcap").open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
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
    assert info["relative_file_paths"] == ["recording.reindexed.mcap"]
    assert info["message_count"] == 500 and info["ros_distro"] == "jazzy"
    assert info["duration"] == {"nanoseconds": 499 * PERIOD_NS}
    assert info["files"][0]["message_count"] == 500
    topic = info["topics_with_message_count"][0]
    assert topic["message_count"] == 500 and topic["topic_metadata"]["type"] == PLANT
    assert topic["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert info["custom_data"]["pdsr_bag.complete"] == "false"  # the recording did not close
    assert info["custom_data"]["pdsr_bag.reindexed"] == "true"
    assert info["custom_data"]["pdsr_bag.reindexed_from"] == "recording.mcap"


def test_reindex_stops_at_a_chunk_cut_short(tmp_path):
    bag = killed_copy(tmp_path, flushed=300, unflushed=50, cut_bytes=100)
    assert reindex(bag).message_count == 300
    assert seqs_and_times(bag)[0] == list(range(300))


def test_reindex_twice_changes_nothing(killed):
    reindex(killed)
    repaired = digest(killed / "recording.reindexed.mcap")
    again = reindex(killed)
    assert again.had_footer and again.message_count == 500
    assert not again.files[0].repaired  # intact: only metadata.yaml is rebuilt
    assert digest(killed / "recording.reindexed.mcap") == repaired
    assert sorted(p.name for p in killed.glob("*.mcap")) == ["recording.mcap",
                                                             "recording.reindexed.mcap"]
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
    with (bag / "recording.reindexed.mcap").open("rb") as stream:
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
    # the console script's entry point passes the exit code on (sys.exit(None) would be 0)
    assert reindex_main([str(tmp_path / "nothing")]) == 1
    assert "no such bag" in capsys.readouterr().err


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


# ------------------------------------------------------------------ damaged and truncated files

CHUNK_HEAD_BYTES = 9 + 8 + 8 + 8 + 4 + 4 + 8
"""An uncompressed Chunk's bytes before its records: prefix, times, size, CRC, empty compression
name, records length (MCAP spec)."""


def intact_bag(tmp_path: Path) -> Path:
    """300 messages on two topics in 6 uncompressed chunks, closed."""
    from test_bag_integrity import small_bag

    return small_bag(tmp_path / "intact", count=150, flush_every=25).parent


def message_ends(mcap: Path) -> list[tuple[tuple[str, int, bytes], int]]:
    """Every message of an intact uncompressed file, in file order, with the file offset where
    its record ends, from mcap's parse: the chunk offsets of its chunk indexes, the message
    offsets of its message indexes, the record lengths from the chunk data itself."""
    with mcap.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        indexes = summary.chunk_indexes
        topics = {cid: channel.topic for cid, channel in summary.channels.items()}
    with mcap.open("rb") as stream:
        records = list(StreamReader(stream, emit_chunks=True).records)
    chunks = [r for r in records if type(r).__name__ == "Chunk"]
    assert len(chunks) == len(indexes) and all(c.compression == "" for c in chunks)
    found = []
    chunk_no = -1
    for record in records:
        if type(record).__name__ == "Chunk":
            chunk_no += 1
        elif type(record).__name__ == "MessageIndex":
            data = chunks[chunk_no].data
            start = indexes[chunk_no].chunk_start_offset + CHUNK_HEAD_BYTES
            for log_time, offset in record.records:
                length = int.from_bytes(data[offset + 1:offset + 9], "little")
                payload = data[offset + 9 + 22:offset + 9 + length]
                found.append(((topics[record.channel_id], log_time, payload),
                              start + offset + 9 + length))
    return sorted(found, key=lambda item: item[1])  # file order


def readable(bag: Path) -> list[tuple[str, int, bytes]]:
    """What our reader reads from ``bag``: (topic, log time, payload) in file order."""
    return [(m.topic, m.log_time_ns, bytes(m.message))
            for m in BagReader(bag).messages(raw=True)]


def damaged_copy(intact: Path, name: str, change) -> Path:
    copy = intact.parent / name
    shutil.copytree(intact, copy)
    source = copy / f"{intact.name}.mcap"
    source.write_bytes(change(source.read_bytes()))
    return copy


def check_repair(bag: Path, expected: list[tuple[str, int, bytes]]) -> None:
    """Reindex ``bag``: the original file untouched, everything readable before kept, the
    repaired bag reads ``expected`` (and rosbags and mcap read it too)."""
    source = next(bag.glob("*.mcap"))
    before_digest = digest(source)
    before = readable(bag)
    result = reindex(bag)
    assert digest(source) == before_digest
    after = readable(bag)
    assert not set(before) - set(after)
    assert after == expected
    assert result.mcap_path != source and result.mcap_path.parent == bag
    with result.mcap_path.open("rb") as stream:
        assert sum(1 for _ in make_reader(stream, validate_crcs=True).iter_messages()) == \
            len(expected)
    with result.mcap_path.open("rb") as stream:  # the repaired file has its chunk CRCs
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if type(r).__name__ == "Chunk"]
    assert chunks and all(c.uncompressed_crc == zlib.crc32(c.data) for c in chunks)
    data = result.mcap_path.read_bytes()  # and its data-section CRC (DataEnd before summary)
    summary_start = int.from_bytes(data[-8 - 29 + 9:-8 - 29 + 17], "little")
    assert data[summary_start - 13] == 0x0F
    assert data[summary_start - 4:summary_start] == \
        zlib.crc32(data[:summary_start - 13]).to_bytes(4, "little")
    with Reader(bag) as rosbag:
        assert rosbag.message_count == len(expected)


def test_reindex_of_a_truncated_file_keeps_every_complete_message(tmp_path):
    intact = intact_bag(tmp_path)
    mcap = intact / "intact.mcap"
    ends = message_ends(mcap)
    size = mcap.stat().st_size
    third = next(index for index, (_m, end) in enumerate(ends) if index == 100)
    cuts = sorted({
        ends[5][1] + 1,                 # one byte into the record after the fifth message
        ends[third][1],                 # exactly at the end of a message record
        ends[third][1] + 20,            # inside the next record's fixed fields
        ends[49][1] + 15,               # inside the message index after the first chunk
        ends[50][1] - 30,               # inside the head of the next chunk's first record
        size // 4, size // 2, (3 * size) // 4, size - 100, size - 5,
    })
    assert len(cuts) >= 8
    for cut in cuts:
        bag = damaged_copy(intact, f"cut_{cut}", lambda data, cut=cut: data[:cut])
        expected = [message for message, end in ends if end <= cut]
        check_repair(bag, expected)


def test_reindex_of_a_flipped_chunk_length_recovers_every_message(tmp_path):
    intact = intact_bag(tmp_path)
    mcap = intact / "intact.mcap"
    everything = [message for message, _end in message_ends(mcap)]
    with mcap.open("rb") as stream:
        third_chunk = make_reader(stream).get_summary().chunk_indexes[2].chunk_start_offset
    # the record length (8 bytes after the opcode) and the records length field, flipped
    targets = [(third_chunk + 1, 0x01), (third_chunk + 2, 0x40), (third_chunk + 8, 0x80),
               (third_chunk + 1 + 8 + 28 + 4, 0x02)]
    for offset, mask in targets:
        def flip(data: bytes, offset=offset, mask=mask) -> bytes:
            changed = bytearray(data)
            changed[offset] ^= mask
            return bytes(changed)

        bag = damaged_copy(intact, f"flip_{offset}_{mask}", flip)
        summary = summarize(bag)
        assert summary.corrupted_chunks >= 1 and summary.problems
        check_repair(bag, everything)


def test_a_crc_mismatch_chunk_is_left_out_unless_keep_corrupt(tmp_path, capsys):
    intact = intact_bag(tmp_path)
    mcap = intact / "intact.mcap"
    ends = message_ends(mcap)
    payload_byte = ends[60][1] - 3  # inside a payload of the second chunk

    def flip(data: bytes) -> bytes:
        changed = bytearray(data)
        changed[payload_byte] ^= 0x04
        return bytes(changed)

    bag = damaged_copy(intact, "payload", flip)
    second_chunk = [m for index, (m, _e) in enumerate(ends) if 50 <= index < 100]
    others = [m for index, (m, _e) in enumerate(ends) if not 50 <= index < 100]
    assert readable(bag) == others
    assert reindex_cli([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "CRC mismatch" in out and "its 50 messages skipped" in out
    assert "50 could not be recovered" in out
    assert readable(bag) == others
    kept = damaged_copy(intact, "kept", flip)
    assert reindex_cli([str(kept), "--keep-corrupt"]) == 0
    assert len(readable(kept)) == len(ends)
    assert sum(1 for m in readable(kept) if m in second_chunk) == 49  # one payload changed


def test_reindex_refuses_to_overwrite_an_earlier_repair(tmp_path, capsys):
    intact = intact_bag(tmp_path)
    bag = damaged_copy(intact, "cut", lambda data: data[:len(data) // 2])
    (bag / "intact.reindexed.mcap").write_bytes(b"an earlier repair")
    assert reindex_cli([str(bag)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists already" in err
    assert (bag / "intact.reindexed.mcap").read_bytes() == b"an earlier repair"


def test_reindex_of_an_intact_bag_writes_no_file(tmp_path, capsys):
    intact = intact_bag(tmp_path)
    before = digest(intact / "intact.mcap")
    assert reindex_cli([str(intact)]) == 0
    assert "intact" in capsys.readouterr().out
    assert [p.name for p in intact.glob("*.mcap")] == ["intact.mcap"]
    assert digest(intact / "intact.mcap") == before
    assert len(readable(intact)) == 300


def test_messages_on_an_undefined_channel_are_named_and_left_out(tmp_path):
    from test_mcap_scan import CHANNEL, SCHEMA, chunk, message, unclosed

    path = tmp_path / "orphans.mcap"  # a bare file: channel 1 defined, channel 2 never
    path.write_bytes(unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 5, b"\x00\x01\x00\x00"
                                                               + bytes(4))
                                    + message(2, 0, 6, b"x") + message(2, 1, 7, b"y"))))
    result = reindex(path)
    (file_result,) = result.files
    assert file_result.output == tmp_path / "orphans.reindexed.mcap"
    assert file_result.message_count == 1 and file_result.left_out == 2
    assert file_result.problems == ["2 messages on channels the file never defines: left out"]
    clean = tmp_path / "clean.mcap"
    clean.write_bytes(unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 5, b"z"))))
    (file_result,) = reindex(clean).files
    assert file_result.problems == [] and file_result.left_out == 0


def test_reindex_says_how_many_messages_it_recovered_from_a_cut_chunk(tmp_path, capsys):
    ts = make_typestore()
    record_bytes = 9 + 22 + len(plant_bytes(ts, 0))  # every payload here has this length
    # 300 flushed messages, then a chunk of 50 of which the head (49 bytes, uncompressed) and
    # three complete records and 10 bytes of a fourth are on disk
    bag = killed_copy(tmp_path, flushed=300, unflushed=50, cut_bytes=49 + 3 * record_bytes + 10)
    assert reindex_cli([str(bag)]) == 0
    out = capsys.readouterr().out
    assert "reindexed 303 messages on 1 topics" in out
    assert "(3 recovered from chunks cut short or damaged)" in out
    assert seqs_and_times(bag)[0] == list(range(303))


def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch, capsys):
    from pdsr_bag import bag_reindex

    intact = intact_bag(tmp_path)
    bag = damaged_copy(intact, "cut", lambda data: data[:len(data) // 2])

    def full_disk(path, *_args) -> None:
        path.write_bytes(b"half a file")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bag_reindex, "_write_mcap", full_disk)
    assert reindex_cli([str(bag)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    assert sorted(p.name for p in bag.iterdir()) == ["intact.mcap", "metadata.yaml"]


def test_a_bag_directory_without_metadata_gets_a_complete_one(tmp_path):
    from test_mcap_scan import CHANNEL, SCHEMA, chunk, message, unclosed

    bag = tmp_path / "bare"
    bag.mkdir()
    (bag / "bare.mcap").write_bytes(unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 5, b"z"))))
    reindex(bag)
    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["bare.reindexed.mcap"]
    (topic,) = info["topics_with_message_count"]
    assert topic["message_count"] == 1
    assert topic["topic_metadata"]["offered_qos_profiles"] == []  # the channel has none
    assert topic["topic_metadata"]["serialization_format"] == "cdr"
    assert topic["topic_metadata"]["type"] == "pkg/msg/T"
    assert topic["topic_metadata"]["name"] == "/t"  # the Channel record's topic
    assert topic["topic_metadata"]["type_description_hash"] == ""  # none recorded


def test_a_directory_of_several_files_without_metadata_is_refused(tmp_path, capsys):
    from test_mcap_scan import CHANNEL, SCHEMA, chunk, message, unclosed

    bag = tmp_path / "two"
    bag.mkdir()
    for name in ("a.mcap", "b.mcap"):
        (bag / name).write_bytes(unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 5, b"z"))))
    assert reindex_cli([str(bag)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected one .mcap file, found 2" in err
    assert sorted(p.name for p in bag.iterdir()) == ["a.mcap", "b.mcap"]


def test_an_unreadable_qos_profile_becomes_an_empty_list(tmp_path):
    import struct

    from test_mcap_scan import SCHEMA, chunk, message, record, string, unclosed

    entry = string("offered_qos_profiles") + string("[unclosed")
    channel = record(0x04, struct.pack("<HH", 1, 1) + string("/t") + string("cdr")
                     + struct.pack("<I", len(entry)) + entry)
    bag = tmp_path / "qos"
    bag.mkdir()
    (bag / "qos.mcap").write_bytes(unclosed(chunk(SCHEMA + channel + message(1, 0, 5, b"z"))))
    reindex(bag)
    info = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    (topic,) = info["rosbag2_bagfile_information"]["topics_with_message_count"]
    assert topic["topic_metadata"]["offered_qos_profiles"] == []


# --------------------------------------------------------------- error paths and bookkeeping
# Bare files built byte by byte (test_mcap_scan's helpers: the MCAP record layouts) with
# hand-picked log times; expected counts, times and metadata.yaml v9 fields worked out here.


def _bare(path: Path, times: list[int], topic: str = "/t", *, extra: bytes = b"") -> Path:
    """An unclosed file (killed recorder): Schema, Channel ``topic``, messages at ``times``."""
    import struct

    from test_mcap_scan import SCHEMA, chunk, message, record, string, unclosed

    channel = record(0x04, struct.pack("<HH", 1, 1) + string(topic) + string("cdr")
                     + struct.pack("<I", 0))
    body = SCHEMA + channel + b"".join(message(1, i, t, bytes([i])) for i, t in enumerate(times))
    path.write_bytes(unclosed(chunk(body)) + extra)
    return path


def _info(bag: Path) -> dict:
    return YAML(typ="safe").load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]


def test_repaired_path_is_beside_the_original_and_its_own_for_a_repaired_file():
    from pdsr_bag.bag_reindex import repaired_path

    assert repaired_path(Path("/d/run.mcap")) == Path("/d/run.reindexed.mcap")
    assert repaired_path(Path("/d/run.reindexed.mcap")) == Path("/d/run.reindexed.mcap")
    assert repaired_path(Path("/d/a.b.mcap")) == Path("/d/a.b.reindexed.mcap")


def test_reindex_refuses_an_unknown_compression_and_files_that_are_not_mcap(tmp_path):
    from test_mcap_scan import MAGIC

    bag = _bare(tmp_path / "a.mcap", [5])
    with pytest.raises(BagError, match=r"^compression must be keep, none, zstd; got 'lz4'$"):
        reindex(bag, "lz4")
    text = tmp_path / "text.mcap"
    text.write_text("not an mcap file at all")
    with pytest.raises(BagError, match=rf"^{text}: not an MCAP file \(bad magic\)$"):
        reindex(text)
    headless = tmp_path / "headless.mcap"
    headless.write_bytes(MAGIC + b"\x00" * 3)  # the file ends inside the first record prefix
    with pytest.raises(BagError, match=rf"^{headless}: no readable MCAP header, nothing to "
                       "recover$"):
        reindex(headless)
    assert not list(tmp_path.glob("*.reindexed.mcap"))


def test_a_metadata_yaml_naming_a_missing_file_is_refused(tmp_path):
    from pdsr_bag.bag_io import write_metadata

    bag = tmp_path / "bag"
    bag.mkdir()
    _bare(bag / "bag.mcap", [5])
    write_metadata(bag / "metadata.yaml", {"relative_file_paths": ["gone.mcap"]})
    with pytest.raises(BagError, match=rf"^{bag}: bag file gone.mcap is missing$"):
        reindex(bag)
    # no file named: the one .mcap of the directory is taken
    write_metadata(bag / "metadata.yaml", {"relative_file_paths": []})
    result = reindex(bag)
    assert [f.source.name for f in result.files] == ["bag.mcap"]
    assert _info(bag)["relative_file_paths"] == ["bag.reindexed.mcap"]


def test_the_rebuilt_metadata_of_two_files_adds_their_counts_and_spans_their_times(tmp_path):
    from pdsr_bag.bag_io import write_metadata

    bag = tmp_path / "bag"
    bag.mkdir()
    _bare(bag / "bag_0.mcap", [100, 300, 200])
    _bare(bag / "bag_1.mcap", [1000, 700])
    _bare(bag / "bag_2.mcap", [], topic="/quiet")  # a topic, no messages: no times
    old_topic = {"name": "/t", "type": "pkg/msg/T", "serialization_format": "cdr",
                 "offered_qos_profiles": [], "type_description_hash": "RIHS01_ab"}
    write_metadata(bag / "metadata.yaml", {
        "version": 9, "relative_file_paths": ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap"],
        "topics_with_message_count": [
            "not a mapping", {"no": "topic_metadata"}, {"topic_metadata": {"type": "x"}},
            {"topic_metadata": old_topic, "message_count": 0}],
        "custom_data": {"operator": "me", "pdsr_bag.complete": "false"}})
    result = reindex(bag)
    assert result.message_count == 5
    assert result.counts == {"/t": 5, "/quiet": 0}
    assert [f.message_count for f in result.files] == [3, 2, 0]
    assert [(f.start_ns, f.end_ns) for f in result.files] == [(100, 300), (700, 1000), (0, 0)]
    assert result.compression == "none"
    assert result.mcap_path == bag / "bag_0.reindexed.mcap"
    assert result.had_footer is False
    info = _info(bag)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["relative_file_paths"] == [f"bag_{k}.reindexed.mcap" for k in range(3)]
    assert info["message_count"] == 5
    assert info["starting_time"] == {"nanoseconds_since_epoch": 100}
    assert info["duration"] == {"nanoseconds": 900}  # 1000 - 100; the empty file adds no time
    assert (info["compression_format"], info["compression_mode"]) == ("", "")
    assert info["files"] == [
        {"path": "bag_0.reindexed.mcap", "starting_time": {"nanoseconds_since_epoch": 100},
         "duration": {"nanoseconds": 200}, "message_count": 3},
        {"path": "bag_1.reindexed.mcap", "starting_time": {"nanoseconds_since_epoch": 700},
         "duration": {"nanoseconds": 300}, "message_count": 2},
        {"path": "bag_2.reindexed.mcap", "starting_time": {"nanoseconds_since_epoch": 0},
         "duration": {"nanoseconds": 0}, "message_count": 0}]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert sorted(topics) == ["/quiet", "/t"]
    assert topics["/t"]["message_count"] == 5
    assert topics["/t"]["topic_metadata"] == old_topic  # the recording's own entry, kept
    assert topics["/quiet"]["message_count"] == 0
    assert info["custom_data"] == {
        "operator": "me", "pdsr_bag.complete": "false", "pdsr_bag.reindexed": "true",
        "pdsr_bag.reindexed_from": "bag_0.mcap,bag_1.mcap,bag_2.mcap"}


def test_the_repaired_file_keeps_header_metadata_and_carries_the_new_metadata(tmp_path):
    import struct

    from test_mcap_scan import CHANNEL, MAGIC, SCHEMA, chunk, message, record, string

    header = record(0x01, string("ros2") + string("recorder 1.0"))
    notes = record(0x0C, string("notes") + struct.pack("<I", len(string("k") + string("v")))
                   + string("k") + string("v"))
    old_rosbag2 = record(0x0C, string("rosbag2") + struct.pack("<I", 0))
    path = tmp_path / "meta.mcap"
    path.write_bytes(MAGIC + header + notes + old_rosbag2
                     + chunk(SCHEMA + CHANNEL + message(1, 4, 50, b"p")))
    (result,) = reindex(path).files
    with result.output.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert (reader.get_header().profile, reader.get_header().library) == \
            ("ros2", "recorder 1.0")
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        messages = [(c.topic, m.sequence, m.log_time, m.publish_time, m.data)
                    for _s, c, m in reader.iter_messages()]
    assert messages == [("/t", 4, 50, 51, b"p")]  # test_mcap_scan's message(): publish = log + 1
    assert sorted(records) == ["notes", "rosbag2"]
    assert records["notes"] == {"k": "v"}
    written = YAML(typ="safe").load(records["rosbag2"]["serialized_metadata"])
    assert written["message_count"] == 1
    assert written["relative_file_paths"] == ["meta.reindexed.mcap"]
    assert written["custom_data"]["pdsr_bag.reindexed_from"] == "meta.mcap"


def test_the_first_definition_of_a_schema_or_channel_id_counts(tmp_path):
    import struct

    from test_mcap_scan import CHANNEL, SCHEMA, chunk, message, record, string, unclosed

    again = record(0x04, struct.pack("<HH", 1, 1) + string("/renamed") + string("cdr")
                   + struct.pack("<I", 0))
    schema_again = record(0x03, struct.pack("<H", 1) + string("pkg/msg/Other")
                          + string("ros2msg") + struct.pack("<I", 7) + b"int32 b")
    path = tmp_path / "twice.mcap"
    path.write_bytes(unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 5, b"a")),
                              chunk(schema_again + again + message(1, 1, 6, b"b"))))
    (result,) = reindex(path).files
    assert result.counts == {"/t": 2}
    with result.output.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert [c.topic for c in summary.channels.values()] == ["/t"]
    assert [s.name for s in summary.schemas.values()] == ["pkg/msg/T"]


def test_describe_words_each_outcome_on_one_line(tmp_path):
    from pdsr_bag.bag_reindex import FileResult, describe

    source, output = tmp_path / "a.mcap", tmp_path / "a.reindexed.mcap"
    intact = FileResult(source, source, had_footer=True, repaired=False, message_count=3,
                        counts={"/t": 3}, compression="zstd")
    assert describe(intact) == [f"{source}: closed, intact; reindexed 3 messages on 1 topics, "
                                "chunk compression zstd; metadata.yaml rebuilt, the file is "
                                "unchanged"]
    plain = FileResult(source, output, had_footer=False, repaired=True, message_count=2,
                       counts={"/t": 1, "/u": 1})
    assert describe(plain) == [f"{source}: had no footer (recording killed); reindexed 2 "
                               "messages on 2 topics, chunk compression none into "
                               f"{output}; the original is unchanged"]
    damaged = FileResult(source, output, had_footer=True, repaired=True, message_count=2,
                         counts={"/t": 2}, recovered=4, left_out=6, problems=["one", "two"])
    assert describe(damaged) == [
        f"{source}: one", f"{source}: two",
        f"{source}: closed; reindexed 2 messages on 1 topics, chunk compression none (4 "
        "recovered from chunks cut short or damaged; 6 could not be recovered) into "
        f"{output}; the original is unchanged"]
    only_lost = FileResult(source, output, had_footer=True, repaired=True, left_out=1)
    assert describe(only_lost)[-1].endswith("compression none (1 could not be recovered) into "
                                            f"{output}; the original is unchanged")


def test_argument_errors_are_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as stopped:
        reindex_cli(["--compression", "lz4", "x"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bag_reindex: error: argument --compression")
    with pytest.raises(SystemExit) as stopped:
        reindex_cli([], prog="ros2 bag reindex")
    assert stopped.value.code == 2
    assert capsys.readouterr().err.startswith("ros2 bag reindex: error: ")


def test_the_cli_prints_a_line_per_file_and_names_errors_with_its_prog(tmp_path, capsys):
    path = _bare(tmp_path / "a.mcap", [5, 6])
    assert reindex_cli([str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"{path}: had no footer (recording killed); reindexed 2 messages on 1 topics, "
                   f"chunk compression none into {tmp_path / 'a.reindexed.mcap'}; the original "
                   "is unchanged"]
    assert reindex_cli([str(path)], prog="ros2 bag reindex") == 1  # the repair exists now
    err = capsys.readouterr().err
    assert err.startswith(f"ros2 bag reindex: error: {path}: a.reindexed.mcap exists already")


def test_a_repaired_file_reindexed_again_is_intact_and_not_rewritten(tmp_path):
    path = _bare(tmp_path / "a.mcap", [5, 6])
    (first,) = reindex(path).files
    before = digest(first.output)
    (again,) = reindex(first.output).files
    assert (again.repaired, again.had_footer, again.output) == (False, True, first.output)
    assert again.problems == [] and again.message_count == 2
    assert (again.start_ns, again.end_ns) == (5, 6)
    assert digest(first.output) == before
    # asking for another compression rewrites it (into itself: its repaired path is its own)
    (zstd,) = reindex(first.output, "zstd").files
    assert zstd.repaired and zstd.compression == "zstd" and zstd.output == first.output
    assert seqs(first.output) == [0, 1]


def seqs(path: Path) -> list[int]:
    with path.open("rb") as stream:
        return [m.sequence for _s, _c, m in make_reader(stream, validate_crcs=True)
                .iter_messages()]


def test_a_closed_file_is_rewritten_only_for_undefined_channels_or_another_compression(tmp_path):
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter

    def closed_file(path: Path, stray: bool, compression: CompressionType) -> Path:
        with path.open("wb") as stream:
            writer = McapWriter(stream, compression=compression, enable_crcs=True,
                                enable_data_crcs=True)
            writer.start(profile="ros2", library="test")
            schema = writer.register_schema("pkg/msg/T", "ros2msg", b"int32 a")
            channel = writer.register_channel("/t", "cdr", schema)
            for i in range(4):
                writer.add_message(channel, log_time=10 + i, data=bytes([i]), publish_time=0)
            if stray:
                writer.add_message(7, log_time=20, data=b"x", publish_time=0)
            writer.finish()
        return path

    zstd = closed_file(tmp_path / "z.mcap", False, CompressionType.ZSTD)
    (result,) = reindex(zstd).files
    assert (result.repaired, result.output, result.compression) == (False, zstd, "zstd")
    assert (result.message_count, result.start_ns, result.end_ns) == (4, 10, 13)
    assert not (tmp_path / "z.reindexed.mcap").exists()
    (result,) = reindex(zstd, "none").files
    assert result.repaired and result.compression == "none"
    with result.output.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert {c.compression for c in reader.get_summary().chunk_indexes} == {""}
    stray = closed_file(tmp_path / "s.mcap", True, CompressionType.NONE)
    (result,) = reindex(stray).files
    assert result.repaired and result.had_footer
    assert (result.message_count, result.left_out, result.recovered) == (4, 1, 0)
    assert seqs(result.output) == [0, 0, 0, 0]  # mcap's writer leaves sequence 0
