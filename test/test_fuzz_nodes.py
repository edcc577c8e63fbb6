"""The fuzz corpus over DDS to every node: 0 node deaths, and the clean peer still answered.

Each test starts its node(s) through the harness (own domain, stopped by PID), sends a topic's
whole corpus (test/malformed_frames.py: 72-123 classes per type, serialized bytes published
raw) in one go, then one clean frame, and checks once: the process is alive, the clean frame
was answered or obeyed, no answer ever named a refused frame's seq, and /diagnostics counted
the bad frames (ERROR). No timing assertion: every wait is a generous bound on a condition.
"""

from __future__ import annotations

import json
import signal
import threading
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from malformed_frames import SENTINEL_SEQ, padded, topic_corpus
from pdsr_common.qos import STREAM_QOS
from pdsr_common.testing import executable_path, wait_until
from test_faults import processes, ros_args  # noqa: F401  (processes: the fixture)

from pdsr_common import cdr
from pdsr_msgs.msg import PlantState, SlopeState, TorqueCommand

rclpy = pytest.importorskip("rclpy")
from rclpy._rclpy_pybind11 import RCLError  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

pytestmark = pytest.mark.ros

START_TIMEOUT_S = 30.0
"""Bound for a node to start and match (a loaded 2-core machine)."""
ANSWER_TIMEOUT_S = 30.0
"""Bound for the answer to the clean frame after the corpus (the node works through the
corpus first, 1 MiB frame included)."""
COMMANDER_TORQUE = 0.25
"""What the test's commander answers every state with [N m] (within the actuator limits)."""
CORPUS_TORQUE = 0.125
"""The torque of the corpus's torque commands (malformed_frames.valid_values): never applied."""
PLANT_RATE = ("control_rate_hz:=100.0",)
"""The realtime plant at 100 Hz: the test's commander answers in Python without strain."""


class Peer:
    """Test-side rclpy nodes in their own context, spun by a thread (a context manager)."""

    def __init__(self, domain_id: int, names: tuple[str, ...]) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.nodes = {name: rclpy.create_node(name, context=self.context) for name in names}
        self.lock = threading.Lock()
        self.diagnostics: list[tuple[float, str, int, str, dict[str, str]]] = []
        first = self.nodes[names[0]]
        first.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)
        self._executor = SingleThreadedExecutor(context=self.context)
        for node in self.nodes.values():
            self._executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._executor.spin_once(timeout_sec=0.05)
            except Exception:  # shutting down
                return

    def _on_diagnostics(self, report: DiagnosticArray) -> None:
        now = time.monotonic()
        with self.lock:
            for status in report.status:
                values = {kv.key: kv.value for kv in status.values}
                self.diagnostics.append((now, status.name, int.from_bytes(status.level, "little")
                                         if isinstance(status.level, bytes) else status.level,
                                         status.message, values))

    def report(self, name: str, since: float, predicate) -> tuple | None:
        """The first /diagnostics status whose name contains ``name``, received after
        ``since``, that satisfies ``predicate(values)``."""
        with self.lock:
            for entry in self.diagnostics:
                if entry[0] > since and name in entry[1] and predicate(entry[4]):
                    return entry
        return None

    def __enter__(self) -> Peer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        for node in self.nodes.values():
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def send_corpus(publisher, topic: str, empty_publisher=None) -> tuple[int, int]:
    """Publish the whole corpus of ``topic``; (frames sent by ``publisher``, of them those its
    guard must refuse). The empty frame goes through ``empty_publisher`` (None: not sent):
    Fast DDS never delivers a 0-byte sample, and a reliable writer that sent one delivers
    nothing after it to that reader (docs/reliability.md, "Bad frames")."""
    sent = refuse = 0
    for _name, data, must in topic_corpus(topic):
        if not data:
            if empty_publisher is not None:
                empty_publisher.publish(data)
            continue
        try:
            publisher.publish(data)
        except RCLError:  # larger than a bounded type's largest sample (/clock): not sendable
            continue
        sent += 1
        refuse += must
    return sent, refuse


def plant_state(seq: int, alpha: float = 0.1) -> bytes:
    sec, nanosec = divmod(seq * 1_000_000, 1_000_000_000)  # 1 kHz stamps
    return cdr.PLANT_STATE.pack(sec, nanosec, "", seq, 0.0, 0.0, alpha, 0.0, 0.0, 0.0, 0.0, 0.0,
                                0.0, seq - 1)


def deserializes(data: bytes, cls: type) -> bool:
    """Whether rclpy's deserializer (what ``ros2 topic echo`` uses) reads ``data``."""
    try:
        deserialize_message(data, cls)
    except Exception:  # rclpy raises several types for malformed data
        return False
    return True


def flushed_messages(bag) -> int:
    """Messages in the flushed part of a bag still being recorded (0 before its first bytes)."""
    from pdsr_bag.bag_io import BagReader

    try:
        return sum(1 for _ in BagReader(bag).messages(raw=True))
    except Exception:  # no file yet, or its first records not written
        return 0


def alive(*processes_) -> bool:
    return all(process.process.poll() is None for process in processes_)


def test_tsmc_node_survives_the_plant_state_corpus_and_answers_the_next_state(processes):  # noqa: F811
    group = processes
    tsmc = group.start("tsmc", "pdsr_control", "tsmc_node", *ros_args())
    with Peer(group.domain_id, ("fuzz_plant",)) as peer:
        node = peer.nodes["fuzz_plant"]
        publisher = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
        empty = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
        answers: list[int] = []
        node.create_subscription(
            TorqueCommand, "torque_command",
            lambda data: answers.append(cdr.TORQUE_COMMAND.unpack(data)[3]), STREAM_QOS, raw=True)

        def answered(seq: int) -> bool:
            return seq in answers

        assert wait_until(lambda: publisher.get_subscription_count() > 0
                          and node.count_publishers("torque_command") > 0, START_TIMEOUT_S), \
            tsmc.output()
        assert wait_until(lambda: publisher.publish(plant_state(0)) or answered(0),
                          START_TIMEOUT_S, interval=0.5), tsmc.output()
        sent_at = time.monotonic()
        sent, must_refuse = send_corpus(publisher, "plant_state", empty)
        publisher.publish(plant_state(1))
        assert wait_until(lambda: answered(1), ANSWER_TIMEOUT_S), tsmc.output()[-3000:]
        assert alive(tsmc), tsmc.output()[-3000:]
        assert SENTINEL_SEQ not in answers
        report = None

        def counted() -> bool:
            nonlocal report
            report = peer.report("tsmc_node", sent_at,
                                 lambda v: int(v.get("bad_frames", 0)) >= must_refuse)
            return report is not None

        assert wait_until(counted, ANSWER_TIMEOUT_S), peer.diagnostics[-2:]
        print(f"\ntsmc_node: {sent} frames sent, {must_refuse} must be refused; diagnostics "
              f"'{report[3]}' bad_frames {report[4]['bad_frames']}")
        assert "bad frame on plant_state from /fuzz_plant" in tsmc.output()
        assert "Traceback" not in tsmc.output()


def test_realtime_plant_locked_to_its_commander_survives_commander_foreign_and_slope_corpora(
        processes):  # noqa: F811
    group = processes
    plant = group.start("plant", "pdsr_sim", "plant_node",
                        *ros_args("mode:=realtime", "horizon:=600.0", "min_subscribers:=1",
                                  *PLANT_RATE))
    names = ("fuzz_commander", "fuzz_foreign", "fuzz_slope")
    with Peer(group.domain_id, names) as peer:
        commander, foreign, slope = (peer.nodes[name] for name in names)
        command_pub = commander.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
        foreign_pub = foreign.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
        foreign_empty = foreign.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
        slope_pub = slope.create_publisher(SlopeState, "slope_state", STREAM_QOS)
        slope_empty = slope.create_publisher(SlopeState, "slope_state", STREAM_QOS)
        states: list[tuple[float, int, float]] = []  # (wall, seq, applied torque)

        def on_state(data: bytes) -> None:
            values = cdr.PLANT_STATE.unpack(data)
            sec, nanosec, seq, applied = values[0], values[1], values[3], values[12]
            states.append((time.monotonic(), seq, applied))
            command_pub.publish(cdr.TORQUE_COMMAND.pack(sec, nanosec, "", seq,
                                                        COMMANDER_TORQUE, COMMANDER_TORQUE))

        commander.create_subscription(PlantState, "plant_state", on_state, STREAM_QOS, raw=True)
        # The realtime plant starts on its first slope sample and a plant_state subscriber.
        assert wait_until(lambda: slope_pub.publish(cdr.SLOPE_STATE.pack(0, 0, "", 0.1, 0.0,
                                                                         0.0)) or states,
                          START_TIMEOUT_S, interval=0.1), plant.output()
        assert wait_until(lambda: states and states[-1][2] == COMMANDER_TORQUE,
                          START_TIMEOUT_S), plant.output()[-3000:]
        # Every writer of a corpus matched first: a frame published before its writer knows
        # the plant's reader is not delivered (volatile), and the counts below want them all.
        assert wait_until(lambda: foreign_pub.get_subscription_count() > 0
                          and slope_pub.get_subscription_count() > 0, START_TIMEOUT_S), \
            plant.output()[-3000:]
        # The lock names its commander (graph discovery, possibly after the lock) before the
        # corpus, so that the plant can attribute each bad frame to its publisher.
        assert wait_until(lambda: peer.report("plant_node", 0.0, lambda v: v.get("commander")
                                              == "/fuzz_commander") is not None,
                          START_TIMEOUT_S), peer.diagnostics[-2:]
        sent_at = time.monotonic()
        foreign_sent, _ = send_corpus(foreign_pub, "torque_command", foreign_empty)
        # (Not the empty frame from the commander: its own stream would stop there.)
        commander_sent, commander_refuse = send_corpus(command_pub, "torque_command")
        slope_sent, slope_refuse = send_corpus(slope_pub, "slope_state", slope_empty)
        done = time.monotonic()
        # Obeyed again after the corpora: a state after them carries the commander's torque.
        assert wait_until(lambda: any(w > done + 0.3 and a == COMMANDER_TORQUE
                                      for w, _s, a in states[-50:]), ANSWER_TIMEOUT_S), \
            plant.output()[-3000:]
        assert alive(plant), plant.output()[-3000:]
        assert CORPUS_TORQUE not in {a for _w, _s, a in states}  # never applied

        report = None

        def counted() -> bool:
            nonlocal report
            # The commander's name comes from graph discovery, which may complete after the
            # lock (the lock names it with the next command once it has): wait for both.
            report = peer.report("plant_node", sent_at, lambda v: (
                int(v.get("foreign_commands", 0)) >= foreign_sent
                and int(v.get("bad_frames", 0)) >= commander_refuse + slope_refuse
                and v.get("commander") == "/fuzz_commander"))
            return report is not None

        assert wait_until(counted, ANSWER_TIMEOUT_S), peer.diagnostics[-2:]
        values = report[4]
        print(f"\nrealtime plant: {foreign_sent} foreign, {commander_sent} commander and "
              f"{slope_sent} slope frames; foreign_commands {values['foreign_commands']}, "
              f"bad_frames {values['bad_frames']}, future_commands "
              f"{values['future_commands']}, rejected {values['rejected_commands']}")
        output = plant.output()
        assert "bad frame on /torque_command from /fuzz_commander" in output, output[-3000:]
        assert "bad frame on /slope_state from /fuzz_slope" in output, output[-3000:]
        assert "Traceback" not in output


def test_slope_scheduler_survives_the_clock_corpus_and_answers_the_next_clock(processes):  # noqa: F811
    group = processes
    scheduler = group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args())
    with Peer(group.domain_id, ("fuzz_clock",)) as peer:
        node = peer.nodes["fuzz_clock"]
        publisher = node.create_publisher(Clock, "/clock", STREAM_QOS)
        empty = node.create_publisher(Clock, "/clock", STREAM_QOS)
        stamps: list[tuple[int, int]] = []
        node.create_subscription(SlopeState, "slope_state",
                                 lambda data: stamps.append(cdr.SLOPE_STATE.unpack(data)[:2]),
                                 STREAM_QOS, raw=True)
        assert wait_until(lambda: publisher.publish(cdr.CLOCK.pack(0, 0)) or (0, 0) in stamps,
                          START_TIMEOUT_S, interval=0.5), scheduler.output()
        sent_at = time.monotonic()
        _sent, must_refuse = send_corpus(publisher, "/clock", empty)
        publisher.publish(cdr.CLOCK.pack(0, 500_000_000))  # t = 0.5 s: steps 500 and 501
        assert wait_until(lambda: (0, 501_000_000) in stamps, ANSWER_TIMEOUT_S), \
            scheduler.output()[-3000:]
        assert alive(scheduler), scheduler.output()[-3000:]
        assert wait_until(lambda: peer.report(
            "slope_scheduler_node", sent_at,
            lambda v: int(v.get("bad_frames", 0)) >= must_refuse), ANSWER_TIMEOUT_S), \
            peer.diagnostics[-2:]
        assert "Traceback" not in scheduler.output()


def test_recorder_records_every_frame_of_the_corpus_and_closes_its_bag(processes, tmp_path):  # noqa: F811
    group = processes
    bag = tmp_path / "bag"
    recorder = group.start("recorder", "pdsr_bag", "bag_recorder",
                           *ros_args(f"bag.path:={bag}", "bag.topics:=/plant_state",
                                     "bag.queue_depth:=1000"))
    with Peer(group.domain_id, ("fuzz_plant",)) as peer:
        node = peer.nodes["fuzz_plant"]
        publisher = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
        empty = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
        assert wait_until(lambda: publisher.get_subscription_count() > 0
                          and empty.get_subscription_count() > 0, START_TIMEOUT_S), \
            recorder.output()
        sent, _must = send_corpus(publisher, "plant_state", empty)
        publisher.publish(plant_state(1))
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=ANSWER_TIMEOUT_S))
        assert alive(recorder), recorder.output()[-3000:]
        # Acknowledged is not yet written: a stop closes the bag with what the recorder has
        # taken, and a starved recorder takes late. Wait until its flushed chunks hold them.
        assert wait_until(lambda: flushed_messages(bag) >= sent + 1, ANSWER_TIMEOUT_S,
                          interval=0.2), (flushed_messages(bag), sent + 1)
    assert recorder.interrupt() == 0, recorder.output()[-3000:]
    output = recorder.output()
    summary = json.loads(output.split("bag_recorder summary: ", 1)[1].splitlines()[0])
    # Every frame but the empty one (which DDS does not deliver), and the clean one.
    assert summary["message_counts"] == {"/plant_state": sent + 1}, summary
    assert "Traceback" not in output


def test_container_with_every_node_survives_every_corpus(processes, tmp_path):  # noqa: F811
    group = processes
    command = [str(executable_path("pdsr_bringup", "container")), "tsmc_node",
               "slope_scheduler_node", "plant_node", "bag_recorder", "--ros-args",
               *ros_args("horizon:=600.0", "min_subscribers:=1", f"bag.path:={tmp_path / 'bag'}")]
    container = group._start("container", command)
    names = ("fuzz_peer",)
    with Peer(group.domain_id, names) as peer:
        node = peer.nodes["fuzz_peer"]
        publishers = {
            "plant_state": node.create_publisher(PlantState, "plant_state", STREAM_QOS),
            "torque_command": node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS),
            "slope_state": node.create_publisher(SlopeState, "slope_state", STREAM_QOS),
            "/clock": node.create_publisher(Clock, "/clock", STREAM_QOS),
        }

        def plant_seq(since: float, above: int) -> int | None:
            report = peer.report("plant_node", since, lambda v: int(v.get("seq", 0)) > above)
            return None if report is None else int(report[4]["seq"])

        assert wait_until(lambda: plant_seq(0.0, 10) is not None, START_TIMEOUT_S), \
            container.output()[-3000:]
        for topic, publisher in publishers.items():
            assert wait_until(lambda p=publisher: p.get_subscription_count() > 0,
                              START_TIMEOUT_S), topic
            empty = node.create_publisher(publisher.msg_type, topic, STREAM_QOS)
            send_corpus(publisher, topic, empty)
        done = time.monotonic()
        before = plant_seq(0.0, 0)
        # The lockstep run goes on: the plant reports a larger seq after the corpora.
        assert wait_until(lambda: plant_seq(done, before + 100) is not None, ANSWER_TIMEOUT_S), \
            container.output()[-3000:]
        assert alive(container), container.output()[-3000:]
        assert wait_until(lambda: peer.report("tsmc_node", done,
                                              lambda v: int(v.get("bad_frames", 0)) > 0),
                          ANSWER_TIMEOUT_S)
    container.send(signal.SIGINT)
    assert container.wait(START_TIMEOUT_S) == 0, container.output()[-3000:]
    assert "Traceback" not in container.output()


def test_ros2_topic_echo_skips_malformed_messages_with_one_line(processes):  # noqa: F811
    group = processes
    command = [str(executable_path("pdsr_cli", "ros2")), "topic", "echo", "/plant_state",
               "pdsr_msgs/msg/PlantState", "--once"]
    echo = group._start("echo", command)
    with Peer(group.domain_id, ("fuzz_plant",)) as peer:
        publisher = peer.nodes["fuzz_plant"].create_publisher(PlantState, "plant_state",
                                                              STREAM_QOS)
        frames = [data for _name, data, _must in topic_corpus("plant_state")
                  if data and not deserializes(padded(data), PlantState)][:20]

        def burst() -> None:
            for data in frames:
                publisher.publish(data)
            publisher.publish(plant_state(7))

        assert wait_until(lambda: burst() or echo.process.poll() is not None,
                          START_TIMEOUT_S, interval=0.5), echo.output()
    assert echo.wait(START_TIMEOUT_S) == 0, echo.output()
    output = echo.output()
    assert "seq: 7" in output and "Traceback" not in output, output
    skipped = [line for line in output.splitlines() if "skipped a malformed message" in line]
    assert skipped and skipped[0].startswith(
        "ros2 topic echo: skipped a malformed message on /plant_state"), output
