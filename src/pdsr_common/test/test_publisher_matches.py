"""The publisher match lines that run_scenario.sh waits for (no DDS: the callback with a
stand-in status)."""

from __future__ import annotations

from types import SimpleNamespace

from pdsr_common.publisher_matches import match_line, match_logging


def test_a_match_and_a_loss_are_one_line_each_and_no_change_is_none():
    assert match_line("/torque_command", 1, 1) == (
        "publisher /torque_command matched 1 subscriber (1 now)")
    assert match_line("/slope_state", 3, 2) == (
        "publisher /slope_state matched 2 subscribers (3 now)")
    assert match_line("/slope_state", 0, -1) == "publisher /slope_state lost 1 subscriber (0 now)"
    assert match_line("/slope_state", 2, 0) == ""


def test_the_callback_logs_the_line_of_the_status_at_info():
    lines: list[str] = []
    callbacks = match_logging(SimpleNamespace(info=lines.append), "/controller_state")
    callbacks.matched(SimpleNamespace(current_count=1, current_count_change=1, total_count=1,
                                      total_count_change=1))
    callbacks.matched(SimpleNamespace(current_count=1, current_count_change=0, total_count=1,
                                      total_count_change=0))
    assert lines == ["publisher /controller_state matched 1 subscriber (1 now)"]
