"""The control period the implicit laws integrate with: from the stamps when they are regular.

Definition (docs/implicit-discretization.md, "The period"): after sample ``n`` with stamp
``t_n``, the last ``window`` stamp steps ``h_i = t_i - t_{i-1}`` are **regular** when all of
them lie within ``tolerance`` (relative) of their mean ``m = (t_n - t_{n-window}) / window``.
Then the period is ``m``, except that a mean within ``snap`` (relative) of the nominal period
``1 / control_rate_hz`` is taken as the nominal period itself (stamps rounded to nanoseconds
then give exactly the configured period). Otherwise (fewer than ``window`` steps since the
start or a reset, jitter, a missed sample, a stamp that stood still or stepped back) the
period is the nominal one. ROS-free; the controllers call :meth:`SamplePeriod.update` with
``Measurement.t``.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass

DEFAULT_WINDOW = 8
"""Stamp steps that must agree before the stamps are trusted for the period."""
DEFAULT_TOLERANCE = 0.05
"""Largest relative deviation of one step from the window's mean that is still regular."""
DEFAULT_SNAP = 1e-6
"""A regular mean this close (relative) to the nominal period is the nominal period."""
CONSECUTIVE_TOLERANCE = 0.5
"""A stamp step within this share of the period of it is one period (the previous sample is
the one just before; a missed sample makes the step about two periods)."""


@dataclass(frozen=True)
class PeriodRule:
    """Parameters of the period estimate.

    Attributes:
        nominal: ``1 / control_rate_hz`` [s], > 0.
        window: number of stamp steps that must be regular (>= 1).
        tolerance: relative deviation of a step from the window mean still regular, in (0, 1).
        snap: relative distance to ``nominal`` under which the mean is replaced by it, >= 0.
    """

    nominal: float
    window: int = DEFAULT_WINDOW
    tolerance: float = DEFAULT_TOLERANCE
    snap: float = DEFAULT_SNAP

    def __post_init__(self) -> None:
        if not (math.isfinite(self.nominal) and self.nominal > 0.0):
            raise ValueError(f"nominal period must be > 0 s, got {self.nominal!r}")
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ValueError(f"window must be an integer >= 1, got {self.window!r}")
        if not (0.0 < self.tolerance < 1.0):
            raise ValueError(f"tolerance must be in (0, 1), got {self.tolerance!r}")
        if not (math.isfinite(self.snap) and self.snap >= 0.0):
            raise ValueError(f"snap must be >= 0, got {self.snap!r}")


def regular_mean(stamps: list[float] | tuple[float, ...], tolerance: float) -> float | None:
    """Mean step of ``stamps`` (oldest first) if every step is within ``tolerance`` of it.

    Returns None for fewer than two stamps, a non-increasing pair or an irregular step.
    """
    if len(stamps) < 2:
        return None
    mean = (stamps[-1] - stamps[0]) / (len(stamps) - 1)
    if not mean > 0.0:
        return None
    bound = tolerance * mean
    for earlier, later in itertools.pairwise(stamps):
        if abs((later - earlier) - mean) > bound:
            return None
    return mean


class SamplePeriod:
    """Running period estimate over the stamps of consecutive samples (module docstring)."""

    def __init__(self, rule: PeriodRule) -> None:
        self.rule = rule
        self._stamps: deque[float] = deque(maxlen=rule.window + 1)
        self.period = rule.nominal
        self.consecutive = False

    def reset(self) -> None:
        """Forget the stamps (after a controller reset): nominal period until regular again."""
        self._stamps.clear()
        self.period = self.rule.nominal
        self.consecutive = False

    def update(self, t: float) -> float:
        """Take the stamp ``t`` [s] of the new sample; return the period to use for it [s].

        Also sets :attr:`consecutive`: whether the previous sample is one period before this
        one (step within ``CONSECUTIVE_TOLERANCE`` of the period).
        """
        rule = self.rule
        stamps = self._stamps
        previous = stamps[-1] if stamps else None
        if previous is not None and not t > previous:
            stamps.clear()  # stood still or stepped back: start over
            previous = None
        stamps.append(t)
        period = rule.nominal
        if len(stamps) == rule.window + 1:
            mean = regular_mean(tuple(stamps), rule.tolerance)
            if mean is not None and abs(mean - rule.nominal) > rule.snap * rule.nominal:
                period = mean
        self.period = period
        self.consecutive = (previous is not None
                            and abs((t - previous) - period) <= CONSECUTIVE_TOLERANCE * period)
        return period


STAMP_PERIOD_TOLERANCE = 0.05
"""A stamp period off ``1 / control_rate_hz`` by more than this share (relative) is reported."""


def mean_stamp_period(first: tuple[int, int] | None, last: tuple[int, int] | None) -> float:
    """The stamp period [s] between two ``(seq, stamp_ns)`` samples: stamp step per seq step;
    NaN when either is missing or seq or stamp did not advance (a re-send, a restart)."""
    if first is None or last is None:
        return math.nan
    seqs, stamps = last[0] - first[0], last[1] - first[1]
    if seqs <= 0 or stamps <= 0:
        return math.nan
    return stamps / seqs * 1e-9


def stamp_period_mismatch(stamp_period: float, control_rate_hz: float,
                          tolerance: float = STAMP_PERIOD_TOLERANCE) -> str | None:
    """The warning when the stamps' period [s] disagrees with ``control_rate_hz`` by more than
    ``tolerance`` (relative), naming both; None when it agrees or is unknown (NaN).

    The laws integrate with the nominal period unless the stamps are regular (this module's
    rule), so a driver that stamps other periods than it is configured for degrades the
    control silently without it (1 ms stamps at 250 Hz: rms 3.5e-3 rad, issue 22)."""
    if not (math.isfinite(stamp_period) and stamp_period > 0.0):
        return None
    nominal = 1.0 / control_rate_hz
    off = abs(stamp_period - nominal) / nominal
    if off <= tolerance:
        return None
    return (f"stamp period {1e3 * stamp_period:.3f} ms ({1.0 / stamp_period:.4g} Hz) disagrees "
            f"with control_rate_hz {control_rate_hz:g} Hz ({1e3 * nominal:.3f} ms) by "
            f"{100 * off:.0f} %")
