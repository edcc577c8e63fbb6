"""The paper's scenario through the real node graph equals the in-process computation.

scripts/run_scenario.sh starts plant_node, slope_scheduler_node, tsmc_node and bag_recorder as
separate processes over DDS (or, with --composed, as nodes of one pdsr_bringup container);
pdsr_offline runs the same core objects in one process. In lockstep all must give the same
numbers, and two graph runs the same traces.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from dataclasses import astuple

import pytest
from graph_and_offline import run_offline
from pdsr_bag.bag_io import read_messages
from pdsr_common.testing import claim_domain
from repo_paths import REPO_ROOT

SCENARIO = "variable_slope"
DURATION_S = 1.0
"""Every check compares with pdsr_offline run for the same duration, or counts the samples of
the run: 1 s (1001 states) checks the same as the 3 s it used to be, at a third of the steps."""
CONTROL_RATE_HZ = 1000.0
METRICS_TOLERANCE = 1e-9
RUN_TIMEOUT_S = 240.0
STREAMS = ("/plant_state", "/torque_command")
EVERY_STEP_TOPICS = ("/plant_state", "/torque_command", "/controller_state", "/clock")
NO_FIGURES = ("--no-figures",)
"""For the runs whose figures no test looks at (pdsr_plot's figures take seconds a run; the
metrics are written all the same). test_figures_are_written checks those of the first run."""
POSE_RATE_HZ = 50.0  # config/plant.yaml default: every 20th state has a pose

FINAL_LOG = re.compile(
    r"horizon .* reached after (?P<steps>\d+) steps .*achieved rate: (?P<rate>[\d.]+) Hz, "
    r"late commands: (?P<late>\d+)"
)


def run_scenario(out, domain: int, *extra: str) -> subprocess.CompletedProcess:
    """Run scripts/run_scenario.sh; fail the test with its output when it fails.

    A realtime run that completed degraded (exit 3: late commands, a watchdog trip or skipped
    periods, a matter of the machine's load) is complete: accepted, as timing is not asserted
    here (test/test_health_gate.py tests the gate)."""
    result = subprocess.run(
        ["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), SCENARIO,
         "--duration", str(DURATION_S), "--domain", str(domain), "--out", str(out), *extra],
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S, stdin=subprocess.DEVNULL,
    )
    completed = (0, 3) if "realtime" in extra else (0,)
    assert result.returncode in completed, \
        f"run_scenario failed:\n{result.stdout}\n{result.stderr}"
    return result


def plant_trace(bag) -> list[tuple[int, float, float, float]]:
    """(seq, theta, theta_dot, x) of every PlantState in the bag, in seq order."""
    samples = [
        (msg.seq, msg.theta, msg.theta_dot, msg.x)
        for _topic, _type, _time, msg in read_messages(bag, ["/plant_state"])
    ]
    return sorted(samples)


pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def lockstep_runs(tmp_path_factory):
    """Two lockstep graph runs of the same scenario (figures of the first only: the second is
    compared sample by sample)."""
    runs = []
    for index in range(2):
        out = tmp_path_factory.mktemp(f"lockstep_{index}")
        with claim_domain() as domain:
            run_scenario(out, domain, "--mode", "lockstep", *(NO_FIGURES if index else ()))
        runs.append(out)
    return runs


def test_graph_metrics_equal_offline_metrics(lockstep_runs, tmp_path) -> None:
    run_offline("--scenario", SCENARIO, "--duration", str(DURATION_S), "--out", str(tmp_path))
    expected = json.loads((tmp_path / "metrics.json").read_text())
    graph = json.loads((lockstep_runs[0] / "metrics.json").read_text())
    assert graph.keys() == expected.keys()
    for key, value in expected.items():
        if value is None:
            assert graph[key] is None, key
        else:
            assert math.isclose(
                graph[key], value, rel_tol=METRICS_TOLERANCE, abs_tol=METRICS_TOLERANCE
            ), f"{key}: graph {graph[key]!r} != offline {value!r}"
    assert graph["duration"] == pytest.approx(DURATION_S)


def test_bag_holds_every_sample_of_the_run(lockstep_runs) -> None:
    trace = plant_trace(lockstep_runs[0] / "bag")
    expected_samples = round(DURATION_S * CONTROL_RATE_HZ) + 1
    assert [sample[0] for sample in trace] == list(range(expected_samples))
    commands = [msg.state_seq for _t, _ty, _time, msg in
                read_messages(lockstep_runs[0] / "bag", ["/torque_command"])]
    # The state at the horizon is published but not answered by a step.
    assert sorted(commands)[: expected_samples - 1] == list(range(expected_samples - 1))


def test_two_lockstep_runs_give_identical_traces(lockstep_runs) -> None:
    first, second = (plant_trace(run / "bag") for run in lockstep_runs)
    assert len(first) > 1
    assert first == second


def test_offline_bag_equals_the_recorded_bag(lockstep_runs, tmp_path) -> None:
    """pdsr_offline --bag writes the same topics, types, seqs and values as the graph."""
    run_offline("--scenario", SCENARIO, "--duration", str(DURATION_S), "--bag", "--out",
                str(tmp_path))
    recorded, written = lockstep_runs[0] / "bag", tmp_path / "bag"
    for topic in ("/plant_state", "/slope_state", "/torque_command", "/controller_state"):
        # Field values, not message objects: each reader's typestore makes classes of its own.
        ours = [(msgtype, astuple(msg)) for _t, msgtype, _time, msg in
                read_messages(written, [topic])]
        theirs = [(msgtype, astuple(msg)) for _t, msgtype, _time, msg in
                  read_messages(recorded, [topic])]
        if topic == "/slope_state":
            # The scheduler runs one step ahead (and re-sends after a stall): compare the
            # distinct samples of the run's steps.
            by_stamp = {fields[0][0]: (msgtype, fields) for msgtype, fields in theirs}
            theirs = [by_stamp[fields[0][0]] for _msgtype, fields in ours]
        assert len(ours) == len(theirs) > 0, topic
        assert ours == theirs, topic


def test_recorded_bag_reads_with_rosbags_and_mcap(lockstep_runs) -> None:
    """The bag of the real nodes, read with rosbags and with mcap + mcap-ros2-support, holds
    what the nodes published: one state per step (seq 0..N) with the values that the same
    core code computes in this process, and one command and controller state per state."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from pdsr_bag.bag_io import make_typestore
    from pdsr_sim.config_files import load_parameter_files
    from pdsr_studies.offline import run
    from rosbags.rosbag2 import Reader

    run_dir = lockstep_runs[0]
    files = (run_dir / "parameter_files.txt").read_text().split()
    expected = run(load_parameter_files(files))
    samples = len(expected["t"])
    assert samples == round(DURATION_S * CONTROL_RATE_HZ) + 1

    def check(per_topic: dict[str, list]) -> None:
        states = sorted(per_topic["/plant_state"], key=lambda m: m.seq)
        assert [m.seq for m in states] == list(range(samples))
        assert [m.theta for m in states] == expected["theta"]
        assert [m.x for m in states] == expected["x"]
        commands = sorted(per_topic["/torque_command"], key=lambda m: m.state_seq)
        assert [m.state_seq for m in commands] == list(range(samples))
        assert [m.torque for m in commands] == expected["torque"]
        internals = sorted(per_topic["/controller_state"], key=lambda m: m.state_seq)
        assert [m.equilibrium for m in internals] == expected["equilibrium"]

    typestore = make_typestore()
    with_rosbags: dict[str, list] = {}
    with Reader(run_dir / "bag") as reader:
        for connection, _time, raw in reader.messages():
            with_rosbags.setdefault(connection.topic, []).append(
                typestore.deserialize_cdr(raw, connection.msgtype))
    check(with_rosbags)

    with_mcap: dict[str, list] = {}
    (mcap_file,) = (run_dir / "bag").glob("*.mcap")
    with mcap_file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            with_mcap.setdefault(channel.topic, []).append(decoded)
    check(with_mcap)
    assert {t: len(m) for t, m in with_mcap.items()} == {t: len(m) for t, m in with_rosbags.items()}


def test_figures_are_written(lockstep_runs) -> None:
    for name in ("output", "tracking_error", "control_input"):
        figure = lockstep_runs[0] / "plots" / f"{name}.png"
        assert figure.is_file() and figure.stat().st_size > 10_000, figure


@pytest.mark.realtime
def test_realtime_run_completes_and_its_streams_are_whole(tmp_path, ros_domain) -> None:
    """A realtime run reaches its horizon and the bag holds every state it published. How fast
    it ran (achieved rate, late commands, round trips) depends on the machine's load and is
    measured by benchmarks/realtime_1khz.py, not asserted here."""
    result = run_scenario(tmp_path, ros_domain, "--mode", "realtime", *NO_FIGURES)
    log = (tmp_path / "logs" / "plant_node.log").read_text()
    match = FINAL_LOG.search(log)
    assert match, f"no final timing line in the plant log:\n{log}"
    steps, late = int(match["steps"]), int(match["late"])
    assert steps == round(DURATION_S * CONTROL_RATE_HZ)
    assert 0 <= late <= steps
    seqs = [seq for seq, *_ in plant_trace(tmp_path / "bag")]
    assert seqs == list(range(steps + 1)), "the bag misses or repeats states"
    # the gate counted the same: the plant's published count against the bag
    recording = json.loads((tmp_path / "metrics.json").read_text())["recording"]
    assert (recording["published"], recording["recorded"], recording["lost"]) == (
        steps + 1, steps + 1, 0)
    print(f"realtime: {match['rate']} Hz achieved, late commands {late}/{steps}\n"
          f"{result.stdout[-400:]}")


def stream(bag, topic: str) -> list[tuple]:
    """Every message of ``topic`` as (type, field values), in the order of the bag."""
    return [(msgtype, astuple(msg)) for _t, msgtype, _time, msg in read_messages(bag, [topic])]


def bag_metadata(bag) -> dict:
    from ruamel.yaml import YAML

    return YAML(typ="safe").load((bag / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]


@pytest.fixture(scope="module")
def composed_lockstep_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("composed_lockstep")
    with claim_domain() as domain:
        run_scenario(out, domain, "--mode", "lockstep", "--composed", *NO_FIGURES)
    return out


def test_composed_run_gives_the_streams_of_separate_processes_and_offline(
        composed_lockstep_run, lockstep_runs, tmp_path) -> None:
    """One container process, four processes and pdsr_offline: the same messages, bit for bit
    (field values compared with ==, in the order each bag holds them)."""
    run_offline("--scenario", SCENARIO, "--duration", str(DURATION_S), "--bag", "--out",
                str(tmp_path))
    samples = round(DURATION_S * CONTROL_RATE_HZ) + 1
    for topic in STREAMS:
        composed = stream(composed_lockstep_run / "bag", topic)
        separate = stream(lockstep_runs[0] / "bag", topic)
        written = stream(tmp_path / "bag", topic)
        # The plant's last state (at the horizon) is answered or not depending on when the
        # recorder stops; every other state is answered once.
        assert len(composed) >= samples - 1, topic
        common = min(len(composed), len(separate), len(written))
        assert common >= samples - 1, topic
        assert composed[:common] == separate[:common], topic
        assert composed[:common] == written[:common], topic
    assert len(stream(composed_lockstep_run / "bag", "/plant_state")) == samples


def test_composed_bag_holds_every_topic_with_none_lost(composed_lockstep_run) -> None:
    bag = composed_lockstep_run / "bag"
    samples = round(DURATION_S * CONTROL_RATE_HZ) + 1
    meta = bag_metadata(bag)
    assert meta["custom_data"]["pdsr_bag.complete"] == "true"
    assert meta["custom_data"]["pdsr_bag.lost_messages"] == "0"
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    seqs = sorted(msg.seq for _t, _ty, _time, msg in read_messages(bag, ["/plant_state"]))
    assert seqs == list(range(samples))
    answered = sorted(msg.state_seq for _t, _ty, _time, msg in
                      read_messages(bag, ["/torque_command", "/controller_state"]))
    # Each of the first samples - 1 states answered once on both topics (the last maybe).
    assert answered[: 2 * (samples - 1)] == sorted(2 * list(range(samples - 1)))
    for topic in EVERY_STEP_TOPICS:
        assert samples - 1 <= counts[topic] <= samples, (topic, counts[topic])
    # The scheduler sends t_0 and then one step ahead: one sample more than the steps taken.
    slope_stamps = {fields[0][0] for _type, fields in stream(bag, "/slope_state")}
    assert len(slope_stamps) >= samples
    stride = round(CONTROL_RATE_HZ / POSE_RATE_HZ)
    assert counts["/pose"] == (samples - 1) // stride + 1
    # /diagnostics is recorded (its topic is in the bag); its reports come once a second of wall
    # time, so a composed run faster than that may hold none: not a count to assert
    assert "/diagnostics" in counts
    assert counts["/rosout"] > 0


@pytest.mark.realtime
def test_composed_realtime_run_records_every_state(tmp_path, ros_domain) -> None:
    """Realtime in one process: every state of the run is in the bag, none lost (no timing
    figure is asserted: benchmarks/ measure those)."""
    run_scenario(tmp_path, ros_domain, "--mode", "realtime", "--composed", *NO_FIGURES)
    log = (tmp_path / "logs" / "container.log").read_text()
    match = FINAL_LOG.search(log)
    assert match, f"no final timing line in the container log:\n{log}"
    steps = int(match["steps"])
    assert steps == round(DURATION_S * CONTROL_RATE_HZ)
    seqs = sorted(msg.seq for _t, _ty, _time, msg in
                  read_messages(tmp_path / "bag", ["/plant_state"]))
    assert seqs == list(range(steps + 1))
    assert bag_metadata(tmp_path / "bag")["custom_data"]["pdsr_bag.lost_messages"] == "0"
