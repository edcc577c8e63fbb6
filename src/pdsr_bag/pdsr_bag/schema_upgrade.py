"""Messages of older bags in today's layout: the fields a type gained since get their defaults.

A bag carries the ``.msg`` schema it was recorded with, and :class:`pdsr_bag.bag_io.BagReader`
deserializes each message with it: the readers (``pdsr_plot``, the tests) see an old message
without the new fields and use ``getattr(message, name, default)``. A *player* publishes the
serialized bytes into today's graph, where subscribers decode them with today's type: those
messages are re-serialized in today's layout first (:class:`SchemaUpgrade`), each missing field
set to its default of :data:`FIELD_DEFAULTS` (the field's documented "unknown"), else the zero of
its primitive type. A field that is gone from today's type, or a missing field that is not a
primitive, cannot be upgraded: :class:`pdsr_bag.bag_io.BagError`, one line naming it.
"""

from __future__ import annotations

import struct
from typing import Any

from rosbags.interfaces import Nodetype

from pdsr_bag.bag_io import BagError, make_typestore

FIELD_DEFAULTS: dict[str, dict[str, Any]] = {
    "pdsr_msgs/msg/PlantState": {"applied_state_seq": -1},  # -1: which command is unknown
}
"""Type -> {field: value} for fields whose zero would be a claim (a seq 0 is a real seq)."""
_ZEROS = {"bool": False, "string": "", "float32": 0.0, "float64": 0.0}


def field_names(typestore: Any, msgtype: str) -> tuple[str, ...]:
    """The field names of ``msgtype`` in ``typestore``, in declaration order."""
    return tuple(name for name, _desc in typestore.fielddefs[msgtype][1])


def _default(msgtype: str, name: str, desc: Any) -> Any:
    if name in FIELD_DEFAULTS.get(msgtype, {}):
        return FIELD_DEFAULTS[msgtype][name]
    kind, rest = desc
    if kind == Nodetype.BASE:
        primitive = rest[0]
        return _ZEROS.get(primitive, 0)
    raise BagError(f"{msgtype}: the bag's schema lacks the field '{name}', which has no default")


class SchemaUpgrade:
    """Re-serialize a bag's messages in the installed layout (module docstring).

    ``bag_typestore``: the reader's (the bag's own schemas); ``installed``: today's types
    (default :func:`pdsr_bag.bag_io.make_typestore`)."""

    def __init__(self, bag_typestore: Any, installed: Any | None = None) -> None:
        self.bag = bag_typestore
        self.installed = installed if installed is not None else make_typestore()

    def missing_fields(self, msgtype: str) -> tuple[str, ...]:
        """Fields of today's ``msgtype`` that the bag's schema lacks (() when it has them all
        or the type is not installed here). BagError when the bag has a field today's type
        has not."""
        if msgtype not in self.installed.fielddefs or msgtype not in self.bag.fielddefs:
            return ()
        old = field_names(self.bag, msgtype)
        new = field_names(self.installed, msgtype)
        gone = [name for name in old if name not in new]
        if gone:
            raise BagError(f"{msgtype}: the bag's field '{gone[0]}' is not in today's type")
        return tuple(name for name in new if name not in old)

    def upgrade(self, data: bytes, msgtype: str) -> bytes:
        """``data`` (serialized with the bag's schema) serialized in today's layout."""
        try:
            old = self.bag.deserialize_cdr(data, msgtype)
            values = {}
            for name, desc in self.installed.fielddefs[msgtype][1]:
                values[name] = (getattr(old, name) if hasattr(old, name)
                                else _default(msgtype, name, desc))
            message = self.installed.types[msgtype](**values)
            return bytes(self.installed.serialize_cdr(message, msgtype))
        except BagError:
            raise
        except (KeyError, ValueError, TypeError, AssertionError, IndexError,
                struct.error) as error:
            raise BagError(f"cannot bring a {msgtype} message of the bag into today's layout "
                           f"({type(error).__name__}: {error})") from None
