"""bag_io: writing with rosbags, reading with the project's reader, rosbags and mcap; errors."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from pdsr_bag.bag_io import BagError, BagReader, BagWriter, make_qos, make_typestore
from pdsr_bag_testing import executable, old_layout_typestore, tool_env
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

PLANT = "pdsr_msgs/msg/PlantState"
COMMAND = "pdsr_msgs/msg/TorqueCommand"


def plant_bytes(ts, i: int, old_layout: bool = False) -> bytes:
    """PlantState ``i``; ``old_layout``: without applied_state_seq (``ts`` of that layout)."""
    types = ts.types
    newer = {} if old_layout else {"applied_state_seq": i - 1}
    msg = types[PLANT](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=i // 100, nanosec=(i % 100) * 10**7),
            frame_id="plane",
        ),
        seq=i, theta=0.01 * i, theta_dot=-0.5 * i, alpha=0.1, alpha_dot=0.0, alpha_ddot=0.0,
        phi=0.0, phi_dot=0.0, x=2.0 + i, applied_torque=0.25, **newer,
    )
    return bytes(ts.serialize_cdr(msg, PLANT))


def command_bytes(ts, i: int) -> bytes:
    types = ts.types
    msg = types[COMMAND](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=i), frame_id=""
        ),
        state_seq=i, torque=1.0 - i, torque_unsaturated=3.0 * i,
    )
    return bytes(ts.serialize_cdr(msg, COMMAND))


def write_bag(
    path: Path, count: int = 200, flush_every: int = 0, command_reliable: bool = False,
    old_layout: bool = False, command_depth: int = 5,
) -> None:
    """``old_layout``: PlantState as recorded before applied_state_seq existed;
    ``command_depth``: the history depth offered for /torque_command."""
    ts = old_layout_typestore() if old_layout else make_typestore()
    with BagWriter(path, ts) as writer:
        plant = writer.add_topic("/plant_state", PLANT, [make_qos(depth=1000)])
        offered = [make_qos(reliable=command_reliable, depth=command_depth)]
        command = writer.add_topic("/torque_command", COMMAND, offered)
        for i in range(count):
            writer.write(plant, 10**7 * i, plant_bytes(ts, i, old_layout))
            writer.write(command, 10**7 * i + 1, command_bytes(ts, i))
            if flush_every and i % flush_every == flush_every - 1:
                writer.flush()


def test_type_hashes_match_rosidl():
    ts = make_typestore()
    msg_dir = Path(get_package_share_directory("pdsr_msgs")) / "msg"
    names = sorted(p.stem for p in msg_dir.glob("*.json"))
    assert names == ["ControllerState", "PlantState", "SlopeState", "TorqueCommand"]
    for name in names:
        rosidl = json.loads((msg_dir / f"{name}.json").read_text())["type_hashes"][0]
        assert rosidl["type_name"] == f"pdsr_msgs/msg/{name}"
        assert ts.hash_rihs01(f"pdsr_msgs/msg/{name}") == rosidl["hash_string"]


def test_a_bag_recorded_before_applied_state_seq_reads_with_its_own_schema(tmp_path):
    bag = tmp_path / "old"
    write_bag(bag, count=20, old_layout=True)
    plants = [item.message for item in BagReader(bag).messages(["/plant_state"])]
    assert [m.seq for m in plants] == list(range(20))
    assert [m.x for m in plants] == [2.0 + i for i in range(20)]
    assert all(m.applied_torque == 0.25 for m in plants)
    assert not any(hasattr(m, "applied_state_seq") for m in plants)
    # today's layout is 8 bytes longer (one int64 at the end): the old bytes are not it
    raw = next(BagReader(bag).messages(["/plant_state"], raw=True)).message
    assert len(raw) + 8 == len(plant_bytes(make_typestore(), 0))


def test_schema_upgrade_brings_old_messages_into_today_s_layout(tmp_path):
    from pdsr_bag.schema_upgrade import SchemaUpgrade

    bag = tmp_path / "old"
    write_bag(bag, count=5, old_layout=True)
    reader = BagReader(bag)
    raw = [item.message for item in reader.messages(["/plant_state"], raw=True)]
    upgrade = SchemaUpgrade(reader.typestore)
    assert upgrade.missing_fields(PLANT) == ("applied_state_seq",)
    assert upgrade.missing_fields(COMMAND) == ()
    today = make_typestore()
    for i, data in enumerate(raw):
        message = today.deserialize_cdr(upgrade.upgrade(data, PLANT), PLANT)
        assert message.applied_state_seq == -1  # unknown, not "the command of state 0"
        old = reader.typestore.deserialize_cdr(data, PLANT)
        assert (message.seq, message.x, message.header.frame_id) == (i, 2.0 + i, "plane")
        assert all(getattr(message, name) == getattr(old, name) for name in
                   ("theta", "theta_dot", "alpha", "phi", "phi_dot", "applied_torque"))


def test_written_bag_reads_back_with_all_three_readers(tmp_path):
    bag = tmp_path / "bag"
    write_bag(bag, count=300)
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == 600
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/plant_state"]["message_count"] == 300
    qos = topics["/torque_command"]["topic_metadata"]["offered_qos_profiles"]
    assert qos[0]["reliability"] == "best_effort" and qos[0]["depth"] == 5
    assert topics["/plant_state"]["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 1000

    # the project's reader
    reader = BagReader(bag)
    items = list(reader.messages())
    assert not reader.truncated
    plants = [m.message for m in items if m.topic == "/plant_state"]
    assert [p.seq for p in plants] == list(range(300))
    assert [p.x for p in plants] == [2.0 + i for i in range(300)]
    assert [m.log_time_ns for m in items if m.topic == "/plant_state"] == [
        10**7 * i for i in range(300)
    ]

    # rosbags
    ts = make_typestore()
    with Reader(bag) as rb:
        seen = [(c.topic, ts.deserialize_cdr(raw, c.msgtype)) for c, _t, raw in rb.messages()]
    commands = [m for topic, m in seen if topic == "/torque_command"]
    assert [c.torque for c in commands] == [1.0 - i for i in range(300)]

    # mcap + mcap-ros2-support
    with (bag / "bag.mcap").open("rb") as stream:
        decoded = list(make_reader(stream, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages())
    thetas = [m.theta for _s, ch, _m, m in decoded if ch.topic == "/plant_state"]
    assert thetas == [0.01 * i for i in range(300)]


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_fast_write_gives_the_bytes_of_rosbags_own_writer(tmp_path, compression):
    """BagWriter.write packs the MCAP Message record itself; the file must be byte for byte the
    one rosbags' Writer.write makes from the same calls: two topics, log times out of order
    (the start/end times are minima/maxima, not first/last), more than 1 MiB so that chunks
    close on size, and a flush in between."""
    ts = make_typestore()
    paths = {}
    for how in ("fast", "rosbags"):
        bag = tmp_path / how / "bag"
        bag.parent.mkdir()
        writer = BagWriter(bag, ts, compression=compression)
        writer.open()
        plant = writer.add_topic("/plant_state", PLANT, [make_qos(depth=1000)])
        command = writer.add_topic("/torque_command", COMMAND, [make_qos()])
        write = writer.write if how == "fast" else writer._writer.write
        for i in range(6000):  # ~190 bytes per pair: ~1.1 MiB
            log_time = 10**6 * i + (7919 * i) % 5000  # not monotonic
            write(plant, log_time, plant_bytes(ts, i))
            write(command, 10**10 - log_time, command_bytes(ts, i))
            if i == 2500:
                writer.flush()
        counts = writer.message_counts()
        writer.close()
        assert counts == {"/plant_state": 6000, "/torque_command": 6000}
        paths[how] = bag
    fast, slow = (paths[h] / "bag.mcap" for h in ("fast", "rosbags"))
    if compression == "none":
        assert fast.stat().st_size > 2**20  # so some chunks were closed on size
    assert fast.read_bytes() == slow.read_bytes()
    assert ((paths["fast"] / "metadata.yaml").read_text()
            == (paths["rosbags"] / "metadata.yaml").read_text())


def test_writer_refuses_an_existing_bag(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag").open()


def test_flushed_chunks_survive_a_missing_footer(tmp_path):
    """A copy of the file taken while recording (no summary, no footer, half a chunk at the
    end) still yields every flushed message, with our reader and with mcap's; ours also reads
    the complete records of the half chunk."""
    ts = make_typestore()
    bag = tmp_path / "bag"
    writer = BagWriter(bag, ts)
    writer.open()
    plant = writer.add_topic("/plant_state", PLANT, [make_qos()])
    for i in range(250):
        writer.write(plant, i, plant_bytes(ts, i))
        if i == 199:
            writer.flush()
            flushed_size = writer.mcap_path.stat().st_size
    writer.flush()  # the chunk of messages 200-249, of which only half will be kept
    snapshot = writer.mcap_path.read_bytes()
    writer.close()
    assert len(snapshot) > flushed_size
    cut = flushed_size + (len(snapshot) - flushed_size) // 2
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(bag / "metadata.yaml", killed / "metadata.yaml")  # the provisional one is similar
    (killed / "bag.mcap").write_bytes(snapshot[:cut])
    meta = (killed / "metadata.yaml")
    meta.write_text(meta.read_text().replace("killed", "bag"))

    reader = BagReader(killed / "bag.mcap")
    seqs = [m.message.seq for m in reader.messages()]
    assert reader.truncated
    # The last chunk (uncompressed, messages 200-249 only) has a 49-byte head (prefix 9, times
    # and size 24, CRC 4, empty compression name 4, records length 8); every Message record is
    # 9 + 22 + len(payload) bytes (all payloads here have the same length).
    record_bytes = 9 + 22 + len(plant_bytes(ts, 200))
    complete = (cut - flushed_size - 49) // record_bytes
    assert 0 < complete < 50
    assert seqs == list(range(200 + complete))
    with pytest.raises(BagError, match="truncated"):
        list(BagReader(killed / "bag.mcap", allow_truncated=False).messages())

    with (killed / "bag.mcap").open("rb") as stream:
        got = []
        with pytest.raises(EndOfFile):
            for _s, _c, message in NonSeekingReader(stream).iter_messages(log_time_order=False):
                got.append(message.log_time)
    assert got == list(range(200))


def test_bare_mcap_from_mcap_ros2_writer(tmp_path):
    from mcap_ros2.writer import Writer as Ros2Writer

    ts = make_typestore()
    msgdef, _ = ts.generate_msgdef(COMMAND, ros_version=2)
    path = tmp_path / "foreign_tool.mcap"
    with path.open("wb") as stream:
        writer = Ros2Writer(stream)
        schema = writer.register_msgdef("pdsr_msgs/TorqueCommand", msgdef)
        for i in range(20):
            writer.write_message(
                topic="/torque_command", schema=schema, log_time=1000 + i, publish_time=1000 + i,
                message={"header": {"stamp": {"sec": 1, "nanosec": i}, "frame_id": "f"},
                         "state_seq": i, "torque": 0.5 * i, "torque_unsaturated": -1.0},
            )
        writer.finish()
    items = list(BagReader(path).messages())
    assert [m.message.torque for m in items] == [0.5 * i for i in range(20)]
    assert {m.msgtype for m in items} == {COMMAND}


def _foreign_files(tmp_path: Path) -> dict[str, Path]:
    from mcap.writer import Writer as McapWriter

    files = {}
    files["missing"] = tmp_path / "does_not_exist"
    text = tmp_path / "notes.mcap"
    text.write_text("hello, I am not a bag\n" * 10)
    files["text"] = text
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    files["empty"] = empty
    good = tmp_path / "good"
    write_bag(good, count=50)
    header_cut = tmp_path / "header_cut.mcap"
    header_cut.write_bytes((good / "good.mcap").read_bytes()[:12])
    files["header_cut"] = header_cut
    nobag = tmp_path / "plain_dir"
    nobag.mkdir()
    (nobag / "readme.txt").write_text("x")
    files["plain_dir"] = nobag
    json_mcap = tmp_path / "json.mcap"
    with json_mcap.open("wb") as stream:
        writer = McapWriter(stream)
        writer.start(profile="", library="test")
        schema = writer.register_schema("Point", "jsonschema", b"{}")
        channel = writer.register_channel("/points", "json", schema)
        writer.add_message(channel, log_time=1, data=b'{"x": 1}', publish_time=1)
        writer.finish()
    files["json"] = json_mcap
    bad_meta = tmp_path / "bad_meta"
    bad_meta.mkdir()
    (bad_meta / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    files["bad_meta"] = bad_meta
    missing_file = tmp_path / "missing_file"
    shutil.copytree(good, missing_file)
    (missing_file / "good.mcap").unlink()
    files["missing_file"] = missing_file
    return files


def test_reader_errors_are_bag_errors(tmp_path):
    for name, path in _foreign_files(tmp_path).items():
        with pytest.raises(BagError) as caught:
            list(BagReader(path).messages())
        text = str(caught.value)
        assert "\n" not in text and str(path) in text, (name, text)


@pytest.mark.slow  # a process per foreign file
@pytest.mark.parametrize("tool", ["pdsr_plot", "bag_player"])
def test_cli_one_line_errors(tmp_path, tool):
    for name, path in _foreign_files(tmp_path).items():
        args = [executable(tool), str(path)]
        if tool == "pdsr_plot":
            args += ["--out", str(tmp_path / f"plots_{name}")]
        result = subprocess.run(args, env=tool_env(), capture_output=True, text=True, timeout=60)
        assert result.returncode != 0, (name, result.stdout)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in result.stderr, (name, result.stderr)
        assert lines[0].startswith(f"{tool}: error:"), (name, lines)


@pytest.mark.parametrize(
    "args", [["--rate", "0"], ["--rate", "x"], ["--clock", "-1"], ["--nope"], []]
)
def test_player_argument_errors_are_one_line(tmp_path, args):
    bag = tmp_path / "bag"
    write_bag(bag, count=5)
    command = [executable("bag_player")] + ([str(bag)] if args else []) + args
    result = subprocess.run(command, env=tool_env(), capture_output=True, text=True, timeout=60)
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
