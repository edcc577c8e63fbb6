"""Loop diagnostics: periodicity, execution time, overruns and their levels (fake times)."""

from __future__ import annotations

import math

import pytest
from pdsr_common.loop_statistics import (
    LEVEL_ERROR,
    LEVEL_OK,
    LEVEL_WARN,
    LoopMonitor,
    LoopThresholds,
    WindowStats,
    loop_problems,
)

PERIOD = 0.004  # 250 Hz


def test_window_stats_mean_and_max_and_reset():
    stats = WindowStats()
    assert stats.count == 0 and math.isnan(stats.mean) and math.isnan(stats.max)
    for value in (3.0, 1.0, 2.0):
        stats.add(value)
    assert (stats.count, stats.mean, stats.max) == (3, 2.0, 3.0)
    stats.reset()
    assert stats.count == 0 and math.isnan(stats.max)


def test_periods_execution_and_overruns_of_hand_made_ticks():
    loop = LoopMonitor(PERIOD)
    # Starts at 0, 4, 9, 12 ms: periods 4, 5, 3 ms (mean 4, largest deviation 1 ms);
    # bodies 1, 1, 5 (> 4: an overrun), 2 ms.
    for start, body in ((0.0, 1.0), (4.0, 1.0), (9.0, 5.0), (12.0, 2.0)):
        loop.tick(start * 1e-3, (start + body) * 1e-3)
    report = loop.report()
    assert report.ticks == 4
    assert report.period_mean == pytest.approx(0.004)
    assert report.period_max_deviation == pytest.approx(0.001)
    assert report.execution_mean == pytest.approx(0.00225)
    assert report.execution_max == pytest.approx(0.005)
    assert (report.overruns, report.overruns_total) == (1, 1)
    # The next window starts empty but keeps the period across the boundary (12 -> 16 ms).
    loop.tick(0.016, 0.0161)
    second = loop.report()
    assert second.ticks == 1 and second.period_mean == pytest.approx(0.004)
    assert (second.overruns, second.overruns_total) == (0, 1)


def test_an_empty_window_is_ok():
    report = LoopMonitor(PERIOD).report()
    assert report.ticks == 0 and math.isnan(report.period_mean)
    assert loop_problems(report, PERIOD, LoopThresholds()) == (LEVEL_OK, [])


def report_of(period_mean: float, execution_mean: float):
    loop = LoopMonitor(PERIOD)
    loop.tick(0.0, execution_mean)
    loop.tick(period_mean, period_mean + execution_mean)
    return loop.report()


def test_levels_follow_the_thresholds():
    thresholds = LoopThresholds(period_warn=0.05, period_error=0.5, execution_warn=0.5,
                                execution_error=1.0)
    assert loop_problems(report_of(0.0041, 0.001), PERIOD, thresholds) == (LEVEL_OK, [])
    level, (message,) = loop_problems(report_of(0.0044, 0.001), PERIOD, thresholds)  # 10 % off
    assert level == LEVEL_WARN and message == "loop period 4.400 ms, 10 % off 4.000 ms"
    assert loop_problems(report_of(0.0064, 0.001), PERIOD, thresholds)[0] == LEVEL_ERROR  # 60 %
    level, (message,) = loop_problems(report_of(0.004, 0.003), PERIOD, thresholds)  # 75 %
    assert level == LEVEL_WARN and message == "step execution 3.000 ms, 75 % of the period"
    level, messages = loop_problems(report_of(0.0044, 0.0045), PERIOD, thresholds)
    assert level == LEVEL_ERROR and len(messages) == 2


@pytest.mark.parametrize("kwargs", [dict(period_warn=0.0), dict(period_warn=0.2, period_error=0.1),
                                    dict(execution_error=math.nan)])
def test_bad_thresholds_are_refused(kwargs):
    with pytest.raises(ValueError, match="warn <= error"):
        LoopThresholds(**kwargs)


def test_the_period_must_be_positive():
    with pytest.raises(ValueError, match="period"):
        LoopMonitor(0.0)
