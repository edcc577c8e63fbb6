"""Read the data of a raw (``raw=True``) subscription with a :mod:`pdsr_common.cdr` codec."""

from __future__ import annotations

from rclpy.serialization import deserialize_message

from pdsr_common.cdr import MessageCodec


def unpack(codec: MessageCodec, msg_class: type, data: bytes) -> tuple:
    """The field values of ``data`` (``codec``'s order): with ``struct`` when it is
    little-endian plain CDR, else through rclpy's deserializer (any other encapsulation)."""
    values = codec.unpack(data)
    if values is None:
        values = codec.values_of(deserialize_message(data, msg_class))
    return values
