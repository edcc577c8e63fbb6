"""ros2 bag record/play options -> the recorder's parameters and the player's arguments, and
the one-line refusals, without processes."""

from __future__ import annotations

import pytest
from pdsr_cli.bag import record_parameters
from pdsr_cli.graph import CliError
from pdsr_cli.main import build_parser, main


def parameters(*argv: str) -> list[str]:
    args = build_parser().parse_args(["bag", "record", *argv])
    given = record_parameters(args)
    assert given[0::2] == ["-p"] * (len(given) // 2)
    return given[1::2]


def test_record_options_become_recorder_parameters(tmp_path):
    out = tmp_path / "run"
    assert parameters("-a", "-d", "1", "-b", "4096", "--exclude-regex", "rosout",
                      "--start-paused", "-o", str(out)) == [
        "bag.compression:=none", f"bag.path:={out}", "bag.exclude_regex:='rosout'",
        "bag.max_bag_size:=4096", "bag.max_bag_duration:=1.0", "bag.paused:=true"]
    assert parameters("/a", "--topics", "/b", "-e", "^/x|y'", "--compression-mode", "file",
                      "--compression-format", "zstd") == [
        "bag.compression:=zstd", "bag.topics:=/a,/b", "bag.regex:='^/x|y'''"]
    assert parameters("-a", "--storage-preset-profile", "zstd_small") == [
        "bag.compression:=zstd"]


@pytest.mark.parametrize(("argv", "words"), [
    (["-a", "/x"], "not both"),
    ([], "Need to specify at least one option"),
    (["/x", "--exclude-regex", "y"], "--exclude-regex argument requires"),
    (["-e", "(x"], "--regex: bad regular expression '(x'"),
    (["-a", "-b", "-1"], "--max-bag-size must be >= 0"),
    (["-a", "-d", "-2"], "--max-bag-duration must be >= 0"),
    (["-a", "--compression-format", "zstd"], "Cannot specify compression format"),
    (["-a", "-s", "sqlite3"], "only mcap"),
])
def test_bad_record_options_are_one_line(argv, words):
    with pytest.raises(CliError) as error:
        parameters(*argv)
    assert words in str(error.value) and "\n" not in str(error.value)


def test_record_refuses_an_existing_output(tmp_path, capsys):
    assert main(["bag", "record", "-a", "-o", str(tmp_path)]) == 1
    assert capsys.readouterr().err.strip() == f"Output folder '{tmp_path}' already exists."


@pytest.mark.parametrize(("argv", "words"), [
    (["--remap", "a:b"], "'a:b' is not of the form old_topic:=new_topic"),
    (["--viz", "--topics", "/a"], "--viz takes --rate and --loop only, not --topics"),
])
def test_bad_play_options_are_one_line(tmp_path, capsys, argv, words):
    assert main(["bag", "play", str(tmp_path / "none"), *argv]) == 1
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_play_viz_hands_the_bag_to_pdsr_viz(monkeypatch, tmp_path):
    from pdsr_viz import viz_node

    calls = []
    monkeypatch.setattr(viz_node, "main", lambda argv: calls.append(argv) or 0)
    assert main(["bag", "play", str(tmp_path / "b"), "--viz", "--rate", "2", "--loop"]) == 0
    assert calls == [["--bag", str(tmp_path / "b"), "--rate", "2", "--loop"]]


def test_play_options_reach_the_player(monkeypatch, tmp_path):
    from pdsr_bag import bag_player

    calls = []
    monkeypatch.setattr(bag_player, "main", lambda argv: calls.append(argv) or 0)
    assert main(["bag", "play", "B", "--start-offset", "1.5", "--playback-duration", "2",
                 "-e", "state", "-x", "truth", "--remap", "/a:=/b", "/c:=/d", "-l"]) == 0
    assert calls == [["B", "--rate", "1.0", "--loop", "--start-offset", "1.5",
                      "--playback-duration", "2", "--regex", "state", "--exclude-regex", "truth",
                      "--ros-args", "-r", "/a:=/b", "-r", "/c:=/d"]]


def test_rt_priority_records_in_realtime_mode_at_exactly_that_priority():
    assert parameters("-a", "--rt-priority", "40") == [
        "bag.compression:=none", "mode:=realtime", "realtime.priority:=40",
        "bag.priority_below:=0"]
    assert parameters("-a", "--rt-priority", "0") == ["bag.compression:=none"]  # the default
    with pytest.raises(CliError, match=r"--rt-priority must be 0\.\.99"):
        parameters("-a", "--rt-priority", "100")
    # what the recorder then asks for: realtime.priority - priority_below, in realtime mode
    from pdsr_common.realtime_scheduling import node_priority, recorder_priority

    assert recorder_priority(node_priority("realtime", 40), 0) == 40


def test_qos_overrides_path_reaches_the_recorder_and_a_missing_file_is_refused(tmp_path):
    overrides = tmp_path / "qos.yaml"
    overrides.write_text("/plant_state:\n  reliability: best_effort\n")
    assert parameters("-a", "--qos-profile-overrides-path", str(overrides)) == [
        "bag.compression:=none", f"bag.qos_overrides_path:='{overrides}'"]
    with pytest.raises(CliError, match="no such file"):
        parameters("-a", "--qos-profile-overrides-path", str(tmp_path / "none.yaml"))
