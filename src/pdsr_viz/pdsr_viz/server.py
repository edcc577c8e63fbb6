"""The Foxglove WebSocket side of pdsr_viz (ROS-free): the server, one channel per relayed
topic (CDR passthrough with its ros2msg schema) and the throttled robot scene.

The hot path is :meth:`VizServer.relay`: one dict lookup and one ``Channel.log`` of the bytes
as they came, and for a ``PlantState`` a reference to it kept as the newest; nothing is decoded.
The scene is coalesced to its frame rate: :meth:`VizServer.render_latest` (the live node's
timer at ``scene_rate_hz``) or :meth:`VizServer.render_due` (the bag replay, throttled) unpacks
only the newest ``PlantState`` (``pdsr_common.cdr``) to place the robot, however many arrived
since the last frame (docs/viewing.md).
"""

from __future__ import annotations

import ipaddress
import time
from collections.abc import Callable

from pdsr_common.cdr import PLANT_STATE

from pdsr_viz.scene import RobotPose, SceneBuilder

SCENE_TOPIC = "/pdsr_viz/scene"
TRANSFORMS_TOPIC = "/pdsr_viz/tf"
PLANT_STATE_TYPE = "pdsr_msgs/msg/PlantState"
LOOPBACK_NAMES = ("localhost",)
SERVER_NAME = "pdsr_viz"
_POSE_FIELDS = ("alpha", "phi", "theta", "x")


class HostRefusedError(ValueError):
    """A non-loopback address without the explicit switch (one-line message)."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only: 127.0.0.0/8, ::1 or ``localhost``."""
    if host.strip().lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip()).is_loopback
    except ValueError:
        return False


def check_host(host: str, allow_remote: bool) -> str:
    """``host`` if it may be bound; :class:`HostRefusedError` for another address without
    ``allow_remote``."""
    if not host.strip():
        raise HostRefusedError("viz.host is empty (give an address, e.g. 127.0.0.1)")
    if not is_loopback(host) and not allow_remote:
        raise HostRefusedError(f"viz.host {host} is not a loopback address: every topic would be "
                          "served to anyone who reaches it; pass --allow-remote "
                          "(viz.allow_remote:=true) to mean it")
    return host.strip()


def ros2msg_schema(msgtype: str, typestore: object) -> str | None:
    """The ros2msg schema text (the type's .msg and every type it uses, as rosbag2 writes
    them) of ``pkg/msg/Type`` from ``typestore`` (a rosbags typestore), or None if unknown."""
    from pdsr_bag.bag_io import ensure_type, normalize_msgtype

    name = normalize_msgtype(msgtype)
    if name not in typestore.fielddefs and not ensure_type(typestore, name):
        return None
    text, _digest = typestore.generate_msgdef(name, ros_version=2)
    return text


def pose_from_plant_state(data: bytes) -> RobotPose | None:
    """The robot pose in a serialized ``PlantState`` (little-endian CDR); None if these bytes
    are not today's layout (the caller may decode them otherwise)."""
    try:
        values = PLANT_STATE.unpack(data)
    except Exception:  # any malformed frame: no scene from it
        return None
    if values is None:
        return None
    return RobotPose(*(float(getattr(values, key)) for key in _POSE_FIELDS))


class SceneThrottle:
    """Lets through at most one update per ``period_s`` of ``clock()`` [s]."""

    def __init__(self, rate_hz: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = 1.0 / float(rate_hz)
        self._clock = clock
        self._next = float("-inf")

    def due(self) -> bool:
        now = self._clock()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return True


class VizServer:
    """A foxglove-sdk WebSocket server with one channel per topic and the robot scene.

    ``fallback_pose(data)`` is asked for a pose when a due ``PlantState`` is not in today's
    CDR layout (an older bag, another encapsulation); it may return None.
    """

    def __init__(self, host: str, port: int, *, allow_remote: bool = False,
                 scene_rate_hz: float = 30.0, shell_radius: float = 0.1,
                 pendulum_length: float = 0.08, trail_length: int = 600,
                 fallback_pose: Callable[[bytes], RobotPose | None] | None = None,
                 listener: object | None = None) -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        host = check_host(host, allow_remote)
        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._server = foxglove.start_server(
            name=SERVER_NAME, host=host, port=int(port), context=self._context,
            server_listener=listener)
        self._channels: dict[str, object] = {}
        self._scene_channel = SceneUpdateChannel(SCENE_TOPIC, context=self._context)
        self._tf_channel = FrameTransformsChannel(TRANSFORMS_TOPIC, context=self._context)
        self._builder = SceneBuilder(shell_radius, pendulum_length, trail_length)
        self._throttle = SceneThrottle(scene_rate_hz)
        self._fallback_pose = fallback_pose
        self._plant_topics: set[str] = set()
        self._newest: tuple[bytes, int | None] | None = None
        """The newest PlantState not yet drawn (bytes, log time [ns])."""
        self.counts: dict[str, int] = {}
        """Messages relayed per topic."""
        self.scene_updates = 0

    @property
    def port(self) -> int:
        """The port the server listens on (the chosen one with ``port=0``)."""
        return int(self._server.port)

    @property
    def server(self) -> object:
        return self._server

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def add_topic(self, topic: str, msgtype: str, schema_text: str) -> None:
        """Advertise ``topic``: CDR messages of ``pkg/msg/Type`` with its ros2msg schema."""
        from pdsr_bag.bag_io import normalize_msgtype

        foxglove = self._foxglove
        msgtype = normalize_msgtype(msgtype)
        schema = foxglove.Schema(name=msgtype, encoding="ros2msg",
                                 data=schema_text.encode("utf-8"))
        self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                                 context=self._context)
        self.counts[topic] = 0
        if msgtype == PLANT_STATE_TYPE and topic.rsplit("/", 1)[-1] == "plant_state":
            self._plant_topics.add(topic)

    def relay(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        """Send one serialized message as it came (the hot path: O(1), no scene work); a
        ``PlantState`` becomes the newest for the next scene frame."""
        channel = self._channels.get(topic)
        if channel is None:
            return
        channel.log(data, log_time=log_time_ns)
        self.counts[topic] += 1
        if topic in self._plant_topics:
            self._newest = (data, log_time_ns)

    def render_latest(self) -> bool:
        """Draw the scene of the newest ``PlantState`` relayed since the last frame (the
        others are skipped: one frame's work however many arrived); False if none came."""
        newest, self._newest = self._newest, None
        if newest is None:
            return False
        self._scene(*newest)
        return True

    def render_due(self) -> bool:
        """:meth:`render_latest` at most ``scene_rate_hz`` times a second (for a caller that
        has no timer, the bag replay, calling it after each relay)."""
        if self._newest is None or not self._throttle.due():
            return False
        return self.render_latest()

    def _scene(self, data: bytes, log_time_ns: int | None) -> None:
        pose = pose_from_plant_state(data)
        if pose is None and self._fallback_pose is not None:
            try:
                pose = self._fallback_pose(data)
            except Exception:  # an undecodable frame: no scene from it
                pose = None
        if pose is None:
            return
        stamp = time.time_ns() if log_time_ns is None else int(log_time_ns)
        scene, transforms = self._builder.messages(pose, stamp)
        self._tf_channel.log(transforms, log_time=stamp)
        self._scene_channel.log(scene, log_time=stamp)
        self.scene_updates += 1

    @property
    def relayed(self) -> int:
        """Messages relayed in all."""
        return sum(self.counts.values())

    def summary(self) -> str:
        """One line: what was relayed (per topic) and the scene updates."""
        topics = ", ".join(f"{topic} {count}" for topic, count in sorted(self.counts.items()))
        return (f"relayed {self.relayed} messages ({topics}), "
                f"{self.scene_updates} scene updates")

    def broadcast_time(self, stamp_ns: int) -> None:
        self._server.broadcast_time(int(stamp_ns))

    def stop(self) -> None:
        """Close every channel and stop the server (idempotent)."""
        server, self._server = self._server, None
        if server is None:
            return
        for channel in self._channels.values():
            channel.close()
        self._scene_channel.close()
        self._tf_channel.close()
        server.stop()
