"""``ros2 topic hz`` statistics over a window of message arrival times (plain Python)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

DEFAULT_WINDOW = 10000
"""Intervals kept for the statistics (ros2 topic hz's default window)."""


@dataclass(frozen=True)
class RateStats:
    rate_hz: float
    min_s: float
    max_s: float
    std_dev_s: float
    window: int

    def format(self) -> str:
        """The two lines ``ros2 topic hz`` prints."""
        return (f"average rate: {self.rate_hz:.3f}\n\tmin: {self.min_s:.3f}s max: "
                f"{self.max_s:.3f}s std dev: {self.std_dev_s:.5f}s window: {self.window}")


class RateWindow:
    """Arrival times in, interval statistics out; ``window`` intervals at most."""

    def __init__(self, window: int = DEFAULT_WINDOW) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._intervals: deque[float] = deque(maxlen=window)
        self._last: float | None = None
        self._new = False

    def add(self, t_s: float) -> None:
        """One message arrived at ``t_s`` [s, any monotonic clock]."""
        if self._last is not None:
            if t_s < self._last:  # the clock went back (e.g. sim time reset): start again
                self._intervals.clear()
            else:
                self._intervals.append(t_s - self._last)
                self._new = True
        self._last = t_s

    def stats(self) -> RateStats | None:
        """Statistics if an interval arrived since the last call, else None."""
        if not self._new or not self._intervals:
            return None
        self._new = False
        intervals = self._intervals
        n = len(intervals)
        mean = sum(intervals) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in intervals) / n)
        return RateStats(1.0 / mean if mean > 0 else 0.0, min(intervals), max(intervals), std, n)
