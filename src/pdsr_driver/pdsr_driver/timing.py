"""Stamps, the lockstep stepper, the realtime schedule and the round-trip meter (ROS-free).

Every class takes times as arguments (an injected clock: the node passes ``time.monotonic()``,
a test passes numbers), so the protocol runs and is tested without rclpy. Times in seconds,
stamps in integer nanoseconds, steps as integers ``n`` with ``t_n = n Ts``.
"""

from __future__ import annotations

import math

NANOSECONDS = 1_000_000_000
DEFAULT_RESEND_PERIOD_S = 1.0
"""Lockstep: wall time without progress after which the state (or the prerequisite request) is
sent again [s]."""
DEFAULT_MAX_CATCH_UP_STEPS = 50
"""Realtime: most steps taken at once to catch up after a stall; the rest are skipped."""
DEFAULT_ROUND_TRIP_RING = 256
"""Realtime: how many recent states keep their publish time for the round-trip measurement."""


def step_stamp_ns(n: int, control_rate_hz: float) -> int:
    """Stamp of step ``n`` [ns]: ``round(n * 1e9 / rate)``, computed from ``n``, never
    accumulated (the scheduled sample time, also in realtime)."""
    return round(n * NANOSECONDS / control_rate_hz)


def stamp_step(stamp_ns: int, control_rate_hz: float) -> int:
    """The step index ``k = round(t / Ts)`` of a stamp [ns]."""
    return round(stamp_ns * control_rate_hz / NANOSECONDS)


class LockstepStepper:
    """The lockstep protocol of the driver side: one step per answered state.

    - Before the first state: the node calls :meth:`start` once its start condition holds
      (matched subscribers and a command publisher: the "match before the first state" rule).
    - :meth:`published` after each publish of state ``n``; :meth:`answers` tells whether a
      command answers the published state ``n`` (``state_seq == n``), else it is counted stale;
      :meth:`stepped` after the step to ``n + 1``.
    - :meth:`poll` returns ``"state"`` (send the state again) or ``"prerequisite"`` (ask again
      for what the state waits for) when nothing moved for ``resend_period_s``; a re-sent state
      carries the same seq and stamp, so an answering controller does not step twice.
    """

    def __init__(self, resend_period_s: float = DEFAULT_RESEND_PERIOD_S) -> None:
        if not resend_period_s > 0.0:
            raise ValueError(f"resend_period_s must be > 0, got {resend_period_s!r}")
        self.resend_period_s = resend_period_s
        self.started = False
        self.state_published = False
        self.stale_commands = 0
        self.resends = 0
        self._last_progress = -math.inf

    def start(self, now: float) -> None:
        self.started = True
        self._last_progress = now

    def published(self, now: float) -> None:
        self.state_published = True
        self._last_progress = now

    def answers(self, state_seq: int, n: int) -> bool:
        """True if a command for ``state_seq`` answers the published state ``n``; counts stale."""
        if self.state_published and state_seq == n:
            return True
        self.stale_commands += 1
        return False

    def stepped(self, now: float) -> None:
        self.state_published = False
        self._last_progress = now

    def poll(self, now: float) -> str | None:
        """``"state"``, ``"prerequisite"`` or None (see the class docstring)."""
        if not self.started or now - self._last_progress < self.resend_period_s:
            return None
        self._last_progress = now
        self.resends += 1
        return "state" if self.state_published else "prerequisite"


class RealtimeSchedule:
    """Wall-clock schedule of a realtime driver: ``t_n`` is due at ``start + n Ts``.

    :meth:`due` returns how many steps to take now: one per tick, more only when the next sample
    time is a whole period overdue (a tick that is merely late must not take two steps: the
    second would always be late), at most ``max_catch_up``; the periods beyond that are skipped
    (counted) and the schedule moves on by them.
    """

    def __init__(self, control_rate_hz: float,
                 max_catch_up: int = DEFAULT_MAX_CATCH_UP_STEPS) -> None:
        if not control_rate_hz > 0.0 or max_catch_up < 1:
            raise ValueError("control_rate_hz must be > 0 and max_catch_up >= 1")
        self.rate = control_rate_hz
        self.period = 1.0 / control_rate_hz
        self.max_catch_up = max_catch_up
        self.start_time = math.nan
        self.schedule_start = math.nan
        self.skipped_periods = 0

    def start(self, now: float) -> None:
        self.start_time = self.schedule_start = now

    def due(self, now: float, n: int) -> int:
        """Steps to take at ``now`` when the current step is ``n`` (>= 1)."""
        due = max(1, math.floor((now - self.schedule_start) * self.rate) - n)
        if due > self.max_catch_up:
            extra = due - self.max_catch_up
            self.skipped_periods += extra
            self.schedule_start += extra * self.period
            due = self.max_catch_up
        return due

    def achieved_rate_hz(self, now: float, n: int) -> float:
        """Steps per second since the start (NaN before it)."""
        elapsed = now - self.start_time
        return n / elapsed if elapsed > 0 else math.nan


class RoundTripMeter:
    """Command round trips: publish of state ``n`` -> receipt of the first command for ``n``."""

    def __init__(self, ring: int = DEFAULT_ROUND_TRIP_RING) -> None:
        self._ring = ring
        self._sent = [(-1, 0.0)] * ring
        self._last_answered = -1
        self.round_trips: list[float] = []

    def sent(self, n: int, now: float) -> None:
        self._sent[n % self._ring] = (n, now)

    def answered(self, state_seq: int, now: float) -> None:
        """Record the round trip of ``state_seq`` if it is the first answer and still known."""
        if state_seq <= self._last_answered:
            return
        self._last_answered = state_seq
        sent_seq, sent_at = self._sent[state_seq % self._ring]
        if sent_seq == state_seq:
            self.round_trips.append(now - sent_at)

    def quantile_ms(self, q: float) -> float:
        """The ``q`` quantile (lower order statistic) of the round trips [ms]; NaN if none."""
        trips = sorted(self.round_trips)
        return 1e3 * trips[int(q * (len(trips) - 1))] if trips else math.nan
