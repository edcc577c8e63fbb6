"""What a driver waits for before its first state, and when it says so (fake clock)."""

from __future__ import annotations

import pytest
from pdsr_driver.start_wait import StartWaitReporter, missing_for_start


def test_missing_names_each_unmet_condition():
    assert missing_for_start(2, 2, 1, needs_command_publisher=True) == []
    assert missing_for_start(1, 2, 0, needs_command_publisher=True) == [
        "plant_state subscribers: 1 of 2", "a torque_command publisher"]
    # Realtime: no torque_command publisher is needed before the start.
    assert missing_for_start(2, 2, 0, needs_command_publisher=False) == []
    assert missing_for_start(0, 1, 0, False, ["a slope_state sample"]) == [
        "plant_state subscribers: 0 of 1", "a slope_state sample"]


def test_a_wait_is_logged_every_period_and_a_quick_start_not_at_all():
    reporter = StartWaitReporter(period_s=5.0)
    missing = ["plant_state subscribers: 1 of 2"]
    assert reporter.line(100.0, missing) is None  # the wait begins
    assert reporter.line(104.9, missing) is None
    assert reporter.line(105.0, missing) == ("waiting 5 s to start, for plant_state "
                                             "subscribers: 1 of 2")
    assert reporter.line(109.0, missing) is None
    assert reporter.line(110.5, ["a slope_state sample"]) == ("waiting 10 s to start, for a "
                                                               "slope_state sample")
    assert reporter.lines == 2
    assert reporter.line(111.0, []) is None  # everything came: nothing to say
    assert reporter.waited_s(111.0) == pytest.approx(11.0)
    quick = StartWaitReporter(period_s=5.0)
    assert [quick.line(t, missing) for t in (0.0, 1.0, 2.0)] == [None, None, None]
    assert quick.line(2.5, []) is None and quick.lines == 0


def test_the_period_must_be_positive():
    with pytest.raises(ValueError, match="period_s"):
        StartWaitReporter(period_s=0.0)
