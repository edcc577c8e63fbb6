"""The implicit laws' noise filters and the output limits, by hand and by their definitions
(docs/implicit-discretization.md, "Measurement noise"; pdsr_control.controller_base)."""

import math

import pytest
from pdsr_control.controller_base import Discretization, Measurement, OutputLimits
from pdsr_control.controller_model import ControllerModel, equilibrium_angle
from pdsr_control.sliding import low_pass, low_pass_coefficient
from pdsr_control.smc import SmcController, SmcGains
from pdsr_control.tsmc import TsmcController, TsmcGains, estimate_velocity

MODEL = ControllerModel()
ALPHA = math.pi / 8
THETA_E = equilibrium_angle(MODEL, ALPHA)
WIDE = OutputLimits(-1e6, 1e6)
CUTOFF_HZ = 500.0 / math.pi
"""With Ts = 1 ms the pole is a = exp(-2 pi (500 / pi) 1e-3) = exp(-1)."""
POLE = math.exp(-1.0)


def test_low_pass_by_hand():
    # y = x + a (y_prev - x): from 0 toward 1 with a = 0.25: 0.75, then 0.9375 (= 1 - a^n)
    assert low_pass(0.0, 1.0, 0.25) == 0.75
    assert low_pass(0.75, 1.0, 0.25) == 0.9375
    assert low_pass(3.0, 3.0, 0.9) == 3.0  # DC gain 1
    assert low_pass_coefficient(CUTOFF_HZ, 1e-3) == pytest.approx(POLE, rel=1e-15)


def test_estimate_velocity_by_hand():
    # predicted = 0.5 + 0.01 (2 + 3 * 0.5 + 4) = 0.575, then toward the measured 1.0 with
    # a = 0.25: 1 + 0.25 (0.575 - 1) = 0.89375
    args = dict(theta_dot=1.0, previous_estimate=0.5, previous_drift=2.0, previous_gain=3.0,
                previous_disturbance=4.0, previous_valid=True, applied_torque=0.5,
                period=0.01, coefficient=0.25)
    assert estimate_velocity(**args) == pytest.approx(0.89375, rel=1e-14)
    # nothing to predict with: the measurement itself
    assert estimate_velocity(**dict(args, previous_valid=False)) == 1.0
    assert estimate_velocity(**dict(args, applied_torque=math.nan)) == 1.0


def test_implicit_smc_velocity_filter_sample_by_sample():
    """velocity_filter_hz = 500/pi: the SMC's theta_dot is low-passed with a = exp(-1). On a
    constant slope the reference is still, so error_dot is the filtered rate: sample 0 takes
    the measurement (0), sample 1 (measured 1) gives 1 - a = 0.632121, sample 2 (measured 1)
    1 + a (0.632121 - 1) = 1 - a^2 = 0.864665."""
    discretization = Discretization("implicit", velocity_filter_hz=CUTOFF_HZ)
    controller = SmcController(MODEL, SmcGains(), WIDE, 1e-3, discretization=discretization)
    rates = [controller.update(Measurement(n * 1e-3, THETA_E, rate, ALPHA)).error_dot
             for n, rate in enumerate((0.0, 1.0, 1.0))]
    assert rates == pytest.approx([0.0, 1.0 - POLE, 1.0 - POLE**2], rel=1e-12, abs=1e-15)
    # a missed sample (3 ms step) restarts the filter from the measurement
    assert controller.update(Measurement(5e-3, THETA_E, 2.0, ALPHA)).error_dot == 2.0


def test_smc_reset_reports_observer_reset_and_restarts_the_filter():
    discretization = Discretization("implicit", velocity_filter_hz=CUTOFF_HZ)
    controller = SmcController(MODEL, SmcGains(), WIDE, 1e-3, discretization=discretization)
    assert controller.update(Measurement(0.0, THETA_E, 0.0, ALPHA)).observer_reset is True
    assert controller.update(Measurement(1e-3, THETA_E, 1.0, ALPHA)).observer_reset is False
    controller.reset()
    after = controller.update(Measurement(2e-3, THETA_E, 1.0, ALPHA))
    assert after.observer_reset is True
    assert after.error_dot == 1.0  # the filter starts from the measurement again


def test_implicit_tsmc_disturbance_filter_follows_its_definition():
    """disturbance_filter_hz: d_f,n = d_hat_n + a (d_f,n-1 - d_hat_n), the first valid raw
    estimate taken as it is. The raw estimates d_hat_n come from an unfiltered controller on
    the same samples (the raw estimate does not depend on the filter: it uses the measured
    rates, the model's f, g and the applied torque only)."""
    samples = [Measurement(n * 1e-3, THETA_E + 1e-3, rate, ALPHA, applied_torque=torque)
               for n, (rate, torque) in enumerate(((0.0, 0.0), (0.2, 0.5), (0.1, 0.3),
                                                   (0.3, -0.2)))]

    def predictions(discretization):
        controller = TsmcController(MODEL, TsmcGains(), WIDE, 1e-3,
                                    discretization=discretization)
        return [(o.disturbance_prediction, o.disturbance_prediction_valid)
                for o in map(controller.update, samples)]

    raw = predictions(Discretization("implicit"))
    filtered = predictions(Discretization("implicit", disturbance_filter_hz=CUTOFF_HZ))
    assert [valid for _, valid in raw] == [False, True, True, True]
    assert filtered[0] == (0.0, False)
    assert filtered[1] == (raw[1][0], True)
    expected = raw[1][0]
    for n in (2, 3):
        expected = raw[n][0] + POLE * (expected - raw[n][0])
        assert filtered[n][0] == pytest.approx(expected, rel=1e-12) and filtered[n][1]
    assert abs(filtered[3][0] - raw[3][0]) > 1.0  # the filter really changes the estimate


def test_filter_options_need_the_implicit_law_and_the_prediction():
    for name in ("disturbance_filter_hz", "velocity_filter_hz"):
        with pytest.raises(ValueError, match=rf"implicit\.{name}' > 0 needs"):
            Discretization("explicit", **{name: 5.0})
        assert getattr(Discretization("implicit", **{name: 5.0}), name) == 5.0
    # a cutoff below 1 Hz is still a filter: it needs the prediction it filters
    with pytest.raises(ValueError, match=r"needs implicit\.disturbance_prediction true"):
        Discretization("implicit", disturbance_prediction=False, disturbance_filter_hz=0.5)
    assert Discretization("implicit", disturbance_prediction=False,
                          velocity_filter_hz=0.5).velocity_filter_hz == 0.5


def test_output_limits_must_be_finite_and_ordered():
    assert OutputLimits(-1.0, 1.5) == OutputLimits()
    for low, high in ((1.0, 1.0), (2.0, 1.0)):  # equal or reversed
        with pytest.raises(ValueError, match="must be smaller than"):
            OutputLimits(low, high)
    with pytest.raises(ValueError, match=r"output\.torque_min"):
        OutputLimits(math.nan, 1.0)


@pytest.mark.parametrize("make", [
    lambda d: TsmcController(MODEL, TsmcGains(), WIDE, 1e-3, discretization=d),
    lambda d: SmcController(MODEL, SmcGains(), WIDE, 1e-3, discretization=d),
])
def test_reset_forgets_the_stamps_of_the_period_estimate(make):
    """Stamps every 4 ms at a nominal 1 ms: once 8 regular steps are seen the implicit law
    integrates over 4 ms; after reset() it is back to the nominal 1 ms until 8 steps again."""
    controller = make(Discretization("implicit"))
    for n in range(10):
        out = controller.update(Measurement(n * 4e-3, THETA_E, 0.0, ALPHA))
    assert out.sample_period == pytest.approx(4e-3, rel=1e-9)
    controller.reset()
    after = controller.update(Measurement(10 * 4e-3, THETA_E, 0.0, ALPHA))
    assert after.sample_period == 1e-3


def test_position_hold_switched_on_at_run_time_shapes_the_reference():
    from pdsr_control.position_hold import PositionHoldConfig

    controller = TsmcController(MODEL, TsmcGains(), WIDE, 1e-3)
    first = controller.update(Measurement(0.0, THETA_E, 0.0, ALPHA, 0.0, 0.0, 0.0, 0.0))
    assert first.reference == first.equilibrium  # hold off: the reference is theta_e
    controller.configure(MODEL, TsmcGains(), WIDE, 0.0, PositionHoldConfig(enabled=True))
    for n in range(1, 20):  # the robot rolls away from where the hold latches
        out = controller.update(Measurement(n * 1e-3, THETA_E, 0.0, ALPHA, 0.0, 0.0,
                                            0.05 * n, 1.0))
    assert abs(out.reference - out.equilibrium) > 1e-4


def test_a_filter_below_one_hertz_still_needs_the_implicit_law():
    for name in ("disturbance_filter_hz", "velocity_filter_hz"):
        with pytest.raises(ValueError, match="needs discretization"):
            Discretization("explicit", **{name: 0.5})
