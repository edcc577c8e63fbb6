"""Slope profiles: derivatives vs finite differences, ranges, file parsing, refusal."""

from __future__ import annotations

import math

import pytest
from pdsr_sim.robot_parameters import ActuatorLimits, RobotParameters
from pdsr_sim.slope_profiles import (
    SlopeProfileConfig,
    SlopeSample,
    carry_slope,
    load_piecewise_file,
    make_slope_profile,
    validate_profile,
)

FD_STEP = 1e-5


def _check_derivatives(profile, times, tol=1e-6):
    for t in times:
        sample = profile(t)
        plus, minus = profile(t + FD_STEP), profile(t - FD_STEP)
        alpha_dot_fd = (plus.alpha - minus.alpha) / (2 * FD_STEP)
        alpha_ddot_fd = (plus.alpha_dot - minus.alpha_dot) / (2 * FD_STEP)
        assert sample.t == t
        assert abs(sample.alpha_dot - alpha_dot_fd) < tol, (t, sample, alpha_dot_fd)
        assert abs(sample.alpha_ddot - alpha_ddot_fd) < tol, (t, sample, alpha_ddot_fd)


def test_paper_sine_is_the_default_and_derivatives_match():
    profile = make_slope_profile(SlopeProfileConfig())
    assert math.isclose(profile(0.0).alpha, math.pi / 8)
    assert math.isclose(profile(20.0).alpha, math.pi / 8 + math.pi / 12)
    assert math.isclose(profile(60.0).alpha, math.pi / 8 - math.pi / 12)
    _check_derivatives(profile, [0.0, 3.3, 19.0, 41.7, 77.0])
    assert max(abs(profile(k * 0.1).alpha_dot) for k in range(800)) <= 0.021  # pi^2/480


@pytest.mark.parametrize("config,times", [
    (SlopeProfileConfig(type="constant", offset=0.2), [0.0, 5.0]),
    (SlopeProfileConfig(type="sine", offset=0.1, amplitude=0.2, angular_frequency=2.0,
                        phase=0.3), [0.1, 1.0, 2.5]),
    (SlopeProfileConfig(type="step", offset=0.1, amplitude=0.2, step_time=1.0), [0.5, 1.5]),
    (SlopeProfileConfig(type="ramp", offset=0.1, ramp_rate=0.02, ramp_start=1.0, ramp_end=5.0),
     [0.5, 2.0, 4.9, 6.0]),
])
def test_profile_derivatives_match_finite_differences(config, times):
    _check_derivatives(make_slope_profile(config), times)


def test_step_and_ramp_values():
    step = make_slope_profile(SlopeProfileConfig(type="step", offset=0.1, amplitude=0.2,
                                                 step_time=1.0))
    assert step(0.999).alpha == 0.1 and math.isclose(step(1.0).alpha, 0.3)
    ramp = make_slope_profile(SlopeProfileConfig(type="ramp", offset=0.1, ramp_rate=0.02,
                                                 ramp_start=1.0, ramp_end=5.0))
    assert ramp(0.0).alpha == 0.1 and math.isclose(ramp(3.0).alpha, 0.14)
    assert math.isclose(ramp(10.0).alpha, 0.18) and ramp(10.0).alpha_dot == 0.0


def test_sine_alpha_range_is_exact_over_horizon():
    profile = make_slope_profile(SlopeProfileConfig())
    low, high = profile.alpha_range(80.0)
    assert math.isclose(low, math.pi / 8 - math.pi / 12) and math.isclose(high, 5 * math.pi / 24)
    low, high = profile.alpha_range(10.0)  # rising quarter not complete: max at the end
    assert math.isclose(high, profile(10.0).alpha) and math.isclose(low, math.pi / 8)


def test_piecewise_file(tmp_path):
    path = tmp_path / "slope.csv"
    path.write_text("# test profile\nt, alpha\n0.0, 0.1\n2.0, 0.3\n\n4.0, 0.2  # down again\n")
    profile = load_piecewise_file(path)
    assert profile(-1.0).alpha == 0.1 and profile(10.0).alpha == 0.2
    assert math.isclose(profile(1.0).alpha, 0.2) and math.isclose(profile(1.0).alpha_dot, 0.1)
    assert math.isclose(profile(3.0).alpha_dot, -0.05) and profile(3.0).alpha_ddot == 0.0
    _check_derivatives(profile, [0.5, 1.7, 3.2])
    config = SlopeProfileConfig(type="piecewise", file=str(path))
    assert make_slope_profile(config).alpha_range(3.0) == (0.1, 0.3)


@pytest.mark.parametrize("text,message", [
    ("0.0, 0.1\n1.0\n", r":2: expected 2 columns"),
    ("0.0, 0.1\n1.0, abc\n", r":2:"),
    ("0.0, 0.1\n0.0, 0.2\n", r":2: time 0.0 s is not after"),
    ("# nothing\n", r"no \(t, alpha\) rows"),
    ("0.0, nan\n", r":1: values must be finite"),
    ("0.0, 0.1\nt, alpha\n", r":2:"),  # a header only before the first row
    ("t, alpha\ntime, angle\n0.0, 0.1\n", r":2:"),  # one header line only
])
def test_piecewise_file_errors_name_file_and_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        load_piecewise_file(path)
    assert str(path) in str(info.value)


def test_piecewise_missing_file_and_missing_parameter(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"profile\.file"):
        load_piecewise_file(tmp_path / "none.csv")
    with pytest.raises(ValueError, match=r"profile\.file"):
        SlopeProfileConfig(type="piecewise")


def test_profile_beyond_climb_limit_is_refused_naming_value_and_limit():
    robot = RobotParameters()
    config = SlopeProfileConfig(offset=math.pi / 8, amplitude=math.pi / 5)  # peaks at 58.5 deg
    with pytest.raises(ValueError, match=r"58\.50 deg.*climb limit.*42\.8\d deg"):
        validate_profile(make_slope_profile(config), robot, ActuatorLimits(), 80.0)
    # Only the part inside the horizon counts: the first 2 s stay below the limit.
    assert validate_profile(make_slope_profile(config), robot, ActuatorLimits(), 2.0) == []
    steep = SlopeProfileConfig(type="constant", offset=-0.8)
    with pytest.raises(ValueError, match="climb limit"):
        validate_profile(make_slope_profile(steep), robot, ActuatorLimits(), 1.0)


def test_paper_profile_passes_and_holding_torque_warning():
    robot = RobotParameters()
    assert validate_profile(make_slope_profile(SlopeProfileConfig()), robot, ActuatorLimits(),
                            80.0) == []
    weak = ActuatorLimits(torque_min=-1.0, torque_max=1.0)  # 1.19 N m needed at 37.5 deg
    warnings = validate_profile(make_slope_profile(SlopeProfileConfig()), robot, weak, 80.0)
    assert len(warnings) == 1 and "holding torque" in warnings[0] and "1.19" in warnings[0]


def test_profile_config_validation():
    with pytest.raises(ValueError, match=r"profile\.type"):
        SlopeProfileConfig(type="zigzag")
    with pytest.raises(ValueError, match=r"profile\.ramp_end"):
        SlopeProfileConfig(type="ramp", ramp_start=5.0, ramp_end=1.0)
    with pytest.raises(ValueError, match=r"profile\.offset"):
        SlopeProfileConfig.from_parameters({"profile.offset": "steep"})
    assert SlopeProfileConfig.from_parameters({"profile.type": "constant"}).type == "constant"
    with pytest.raises(ValueError, match=r"'profile\.amplitud' \(closest known: "
                                         r"'profile\.amplitude'\)"):
        SlopeProfileConfig.from_parameters({"profile.amplitud": 0.1})


def test_carry_slope_hand_computed_forwards_and_backwards():
    sample = SlopeSample(1.0, 0.5, 0.02, -0.004)
    ahead = carry_slope(sample, 1.5)
    # dt = 0.5: 0.5 + (0.02 - 0.5 * 0.004 * 0.5) * 0.5 = 0.5 + 0.019 * 0.5 = 0.5095;
    # alpha_dot = 0.02 - 0.004 * 0.5 = 0.018
    assert (ahead.t, ahead.alpha, ahead.alpha_dot, ahead.alpha_ddot) == pytest.approx(
        (1.5, 0.5095, 0.018, -0.004), rel=1e-12)
    behind = carry_slope(sample, 0.5)
    # dt = -0.5: 0.5 + (0.02 + 0.001) * -0.5 = 0.4895; alpha_dot = 0.02 + 0.002 = 0.022
    assert (behind.alpha, behind.alpha_dot) == pytest.approx((0.4895, 0.022), rel=1e-12)
    assert carry_slope(sample, 1.0) == sample


def test_samples_of_one_profile_carried_to_the_same_time_agree_to_third_order():
    # The realtime plant holds the newest sample; whenever a sample was taken (a late one
    # too), carried from its own time to t_n it gives the profile there up to the Taylor
    # remainder J age^3 / 6, J = amplitude * omega^3 the sine's largest third derivative.
    profile = make_slope_profile(SlopeProfileConfig())  # the paper's sine
    jerk = profile.amplitude * profile.angular_frequency ** 3
    t_n = 10.0
    exact = profile(t_n).alpha
    for age in (0.0, 0.004, 0.01, 0.05, 0.2, 1.0):
        carried = carry_slope(profile(t_n - age), t_n)
        assert abs(carried.alpha - exact) <= jerk * age ** 3 / 6 + 1e-15, age
    # Held from its arrival instead (the former rule), a sample 50 ms late is off by about
    # alpha_dot * 0.05 = (pi/12)(pi/40) cos(pi/4) * 0.05 = 7.3e-4 rad at t = 10 s.
    late = profile(t_n - 0.05)
    assert abs(late.alpha - exact) == pytest.approx(7.3e-4, rel=0.01)


def test_piecewise_table_needs_one_alpha_per_time_and_increasing_times():
    from pdsr_sim.slope_profiles import PiecewiseLinearProfile

    assert PiecewiseLinearProfile([2.0], [0.1])(5.0).alpha == 0.1  # one point: held
    for times, alphas in (([0.0, 1.0], [0.1]), ([0.0], [0.1, 0.2]), ([], [])):
        with pytest.raises(ValueError, match="at least one"):
            PiecewiseLinearProfile(times, alphas)
    for times in ([0.0, 1.0, 1.0], [0.0, 2.0, 1.0]):  # equal or falling
        with pytest.raises(ValueError, match="strictly increasing"):
            PiecewiseLinearProfile(times, [0.1, 0.2, 0.3])


@pytest.mark.parametrize("phase", [-2.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.5, 4.0])
@pytest.mark.parametrize("t_end", [3.0, 11.0, 50.0])
def test_sine_alpha_range_equals_brute_force(phase, t_end):
    """The range over [0, t_end] against the extremes of 40 001 samples (the grid misses the
    true extreme by at most amplitude (w dt)^2 / 8 = 0.2 (0.5 t_end / 40000)^2 / 8)."""
    from pdsr_sim.slope_profiles import SineProfile

    profile = SineProfile(0.3, 0.2, 0.5, phase)
    values = [profile(t_end * i / 40_000).alpha for i in range(40_001)]
    grid_error = 0.2 * (0.5 * t_end / 40_000) ** 2 / 8 + 1e-15
    low, high = profile.alpha_range(t_end)
    assert min(values) - grid_error <= low <= min(values) + 1e-15
    assert max(values) - 1e-15 <= high <= max(values) + grid_error


def test_a_ramp_that_ends_before_it_starts_is_constant():
    from pdsr_sim.slope_profiles import ramp_profile

    for start, end in ((5.0, 5.0), (5.0, 2.0)):
        profile = ramp_profile(0.1, 0.01, start, end)
        assert [profile(t).alpha for t in (0.0, 5.0, 9.0)] == [0.1, 0.1, 0.1]
        assert profile(6.0).alpha_dot == 0.0


def test_scheduler_options_are_validated():
    from pdsr_sim.slope_profiles import SlopeSchedulerOptions

    for rate in (0.0, -10.0, math.nan):
        with pytest.raises(ValueError, match=r"slope\.realtime_rate_hz"):
            SlopeSchedulerOptions(realtime_rate_hz=rate)


def test_step_alpha_range_by_hand():
    from pdsr_sim.slope_profiles import StepProfile

    profile = StepProfile(0.1, 0.2, 1.0)  # 0.1 rad, then 0.3 rad from t = 1 s
    assert profile.alpha_range(0.5) == (0.1, 0.1)  # before the step
    assert profile.alpha_range(2.0) == pytest.approx((0.1, 0.3), rel=1e-15)
    assert StepProfile(0.3, -0.2, 1.0).alpha_range(2.0) == pytest.approx((0.1, 0.3))  # down
