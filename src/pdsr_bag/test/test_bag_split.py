"""BagWriter splitting (ros2 bag record -b/-d) driven by the messages' log times, no DDS: the
files, metadata.yaml, and the set read back as one bag by our reader, rosbags and mcap."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader
from pdsr_bag.bag_io import BagError, BagReader, BagWriter, make_qos, make_typestore, split_due
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

STRING = "std_msgs/msg/String"
STEP_NS = 100_000_000
"""One message every 0.1 s of log time."""
SECOND_NS = 1_000_000_000
MCAP_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
"""Bytes of an MCAP Message record besides its data (opcode, length, channel id, sequence, log
and publish time: the MCAP specification)."""


def string_bytes(ts, text: str) -> bytes:
    return bytes(ts.serialize_cdr(ts.types[STRING](data=text), STRING))


def metadata(bag) -> dict:
    return YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_split_due_by_hand():
    assert not split_due(None, 10**9, 10**12, max_bytes=1, max_duration_ns=1)  # empty file
    assert not split_due(0, 99, 5, max_bytes=100)
    assert split_due(0, 100, 5, max_bytes=100)
    assert not split_due(10, 0, 10 + SECOND_NS, max_duration_ns=SECOND_NS)  # not more than
    assert split_due(10, 0, 11 + SECOND_NS, max_duration_ns=SECOND_NS)
    assert not split_due(0, 10**9, 10**15)  # both off


def test_duration_split_by_log_time(tmp_path):
    """40 messages 0.1 s apart, -d 1 s: a message more than 1 s after its file's first starts
    the next file, so the files hold i = 0..10, 11..21, 22..32, 33..39; a topic added after the
    first split (its messages at the same log times) is defined in the files from then on."""
    ts = make_typestore()
    bag = tmp_path / "split"
    with BagWriter(bag, ts, max_bag_duration_ns=SECOND_NS) as writer:
        chatter = writer.add_topic("/chatter", STRING, [make_qos()])
        late = None
        for i in range(40):
            writer.write(chatter, i * STEP_NS, string_bytes(ts, f"m{i}"))
            if i == 15:
                late = writer.add_topic("/late", STRING, [make_qos()])
            if late is not None and i >= 16:
                writer.write(late, i * STEP_NS, string_bytes(ts, f"late{i}"))
    names = [f"split_{k}.mcap" for k in range(4)]
    info = metadata(bag)
    assert info["relative_file_paths"] == names
    assert sorted(p.name for p in bag.glob("*.mcap")) == names
    late_per_file = [0, 21 - 16 + 1, 11, 7]  # /late from i = 16
    chatter_per_file = [11, 11, 11, 7]
    assert [f["message_count"] for f in info["files"]] == [
        c + n for c, n in zip(chatter_per_file, late_per_file, strict=True)]
    assert [f["starting_time"]["nanoseconds_since_epoch"] for f in info["files"]] == [
        0, 11 * STEP_NS, 22 * STEP_NS, 33 * STEP_NS]
    assert info["message_count"] == 40 + 24
    for name, chatter_count in zip(names, chatter_per_file, strict=True):
        with (bag / name).open("rb") as stream:  # each file alone: a complete MCAP
            reader = make_reader(stream)
            summary = reader.get_summary()
            assert summary is not None and summary.statistics is not None
            texts = [m.data for _s, _c, m in reader.iter_messages(topics=["/chatter"])]
            assert len(texts) == chatter_count
    ours = [(m.topic, m.message.data) for m in BagReader(bag).messages()]
    assert [text for topic, text in ours if topic == "/chatter"] == [f"m{i}" for i in range(40)]
    assert [text for topic, text in ours if topic == "/late"] == [
        f"late{i}" for i in range(16, 40)]
    with Reader(bag) as reader:  # rosbags: the set is one bag
        stamps = [stamp for _c, stamp, _d in reader.messages()]
        assert reader.message_count == 64
    assert sorted(stamps) == sorted([i * STEP_NS for i in range(40)]
                                    + [i * STEP_NS for i in range(16, 40)])


def test_size_split(tmp_path):
    """Equal messages of R bytes of record, -b B: each file but the last holds the same n
    messages, the fewest that reach B with the file's head (< 2 KiB here): (n-1) R < B <= n R
    + 2 KiB; every file is at least B on disk."""
    ts = make_typestore()
    bag = tmp_path / "sized"
    limit = 10_000
    payload = string_bytes(ts, "x" * 480)
    record = MCAP_MESSAGE_OVERHEAD + len(payload)
    with BagWriter(bag, ts, max_bag_size=limit) as writer:
        chatter = writer.add_topic("/chatter", STRING, [make_qos()])
        for i in range(200):
            writer.write(chatter, i, payload)
    counts = [f["message_count"] for f in metadata(bag)["files"]]
    assert sum(counts) == 200 and len(counts) >= 5
    n = counts[0]
    assert counts[:-1] == [n] * (len(counts) - 1) and 0 < counts[-1] <= n
    assert (n - 1) * record < limit <= n * record + 2048
    for name in metadata(bag)["relative_file_paths"][:-1]:
        assert (bag / name).stat().st_size >= limit
    assert len(list(BagReader(bag).messages(raw=True))) == 200


def test_no_split_by_default_keeps_one_file(tmp_path):
    ts = make_typestore()
    with BagWriter(tmp_path / "one", ts) as writer:
        chatter = writer.add_topic("/chatter", STRING, [make_qos()])
        for i in range(30):
            writer.write(chatter, i * SECOND_NS, string_bytes(ts, "a"))
    assert metadata(tmp_path / "one")["relative_file_paths"] == ["one.mcap"]


def test_negative_limits_are_refused(tmp_path):
    with pytest.raises(BagError, match="max_bag_size"):
        BagWriter(tmp_path / "bad", max_bag_size=-1)


@pytest.mark.slow  # pdsr_plot twice (matplotlib)
def test_a_split_run_plots_and_reindexes_as_the_single_file(tmp_path):
    """A run split by convert into 1-s files: pdsr_plot computes the same metrics as from the
    single file, and bag_reindex takes every file."""
    import json

    from pdsr_bag.bag_convert import main as convert
    from pdsr_bag_testing import TS, N, write_run

    from pdsr_bag import bag_reindex
    from pdsr_studies import plot

    single = tmp_path / "single"
    write_run(single)
    options = tmp_path / "split.yaml"
    options.write_text(f"output_bags:\n- uri: {tmp_path / 'split'}\n  all_topics: true\n"
                       "  max_bagfile_duration: 1\n")
    assert convert(["-i", str(single), "-o", str(options)]) == 0
    names = metadata(tmp_path / "split")["relative_file_paths"]
    assert len(names) == int((N - 1) * TS // 1) + 1 >= 2  # a file per started second
    for bag, out in ((single, "one"), (tmp_path / "split", "many")):
        assert plot.main([str(bag), "--out", str(tmp_path / out)]) == 0
    assert json.loads((tmp_path / "one" / "metrics.json").read_text()) == json.loads(
        (tmp_path / "many" / "metrics.json").read_text())
    assert bag_reindex.run([str(tmp_path / "split")]) == 0
