"""Bag integrity: the CRCs BagWriter writes, read by mcap, rosbags and our reader, and a byte
flipped anywhere in a closed bag detected by our reader (no ROS processes).

Independent facts: mcap's own reader (``validate_crcs=True``) checks the CRCs we write; the
chunk layout (which messages a chunk holds, where its records are) comes from mcap's summary
and message indexes of the intact file, not from pdsr_bag's walk."""

from __future__ import annotations

import random
import shutil
import subprocess
import zlib
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from pdsr_bag.bag_io import BagError, BagReader, BagWriter, make_qos, make_typestore
from pdsr_bag_testing import executable, tool_env
from rosbags.rosbag2 import Reader
from test_bag_io import COMMAND, PLANT, command_bytes, plant_bytes

FLIP_SEED = 24
UNIFORM_FLIPS = 200
"""Flips at uniformly drawn offsets of the whole file (the chunks' bytes dominate)."""
OUTSIDE_CHUNK_FLIPS = 200
"""Further flips drawn among the bytes outside the chunks' records (header, message indexes,
metadata, DataEnd, summary, footer, magic)."""


def small_bag(path: Path, count: int = 120, flush_every: int = 30,
              compression: str = "none") -> Path:
    """Two topics, ``count`` messages each, a chunk every ``flush_every`` steps."""
    ts = make_typestore()
    with BagWriter(path, ts, compression=compression) as writer:
        plant = writer.add_topic("/plant_state", PLANT, [make_qos()])
        command = writer.add_topic("/torque_command", COMMAND, [make_qos()])
        for i in range(count):
            writer.write(plant, 10**6 * i, plant_bytes(ts, i))
            writer.write(command, 10**6 * i + 1, command_bytes(ts, i))
            if i % flush_every == flush_every - 1:
                writer.flush()
    return path / f"{path.name}.mcap"


def chunk_layout(mcap: Path) -> list[tuple[int, int, int]]:
    """``(record start, record end, message count)`` of every chunk: offsets from mcap's chunk
    indexes, counts from the message index records mcap parses after each chunk."""
    with mcap.open("rb") as stream:
        indexes = make_reader(stream).get_summary().chunk_indexes
    with mcap.open("rb") as stream:
        counts: list[int] = []
        for record in StreamReader(stream, emit_chunks=True).records:
            if type(record).__name__ == "Chunk":
                counts.append(0)
            elif type(record).__name__ == "MessageIndex":
                counts[-1] += len(record.records)
    return [(index.chunk_start_offset, index.chunk_start_offset + index.chunk_length, count)
            for index, count in zip(indexes, counts, strict=True)]


def detected(mcap: Path) -> bool:
    """Whether our reader refuses the file or reports a problem with it."""
    try:
        reader = BagReader(mcap)
        for _ in reader.messages(raw=True):
            pass
    except BagError:
        return True
    return bool(reader.problems)


def test_every_crc_is_written_and_checked_by_mcap_and_rosbags(tmp_path):
    for compression in ("none", "zstd"):
        mcap = small_bag(tmp_path / f"bag_{compression}", compression=compression)
        with mcap.open("rb") as stream:  # raises on any chunk or data-section CRC mismatch
            records = list(StreamReader(stream, emit_chunks=True, validate_crcs=True).records)
        chunks = [r for r in records if type(r).__name__ == "Chunk"]
        assert len(chunks) == 4 and all(c.uncompressed_crc for c in chunks)
        data_end = next(r for r in records if type(r).__name__ == "DataEnd")
        data = mcap.read_bytes()
        footer_at = len(data) - 8 - 29
        summary_start = int.from_bytes(data[footer_at + 9:footer_at + 17], "little")
        # DataEnd's CRC covers the file up to the DataEnd record (13 bytes before the summary).
        assert data_end.data_section_crc == zlib.crc32(data[:summary_start - 13])
        stored = int.from_bytes(data[footer_at + 25:footer_at + 29], "little")
        assert stored == zlib.crc32(data[summary_start:footer_at + 25])
        with mcap.open("rb") as stream:
            assert sum(1 for _ in make_reader(stream, validate_crcs=True).iter_messages()) == 240
        with Reader(mcap.parent) as bag:  # rosbags checks the chunk CRCs it reads
            assert sum(1 for _ in bag.messages()) == 240
        reader = BagReader(mcap)
        assert sum(1 for _ in reader.messages()) == 240 and not reader.problems


def test_a_payload_flip_skips_exactly_its_chunk_and_names_it(tmp_path):
    mcap = small_bag(tmp_path / "bag")
    layout = chunk_layout(mcap)
    start, end, messages = layout[1]  # the second chunk
    assert messages == 60  # 30 steps of two topics
    data = bytearray(mcap.read_bytes())
    data[(start + end) // 2] ^= 0x10
    mcap.write_bytes(bytes(data))
    reader = BagReader(mcap)
    seqs = [m.message.seq for m in reader.messages() if m.topic == "/plant_state"]
    assert seqs == list(range(30)) + list(range(60, 120))
    lines = reader.warnings()
    chunk_lines = [line for line in lines if "CRC mismatch" in line and " chunk " in line]
    assert len(chunk_lines) == 1
    assert f"chunk 2 at offset {start}" in chunk_lines[0]
    assert "its 60 messages skipped" in chunk_lines[0]
    assert reader.corrupted_chunks == 1
    assert any("data section CRC mismatch" in line for line in lines)


def flip_offsets(size: int, outside: list[int], rng: random.Random) -> list[int]:
    offsets = [rng.randrange(size) for _ in range(UNIFORM_FLIPS)]
    offsets += rng.sample(outside, min(OUTSIDE_CHUNK_FLIPS, len(outside)))
    return offsets


@pytest.mark.slow  # 400 reads of a bag per compression, seconds
@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_any_flipped_byte_is_detected(tmp_path, compression):
    mcap = small_bag(tmp_path / "bag", compression=compression)
    original = mcap.read_bytes()
    assert not detected(mcap)  # the control: the intact file has no problem
    inside = set()
    for start, end, _ in chunk_layout(mcap):
        inside.update(range(start, end))
    outside = [i for i in range(len(original)) if i not in inside]
    rng = random.Random(FLIP_SEED)
    offsets = flip_offsets(len(original), outside, rng)
    assert len(offsets) >= 400
    missed = []
    for offset in offsets:
        flipped = bytearray(original)
        flipped[offset] ^= rng.randrange(1, 256)
        mcap.write_bytes(bytes(flipped))
        if not detected(mcap):
            missed.append(offset)
    assert missed == []


@pytest.mark.slow  # two tool processes
def test_the_tools_exit_non_zero_or_warn_on_a_flipped_bag(tmp_path):
    mcap = small_bag(tmp_path / "bag")
    layout = chunk_layout(mcap)
    data = bytearray(mcap.read_bytes())
    data[(layout[0][0] + layout[0][1]) // 2] ^= 0x01
    mcap.write_bytes(bytes(data))
    result = subprocess.run([executable("bag_info"), str(mcap.parent)], env=tool_env(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert "Corrupted:         1 corrupted chunk" in result.stdout
    plots = tmp_path / "plots"
    copy = tmp_path / "copy"
    shutil.copytree(mcap.parent, copy)
    result = subprocess.run([executable("pdsr_plot"), str(copy), "--out", str(plots)],
                            env=tool_env(), capture_output=True, text=True, timeout=120)
    assert "Traceback" not in result.stderr
    assert "CRC mismatch" in result.stderr


def garbage_frames(good: bytes) -> list[bytes]:
    """Frames on /plant_state that do not decode as a PlantState (each class of issue 24)."""
    huge_string = good[:12] + (0xFFFFFFF0).to_bytes(4, "little") + good[16:]
    bad_utf8 = good[:16] + b"\xff\xfe\xfd\xfc\xfb" + good[21:]
    return [b"", b"\x00\x01\x00\x00", good[:20], huge_string, bad_utf8, good + bytes(64),
            bytes(random.Random(FLIP_SEED).randrange(256) for _ in range(len(good)))]


def run_with_garbage(tmp_path: Path) -> tuple[Path, int, int]:
    """A pdsr run (test_plot's synthetic one) copied with garbage frames between its
    /plant_state messages; returns (bag, good messages, garbage frames)."""
    from pdsr_bag_testing import write_run

    source = tmp_path / "clean"
    write_run(source)
    ts = make_typestore()
    reader = BagReader(source)
    items = list(reader.messages(raw=True))
    good_plant = next(item.message for item in items if item.topic == "/plant_state")
    garbage = garbage_frames(good_plant)
    bag = tmp_path / "garbage"
    inserted = 0
    with BagWriter(bag, ts) as writer:
        connections = {name: writer.add_topic(name, info.msgtype, [make_qos()])
                       for name, info in reader.topics.items()}
        for index, item in enumerate(items):
            writer.write(connections[item.topic], item.log_time_ns, item.message)
            if index % 500 == 250 and inserted < len(garbage):
                writer.write(connections["/plant_state"], item.log_time_ns, garbage[inserted])
                inserted += 1
    return bag, len(items), inserted


@pytest.mark.slow  # three tool processes
def test_undecodable_frames_are_skipped_and_counted_by_every_reader(tmp_path):
    from pdsr_bag.bag_player import load_messages

    bag, good, garbage = run_with_garbage(tmp_path)
    assert garbage == 7
    reader = BagReader(bag)
    assert sum(1 for _ in reader.messages()) == good
    assert reader.undecodable == {"/plant_state": garbage} and not reader.problems
    assert reader.warnings() == [f"{bag}: 7 messages on /plant_state do not decode as "
                                 "pdsr_msgs/msg/PlantState: skipped"]

    _reader, items = load_messages(str(bag), None)  # the player replays only what decodes
    assert len(items) == good

    result = subprocess.run([executable("bag_info"), str(bag)], env=tool_env(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "Traceback" not in result.stderr
    assert "Undecodable:       7 messages (/plant_state: 7)" in result.stdout
    assert result.stderr.count("\n") == 1 and "7 messages on /plant_state" in result.stderr

    out = tmp_path / "plots"
    result = subprocess.run([executable("pdsr_plot"), str(bag), "--out", str(out)],
                            env=tool_env(), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == (f"pdsr_plot: warning: {bag}: 7 messages on /plant_state "
                                     "do not decode as pdsr_msgs/msg/PlantState: skipped")
    assert (out / "metrics.json").is_file()
    strict = subprocess.run([executable("pdsr_plot"), str(bag), "--out", str(out / "s"),
                             "--strict"], env=tool_env(), capture_output=True, text=True,
                            timeout=300)
    assert strict.returncode == 1 and "Traceback" not in strict.stderr


def test_a_corrupted_first_chunk_does_not_orphan_the_later_ones(tmp_path):
    """The first chunk holds the Schema and Channel records; the summary repeats them."""
    mcap = small_bag(tmp_path / "bag")
    _start, end, messages = chunk_layout(mcap)[0]
    data = bytearray(mcap.read_bytes())
    data[end - 10] ^= 0x08  # in the last message of the first chunk
    mcap.write_bytes(bytes(data))
    reader = BagReader(mcap)
    seqs = [m.message.seq for m in reader.messages() if m.topic == "/plant_state"]
    assert seqs == list(range(30, 120)) and messages == 60
    assert reader.corrupted_chunks == 1
