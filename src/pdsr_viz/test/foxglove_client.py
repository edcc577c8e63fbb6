"""A minimal Foxglove WebSocket protocol client for the tests (``websockets``' sync client):
server info, advertised channels, subscribe, message data frames."""

from __future__ import annotations

import json
import socket
import struct
import time
from contextlib import ExitStack
from dataclasses import dataclass, field

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA_OPCODE = 0x01
_MESSAGE_HEADER = struct.Struct("<BIQ")
"""Opcode, subscription id, log time [ns] of a binary MessageData frame."""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class FoxgloveClient:
    url: str
    server_info: dict | None = None
    channels: dict[int, dict] = field(default_factory=dict)
    """Advertised channels by id."""
    subscriptions: dict[int, int] = field(default_factory=dict)
    """Subscription id -> channel id."""

    def __post_init__(self) -> None:
        from websockets.sync.client import connect

        self._stack = ExitStack()
        self._socket = self._stack.enter_context(connect(
            self.url, subprotocols=list(SUBPROTOCOLS), open_timeout=10, max_size=None))

    def close(self) -> None:
        self._stack.close()

    def _handle_text(self, text: str) -> None:
        message = json.loads(text)
        op = message.get("op")
        if op == "serverInfo":
            self.server_info = message
        elif op == "advertise":
            for channel in message["channels"]:
                self.channels[int(channel["id"])] = channel
        elif op == "unadvertise":
            for channel_id in message["channelIds"]:
                self.channels.pop(int(channel_id), None)

    def receive(self, timeout: float) -> tuple[int, int, bytes] | None:
        """The next MessageData frame ``(channel id, log time, payload)`` within ``timeout``
        [s]; text frames are handled on the way. None on timeout."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                frame = self._socket.recv(timeout=remaining)
            except TimeoutError:
                return None
            if isinstance(frame, str):
                self._handle_text(frame)
                continue
            if frame and frame[0] == MESSAGE_DATA_OPCODE:
                _op, sub_id, log_time = _MESSAGE_HEADER.unpack_from(frame)
                channel = self.subscriptions.get(sub_id)
                if channel is not None:
                    return channel, log_time, bytes(frame[_MESSAGE_HEADER.size:])

    def wait_for_topics(self, topics: set[str], timeout: float) -> bool:
        """Read text frames until every topic of ``topics`` is advertised."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if topics <= {channel["topic"] for channel in self.channels.values()}:
                return True
            self.receive(0.2)
        return topics <= {channel["topic"] for channel in self.channels.values()}

    def channel_of(self, topic: str) -> dict:
        return next(c for c in self.channels.values() if c["topic"] == topic)

    def subscribe_all(self) -> None:
        """Subscribe to every advertised channel not subscribed yet."""
        taken = set(self.subscriptions.values())
        topics = [c["topic"] for i, c in self.channels.items() if i not in taken]
        if topics:
            self.subscribe(topics)

    def subscribe(self, topics: list[str]) -> None:
        subscriptions = []
        for topic in topics:
            channel_id = int(self.channel_of(topic)["id"])
            sub_id = len(self.subscriptions) + 1
            self.subscriptions[sub_id] = channel_id
            subscriptions.append({"id": sub_id, "channelId": channel_id})
        self._socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
