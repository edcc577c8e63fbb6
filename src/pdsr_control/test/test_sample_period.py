"""The period of the implicit laws: from regular stamps, else from control_rate_hz."""

import math

import pytest
from pdsr_control.sample_period import (
    PeriodRule,
    SamplePeriod,
    mean_stamp_period,
    regular_mean,
    stamp_period_mismatch,
)


def periods(estimator, stamps):
    return [estimator.update(t) for t in stamps]


def test_nominal_until_the_window_is_full_then_the_stamps():
    estimator = SamplePeriod(PeriodRule(nominal=1e-3, window=4))
    # stamps every 4 ms (a plant at 250 Hz, the controller configured for 1 kHz)
    got = periods(estimator, [0.004 * n for n in range(8)])
    assert got[:4] == [1e-3] * 4  # fewer than 4 steps seen
    assert got[4:] == pytest.approx([0.004] * 4, rel=1e-12)
    assert estimator.consecutive is True


def test_nanosecond_stamps_of_the_nominal_rate_give_the_nominal_period_exactly():
    nominal = 1.0 / 300.0  # 3333333.33 ns: stamps rounded to ns step by 3333333 or ...334
    estimator = SamplePeriod(PeriodRule(nominal=nominal))
    got = periods(estimator, [round(n * nominal * 1e9) / 1e9 for n in range(50)])
    assert got == [nominal] * 50  # the mean is within 1e-6 of nominal: snapped, bit-exact


def test_jitter_falls_back_to_the_nominal_period():
    estimator = SamplePeriod(PeriodRule(nominal=4e-3, window=4, tolerance=0.05))
    # steps 4 ms +- 10 %: irregular
    stamps = [0.0]
    for n in range(20):
        stamps.append(stamps[-1] + (0.0044 if n % 2 else 0.0036))
    assert periods(estimator, stamps) == [4e-3] * len(stamps)


def test_the_tolerance_bound_is_inclusive():
    # window 2, mean 4: steps 3 and 5 deviate by exactly 0.25 * 4 (regular), steps 2.75
    # and 5.25 by 1.25 (not); binary fractions, so the comparison is exact.
    assert regular_mean([0.0, 3.0, 8.0], 0.25) == 4.0
    assert regular_mean([0.0, 2.75, 8.0], 0.25) is None
    assert regular_mean([0.0, 4.0], 0.25) == 4.0
    assert regular_mean([1.0, 1.0], 0.25) is None  # stood still
    assert regular_mean([1.0], 0.25) is None


def test_a_missed_sample_is_not_consecutive_and_breaks_regularity():
    estimator = SamplePeriod(PeriodRule(nominal=1e-3, window=4))
    stamps = [0.002 * n for n in range(6)]  # regular at 2 ms
    periods(estimator, stamps)
    assert estimator.period == pytest.approx(0.002)
    period = estimator.update(0.014)  # 0.012 skipped: step 4 ms
    assert estimator.consecutive is False
    assert period == 1e-3  # the window now holds an irregular step: nominal
    for t in (0.016, 0.018, 0.020):
        estimator.update(t)
        assert estimator.period == 1e-3  # the 4 ms step is still in the window
    assert estimator.update(0.022) == pytest.approx(0.002)  # four 2 ms steps again


def test_a_stamp_stepping_back_restarts_and_reset_forgets():
    estimator = SamplePeriod(PeriodRule(nominal=1e-3, window=2))
    periods(estimator, [0.0, 0.002, 0.004])
    assert estimator.period == pytest.approx(0.002)
    assert estimator.update(0.003) == 1e-3
    assert estimator.consecutive is False
    estimator.reset()
    assert estimator.update(0.010) == 1e-3 and estimator.consecutive is False


@pytest.mark.parametrize("kwargs", [{"nominal": 0.0}, {"nominal": 1e-3, "window": 0},
                                    {"nominal": 1e-3, "tolerance": 1.0},
                                    {"nominal": 1e-3, "snap": -1.0}])
def test_bad_rules_are_refused(kwargs):
    with pytest.raises(ValueError):
        PeriodRule(**kwargs)


def test_reset_returns_to_the_nominal_period_at_once():
    estimator = SamplePeriod(PeriodRule(nominal=1e-3, window=2))
    periods(estimator, [0.0, 0.004, 0.008])
    assert estimator.period == pytest.approx(0.004, rel=1e-12)  # regular 4 ms stamps
    estimator.reset()
    assert estimator.period == 1e-3 and estimator.consecutive is False


@pytest.mark.parametrize(("step", "consecutive"), [
    (1.0, True), (1.5, True),    # within half a period of one period: the sample just before
    (1.625, False), (2.0, False),  # about two periods: a sample is missing
    (0.5, True), (0.375, False),
])
def test_consecutive_means_one_period_within_half_a_period(step, consecutive):
    # nominal 1 (binary fractions: the comparisons are exact); the window never fills
    estimator = SamplePeriod(PeriodRule(nominal=1.0, window=8))
    estimator.update(10.0)
    estimator.update(10.0 + step)
    assert estimator.consecutive is consecutive


def test_a_new_estimator_has_no_previous_sample_and_reset_empties_the_window():
    estimator = SamplePeriod(PeriodRule(nominal=1e-3, window=2))
    assert estimator.consecutive is False and estimator.period == 1e-3
    periods(estimator, [0.0, 0.004, 0.008])  # window full: 4 ms
    estimator.reset()
    # the window starts empty: two more regular steps are needed before 4 ms is trusted
    assert periods(estimator, [0.012, 0.016, 0.020]) == pytest.approx([1e-3, 1e-3, 0.004])


def test_the_stamp_period_is_stamp_step_per_seq_step():
    # 250 states 4 ms apart, one missing in between: still 4 ms per seq.
    assert mean_stamp_period((10, 40_000_000), (260, 1_040_000_000)) == pytest.approx(0.004)
    assert math.isnan(mean_stamp_period(None, (1, 4_000_000)))
    assert math.isnan(mean_stamp_period((5, 20_000_000), (5, 20_000_000)))  # a re-send
    assert math.isnan(mean_stamp_period((500, 2_000_000_000), (3, 12_000_000)))  # a restart


def test_a_stamp_period_off_the_rate_by_more_than_5_percent_is_named_with_the_rate():
    # A driver stamping 1 ms steps while the controller runs at 250 Hz (4 ms).
    message = stamp_period_mismatch(0.001, 250.0)
    assert message == ("stamp period 1.000 ms (1000 Hz) disagrees with control_rate_hz 250 Hz "
                       "(4.000 ms) by 75 %")
    assert stamp_period_mismatch(0.004 * 1.049, 250.0) is None  # within 5 %: agrees
    assert stamp_period_mismatch(0.004 * 1.051, 250.0) is not None
    assert stamp_period_mismatch(0.004 * 0.949, 250.0) is not None
    assert stamp_period_mismatch(math.nan, 250.0) is None

