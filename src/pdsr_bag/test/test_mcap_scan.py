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
