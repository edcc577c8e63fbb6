"""``pdsr_viz --bag BAG``: a recorded run sent to the viewer's server (ROS-free).

The bag is read raw (``pdsr_bag.bag_io.BagReader``): every topic is advertised with the
ros2msg schema the bag carries and its messages are relayed as recorded, paced by their log
times divided by ``rate``; the robot scene is built as in the live view. With ``loop`` the bag
starts again at its end, its log times shifted by the bag's span each round so that the
viewer's clock keeps going forward.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from pdsr_bag.bag_io import BagReader

from pdsr_viz.scene import RobotPose
from pdsr_viz.server import PLANT_STATE_TYPE, VizServer, ros2msg_schema

LONGEST_SLEEP_S = 0.1
"""Pacing sleeps in slices of at most this [s], so a stop request is seen soon."""


def pose_decoder(reader: BagReader) -> Callable[[bytes], RobotPose | None]:
    """A fallback decoder of ``PlantState`` frames with the bag's own schema (older layouts)."""

    def decode(data: bytes) -> RobotPose | None:
        message = reader.typestore.deserialize_cdr(data, PLANT_STATE_TYPE)
        return RobotPose(float(message.alpha), float(message.phi), float(message.theta),
                         float(message.x))

    return decode


def _sleep_until(deadline: float, stop: threading.Event) -> None:
    while not stop.is_set():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return
        stop.wait(min(remaining, LONGEST_SLEEP_S))


def advertise_all(reader: BagReader, server: VizServer) -> int:
    """Advertise every topic of the bag before playing (so a client can subscribe first);
    reads until each topic of the metadata was met (no metadata: the whole bag). Returns the
    number of topics advertised."""
    metadata = reader.info.metadata or {}
    expected = len(metadata.get("topics_with_message_count") or []) or None
    met: set[str] = set()
    for item in reader.messages(raw=True):
        met.add(item.topic)
        if not server.has_topic(item.topic):
            schema = ros2msg_schema(item.msgtype, reader.typestore)
            if schema is not None:
                server.add_topic(item.topic, item.msgtype, schema)
        if expected is not None and len(met) >= expected:
            break
    return sum(server.has_topic(topic) for topic in met)


def play(reader: BagReader, server: VizServer, *, rate: float = 1.0, loop: bool = False,
         stop: threading.Event | None = None) -> int:
    """Relay the bag's messages to ``server`` in time; returns how many were sent.

    Ends at the bag's end (``loop``: never) or when ``stop`` is set."""
    stop = stop if stop is not None else threading.Event()
    sent = 0
    offset_ns = 0
    while not stop.is_set():
        first_ns: int | None = None
        last_ns = 0
        start = time.monotonic()
        for item in reader.messages(raw=True):
            if stop.is_set():
                break
            if not server.has_topic(item.topic):
                schema = ros2msg_schema(item.msgtype, reader.typestore)
                if schema is None:
                    continue
                server.add_topic(item.topic, item.msgtype, schema)
            if first_ns is None:
                first_ns = item.log_time_ns
            _sleep_until(start + (item.log_time_ns - first_ns) * 1e-9 / rate, stop)
            server.relay(item.topic, bytes(item.message), item.log_time_ns + offset_ns)
            server.render_due()
            last_ns = item.log_time_ns
            sent += 1
        if not loop or first_ns is None:
            break
        offset_ns += max(last_ns - first_ns, 1) + 1
    return sent

