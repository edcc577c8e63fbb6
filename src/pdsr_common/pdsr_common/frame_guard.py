"""Received frames decoded under a guard, and the bad ones counted (ROS-free).

A node's message callback decodes with :func:`decode_frame` and checks the values it will use
with a :class:`ValueCheck`; both raise :class:`BadFrameError` with a reason a user can read. The
node then records the frame in its :class:`BadFrameLog` (counted per topic and publisher, one log
line at most every ``throttle_s`` per topic, a summary for its /diagnostics report) and changes
nothing else. The rules and their reasons: docs/reliability.md, "Bad frames".
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from pdsr_common.cdr import ENCAPSULATION_CDR_LE, HEADER_BYTES, DecodeError, MessageCodec

PLAUSIBLE_MAGNITUDE = 1e6
"""Largest magnitude of a state or slope value a model is given (SI units). Beyond it (or not
finite) a value is a fault of the sender, not a measurement: the models' trigonometry and
squares lose every digit long before float64 overflows (1e308 became "math domain error")."""
NANOSECONDS = 1_000_000_000
LOG_THROTTLE_S = 1.0
"""At most one log line per topic in this many seconds [s]."""
MAX_REASON_CHARS = 160
"""Longest reason kept (a fallback deserializer's message may be long)."""
UNKNOWN_PUBLISHER = "(unknown publisher)"

PLANT_STATE_UNITS: Mapping[str, str] = {
    "theta": "rad", "theta_dot": "rad/s", "alpha": "rad", "alpha_dot": "rad/s",
    "alpha_ddot": "rad/s^2", "phi": "rad", "phi_dot": "rad/s"}
"""The PlantState values the controller uses, with their units (all must be plausible; ``x``
is not used)."""
SLOPE_STATE_UNITS: Mapping[str, str] = {
    "alpha": "rad", "alpha_dot": "rad/s", "alpha_ddot": "rad/s^2"}
"""The SlopeState values the plant uses."""
NAN_ALLOWED: frozenset[str] = frozenset({"applied_torque"})
"""Fields for which NaN means "not known" (docs/driver-contract.md); other non-finite values
and implausible magnitudes are still refused."""


class BadFrameError(ValueError):
    """A received frame that does not decode, or holds values its receiver cannot use."""


def _first_line(error: BaseException) -> str:
    lines = str(error).strip().splitlines()
    text = lines[0] if lines else type(error).__name__
    return text[:MAX_REASON_CHARS]


def decode_frame(codec: MessageCodec, data: bytes | memoryview,
                 fallback: Callable[[bytes], tuple] | None = None) -> tuple:
    """The field values of ``data`` (``codec``'s order), or :class:`BadFrameError`.

    Little-endian plain CDR is read by ``codec``; any other encapsulation by ``fallback``
    (rclpy's deserializer in a node), whose exceptions of any type become BadFrameError too;
    without a fallback it is refused.
    """
    size = len(data)
    if size < HEADER_BYTES:
        raise BadFrameError(f"{size} bytes: shorter than the {HEADER_BYTES}-byte CDR "
                       "encapsulation header")
    try:
        values = codec.unpack(data)
    except DecodeError as error:
        raise BadFrameError(str(error)) from None
    if values is not None:
        return values
    header = bytes(data[:HEADER_BYTES]).hex(" ")
    if fallback is None:
        raise BadFrameError(f"encapsulation {header} is not little-endian plain CDR "
                       f"({ENCAPSULATION_CDR_LE.hex(' ')})")
    try:
        return fallback(bytes(data))
    except Exception as error:  # a deserializer raises many types; every one is a bad frame
        raise BadFrameError(f"not a serialized {codec.type_name} (encapsulation {header}): "
                       f"{_first_line(error)}") from None


def implausible(value: object, allow_nan: bool = False) -> bool:
    """Whether a float value is unusable: not a float, infinite, NaN (unless allowed) or
    beyond :data:`PLAUSIBLE_MAGNITUDE`."""
    if not isinstance(value, float):
        return True
    if math.isnan(value):
        return not allow_nan
    return not abs(value) <= PLAUSIBLE_MAGNITUDE


def _picker(indices: tuple[int, ...]) -> Callable[[Sequence[object]], tuple]:
    """``values -> tuple of values[i] for i in indices`` (``operator.itemgetter``, always a
    tuple; ``(0.0,)`` for no index)."""
    if not indices:
        return lambda _values: (0.0,)
    getter = operator.itemgetter(*indices)
    if len(indices) == 1:
        return lambda values: (getter(values),)
    return getter


@dataclass(frozen=True)
class ValueCheck:
    """The plausibility check of one message type's decoded values: the fields of ``units``
    and those of :data:`NAN_ALLOWED` present must be finite (NaN allowed for the latter) and
    within :data:`PLAUSIBLE_MAGNITUDE`; a stamp's nanoseconds below 1e9."""

    codec: MessageCodec
    units: Mapping[str, str]

    def __post_init__(self) -> None:
        names = self.codec.names
        checked = tuple(i for i, name in enumerate(names)
                        if name in self.units or name in NAN_ALLOWED)
        object.__setattr__(self, "_checked", checked)
        object.__setattr__(self, "_pick", _picker(checked))
        object.__setattr__(self, "_nanosec", names.index("nanosec") if "nanosec" in names
                           else None)

    def __call__(self, values: Sequence[object]) -> None:
        """Raise :class:`BadFrameError` naming the first unusable value (hot path: one comparison
        per checked field when all are fine)."""
        limit = PLAUSIBLE_MAGNITUDE
        try:
            for value in self._pick(values):
                if not -limit <= value <= limit:  # False for NaN too
                    break
            else:
                nanosec = self._nanosec
                if nanosec is None or 0 <= values[nanosec] < NANOSECONDS:
                    return
        except TypeError:  # not a number at all
            pass
        self._explain(values)

    def _explain(self, values: Sequence[object]) -> None:
        names = self.codec.names
        if self._nanosec is not None and not 0 <= values[self._nanosec] < NANOSECONDS:
            raise BadFrameError(f"stamp nanosec = {values[self._nanosec]} is not below 1e9")
        for index in self._checked:
            name = names[index]
            value = values[index]
            if implausible(value, name in NAN_ALLOWED):
                unit = self.units.get(name, "")
                raise BadFrameError(f"{name} = {value!r}{' ' + unit if unit else ''} is not "
                               f"finite/plausible (|{name}| <= {PLAUSIBLE_MAGNITUDE:g} "
                               "expected)")


def check_values(codec: MessageCodec, values: Sequence[object],
                 units: Mapping[str, str]) -> None:
    """:class:`ValueCheck` ``(codec, units)`` applied once (build the check once on a hot
    path)."""
    ValueCheck(codec, units)(values)


@dataclass
class BadFrameLog:
    """Counts of bad frames per topic and publisher, with a throttled log and a per-report
    summary. Times in seconds of an injected clock."""

    throttle_s: float = LOG_THROTTLE_S
    total: int = 0
    by_source: dict[tuple[str, str], int] = field(default_factory=dict)
    last_reason: str = ""
    _period: dict[tuple[str, str], int] = field(default_factory=dict)
    _logged_at: dict[str, float] = field(default_factory=dict)
    _unlogged: dict[str, int] = field(default_factory=dict)

    def record(self, topic: str, publisher: str, reason: str, now: float) -> str | None:
        """Count one bad frame; returns the line to log (None: throttled, counted in the next
        line)."""
        source = (topic, publisher or UNKNOWN_PUBLISHER)
        self.total += 1
        self.by_source[source] = self.by_source.get(source, 0) + 1
        self._period[source] = self._period.get(source, 0) + 1
        self.last_reason = f"{topic}: {reason}"
        if now - self._logged_at.get(topic, -math.inf) < self.throttle_s:
            self._unlogged[topic] = self._unlogged.get(topic, 0) + 1
            return None
        self._logged_at[topic] = now
        skipped = self._unlogged.pop(topic, 0)
        more = f", {skipped} more since the last line" if skipped else ""
        return (f"bad frame on {topic} from {source[1]} ignored ({self.by_source[source]} from "
                f"it, {self.total} in all{more}): {reason}")

    def take_period(self) -> tuple[int, str]:
        """Bad frames since the last call and their sources (``"topic from node: N"``); resets
        the period."""
        period, self._period = self._period, {}
        count = sum(period.values())
        text = ", ".join(f"{topic} from {publisher}: {n}"
                         for (topic, publisher), n in sorted(period.items()))
        return count, text

    def values(self) -> list[tuple[str, object]]:
        """Key/values for /diagnostics (totals)."""
        return [("bad_frames", self.total),
                ("bad_frames_by_source", ", ".join(
                    f"{topic} from {publisher}: {n}"
                    for (topic, publisher), n in sorted(self.by_source.items()))),
                ("last_bad_frame", self.last_reason)]
