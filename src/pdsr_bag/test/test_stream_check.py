"""The recording part of the health gate: samples missing from a bag, named and counted.

The bags are written with the project's writer (BagWriter) with seqs chosen by hand, so the
missing ranges and counts below are known independently of the checker.
"""

from __future__ import annotations

import json

from pdsr_bag.bag_io import BagWriter, make_qos, make_typestore
from pdsr_bag.stream_check import EXIT_DEGRADED, main, stream_losses
from pdsr_bag_testing import make

PLANT = "pdsr_msgs/msg/PlantState"


def write_seqs(path, seqs, lost_by_topic: dict | None = None) -> None:
    """A bag whose /plant_state holds exactly ``seqs``, in that order; ``lost_by_topic``: the
    recorder's lost-sample counts in its custom data."""
    ts = make_typestore()
    types = ts.types
    with BagWriter(path, ts) as writer:
        writer.set_custom_data("pdsr_bag.lost_by_topic", json.dumps(lost_by_topic or {}))
        plant = writer.add_topic("/plant_state", PLANT, [make_qos(depth=1000)])
        for index, seq in enumerate(seqs):
            header = types["std_msgs/msg/Header"](
                stamp=types["builtin_interfaces/msg/Time"](sec=seq // 1000,
                                                           nanosec=(seq % 1000) * 10**6),
                frame_id="")
            message = make(types[PLANT], header=header, seq=seq)
            writer.write(plant, 10**6 * index, bytes(ts.serialize_cdr(message, PLANT)))


def summary_file(tmp_path, published: int):
    path = tmp_path / "realtime_summary.json"
    path.write_text(json.dumps({"steps": published - 1, "states_published": published}))
    return path


def test_gaps_head_and_tail_against_the_published_count() -> None:
    seqs = [*range(3, 40), *range(60, 95)]  # 0-2, 40-59 and 95-99 missing of 100
    losses = stream_losses(seqs, expected=100)
    assert losses.missing == ((0, 2), (40, 59), (95, 99))
    assert (losses.lost, losses.recorded) == (3 + 20 + 5, 72)


def test_duplicates_count_once_and_an_unknown_count_sees_only_inner_gaps() -> None:
    losses = stream_losses([0, 1, 1, 2, 5, 5, 6], expected=None)
    assert (losses.missing, losses.lost, losses.recorded) == (((3, 4),), 2, 5)
    assert stream_losses([], expected=4).missing == ((0, 3),)
    assert stream_losses(range(10), expected=10).lost == 0


def test_seqs_beyond_the_published_count_are_not_samples_of_it() -> None:
    losses = stream_losses([0, 1, 2, 7], expected=3)
    assert (losses.lost, losses.unexpected) == (0, 1)


def test_a_bag_with_a_gap_fails_the_gate_naming_topic_and_number(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    write_seqs(bag, [seq for seq in range(1000) if not 300 <= seq < 550])
    metrics = tmp_path / "metrics.json"
    metrics.write_text(json.dumps({"rms_error_after_1s": 1e-8}))
    code = main([str(bag), "--summary", str(summary_file(tmp_path, 1000)),
                 "--metrics", str(metrics)])
    out = capsys.readouterr()
    assert code == EXIT_DEGRADED
    assert "/plant_state: 250 of 1000 samples lost in the bag" in out.err
    assert "missing seq 300-549" in out.err
    recording = json.loads(metrics.read_text())["recording"]
    assert (recording["lost"], recording["recorded"], recording["published"]) == (250, 750, 1000)
    assert recording["missing"] == [[300, 549]] and recording["degraded"] is True
    assert json.loads(metrics.read_text())["rms_error_after_1s"] == 1e-8  # kept


def test_a_bag_short_of_the_published_count_fails_too(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    write_seqs(bag, range(800))  # consecutive, but the plant published 1000
    code = main([str(bag), "--summary", str(summary_file(tmp_path, 1000))])
    assert code == EXIT_DEGRADED
    assert "200 of 1000 samples lost" in capsys.readouterr().err


def test_a_whole_bag_passes(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    write_seqs(bag, range(1000))
    assert main([str(bag), "--summary", str(summary_file(tmp_path, 1000))]) == 0
    assert "/plant_state: 1000 of 1000 samples recorded, none lost" in capsys.readouterr().out


def test_a_summary_without_the_count_is_one_line_and_exit_1(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    write_seqs(bag, range(10))
    summary = tmp_path / "old.json"
    summary.write_text(json.dumps({"steps": 9}))
    assert main([str(bag), "--summary", str(summary)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "states_published" in err[0]


def test_samples_the_recorder_lost_on_another_topic_fail_the_gate_too(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    write_seqs(bag, range(100), {"/plant_state": 0, "/torque_command": 12})
    metrics = tmp_path / "metrics.json"
    assert main([str(bag), "--published", "100", "--metrics", str(metrics)]) == EXIT_DEGRADED
    err = capsys.readouterr().err
    assert "/torque_command: the recorder lost 12 samples" in err
    assert "/plant_state" not in err  # whole: not named
    recording = json.loads(metrics.read_text())["recording"]
    assert recording["recorder_lost_by_topic"] == {"/torque_command": 12}
    assert recording["lost"] == 0 and recording["degraded"] is True
