"""The controller's gap rule (pdsr_control.stream_monitor), state by state, without ROS.

Numbers: control_rate_hz = 1000 -> Ts = 1e6 ns; gap_threshold G = 2 -> a seq step of up to
G + 1 = 3 is continuous, and a stamp step of up to (G + 1 + 0.5) Ts = 3.5e6 ns.
"""

from __future__ import annotations

import pytest
from pdsr_control.stream_monitor import StreamEvent, StreamMonitor

RATE_HZ = 1000.0
TS_NS = 1_000_000  # 1e9 / 1000
G = 2


def monitor_after(seq: int, stamp_ns: int, rate: float = RATE_HZ, g: int = G) -> StreamMonitor:
    monitor = StreamMonitor(g, rate)
    assert monitor.observe(seq, stamp_ns).event is StreamEvent.CONTINUOUS  # first: never a gap
    return monitor


def test_consecutive_states_are_continuous():
    monitor = monitor_after(0, 0)
    for n in range(1, 5):
        assert monitor.observe(n, n * TS_NS).event is StreamEvent.CONTINUOUS


@pytest.mark.parametrize("seq_step,event", [
    (3, StreamEvent.CONTINUOUS),  # = G + 1: G samples missing, allowed
    (4, StreamEvent.GAP),  # = G + 2: one sample too many missing
])
def test_seq_step_threshold_is_strictly_greater(seq_step, event):
    # Stamps follow the seq (seq_step periods), so only the seq rule can decide.
    monitor = monitor_after(10, 10 * TS_NS)
    verdict = monitor.observe(10 + seq_step, (10 + seq_step) * TS_NS)
    assert verdict.event is event, verdict


def test_seq_standing_still_or_back_is_a_gap():
    monitor = monitor_after(5, 5 * TS_NS)
    assert monitor.observe(5, 6 * TS_NS).event is StreamEvent.GAP  # same seq, new stamp
    assert monitor.observe(4, 7 * TS_NS).event is StreamEvent.GAP


def test_stamp_standing_still_or_back_is_a_gap():
    monitor = monitor_after(5, 5 * TS_NS)
    assert monitor.observe(6, 5 * TS_NS).event is StreamEvent.GAP
    monitor = monitor_after(5, 5 * TS_NS)
    assert monitor.observe(6, 4 * TS_NS).event is StreamEvent.GAP


@pytest.mark.parametrize("stamp_step_ns,event", [
    (3_500_000, StreamEvent.CONTINUOUS),  # exactly (2 + 1 + 0.5) * 1e6 ns: allowed
    (3_500_001, StreamEvent.GAP),  # 1 ns more: a stamp jump
])
def test_stamp_jump_threshold_at_the_default_rate(stamp_step_ns, event):
    monitor = monitor_after(100, 100 * TS_NS)
    verdict = monitor.observe(101, 100 * TS_NS + stamp_step_ns)  # seq +1: seq rule passes
    assert verdict.event is event, verdict
    if event is StreamEvent.GAP:
        assert "stamp jumped" in verdict.reason


@pytest.mark.parametrize("rate,stamp_step_ns,event", [
    # 250 Hz: Ts = 4e6 ns, bound 3.5 * 4e6 = 14e6 ns.
    (250.0, 14_000_000, StreamEvent.CONTINUOUS),
    (250.0, 14_000_001, StreamEvent.GAP),
    # 2 Hz: Ts = 5e8 ns, bound 3.5 * 5e8 = 1.75e9 ns (a period computed as 1e9 * rate would
    # be 2e9 ns and accept a 7e9 ns jump).
    (2.0, 1_750_000_000, StreamEvent.CONTINUOUS),
    (2.0, 1_750_000_001, StreamEvent.GAP),
    (2.0, 3_000_000_000, StreamEvent.GAP),
])
def test_stamp_jump_period_is_one_over_the_rate(rate, stamp_step_ns, event):
    monitor = monitor_after(0, 0, rate=rate)
    assert monitor.observe(1, stamp_step_ns).event is event


def test_a_stamp_jump_with_consecutive_seq_at_1khz():
    # A driver that restarts its clock but not its seq: seq +1 while 50 ms passed.
    monitor = monitor_after(7, 7 * TS_NS)
    assert monitor.observe(8, 57 * TS_NS).event is StreamEvent.GAP


def test_gap_threshold_zero_allows_only_consecutive_seq():
    monitor = monitor_after(0, 0, g=0)
    assert monitor.observe(1, TS_NS).event is StreamEvent.CONTINUOUS
    assert monitor.observe(3, 3 * TS_NS).event is StreamEvent.GAP  # one sample missing


def test_resend_only_after_an_answer_and_then_no_gap():
    monitor = monitor_after(3, 3 * TS_NS)
    # Not answered (e.g. the state was rejected): the same state again is a gap (seq stood still).
    assert monitor.observe(3, 3 * TS_NS).event is StreamEvent.GAP
    monitor.answered()
    assert monitor.observe(3, 3 * TS_NS).event is StreamEvent.RESEND
    assert monitor.observe(3, 3 * TS_NS).event is StreamEvent.RESEND  # answered stays true
    assert monitor.observe(4, 4 * TS_NS).event is StreamEvent.CONTINUOUS


def test_the_previous_state_moves_on_after_a_gap():
    monitor = monitor_after(0, 0)
    assert monitor.observe(100, 100 * TS_NS).event is StreamEvent.GAP
    assert monitor.last_seq == 100
    assert monitor.observe(101, 101 * TS_NS).event is StreamEvent.CONTINUOUS


def test_an_answer_covers_only_the_state_it_answered():
    """State 3 answered, state 4 arrives (continuous) and is not answered: 4 again is not a
    re-send (the answer was to 3) but a gap, seq standing still."""
    monitor = monitor_after(3, 3 * TS_NS)
    monitor.answered()
    assert monitor.observe(4, 4 * TS_NS).event is StreamEvent.CONTINUOUS
    assert monitor.observe(4, 4 * TS_NS).event is StreamEvent.GAP
