"""The controller's view of the ``plant_state`` stream: re-sends and gaps (ROS-free).

The gap rule, complete (docs/driver-contract.md). Let the previous state have ``seq = s0`` and
stamp ``t0`` [ns], the new one ``s1`` and ``t1``, ``G = gap_threshold``,
``Ts = 1e9 / control_rate_hz`` [ns]:

- the first state of the stream is never a gap;
- ``s1 == s0`` and ``t1 == t0`` and the previous state was answered: a **re-send** (answered
  again with the same command, the controller does not step);
- otherwise it is a **gap** (the controller is reset) when, checked in this order:
  1. ``s1 - s0 <= 0`` (seq stepped back or stood still),
  2. ``s1 - s0 > G + 1`` (more than ``G`` samples missing),
  3. ``t1 - t0 <= 0`` (stamp stepped back or stood still),
  4. ``t1 - t0 > (G + 1 + STAMP_GAP_SLACK) * Ts`` (a stamp jump: more time passed than the
     allowed seq step explains, with half a period of slack for rounding of the stamps);
- else the stream is continuous.

Only seq and stamps are used, never a clock, so lockstep runs stay deterministic.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

NANOSECONDS = 1_000_000_000
STAMP_GAP_SLACK = 0.5
"""Extra periods allowed on top of ``gap_threshold + 1`` before a stamp jump counts as a gap."""


class StreamEvent(enum.Enum):
    CONTINUOUS = "continuous"
    RESEND = "resend"
    GAP = "gap"


@dataclass(frozen=True)
class Verdict:
    event: StreamEvent
    reason: str = ""


class StreamMonitor:
    """Classifies each arriving state (see the module docstring)."""

    def __init__(self, gap_threshold: int, control_rate_hz: float) -> None:
        self.gap_threshold = gap_threshold
        self.control_rate_hz = control_rate_hz
        self.last_seq: int | None = None
        self.last_stamp_ns = 0
        self._answered = False

    def answered(self) -> None:
        """The last observed state got a command (a re-send of it is answered again)."""
        self._answered = True

    def observe(self, seq: int, stamp_ns: int) -> Verdict:
        """Classify the state (``seq``, stamp [ns]) and make it the previous one."""
        last_seq = self.last_seq
        if last_seq is not None and seq == last_seq and stamp_ns == self.last_stamp_ns \
                and self._answered:
            return Verdict(StreamEvent.RESEND)
        self._answered = False
        reason = None if last_seq is None else self._gap_reason(seq, stamp_ns)
        self.last_seq = seq
        self.last_stamp_ns = stamp_ns
        if reason is None:
            return Verdict(StreamEvent.CONTINUOUS)
        return Verdict(StreamEvent.GAP, reason)

    def _gap_reason(self, seq: int, stamp_ns: int) -> str | None:
        last_seq = self.last_seq
        seq_step = seq - last_seq
        stamp_step = stamp_ns - self.last_stamp_ns
        allowed = self.gap_threshold + 1
        if seq_step <= 0:
            return f"seq went from {last_seq} to {seq}"
        if seq_step > allowed:
            return f"{seq_step - 1} samples missing (seq {last_seq} -> {seq})"
        if stamp_step <= 0:
            return f"stamp stepped back or stood still ({stamp_step} ns)"
        period_ns = NANOSECONDS / self.control_rate_hz
        if stamp_step > (allowed + STAMP_GAP_SLACK) * period_ns:
            return f"stamp jumped by {stamp_step / NANOSECONDS:.6f} s"
        return None
