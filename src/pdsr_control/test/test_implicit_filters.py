"""implicit.disturbance_filter_hz and implicit.velocity_filter_hz: the filter against its closed
form, hand-computed samples of the TSMC with both filters and of the SMC with the velocity
filter, validation, vector = scalar."""

import math

import pytest
from pdsr_control.controller_base import Discretization, Measurement, OutputLimits
from pdsr_control.controller_model import ControllerModel, equilibrium_angle
from pdsr_control.controllers import make_controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.sliding import low_pass, low_pass_coefficient
from pdsr_control.smc import SmcController, SmcGains
from pdsr_control.tsmc import TsmcController, TsmcGains, estimate_velocity, filter_disturbance

MODEL = ControllerModel()
ALPHA = math.pi / 8
THETA_E = equilibrium_angle(MODEL, ALPHA)
WIDE = OutputLimits(-1e6, 1e6)


def test_coefficient_is_the_sampled_pole():
    # a = exp(-2 pi f Ts), f = 5 Hz, Ts = 1 ms: x = 2 pi 5e-3 = 0.0314159265,
    # 1 - x + x^2/2 - x^3/6 + x^4/24 - x^5/120
    # = 1 - 0.0314159265 + 0.0004934802 - 0.0000051677 + 0.0000000406 - 0.0000000003
    # = 0.9690724263
    assert low_pass_coefficient(5.0, 1e-3) == pytest.approx(0.9690724263, rel=1e-10)
    # every cutoff the schema admits (0 < f < 1 / (2 Ts)) gives a pole in (exp(-pi), 1):
    # a stable filter at any rate
    for cutoff, period in ((1e-6, 1e-3), (499.0, 1e-3), (0.499, 1.0)):
        assert math.exp(-math.pi) < low_pass_coefficient(cutoff, period) < 1.0


def test_low_pass_first_samples_by_hand():
    a = 0.75
    # y_n = x_n + a (y_{n-1} - x_n) from y_0 = 0:
    y1 = low_pass(0.0, 4.0, a)  # 4 + 0.75 (0 - 4) = 1
    y2 = low_pass(y1, 4.0, a)  # 4 + 0.75 (1 - 4) = 1.75
    y3 = low_pass(y2, 8.0, a)  # 8 + 0.75 (1.75 - 8) = 3.3125
    assert (y1, y2, y3) == (1.0, 1.75, 3.3125)  # exact in binary


def test_step_response_is_one_minus_a_to_the_n():
    a = low_pass_coefficient(5.0, 1e-3)
    y = 0.0
    for n in range(1, 1001):
        y = low_pass(y, 1.0, a)
        assert y == pytest.approx(1.0 - a**n, rel=1e-12, abs=1e-15)
    # after 1 s = 5 time constants 2 pi: 1 - exp(-2 pi 5) = 1 - 2.3e-14
    assert 1.0 - y == pytest.approx(math.exp(-2.0 * math.pi * 5.0), rel=1e-6)


def test_dc_gain_is_one():
    a = low_pass_coefficient(2.0, 1e-3)
    # a constant input through a filter at rest on it stays exactly that constant
    for c in (235.456919, -1e-300, 7.0, -3.25e8):
        assert low_pass(c, c, a) == c
    # and from 0 it converges to it (geometric series of the step response)
    y = 0.0
    for _ in range(20000):
        y = low_pass(y, 42.0, a)
    assert y == pytest.approx(42.0, rel=1e-13)


def test_filter_disturbance_starts_holds_and_advances():
    a = 0.5
    # no state yet, no valid raw estimate: nothing to predict with
    assert filter_disturbance(math.nan, 9.0, False, a)[1:] == (0.0, False)
    # the first valid raw estimate is taken as it is (no start-up lag from 0)
    state, d_hat, valid = filter_disturbance(math.nan, 10.0, True, a)
    assert (state, d_hat, valid) == (10.0, 10.0, True)
    # an invalid raw estimate (missed sample) keeps the state: 10
    assert filter_disturbance(state, 99.0, False, a) == (10.0, 10.0, True)
    # the next valid one advances it: 14 + 0.5 (10 - 14) = 12
    assert filter_disturbance(state, 14.0, True, a) == (12.0, 12.0, True)


def test_estimate_velocity_by_hand():
    # prediction 0.1 + 1e-3 (-100 + 150 * 0.6 + 20) = 0.1 + 1e-3 * 10 = 0.11;
    # toward the measurement 0.13: 0.13 + 0.75 (0.11 - 0.13) = 0.115
    assert estimate_velocity(0.13, 0.1, -100.0, 150.0, 20.0, True, 0.6, 1e-3,
                             0.75) == pytest.approx(0.115, rel=1e-12)
    # nothing to predict with: the measurement itself
    assert estimate_velocity(0.13, 0.1, -100.0, 150.0, 20.0, True, math.nan, 1e-3, 0.75) == 0.13
    assert estimate_velocity(0.13, 0.1, -100.0, 150.0, 20.0, False, 0.6, 1e-3, 0.75) == 0.13


def test_controller_with_both_filters_first_samples_by_hand():
    controller = TsmcController(MODEL, TsmcGains(), WIDE, 1e-3,
                                discretization=Discretization("implicit", True, 5.0, 20.0))
    theta = THETA_E + 1e-3
    first = controller.update(Measurement(0.0, theta, 0.0, ALPHA, applied_torque=0.0))
    assert first.disturbance_prediction_valid is False and first.disturbance_prediction == 0.0
    # Sample 1: no valid d_hat at sample 0, so the measured rate is used, and the first raw
    # estimate starts the filter as it is: the value of the unfiltered law
    # (test_implicit_law: 200 + 105.359494 - 69.902575 = 235.456919).
    second = controller.update(Measurement(1e-3, theta, 0.2, ALPHA, applied_torque=0.5))
    assert second.error_dot == 0.2
    assert second.disturbance_prediction == pytest.approx(235.456919, rel=1e-8)
    f1, g1 = second.drift, second.input_gain
    assert f1 == pytest.approx(-105.383336, rel=1e-8)  # the model at theta_dot = 0.2
    assert g1 == pytest.approx(139.805150, rel=1e-8)
    # Sample 2: measured 0.5 rad/s, -1 N m applied over the period.
    third = controller.update(Measurement(2e-3, theta, 0.5, ALPHA, applied_torque=-1.0))
    # prediction 0.2 + 1e-3 (-105.383336 - 139.805150 + 235.456919) = 0.190268433;
    # a_v = exp(-2 pi 20e-3) = exp(-0.1256637)
    #     = 1 - 0.1256637 + 0.0078957 - 0.0003307 + 0.0000104 - 0.0000003 = 0.8819114;
    # estimate 0.5 + 0.8819114 (0.190268433 - 0.5) = 0.2268442 (the slope is constant, so
    # error_dot = theta_dot)
    assert third.error_dot == pytest.approx(0.2268442, rel=1e-6)
    # raw d_hat from the estimates: (0.2268442 - 0.2) / 1e-3 + 105.383336 + 139.805150
    #   = 26.8442 + 245.188486 = 272.032686;
    # filtered with a_d = 0.9690724 (test above): 272.0327 + 0.9690724 (235.456919 - 272.0327)
    #   = 272.0327 - 35.44464 = 236.5881
    assert third.disturbance_prediction == pytest.approx(236.5881, rel=1e-6)
    assert third.disturbance_prediction_valid is True


def test_filters_off_are_the_unfiltered_law_bit_for_bit():
    # 0 Hz is off: the same outputs, bit for bit, as the law without the options (the
    # hand-computed samples of test_implicit_law pin that law), over a noisy closed loop.
    plain = make_controller(ControllerConfig.from_parameters({"discretization": "implicit"}))
    zero = make_controller(ControllerConfig.from_parameters({
        "discretization": "implicit", "implicit.disturbance_filter_hz": 0.0,
        "implicit.velocity_filter_hz": 0.0}))
    on = make_controller(ControllerConfig.from_parameters({
        "discretization": "implicit", "implicit.disturbance_filter_hz": 5.0}))
    differs = False
    for n in range(50):
        m = Measurement(n * 1e-3, THETA_E + 1e-3 * math.sin(n), 0.1 * math.cos(3 * n), ALPHA,
                        applied_torque=0.5 * math.sin(7 * n))
        expected = plain.update(m)
        assert zero.update(m) == expected
        differs |= on.update(m) != expected
    assert differs  # the option, when on, does change the law


@pytest.mark.parametrize("name", ["implicit.disturbance_filter_hz", "implicit.velocity_filter_hz"])
def test_bad_cutoffs_are_refused(name):
    implicit = {"discretization": "implicit"}
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            ControllerConfig.from_parameters({**implicit, name: bad})
    with pytest.raises(ValueError, match="half the control rate"):  # 1 kHz: < 500 Hz
        ControllerConfig.from_parameters({**implicit, name: 500.0})
    assert ControllerConfig.from_parameters({**implicit, name: 499.0})
    with pytest.raises(ValueError, match="implicit"):  # the explicit law has no prediction
        ControllerConfig.from_parameters({name: 5.0})
    with pytest.raises(ValueError, match="disturbance_prediction"):
        ControllerConfig.from_parameters({**implicit, "implicit.disturbance_prediction": False,
                                          name: 5.0})
    # the SMC ignores implicit.disturbance_prediction, so its velocity filter does not need it
    assert ControllerConfig.from_parameters({
        **implicit, "controller": "smc", "implicit.disturbance_prediction": False,
        "implicit.velocity_filter_hz": 5.0}).discretization.velocity_filter_hz == 5.0
    smc = {**implicit, "controller": "smc", name: 5.0}
    if name == "implicit.disturbance_filter_hz":  # the SMC has no disturbance estimate
        with pytest.raises(ValueError, match="TSMC only"):
            ControllerConfig.from_parameters(smc)
    else:
        assert ControllerConfig.from_parameters(smc).discretization.velocity_filter_hz == 5.0
    config = ControllerConfig.from_parameters({**implicit, name: 5.0})
    with pytest.raises(ValueError, match="run time"):
        from pdsr_control.controllers import update_parameters

        update_parameters(make_controller(config), config, {name: 6.0})


def test_smc_velocity_filter_by_hand():
    controller = SmcController(MODEL, SmcGains(), WIDE, 1e-3, discretization=Discretization(
        "implicit", velocity_filter_hz=20.0))
    theta = THETA_E + 1e-3
    first = controller.update(Measurement(0.0, theta, 0.4, ALPHA))
    assert first.error_dot == 0.4  # no previous sample: the measurement
    # a = exp(-2 pi 20e-3) = 0.8819114 (above): 0.1 + 0.8819114 (0.4 - 0.1) = 0.3645734
    second = controller.update(Measurement(1e-3, theta, 0.1, ALPHA))
    assert second.error_dot == pytest.approx(0.3645734, rel=1e-6)
    # s = e_dot + lambda e = 0.3645734 + 10 * 1e-3 = 0.3745734
    assert second.s2 == pytest.approx(0.3745734, rel=1e-6)
    # a missed sample (stamp 3 ms, 2 periods on) restarts the filter at the measurement
    assert controller.update(Measurement(3e-3, theta, -0.2, ALPHA)).error_dot == -0.2


@pytest.mark.parametrize(("controller_name", "disturbance_hz", "velocity_hz"),
                         [("tsmc", 5.0, 0.0), ("tsmc", 0.0, 20.0), ("tsmc", 5.0, 20.0),
                          ("smc", 0.0, 20.0)])
def test_vector_law_with_filters_equals_the_scalar_law(controller_name, disturbance_hz,
                                                       velocity_hz):
    pytest.importorskip("numpy")
    from vector_law_check import assert_vector_law_equals_scalar_laws, random_samples

    config = ControllerConfig.from_parameters({
        "controller": controller_name, "discretization": "implicit",
        "implicit.disturbance_filter_hz": disturbance_hz,
        "implicit.velocity_filter_hz": velocity_hz, "control_rate_hz": 250.0})
    theta, theta_dot, applied, alpha = random_samples(11, THETA_E, ALPHA)
    applied[20, 1] = math.nan  # run 1 does not report one torque: per-run validity
    stamps = [n for n in range(len(theta)) if n != 40]  # a missed sample for all runs
    assert_vector_law_equals_scalar_laws(
        config, theta, theta_dot, applied, alpha, ("torque_unsaturated", "error_dot",
        "observer_s", "disturbance_estimate", "disturbance_prediction", "virtual_control"),
        stamps)
