"""Read the data of a raw (``raw=True``) subscription with a :mod:`pdsr_common.cdr` codec."""

from __future__ import annotations

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from pdsr_common.cdr import HEADER_BYTES, DecodeError, MessageCodec
from pdsr_common.frame_guard import UNKNOWN_PUBLISHER, BadFrameError, decode_frame

UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
"""What the graph reports as the node of an endpoint whose node info is not discovered yet."""


def unpack(codec: MessageCodec, data: bytes) -> tuple:
    """The field values of ``data`` (a ``codec.Fields``): with ``struct`` when it is
    little-endian plain CDR, else through rclpy's deserializer (any other encapsulation)."""
    values = codec.unpack(data)
    if values is None:
        values = codec.values_of(deserialize_message(data, codec.message_class))
    return values


def decode(codec: MessageCodec, data: bytes) -> tuple:
    """:func:`unpack` under the guard: the values (a ``codec.Fields``), or
    :class:`pdsr_common.frame_guard.BadFrameError` with the reason (never another exception)."""
    if len(data) >= HEADER_BYTES:  # the hot path: little-endian plain CDR, no closure built
        try:
            values = codec.unpack(data)
        except DecodeError as error:
            raise BadFrameError(str(error)) from None
        if values is not None:
            return values
    return decode_frame(codec, data, lambda raw: codec.values_of(
        deserialize_message(raw, codec.message_class)))


def publishers_of(node: Node, topic: str) -> str:
    """Who may have sent a frame on ``topic`` when the transport does not say: the node of its
    only publisher, ``one of /a, /b`` for several (from the ROS graph)."""
    try:
        infos = node.get_publishers_info_by_topic(topic)
    except Exception:  # the graph is not readable (shutting down): say so, do not fail
        return UNKNOWN_PUBLISHER
    names = sorted({f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                    for info in infos if info.node_name != UNKNOWN_NODE_NAME})
    if not names:
        return UNKNOWN_PUBLISHER
    return names[0] if len(names) == 1 else f"one of {', '.join(names)}"
