"""mcap_scan on small MCAP files built by hand or by mcap's own writer (no ROS, no rosbags).

Independent facts: the record layouts of the MCAP specification, written out here with
``struct`` (opcode, u64 length, fields), and files written by ``mcap``'s Writer."""

from __future__ import annotations

import io
import struct
import zlib

import pytest
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from pdsr_bag.mcap_scan import (
    MAGIC,
    OP_MESSAGE,
    McapScan,
    RawMessage,
    decompress,
    parse_body,
    split_records,
)


def record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def string(text: str) -> bytes:
    return struct.pack("<I", len(text)) + text.encode()


def message(channel: int, sequence: int, log_time: int, data: bytes) -> bytes:
    return record(0x05, struct.pack("<HIQQ", channel, sequence, log_time, log_time + 1) + data)


def chunk(records: bytes, crc: int | None = None) -> bytes:
    """An uncompressed Chunk of ``records`` (times 10..20), with their CRC unless given."""
    crc = zlib.crc32(records) if crc is None else crc
    body = (struct.pack("<QQQI", 10, 20, len(records), crc) + string("")
            + struct.pack("<Q", len(records)) + records)
    return record(0x06, body)


HEADER = record(0x01, string("ros2") + string("test"))
SCHEMA = record(0x03, struct.pack("<H", 1) + string("pkg/msg/T") + string("ros2msg")
                + struct.pack("<I", 7) + b"int32 a")
CHANNEL = record(0x04, struct.pack("<HH", 1, 1) + string("/t") + string("cdr")
                 + struct.pack("<I", 0))


def unclosed(*chunks: bytes) -> bytes:
    """Magic, Header and ``chunks``: a file whose recorder was killed after them."""
    return MAGIC + HEADER + b"".join(chunks)


def closed_file(count: int = 30, compression: CompressionType = CompressionType.NONE) -> bytes:
    """A closed file from mcap's writer: one channel, ``count`` messages, CRCs everywhere."""
    stream = io.BytesIO()
    writer = McapWriter(stream, chunk_size=400, compression=compression,
                        enable_crcs=True, enable_data_crcs=True)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("pkg/msg/T", "ros2msg", b"int32 a")
    channel = writer.register_channel("/t", "cdr", schema)
    for i in range(count):
        writer.add_message(channel, log_time=i, data=struct.pack("<4xi", i), publish_time=i)
    writer.finish()
    return stream.getvalue()


def walk(data: bytes, **options) -> tuple[McapScan, list]:
    scan = McapScan(data, **options)
    return scan, list(scan.records())


def test_parse_body_reads_the_fields_of_a_message_as_laid_out_in_the_spec():
    body = struct.pack("<HIQQ", 7, 9, 100, 101) + b"payload"
    assert parse_body(OP_MESSAGE, body) == RawMessage(7, 9, 100, 101, b"payload")
    with pytest.raises(ValueError, match="shorter"):
        parse_body(OP_MESSAGE, body[:21])
    assert parse_body(OP_MESSAGE, body[:22]).data == b""
    with pytest.raises(ValueError, match="does not parse"):
        parse_body(0x03, SCHEMA[9:-1])  # the schema's data cut by one byte
    with pytest.raises(ValueError, match="unknown opcode"):
        parse_body(0x42, b"")
    # a Footer is u64 summary start, u64 summary offset start, u32 CRC (20 bytes) and a DataEnd
    # a u32 CRC: an empty body holds neither
    for opcode, name in ((0x02, "Footer"), (0x0F, "DataEnd")):
        with pytest.raises(ValueError, match=f"{name} record does not parse"):
            parse_body(opcode, b"")


def test_split_records_stops_at_the_first_record_that_does_not_parse():
    records = SCHEMA + CHANNEL + message(1, 0, 5, b"ab") + message(1, 1, 6, b"cd")
    parsed, end, why = split_records(records)
    assert [opcode for opcode, _ in parsed] == [0x03, 0x04, 0x05, 0x05] and why == ""
    assert end == len(records)
    parsed, end, why = split_records(records[:-1])
    assert len(parsed) == 3 and why == "ends inside a record"
    assert end == len(records) - len(message(1, 1, 6, b"cd"))
    parsed, _end, why = split_records(records + b"\x05\x00")  # 2 bytes: no room for a prefix
    assert len(parsed) == 4 and why == "ends inside a record"
    parsed, _end, why = split_records(records + record(0x30, b""))
    assert len(parsed) == 4 and why == "unknown opcode 0x30"


def test_decompress():
    assert decompress("", b"abc", 3) == b"abc"
    with pytest.raises(ValueError, match="unknown compression"):
        decompress("brotli", b"", 0)
    from backports import zstd

    packed = zstd.compress(b"x" * 1000)
    assert decompress("zstd", packed, 1000) == b"x" * 1000
    with pytest.raises(ValueError, match="decompresses to 1000 bytes"):
        decompress("zstd", packed, 999)
    with pytest.raises(ValueError, match="does not decompress"):
        decompress("zstd", b"not zstd", 5)


def test_a_closed_file_of_another_writer_walks_without_problems():
    for compression in (CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4):
        scan, records = walk(closed_file(compression=compression))
        messages = [r for opcode, r in records if opcode == OP_MESSAGE]
        assert [m.log_time for m in messages] == list(range(30))
        assert [struct.unpack("<4xi", m.data)[0] for m in messages] == list(range(30))
        assert scan.problems == [] and scan.saw_footer and scan.saw_data_end
        assert not scan.truncated and scan.has_trailer and scan.chunks >= 3
        assert scan.chunks_with_crc == scan.chunks


def test_a_killed_file_is_truncated_and_its_cut_chunk_read_up_to_the_cut():
    inner = SCHEMA + CHANNEL + b"".join(message(1, i, i, b"xy") for i in range(5))
    whole = unclosed(chunk(inner))
    one_message = len(message(1, 0, 0, b"xy"))
    scan, records = walk(whole[:-one_message + 3])  # all but 3 bytes of the last message cut
    assert scan.truncated and scan.problems == []
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1, 2, 3]
    assert scan.cut_chunk_messages == 4 and scan.recovered_messages == 4
    scan, records = walk(whole)  # complete chunk, no footer
    assert scan.truncated and scan.problems == [] and scan.cut_chunk_messages == 0
    assert len([r for op, r in records if op == OP_MESSAGE]) == 5
    scan, records = walk(whole[:len(MAGIC) + len(HEADER) + 5])  # inside the chunk's prefix
    assert scan.truncated and scan.problems == [] and records[1:] == []


def test_a_chunk_with_a_wrong_crc_is_skipped_and_counted():
    good = SCHEMA + CHANNEL + message(1, 0, 0, b"a")
    bad = b"".join(message(1, i, i, b"b") for i in range(1, 4))
    data = unclosed(chunk(good), chunk(bad, crc=zlib.crc32(bad) ^ 1), chunk(message(1, 9, 9,
                                                                                   b"c")))
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 9]
    (problem,) = scan.problems
    assert problem.chunk and problem.messages == 3
    assert problem.offset == len(MAGIC) + len(HEADER) + len(chunk(good))
    assert problem.text.startswith(f"chunk 2 at offset {problem.offset}: CRC mismatch")
    assert scan.corrupted_chunks == 1 and scan.skipped_messages == 3
    kept, records = walk(data, keep_corrupt=True)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1, 2, 3, 9]
    assert kept.corrupted_chunks == 1 and kept.skipped_messages == 0
    assert kept.recovered_messages == 3
    unchecked, records = walk(unclosed(chunk(good, crc=0)))  # CRC 0: not written, not checked
    assert unchecked.problems == [] and unchecked.chunks_with_crc == 0


def test_closing_crcs_and_trailer_are_checked():
    data = closed_file()
    footer_at = len(data) - len(MAGIC) - 29
    summary_start = struct.unpack_from("<Q", data, footer_at + 9)[0]
    cases = {
        "data section CRC mismatch": summary_start - 13 + 9,   # DataEnd's CRC
        "summary CRC mismatch": footer_at + 25,                # the Footer's CRC
        "not followed by the MCAP magic": len(data) - 1,
    }
    for text, offset in cases.items():
        changed = bytearray(data)
        changed[offset] ^= 0x20
        scan, _records = walk(bytes(changed))
        assert any(text in p.text for p in scan.problems), (text, scan.problems)
    no_data_end = data[:summary_start - 13] + data[summary_start:]
    scan, _ = walk(no_data_end)
    assert any("without a DataEnd" in p.text for p in scan.problems)


def test_an_unknown_opcode_is_skipped_by_its_length_and_reported():
    extra = record(0x30, b"future record")
    data = unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a")), extra,
                    chunk(message(1, 1, 1, b"b")))
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1]
    (problem,) = scan.problems
    assert problem.text.endswith(f"unknown record opcode 0x30 ({len(extra) - 9} bytes skipped)")
    assert not problem.chunk


def test_a_damaged_length_resyncs_on_the_next_chunk():
    first = chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a"))
    second = chunk(message(1, 1, 1, b"b"))
    third = chunk(message(1, 2, 2, b"c"))
    broken = bytearray(second)
    broken[1:9] = struct.pack("<Q", 10**9)  # record length past the end ...
    broken[9 + 24 + 4 + 4] ^= 0x01            # ... and the records length disagreeing too
    data = unclosed(first, bytes(broken), third) + closed_tail()
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 2]
    assert scan.corrupted_chunks == 1
    assert any("bytes skipped to the next record that checks out" in p.text
               for p in scan.problems)
    _scan, records = walk(data, recover=True)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1, 2]


def closed_tail() -> bytes:
    """DataEnd, and a Footer without summary, and the magic (CRCs 0: not checked)."""
    return record(0x0F, struct.pack("<I", 0)) + record(0x02, struct.pack("<QQI", 0, 0, 0)) + MAGIC


def test_a_file_that_ends_with_the_magic_but_stops_short_is_damaged_not_killed():
    data = unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a"))) + closed_tail()
    scan, _ = walk(data)
    assert scan.problems == [] and scan.saw_footer
    broken = bytearray(data)
    broken[-len(MAGIC) - 29 + 8] ^= 0x80  # the Footer's length, high byte
    scan, _ = walk(bytes(broken))
    assert scan.problems and scan.looks_closed and not scan.has_trailer


def test_summary_records_are_the_schemas_and_channels_of_a_closed_file():
    data = closed_file()
    found = McapScan(data).summary_records()
    assert [(opcode, getattr(r, "name", getattr(r, "topic", None))) for opcode, r in found] == \
        [(0x03, "pkg/msg/T"), (0x04, "/t")]
    assert McapScan(data[:-1]).summary_records() == []  # no trailer: no summary
    changed = bytearray(data)
    footer_at = len(data) - len(MAGIC) - 29
    summary_start = struct.unpack_from("<Q", data, footer_at + 9)[0]
    changed[summary_start + 12] ^= 0x01  # inside the summary's Schema record
    assert McapScan(bytes(changed)).summary_records() == []  # its CRC fails: not trusted


def test_a_file_without_the_magic_is_refused():
    for data in (b"", b"\x89MCAP0\r", b"\x89MCAP1\r\n" + HEADER, b"x" * 100):
        with pytest.raises(ValueError, match="bad magic"):
            list(McapScan(data).records())


def test_a_cut_anywhere_in_a_chunk_head_is_a_truncation_not_a_crash():
    first = chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a"))
    second = chunk(message(1, 1, 1, b"b"))
    whole = unclosed(first, second)
    start = len(whole) - len(second)
    head = 9 + 8 + 8 + 8 + 4 + 4 + 8  # prefix, times, size, CRC, name length, records length
    for cut in range(start, start + head + 1):
        scan, records = walk(whole[:cut])
        assert scan.truncated and scan.problems == [], cut
        assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0], cut


def test_a_record_that_does_not_parse_is_skipped_by_its_length_and_reported():
    bad_schema = record(0x03, struct.pack("<H", 2) + struct.pack("<I", 99) + b"short")
    data = unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a")), bad_schema,
                    chunk(message(1, 1, 1, b"b")))
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1]
    (problem,) = scan.problems
    offset = len(MAGIC) + len(HEADER) + len(chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a")))
    assert problem.offset == offset
    assert problem.text == (f"offset {offset}: Schema record does not parse "
                            f"(a field runs past its end) ({len(bad_schema) - 9} bytes skipped)")


def test_resync_finds_a_last_chunk_that_ends_at_the_end_of_the_file():
    garbage = b"\x30" + struct.pack("<Q", 3) + b"abc" + b"\xff"  # no record follows it
    data = unclosed(chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a")), garbage,
                    chunk(message(1, 1, 1, b"b")))
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1]
    (problem,) = scan.problems
    assert problem.text.endswith(f"{len(garbage)} bytes skipped to the next record that "
                                 "checks out")


def test_resync_passes_over_bytes_that_only_look_like_a_chunk():
    # A Chunk record's length is the size of its fields (spec): 8 + 8 + 8 + 4 + (4 + name) +
    # 8 + records. The decoy's fields parse (no compression, 4 records bytes, inside the file)
    # but its length says 1000: not a chunk, so the resync after the unreadable record must not
    # stop there, and no record is read from it.
    decoy_records = b"\x00" * 4
    decoy_fields = (struct.pack("<QQQI", 0, 0, 4, 1) + string("")
                    + struct.pack("<Q", len(decoy_records)) + decoy_records)
    assert len(decoy_fields) == 8 + 8 + 8 + 4 + 4 + 8 + 4
    decoy = struct.pack("<BQ", 0x06, 1000) + decoy_fields
    garbage = b"\x30" + struct.pack("<Q", 3) + b"abc" + b"\xff" + decoy
    first = chunk(SCHEMA + CHANNEL + message(1, 0, 0, b"a"))
    data = unclosed(first, garbage, chunk(message(1, 1, 1, b"b")))
    scan, records = walk(data)
    assert [r.log_time for op, r in records if op == OP_MESSAGE] == [0, 1]
    (problem,) = scan.problems
    assert problem.offset == len(MAGIC) + len(HEADER) + len(first)
    assert problem.text.endswith(f"{len(garbage)} bytes skipped to the next record that "
                                 "checks out")
    assert scan.chunks == 2


# ------------------------------------------------------------ error paths, one by one
# Each file below is written out byte by byte from the MCAP specification's record layouts; the
# expected offsets, counts and lengths are worked out from those layouts here, not read from a run.

DATA_END = record(0x0F, struct.pack("<I", 0))
FOOTER = record(0x02, struct.pack("<QQI", 0, 0, 0))
"""A Footer without summary (summary start 0) and without summary CRC (0: not written)."""


def closed(*records: bytes) -> bytes:
    """Magic, Header, ``records``, DataEnd (no CRC), Footer (no summary), magic."""
    return MAGIC + HEADER + b"".join(records) + DATA_END + FOOTER + MAGIC


def chunk_with(records: bytes, *, compression: str = "", usize: int | None = None,
               crc: int | None = None, data: bytes | None = None) -> bytes:
    """A Chunk whose fields are given one by one (default: uncompressed, true size and CRC)."""
    data = records if data is None else data
    usize = len(records) if usize is None else usize
    crc = zlib.crc32(records) if crc is None else crc
    body = (struct.pack("<QQQI", 10, 20, usize, crc) + string(compression)
            + struct.pack("<Q", len(data)) + data)
    return record(0x06, body)


MSG_A = message(1, 0, 10, b"a")
MSG_B = message(1, 1, 11, b"bb")


def test_parse_body_names_each_way_a_record_fails_to_parse():
    with pytest.raises(ValueError, match=r"unknown opcode 0x10"):
        parse_body(0x10, b"")
    # a Channel whose topic string is not UTF-8 (0xff never starts a UTF-8 sequence)
    bad_topic = struct.pack("<HHI", 1, 1, 2) + b"\xff\xfe" + string("cdr") + struct.pack("<I", 0)
    with pytest.raises(ValueError, match=r"Channel record does not parse \(a string is not UTF-8"):
        parse_body(0x04, bad_topic)
    # a Schema whose data length (100) runs past its 7 bytes
    short = struct.pack("<H", 1) + string("pkg/msg/T") + string("ros2msg") + struct.pack("<I", 100)
    with pytest.raises(ValueError, match=r"Schema record does not parse \(a field runs past"):
        parse_body(0x03, short + b"int32 a")
    header = parse_body(0x01, string("ros2") + string("lib"))
    assert (header.profile, header.library) == ("ros2", "lib")


def test_decompress_refuses_unknown_codecs_garbage_and_a_wrong_size():
    with pytest.raises(ValueError, match=r"unknown compression 'xz'"):
        decompress("xz", b"", 0)
    with pytest.raises(ValueError, match=r"zstd data does not decompress"):
        decompress("zstd", b"not zstd at all", 15)
    with pytest.raises(ValueError, match=r"lz4 data does not decompress"):
        decompress("lz4", b"not lz4 at all", 14)
    import lz4.frame
    packed = lz4.frame.compress(b"x" * 50)
    with pytest.raises(ValueError, match=r"decompresses to 50 bytes, its header says 49"):
        decompress("lz4", packed, 49)
    assert decompress("lz4", packed, 50) == b"x" * 50
    # uncompressed data is returned as it is, whatever the size field says
    assert decompress("", b"abc", 99) == b"abc"


@pytest.mark.parametrize("codec", ["zstd", "lz4"])
def test_partial_decompress_gives_a_prefix_of_a_cut_stream(codec):
    original = bytes(range(256)) * 40
    if codec == "zstd":
        try:
            from compression import zstd
        except ImportError:
            from backports import zstd
        packed = zstd.compress(original)
    else:
        import lz4.frame
        packed = lz4.frame.compress(original)
    out = decompress(codec, packed[:len(packed) // 2], len(original), partial=True)
    assert original.startswith(out)
    assert decompress(codec, packed, len(original), partial=True) == original


def test_split_records_reports_where_and_why_it_stopped():
    # a nested Chunk is not allowed inside a chunk (MCAP: chunks hold data records only)
    nested = chunk_with(MSG_A)
    records, end, why = split_records(MSG_A + nested)
    assert (len(records), end, why) == (1, len(MSG_A), "unknown opcode 0x06")
    # fewer than the 9 bytes of a record prefix left
    records, end, why = split_records(MSG_A + b"\x05\x00")
    assert (len(records), end, why) == (1, len(MSG_A), "ends inside a record")
    # a Message whose length (3) is shorter than its 22 bytes of fields
    records, end, why = split_records(MSG_A + record(0x05, b"abc") + MSG_B)
    assert (len(records), end) == (1, len(MSG_A))
    assert "shorter" in why
    records, end, why = split_records(MSG_A + MSG_B)
    assert [r.data for _, r in records] == [b"a", b"bb"]
    assert (end, why) == (len(MSG_A) + len(MSG_B), "")


def test_the_first_record_must_be_a_header():
    data = MAGIC + SCHEMA + HEADER + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    assert [p.text for p in scan.problems] == [
        "offset 8: the first record is not a Header (opcode 0x03)"]
    assert [op for op, _ in records] == [0x03, 0x01, 0x0F]


def test_counters_of_a_walk_over_two_chunks_one_without_crc():
    data = closed(SCHEMA, CHANNEL, chunk_with(MSG_A), chunk_with(MSG_B, crc=0))
    scan, records = walk(data)
    assert scan.problems == []
    assert (scan.chunks, scan.chunks_with_crc) == (2, 1)
    assert scan.compressions == {"none"}
    assert (scan.saw_header, scan.saw_data_end, scan.saw_footer) == (True, True, True)
    assert (scan.has_trailer, scan.looks_closed, scan.truncated) == (True, True, False)
    assert (scan.recovered_messages, scan.cut_chunk_messages) == (0, 0)
    assert (scan.corrupted_chunks, scan.skipped_messages) == (0, 0)
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]


def test_a_chunk_whose_size_field_disagrees_with_its_records_is_reported_and_read():
    data = closed(chunk_with(MSG_A, usize=len(MSG_A) + 5))
    scan, records = walk(data)
    at = len(MAGIC) + len(HEADER)
    assert [(p.offset, p.chunk, p.messages) for p in scan.problems] == [(at, True, 0)]
    assert scan.problems[0].text == (f"chunk 1 at offset {at}: {len(MSG_A)} bytes of records, "
                                     f"its uncompressed size field says {len(MSG_A) + 5}")
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a"]


def test_a_record_inside_a_chunk_that_does_not_parse_keeps_the_messages_before_it():
    inner = MSG_A + MSG_B + record(0x05, b"xyz") + message(1, 2, 12, b"c")
    data = closed(chunk_with(inner))
    scan, records = walk(data)
    at = len(MAGIC) + len(HEADER)
    stop = len(MSG_A) + len(MSG_B)
    assert len(scan.problems) == 1
    problem = scan.problems[0]
    assert (problem.offset, problem.chunk, problem.messages) == (at, True, 0)
    assert problem.text.startswith(f"chunk 1 at offset {at}: a record at byte {stop} of its data "
                                   "does not parse (")
    assert problem.text.endswith("read the 2 messages before it")
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]
    assert scan.corrupted_chunks == 1


def test_a_chunk_with_an_unknown_compression_does_not_parse_and_the_walk_resyncs():
    bad = chunk_with(MSG_A, compression="xz")
    good = chunk_with(MSG_B)
    data = closed(bad, good)
    scan, records = walk(data)
    at = len(MAGIC) + len(HEADER)
    assert [(p.offset, p.chunk) for p in scan.problems] == [(at, True)]
    assert scan.problems[0].text == (f"offset {at}: chunk 1 at offset {at}: its fields do not "
                                     f"parse; {len(bad)} bytes skipped to the next record that "
                                     "checks out")
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"bb"]


@pytest.mark.parametrize("name", [b"\xff\xfe", b"zstdzstd"])
def test_a_chunk_head_with_a_non_ascii_or_too_long_compression_name_is_not_a_chunk(name):
    body = (struct.pack("<QQQI", 10, 20, len(MSG_A), zlib.crc32(MSG_A))
            + struct.pack("<I", len(name)) + name + struct.pack("<Q", len(MSG_A)) + MSG_A)
    scan, records = walk(closed(record(0x06, body)))
    assert [p.chunk for p in scan.problems] == [True]
    assert "its fields do not parse" in scan.problems[0].text
    assert [op for op, _ in records] == [0x01, 0x0F]


def test_a_zstd_chunk_whose_bytes_do_not_decompress_is_damaged():
    junk = b"\x00" * 12
    bad = chunk_with(MSG_A, compression="zstd", data=junk)
    scan, records = walk(closed(bad, chunk_with(MSG_B)))
    at = len(MAGIC) + len(HEADER)
    assert len(scan.problems) == 1
    problem = scan.problems[0]
    assert (problem.offset, problem.chunk, problem.messages) == (at, True, 0)
    assert problem.text == (f"chunk 1 at offset {at}: its records do not decompress (zstd); "
                            f"its 0 messages left out; {len(bad)} bytes skipped to the next "
                            "record that checks out")
    assert scan.compressions == {"zstd", "none"}
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"bb"]


def test_a_chunk_running_past_the_end_of_a_closed_file_is_damaged_recover_reads_it():
    # the chunk's record length and its records length both claim 1000 more bytes than exist
    inner = MSG_A + MSG_B
    body = (struct.pack("<QQQI", 10, 20, len(inner), zlib.crc32(inner)) + string("")
            + struct.pack("<Q", len(inner) + 1000) + inner)
    bad = struct.pack("<BQ", 0x06, len(body) + 1000) + body
    data = closed(bad)
    at = len(MAGIC) + len(HEADER)
    footer_at = len(data) - len(MAGIC) - len(FOOTER)
    data_end_at = footer_at - len(DATA_END)
    scan, records = walk(data)
    assert len(scan.problems) == 1
    problem = scan.problems[0]
    # the records that parse from the chunk's data up to the end of the file: the two messages,
    # then DataEnd and Footer (known opcodes), then the magic's 0x89 (no opcode) stops it
    assert (problem.offset, problem.chunk) == (at, True)
    assert problem.text.startswith(f"chunk 1 at offset {at}: its length runs past the end of "
                                   "the file; ")
    assert problem.text.endswith(f"{data_end_at - at} bytes skipped to the next record that "
                                 "checks out")
    assert scan.skipped_messages == problem.messages == 2
    assert scan.recovered_messages == 0
    scan, records = walk(data, recover=True)
    assert scan.problems[0].messages == 0
    assert scan.recovered_messages == 2
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]


def with_summary(summary: bytes, *, crc: bool = True, start: int | None = None) -> bytes:
    """A closed file whose summary section is ``summary`` (after DataEnd): the Footer's summary
    start points at it and its CRC covers the summary and the Footer up to the CRC field."""
    head = MAGIC + HEADER + DATA_END
    summary_start = len(head) if start is None else start
    footer_head = struct.pack("<BQQQ", 0x02, 20, summary_start, 0)
    value = zlib.crc32(summary + footer_head) if crc else 0
    return head + summary + footer_head + struct.pack("<I", value) + MAGIC


def test_a_summary_is_found_by_the_footer_and_checked_by_its_crc():
    data = with_summary(SCHEMA + CHANNEL)
    scan, _ = walk(data)
    assert scan.problems == []
    assert [op for op, _ in scan.summary_records()] == [0x03, 0x04]
    # CRC 0: "not written", the summary is taken unchecked
    assert [op for op, _ in McapScan(with_summary(SCHEMA + CHANNEL, crc=False))
            .summary_records()] == [0x03, 0x04]
    changed = bytearray(data)
    changed[len(MAGIC) + len(HEADER) + len(DATA_END) + 16] ^= 0x01  # the Schema's name: pkg -> pjg
    scan, _ = walk(bytes(changed))
    footer_at = len(data) - len(MAGIC) - len(FOOTER)
    stored = struct.unpack_from("<I", data, footer_at + 25)[0]
    computed = zlib.crc32(bytes(changed[footer_at - len(SCHEMA + CHANNEL):footer_at + 25]))
    assert [p.text for p in scan.problems] == [
        f"offset {footer_at}: summary CRC mismatch (stored {stored:08x}, computed {computed:08x})"]
    assert McapScan(bytes(changed)).summary_records() == []


def test_summary_records_keep_schemas_and_channels_only_and_stop_at_a_bad_record():
    statistics = record(0x0B, struct.pack("<QHIIIQQ", 0, 0, 0, 0, 0, 0, 0) + struct.pack("<I", 0))
    data = with_summary(statistics + SCHEMA + CHANNEL)
    assert [op for op, _ in McapScan(data).summary_records()] == [0x03, 0x04]
    broken_channel = record(0x04, struct.pack("<HH", 2, 1) + struct.pack("<I", 50))
    data = with_summary(SCHEMA + broken_channel + CHANNEL)
    assert [op for op, _ in McapScan(data).summary_records()] == [0x03]
    # a record whose length runs into the Footer ends the summary
    data = with_summary(SCHEMA + struct.pack("<BQ", 0x04, 500))
    assert [op for op, _ in McapScan(data).summary_records()] == [0x03]


@pytest.mark.parametrize("start", [3, 10**6])
def test_a_footer_whose_summary_start_is_outside_the_file_is_reported(start):
    data = with_summary(SCHEMA, start=start)
    footer_at = len(data) - len(MAGIC) - len(FOOTER)
    scan, _ = walk(data)
    assert any(p.text == f"offset {footer_at}: footer's summary start {start} is not in the file"
               for p in scan.problems), scan.problems
    assert McapScan(data).summary_records() == []


def test_the_data_section_crc_covers_every_byte_before_the_data_end_record():
    body = MAGIC + HEADER + SCHEMA + CHANNEL + chunk_with(MSG_A)
    good = body + record(0x0F, struct.pack("<I", zlib.crc32(body))) + FOOTER + MAGIC
    assert walk(good)[0].problems == []
    wrong = zlib.crc32(body) ^ 1
    bad = body + record(0x0F, struct.pack("<I", wrong)) + FOOTER + MAGIC
    scan, _ = walk(bad)
    assert [p.text for p in scan.problems] == [
        f"offset {len(body)}: data section CRC mismatch (stored {wrong:08x}, computed "
        f"{zlib.crc32(body):08x}): the file changed after it was written"]


def test_a_footer_without_data_end_and_with_bytes_after_it():
    data = MAGIC + HEADER + FOOTER + MAGIC + b"x"
    scan, _ = walk(data)
    footer_at = len(MAGIC) + len(HEADER)
    end = footer_at + len(FOOTER)
    assert [p.text for p in scan.problems] == [
        f"offset {footer_at}: footer without a DataEnd record before it",
        f"offset {end}: the footer is not followed by the MCAP magic and the end of the file"]


def test_a_record_claiming_bytes_past_the_end_of_a_closed_file_is_skipped_to_data_end():
    at = len(MAGIC) + len(HEADER)
    bad = struct.pack("<BQ", 0x03, 10**6) + b"\x00" * 5
    data = MAGIC + HEADER + bad + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    assert [p.text for p in scan.problems] == [
        f"offset {at}: record (opcode 0x03) claims {10**6} bytes, past the end of the file; "
        f"{len(bad)} bytes skipped to the next record that checks out"]
    assert [op for op, _ in records] == [0x01, 0x0F]
    assert not scan.truncated


def test_a_record_that_does_not_parse_and_is_not_followed_by_a_record_resyncs():
    at = len(MAGIC) + len(HEADER)
    # a Channel 3 bytes long (its id and schema id need 4), then 0xee (no opcode) bytes
    junk = record(0x04, b"\x01\x00\x01") + b"\xee" * 7
    data = MAGIC + HEADER + junk + chunk_with(MSG_A) + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    assert len(scan.problems) == 1
    assert scan.problems[0].text.startswith(f"offset {at}: Channel record does not parse")
    assert scan.problems[0].text.endswith(f"; {len(junk)} bytes skipped to the next record that "
                                          "checks out")
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a"]
    # an unknown opcode not followed by a record: resync too
    junk = record(0x42, b"ab") + b"\xee" * 3
    data = MAGIC + HEADER + junk + chunk_with(MSG_A) + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    assert [p.text for p in scan.problems] == [
        f"offset {at}: unknown record opcode 0x42; {len(junk)} bytes skipped to the next "
        "record that checks out"]
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a"]


def test_a_killed_file_s_cut_chunk_counts_its_complete_messages():
    whole = chunk_with(MSG_A + MSG_B + message(1, 2, 12, b"ccc"))
    cut = whole[:-12]  # the last message loses 12 of its 34 bytes (the magic after it: 8)
    scan, records = walk(unclosed(cut))
    assert scan.problems == [] and scan.truncated
    assert (scan.recovered_messages, scan.cut_chunk_messages) == (2, 2)
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]
    # the same cut in a file that ends with the magic (no Footer): damage, reported
    scan, records = walk(unclosed(cut) + MAGIC)
    at = len(MAGIC) + len(HEADER)
    assert any(p.chunk and p.offset == at and p.text.endswith("read its 2 complete messages")
               for p in scan.problems), scan.problems


def test_keep_corrupt_reads_a_crc_mismatch_chunk_and_counts_it_recovered():
    bad = chunk_with(MSG_A + MSG_B, crc=zlib.crc32(MSG_A + MSG_B) ^ 0xFF)
    data = closed(SCHEMA, CHANNEL, bad)
    scan, records = walk(data)
    assert [(p.chunk, p.messages) for p in scan.problems] == [(True, 2)]
    assert scan.problems[0].text.endswith("its 2 messages skipped")
    assert (scan.recovered_messages, scan.skipped_messages) == (0, 2)
    assert [op for op, _ in records if op == OP_MESSAGE] == []
    scan, records = walk(data, keep_corrupt=True)
    assert [(p.chunk, p.messages) for p in scan.problems] == [(True, 0)]
    assert scan.problems[0].text.endswith("its 2 messages kept (--keep-corrupt)")
    assert (scan.recovered_messages, scan.skipped_messages) == (2, 0)
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]


def test_resync_passes_over_a_chunk_opcode_whose_fields_do_not_parse():
    at = len(MAGIC) + len(HEADER)
    # an unknown record, then 0x06 (the Chunk opcode) whose would-be compression name length
    # (bytes 0xee...) is far above any known name's: not a chunk start, the walk goes on
    junk = record(0x42, b"ab") + b"\xee\x06" + b"\xee" * 40
    data = MAGIC + HEADER + junk + chunk_with(MSG_A) + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    assert [p.text for p in scan.problems] == [
        f"offset {at}: unknown record opcode 0x42; {len(junk)} bytes skipped to the next "
        "record that checks out"]
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a"]


def test_the_smallest_files_trailer_and_closed_look():
    # magic + Footer + magic: the shortest file with a trailer (45 bytes)
    scan = McapScan(MAGIC + FOOTER + MAGIC)
    assert (scan.has_trailer, scan.looks_closed) == (True, True)
    # the magic alone: shorter than two magics, a recorder killed at once (no complaint)
    scan, records = walk(MAGIC)
    assert (scan.has_trailer, scan.looks_closed, scan.truncated) == (False, False, True)
    assert scan.problems == [] and records == []
    # two magics (16 bytes): "closed", but 8 bytes cannot hold a record prefix (9)
    scan, _ = walk(MAGIC + MAGIC)
    assert (scan.has_trailer, scan.looks_closed, scan.truncated) == (False, True, True)
    assert [p.text for p in scan.problems] == [
        "offset 8: the file ends inside a record prefix, but the file ends with the MCAP magic",
        "the walk did not reach the footer of a closed file"]


def test_a_chunk_length_shorter_than_its_own_head_is_read_by_its_fields():
    good = chunk_with(MSG_A)
    from_fields = len(good) - 9
    bad = good[:1] + struct.pack("<Q", 10) + good[9:]  # a record length of 10 bytes
    scan, records = walk(closed(SCHEMA, CHANNEL, bad))
    at = len(MAGIC) + len(HEADER) + len(SCHEMA) + len(CHANNEL)
    assert [p.text for p in scan.problems] == [
        f"chunk 1 at offset {at}: its record length 10 and its fields ({from_fields}) "
        f"disagree; read as {from_fields} bytes"]
    assert scan.corrupted_chunks == 1 and scan.skipped_messages == 0
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a"]


def test_a_chunk_without_crc_followed_by_no_record_is_damaged():
    bad = chunk_with(MSG_A, crc=0)
    junk = b"\xee" * 4  # no opcode starts with 0xee
    data = MAGIC + HEADER + bad + junk + chunk_with(MSG_B) + DATA_END + FOOTER + MAGIC
    scan, records = walk(data)
    at = len(MAGIC) + len(HEADER)
    assert len(scan.problems) == 1
    assert scan.problems[0].text == (
        f"chunk 1 at offset {at}: no record follows it under any of its lengths; its 1 "
        f"messages left out; {len(bad) + len(junk)} bytes skipped to the next record that "
        "checks out")
    assert scan.skipped_messages == 1 and scan.corrupted_chunks == 1
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"bb"]
    # the same chunk with its CRC: the CRC vouches for it, the walk reads it and resyncs after
    data = MAGIC + HEADER + chunk_with(MSG_A) + junk + chunk_with(MSG_B) + DATA_END + FOOTER \
        + MAGIC
    scan, records = walk(data)
    assert [r.data for op, r in records if op == OP_MESSAGE] == [b"a", b"bb"]
    assert [p.text.split(":")[0] for p in scan.problems] == [
        f"offset {at + len(bad)}"]  # the 4 junk bytes, skipped
