"""bag_recorder: record every topic of the graph into a rosbag2 (v9, MCAP) bag, like
``ros2 bag record -a``.

Raw subscriptions hand the serialized CDR bytes straight to the writer (no deserialization).
Topics are discovered every ``bag.discovery_period``; the pending chunk is flushed every
``bag.flush_period`` (<= 1 s), so a SIGKILL loses at most that much. SIGINT/SIGTERM close the
bag with complete metadata. Receive times (MCAP log_time): the middleware's receive time (system
clock) or, with ``use_sim_time``, the simulation time when the message is taken. In realtime mode
the recorder runs at ``bag.niceness`` and takes messages at most every ``bag.batch_period``.
In a pdsr_bringup container (``BagRecorder(standalone=False)``) neither applies; there it
subscribes best-effort to topics published only inside its own process (docs/architecture.md,
"Composition").
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import sys
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

from pdsr_common.node_main import run_node
from pdsr_common.rclpy_compat import clock_reader, message_take, parameter_overrides
from pdsr_common.realtime_scheduling import node_priority, recorder_priority
from pdsr_common.ros_parameters import ParameterError, declare_parameters, on_parameter_change
from pdsr_common.spinning import drain_nodes, spin_until_shutdown
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pdsr_bag.bag_io import BagError, BagWriter, qos_from_profile
from pdsr_bag.recorder_config import (
    PARAMETER_SPECS,
    QosOverride,
    load_qos_overrides,
    topic_filter,
)

NODE_NAME = "bag_recorder"
GUID_PREFIX_BYTES = 12
"""DDS GUID prefix length: the endpoints of one participant (process context) share it."""
DRAIN_LIMIT = 200
"""Most queued messages of one topic written per callback (the others and the timers get a turn
after that)."""
STOP_DRAIN_TIMEOUT_S = 2.0
"""After a stop request, the longest time spent writing what the subscriptions still hold [s]
(their queues are bounded by ``bag.queue_depth``; publishers that keep sending are cut off)."""
STOP_DRAIN_ROUNDS = 1000
"""Most zero-timeout rounds of that drain."""

def message_class(msgtype: str):
    """Python class of ``pkg/msg/Type`` (or ``pkg/Type``); ``None`` if it cannot be imported."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        return None
    try:
        module = importlib.import_module(f"{parts[0]}.{parts[1]}")
    except ImportError:
        return None
    return getattr(module, parts[2], None)


def overridden_qos(qos: QoSProfile, override: QosOverride) -> QoSProfile:
    """``qos`` with the policies ``override`` gives (bag.qos_overrides_path)."""
    policies: dict[str, object] = {}
    if override.history is not None:
        policies["history"] = HistoryPolicy[override.history.upper()]
    if override.depth is not None:
        policies["depth"] = override.depth
    if override.reliability is not None:
        policies["reliability"] = ReliabilityPolicy[override.reliability.upper()]
    if override.durability is not None:
        policies["durability"] = DurabilityPolicy[override.durability.upper()]
    return QoSProfile(**{"history": qos.history, "depth": qos.depth,
                         "reliability": qos.reliability, "durability": qos.durability,
                         **policies})


def describe_qos(qos: QoSProfile) -> str:
    """``reliable, volatile, keep_last 10``: the subscription's policies, for the log."""
    history = qos.history.name.lower()
    return (f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}, {history}"
            + (f" {qos.depth}" if qos.history == HistoryPolicy.KEEP_LAST else ""))


def default_bag_path() -> Path:
    return Path.cwd() / datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


class BagRecorder(Node):
    """Records every (or the selected) topic of the graph into one bag."""

    def __init__(self, standalone: bool = True, **node_options: object) -> None:
        """``standalone=False``: the recorder shares its process (the container), so it leaves
        the nice value alone (it would slow the plant too), and it subscribes best-effort to
        topics whose publishers are all in this process (see :meth:`_subscribe`).
        ``node_options``: rclpy ``Node`` keywords (a test's ``context`` and
        ``parameter_overrides``)."""
        super().__init__(NODE_NAME, **node_options)
        params = declare_parameters(self, PARAMETER_SPECS)
        self._path = Path(str(params["bag.path"])) if params["bag.path"] else default_bag_path()
        try:
            self._filter = topic_filter(params, self.resolve_topic_name)
            self._qos_overrides = load_qos_overrides(str(params["bag.qos_overrides_path"]))
        except ValueError as error:
            raise ParameterError(str(error)) from None
        self.paused = bool(params["bag.paused"])
        self._queue_depth = int(params["bag.queue_depth"])
        self._flush_period = float(params["bag.flush_period"])
        realtime = params["mode"] == "realtime"
        self.batch_period = float(params["bag.batch_period"]) if realtime else 0.0
        self._standalone = standalone
        self._gid_prefix: bytes | None = None  # this participant's GUID prefix, once known
        # Its process's SCHED_FIFO priority (pdsr_common.node_main.requested_priority): below
        # the control path's; none in a container, which takes the plant's.
        control_priority = node_priority(str(params["mode"]), int(params["realtime.priority"]))
        self.realtime_priority = (recorder_priority(control_priority,
                                                    int(params["bag.priority_below"]))
                                  if standalone else 0)
        if realtime and standalone and int(params["bag.niceness"]) > 0:
            try:
                os.nice(int(params["bag.niceness"]))
            except OSError as error:  # not allowed here: record at the normal priority
                self.get_logger().warn(f"bag.niceness not applied: {error}")
        self._writer = BagWriter(
            self._path, compression=str(params["bag.compression"]),
            max_bag_size=int(params["bag.max_bag_size"]),
            max_bag_duration_ns=round(float(params["bag.max_bag_duration"]) * 1e9))
        self._writer.open()  # BagError if the path exists
        self._writer.set_custom_data("pdsr_bag.recorder_parameters", json.dumps(params))
        self._writer.set_custom_data("pdsr_bag.parameters", json.dumps(self._override_values()))
        self._subscriptions_by_topic: dict[str, object] = {}
        self._skipped: set[str] = set()
        self.lost: dict[str, int] = {}
        # Discovery and flushing run on the steady clock: with use_sim_time the ROS clock stands
        # still until /clock arrives, and a lockstep plant waits for the recorder first.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(
            float(params["bag.discovery_period"]), self._discover, clock=steady
        )
        self._flush_timer = self.create_timer(
            self._flush_period, self._writer.flush, clock=steady
        )
        self.add_on_set_parameters_callback(
            on_parameter_change(PARAMETER_SPECS, self._apply_parameters))
        self.get_logger().info(f"recording {self._filter.describe()} to {self._path}"
                               + (" (paused: bag.paused true)" if self.paused else ""))
        self._discover()

    def _apply_parameters(self, changed: dict[str, object]) -> None:
        """Run-time changes: only ``bag.paused`` (the others are read-only)."""
        if "bag.paused" in changed and bool(changed["bag.paused"]) != self.paused:
            self.paused = bool(changed["bag.paused"])
            self.get_logger().info("paused" if self.paused else "resumed recording")

    @property
    def path(self) -> Path:
        return self._path

    @property
    def is_open(self) -> bool:
        """Whether the bag is still open (not closed by :meth:`close_bag`)."""
        return self._writer.is_open

    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return self._writer.message_counts()

    def _override_values(self) -> dict[str, object]:
        """Every parameter given to this process (the shared config files), for the bag's
        custom_data, so the plots can read e.g. the torque limits of the run.

        Empty where rclpy's overrides cannot be read
        (:func:`pdsr_common.rclpy_compat.parameter_overrides`)."""
        overrides = parameter_overrides(self) or {}
        values: dict[str, object] = {}
        for name, parameter in overrides.items():
            try:
                value = parameter.value
                json.dumps(value)
            except (TypeError, ValueError, AttributeError):
                value = str(getattr(parameter, "value", parameter))
            values[name] = list(value) if isinstance(value, tuple) else value
        return values

    def _wanted(self, topic: str) -> bool:
        return self._filter.wanted(topic)

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or topic in self._skipped:
                continue
            if not self._wanted(topic):
                continue
            if len(types) != 1:
                self.get_logger().warn(f"not recording {topic}: several types {types}")
                self._skipped.add(topic)
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: look again at the next discovery
            self._subscribe(topic, types[0], publishers)

    def _subscribe(self, topic: str, msgtype: str, publishers) -> None:
        cls = message_class(msgtype)
        if cls is None:
            self.get_logger().warn(f"not recording {topic}: cannot import type {msgtype}")
            self._skipped.add(topic)
            return
        offered = [info.qos_profile for info in publishers]
        all_reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
        # In a container, a topic published only by nodes of this process is delivered inside
        # the process, synchronously into the recorder's queue (bag.queue_depth): nothing on a
        # wire to repeat, so a best-effort subscription loses nothing and costs each publish
        # about half of what a reliable one does. A drop would still show in the lost count.
        in_process = not self._standalone and all(map(self._in_this_process, publishers))
        all_transient = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self._queue_depth,
            reliability=(
                ReliabilityPolicy.RELIABLE if all_reliable and not in_process
                else ReliabilityPolicy.BEST_EFFORT
            ),
            durability=(
                DurabilityPolicy.TRANSIENT_LOCAL if all_transient else DurabilityPolicy.VOLATILE
            ),
        )
        override = self._qos_overrides.get(topic)
        if override is not None:
            qos = overridden_qos(qos, override)
        try:
            offered_qos = [qos_from_profile(p) for p in offered]
            connection = self._writer.add_topic(topic, msgtype, offered_qos)
        except BagError as error:
            self.get_logger().warn(f"not recording {topic}: {error}")
            self._skipped.add(topic)
            return
        write = self._writer.write
        now_ns = clock_reader(self.get_clock())
        # Receive time: the middleware's (system clock, as the node clock without sim time; not
        # shifted by batching), or the simulation time at the take with use_sim_time.
        sim_time = bool(self.get_parameter("use_sim_time").value)

        taken: dict[str, object] = {}

        def on_message(data: bytes, info: dict) -> None:  # hot path
            if self.paused:  # taken and dropped, as rosbag2's paused recorder does
                return
            write(connection,
                  now_ns() if sim_time else info["received_timestamp"], data)
            # Drain what is already queued on this topic: one executor round (wait set, ready
            # scan, task) per burst instead of per message. The executor's per-message
            # overhead, not the writer, bounds the recorder (benchmarks/recorder_rate.py).
            take = taken.get("take")
            if take is None:
                return
            for _ in range(DRAIN_LIMIT):
                item = take(cls, True)
                if item is None:
                    return
                write(connection, now_ns() if sim_time else item[1]["received_timestamp"],
                      item[0])

        self.lost[topic] = 0

        def on_lost(info, topic=topic) -> None:
            self.lost[topic] += int(getattr(info, "total_count_change", 1))

        try:
            events = SubscriptionEventCallbacks(message_lost=on_lost)
            subscription = self.create_subscription(
                cls, topic, on_message, qos, raw=True, event_callbacks=events
            )
        except Exception:  # message-lost events unsupported by this RMW: record without them
            subscription = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self._subscriptions_by_topic[topic] = subscription
        taken["take"] = message_take(subscription)
        self.get_logger().info(f"recording {topic} [{msgtype}]"
                               + (" (in-process publishers only: best effort)"
                                  if in_process and all_reliable and override is None else "")
                               + (f" (QoS override: {describe_qos(qos)})" if override else ""))

    def _in_this_process(self, info) -> bool:
        """Whether a publisher (TopicEndpointInfo) belongs to this process's participant: its
        GID starts with the participant's GUID prefix, the first 12 bytes of every endpoint
        GID of this node (taken from its own /rosout publisher; unknown: False)."""
        prefix = self._gid_prefix
        if prefix is None:
            for own in self.get_publishers_info_by_topic("/rosout"):
                if (own.node_name, own.node_namespace) == (self.get_name(),
                                                           self.get_namespace()):
                    prefix = self._gid_prefix = bytes(own.endpoint_gid)[:GUID_PREFIX_BYTES]
                    break
            else:
                return False
        return bytes(info.endpoint_gid)[:GUID_PREFIX_BYTES] == prefix

    def close_bag(self) -> dict[str, object]:
        """Close the bag with complete metadata; returns the summary (also logged)."""
        if not self._writer.is_open:
            return {}
        counts = self._writer.message_counts()
        lost_total = sum(self.lost.values())
        self._writer.set_custom_data("pdsr_bag.lost_messages", str(lost_total))
        self._writer.set_custom_data("pdsr_bag.lost_by_topic", json.dumps(self.lost))
        self._writer.set_custom_data("pdsr_bag.complete", "true")
        self._writer.close()
        summary = {
            "path": str(self._path),
            "message_counts": counts,
            "lost_messages": lost_total,
            "lost_by_topic": dict(self.lost),
        }
        text = f"closed {self._path}: {sum(counts.values())} messages, {lost_total} lost"
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after Ctrl-C the context is shut down and /rosout is gone
            print(f"[bag_recorder] {text}", file=sys.stderr, flush=True)
        print("bag_recorder summary: " + json.dumps(summary), flush=True)
        return summary


def record_until(recorder: BagRecorder, stop: Callable[[], bool]) -> int:
    """Record until ``stop()`` or shutdown, then write what the subscriptions still hold (a
    recorder that lagged would otherwise close its bag without it: docs/reliability.md,
    "Recorder losses"); returns the messages written after the stop."""
    spin_until_shutdown(recorder, done=stop, min_round_period_s=recorder.batch_period)
    return write_queued(recorder)


def write_queued(recorder: BagRecorder) -> int:
    """Take and write every message queued for ``recorder`` (bounded by the queue depths and
    :data:`STOP_DRAIN_TIMEOUT_S`); the number written, logged when not 0."""
    if not recorder.context.ok() or not recorder.is_open:
        return 0
    before = sum(recorder.message_counts().values())
    drain_nodes([recorder], max_rounds=STOP_DRAIN_ROUNDS, timeout_s=STOP_DRAIN_TIMEOUT_S)
    written = sum(recorder.message_counts().values()) - before
    if written:
        recorder.get_logger().info(f"wrote {written} messages still queued at the stop")
    return written


def main(args: list[str] | None = None) -> int:
    """Record until Ctrl-C or SIGTERM (the bag is closed with complete metadata); exit code."""
    stop = {"requested": False}

    def on_stop(signum, frame) -> None:
        stop["requested"] = True

    def make_recorder() -> BagRecorder:
        # In place of run_node's handlers, which raise KeyboardInterrupt wherever the main
        # thread is (in the middle of a write, too): Ctrl-C and SIGTERM only end the spin loop
        # (it looks at least every spinning.SPIN_PERIOD_S), so the bag closes after whole
        # records. During construction run_node's handlers still stop the process.
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, on_stop)
        return BagRecorder()

    def spin(recorder: BagRecorder) -> None:
        record_until(recorder, lambda: stop["requested"])

    return run_node(make_recorder, NODE_NAME, args, spin=spin, failures=(BagError,),
                    cleanup=BagRecorder.close_bag)


if __name__ == "__main__":
    sys.exit(main())
