"""What a driver waits for before its first state, and when to say so (ROS-free).

Before step 0 a driver waits for ``min_subscribers`` subscribers of ``plant_state``, in
lockstep a ``torque_command`` publisher, and the driver's own prerequisites (the simulator's
slope). A driver that waits for ever without a word (its controller already gone) looks hung:
:class:`StartWaitReporter` gives one line naming what is missing every
``period_s`` while the wait lasts (none for a start within the first period), and
:func:`missing_for_start` builds the list. Times are arguments [s].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

DEFAULT_WAIT_LOG_PERIOD_S = 5.0
"""Wall time between two "waiting to start" lines [s]."""


def missing_for_start(state_subscribers: int, min_subscribers: int, command_publishers: int,
                      needs_command_publisher: bool, driver_missing: Sequence[str] = ()
                      ) -> list[str]:
    """What keeps the driver from starting, in words (empty: it may start)."""
    missing = []
    if state_subscribers < min_subscribers:
        missing.append(f"plant_state subscribers: {state_subscribers} of {min_subscribers}")
    if needs_command_publisher and command_publishers == 0:
        missing.append("a torque_command publisher")
    missing.extend(driver_missing)
    return missing


class StartWaitReporter:
    """When to log the wait: :meth:`line` returns the text to log now, or None."""

    def __init__(self, period_s: float = DEFAULT_WAIT_LOG_PERIOD_S) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = period_s
        self.waiting_since = math.nan
        self._last_line = math.nan
        self.lines = 0

    def line(self, now: float, missing: Sequence[str]) -> str | None:
        """The line for ``missing`` at ``now``: once the wait is ``period_s`` old, then every
        ``period_s``; None while nothing is missing, within a period, or between lines."""
        if not missing:
            return None
        if math.isnan(self.waiting_since):
            self.waiting_since = self._last_line = now
            return None
        if now - self._last_line < self.period_s:
            return None
        self._last_line = now
        self.lines += 1
        return (f"waiting {now - self.waiting_since:.0f} s to start, for "
                f"{', '.join(missing)}")

    def waited_s(self, now: float) -> float:
        """How long the wait has lasted at ``now`` (0 when it never began)."""
        return 0.0 if math.isnan(self.waiting_since) else now - self.waiting_since
