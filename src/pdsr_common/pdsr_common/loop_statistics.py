"""Loop diagnostics as ros2_control reports them: periodicity, execution time, overruns (ROS-free).

A periodic loop (the driver's realtime tick) calls :meth:`LoopMonitor.tick` with the start and
end of each run of its body; once per report it takes :meth:`LoopMonitor.report`: the achieved
period between tick starts (mean, largest deviation from the nominal period), the execution
time of the body (mean, max) and the overruns (a body longer than the period) in the window
and in all. :func:`loop_problems` judges a report against :class:`LoopThresholds` (relative to
the nominal period) into a level (:data:`LEVEL_OK`, :data:`LEVEL_WARN`, :data:`LEVEL_ERROR`,
the values of diagnostic_msgs' status levels) and its messages. :class:`WindowStats` is the
running mean/max of one quantity (the controller's answer time). Times in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LEVEL_OK = 0
LEVEL_WARN = 1
LEVEL_ERROR = 2
DEFAULT_PERIOD_WARN = 0.05
"""Mean achieved period off the nominal one by more than this share: WARN (ros2_control's
periodicity mean error)."""
DEFAULT_PERIOD_ERROR = 1.0
"""... by more than this share (the loop ran at half its rate or less): ERROR."""
DEFAULT_EXECUTION_WARN = 0.5
"""Mean execution time above this share of the period: WARN."""
DEFAULT_EXECUTION_ERROR = 1.5
"""Mean execution time above this share of the period (the loop cannot keep up, whatever the
measurement's own share of preemption): ERROR."""


class WindowStats:
    """Count, mean and max of the values added since the last :meth:`reset`."""

    def __init__(self) -> None:
        self.count = 0
        self.total = 0.0
        self.max = math.nan

    def add(self, value: float) -> None:
        self.count += 1
        self.total += value
        if not value <= self.max:  # also the first value (max NaN)
            self.max = value

    @property
    def mean(self) -> float:
        """Mean of the window (NaN when empty)."""
        return self.total / self.count if self.count else math.nan

    def reset(self) -> None:
        self.count, self.total, self.max = 0, 0.0, math.nan


@dataclass(frozen=True)
class LoopReport:
    """One report window of a loop (times in s; NaN: no data in the window)."""

    ticks: int
    period_mean: float
    period_max_deviation: float
    execution_mean: float
    execution_max: float
    overruns: int
    overruns_total: int


class LoopMonitor:
    """Periodicity, execution time and overruns of a loop of nominal period ``period`` [s]."""

    def __init__(self, period: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period must be > 0 s, got {period!r}")
        self.period = period
        self._periods = WindowStats()
        self._deviation = WindowStats()
        self._execution = WindowStats()
        self._last_start = math.nan
        self._overruns = 0
        self.overruns_total = 0

    def tick(self, start: float, end: float) -> None:
        """One run of the loop's body from ``start`` to ``end``."""
        if not math.isnan(self._last_start):
            achieved = start - self._last_start
            self._periods.add(achieved)
            self._deviation.add(abs(achieved - self.period))
        self._last_start = start
        execution = end - start
        self._execution.add(execution)
        if execution > self.period:
            self._overruns += 1
            self.overruns_total += 1

    def report(self) -> LoopReport:
        """The window since the previous report; starts a new one."""
        report = LoopReport(self._execution.count, self._periods.mean, self._deviation.max,
                            self._execution.mean, self._execution.max, self._overruns,
                            self.overruns_total)
        self._periods.reset()
        self._deviation.reset()
        self._execution.reset()
        self._overruns = 0
        return report


@dataclass(frozen=True)
class LoopThresholds:
    """WARN/ERROR bounds of a loop report, as shares of the nominal period."""

    period_warn: float = DEFAULT_PERIOD_WARN
    period_error: float = DEFAULT_PERIOD_ERROR
    execution_warn: float = DEFAULT_EXECUTION_WARN
    execution_error: float = DEFAULT_EXECUTION_ERROR

    def __post_init__(self) -> None:
        for name in ("period", "execution"):
            warn, error = getattr(self, f"{name}_warn"), getattr(self, f"{name}_error")
            if not (math.isfinite(warn) and warn > 0.0 and math.isfinite(error)
                    and error >= warn):
                raise ValueError(f"{name} thresholds must satisfy 0 < warn <= error, got "
                                 f"warn {warn!r}, error {error!r}")


def loop_problems(report: LoopReport, period: float, thresholds: LoopThresholds
                  ) -> tuple[int, list[str]]:
    """Level and messages of a report: the mean period's relative error and the mean execution
    time as a share of ``period`` [s] against the thresholds (a window without data is OK)."""
    level, problems = LEVEL_OK, []
    if not math.isnan(report.period_mean):
        error = abs(report.period_mean - period) / period
        if error > thresholds.period_warn:
            level = LEVEL_ERROR if error > thresholds.period_error else LEVEL_WARN
            problems.append(f"loop period {1e3 * report.period_mean:.3f} ms, "
                            f"{100 * error:.0f} % off {1e3 * period:.3f} ms")
    if not math.isnan(report.execution_mean):
        share = report.execution_mean / period
        if share > thresholds.execution_warn:
            level = max(level, LEVEL_ERROR if share > thresholds.execution_error else LEVEL_WARN)
            problems.append(f"step execution {1e3 * report.execution_mean:.3f} ms, "
                            f"{100 * share:.0f} % of the period")
    return level, problems
