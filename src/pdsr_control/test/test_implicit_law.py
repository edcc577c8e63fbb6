"""discretization: implicit: hand-computed samples of the TSMC and SMC, stability at 100 Hz."""

import math

import pytest
from pdsr_control.controller_base import Discretization, Measurement, OutputLimits
from pdsr_control.controller_model import ControllerModel, drift, equilibrium_angle, input_gain
from pdsr_control.controllers import make_controller, update_parameters
from pdsr_control.parameters import ControllerConfig
from pdsr_control.smc import SmcController, SmcGains
from pdsr_control.tsmc import (
    TsmcController,
    TsmcGains,
    applied_torque_offset,
    delayed_disturbance,
)

from pdsr_control import tsmc

MODEL = ControllerModel()
ALPHA = math.pi / 8
THETA_E = equilibrium_angle(MODEL, ALPHA)
IMPLICIT = Discretization("implicit")
WIDE = OutputLimits(-1e6, 1e6)


def test_tsmc_first_two_samples_hand_computed():
    controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), 1e-3,
                                discretization=IMPLICIT)
    theta = THETA_E + 1e-3
    f0 = drift(MODEL, theta, 0.0, ALPHA)
    g0 = input_gain(MODEL, theta)
    assert f0 == pytest.approx(-105.359494, rel=1e-8)  # the model at theta_e + 1 mrad
    assert g0 == pytest.approx(139.805150, rel=1e-8)

    first = controller.update(Measurement(0.0, theta, 0.0, ALPHA, applied_torque=0.0))
    # z0 = theta_dot0 = 0 -> s = 0; no previous sample -> d_hat = 0 (and said so).
    assert first.observer_reset is True
    assert first.disturbance_prediction == 0.0
    assert first.disturbance_prediction_valid is False
    assert first.sample_period == 1e-3
    # y = s - Ts (f0 + 0) = 0.1053595; band Ts (gamma + |f0|) = 0.1153595 > |y| -> x = 0,
    # the correction is -y / Ts = f0 and D_hat = C - f0 = 0 (the explicit law gives -f0).
    assert first.disturbance_estimate == pytest.approx(0.0, abs=1e-9)
    # s2 = 100 * 1e-3 + 0.7 * (1e-3)^0.6 = 0.1110943 (as the explicit law)
    assert first.s2 == pytest.approx(0.11109425, rel=1e-7)
    # reaching: 1.1 r + 6e-4 r^0.6 = 0.11109425; r^0.6(0.10085706) = 0.25247814,
    # r = (0.11109425 - 1.5148688e-4) / 1.1 = 0.10085706 -> R = (r - s2) / Ts = -10.237193
    # v_r = -f0 + R = 105.359494 - 10.237193 = 95.122301
    assert first.virtual_control == pytest.approx(95.122301, rel=1e-6)
    # z1 = z0 + Ts (C + v_r) = 1e-3 (-105.359494 + 95.122301) = -0.010237193
    assert controller.observer_state == pytest.approx(-0.010237193, rel=1e-6)

    # u0 = g0 v_r / (g0^2 + tau) = 139.805150 * 95.122301 / 19545.489967 = 0.68039162
    assert first.torque == pytest.approx(0.68039162, rel=1e-7)

    # Second sample: theta_dot = 0.2 rad/s, and 0.5 N m (not u0) applied over the first period.
    second = controller.update(Measurement(1e-3, theta, 0.2, ALPHA, applied_torque=0.5))
    f1 = drift(MODEL, theta, 0.2, ALPHA)
    assert f1 == pytest.approx(-105.383336, rel=1e-8)
    # d_hat = (0.2 - 0) / 1e-3 - f0 - g0 * 0.5 = 200 + 105.359494 - 69.902575 = 235.456919
    assert second.disturbance_prediction_valid is True
    assert second.disturbance_prediction == pytest.approx(235.456919, rel=1e-8)
    # z1 moves to the applied torque: + Ts g0 (0.5 - u0) = 1e-3 * 139.805150 * -0.18039162
    # = -0.025219677, so z1 = -0.010237193 - 0.025219677 = -0.035456870 (reported as z)
    assert second.observer_z == pytest.approx(-0.035456870, rel=1e-7)
    # s = z1 - theta_dot = -0.035456870 - 0.2 = -0.235456870 (!= 0: the switching terms act)
    assert second.observer_s == pytest.approx(-0.235456870, rel=1e-7)
    # y = s - Ts (f1 + d_hat) = -0.235456870 - 1e-3 (-105.383336 + 235.456919) = -0.365530453
    # band = Ts (10 + 105.383336) = 0.115383336 < |y| -> x = -r,
    # (1 + 1000 Ts) r + 0.8 Ts r^(7/9) = 0.365530453 - 0.115383336 = 0.250147117:
    # r^(7/9)(0.12499419) = 0.19841796 -> r = (0.250147117 - 1.5873437e-4) / 2 = 0.12499419
    # C = (x - y) / Ts = (-0.12499419 + 0.365530453) / 1e-3 = 240.536262
    # D_hat = C - f1 = 240.536262 + 105.383336 = 345.919598
    assert second.disturbance_estimate == pytest.approx(345.919598, rel=1e-7)
    # s2 = 0.2 + 0.1 + 0.7 * 0.0158489 - 0.235456870 = 0.07563738
    assert second.s2 == pytest.approx(0.07563738, rel=1e-6)
    # reaching: 1.1 r + 6e-4 r^0.6 = 0.07563738, r^0.6(0.06865192) = 0.20044334,
    # r = (0.07563738 - 1.2026600e-4) / 1.1 = 0.06865192 -> R = -6.985458
    # d/dt sig(s1) = 0.6 (1e-3)^-0.4 * 0.2 = 1.9018718
    # v_r = -f1 - 100 * 0.2 - 0.7 * 1.9018718 - D_hat + R
    #     = 105.383336 - 20 - 1.331310 - 345.919598 - 6.985458 = -268.853030
    assert second.virtual_control == pytest.approx(-268.853030, rel=1e-7)
    # u = g v_r / (g^2 + tau) = 139.805150 * -268.853030 / 19545.489967 = -1.923054 -> limit -1
    assert second.torque_unsaturated == pytest.approx(-1.923054, rel=1e-6)
    assert second.torque == -1.0
    # z2 = z1 + Ts (C + v_r) = -0.035456870 + 1e-3 (240.536262 - 268.853030) = -0.063773639
    assert controller.observer_state == pytest.approx(-0.063773639, rel=1e-7)


def test_tsmc_without_prediction_uses_y_equal_s():
    controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), 1e-3,
                                discretization=Discretization("implicit", False))
    theta = THETA_E + 1e-3
    first = controller.update(Measurement(0.0, theta, 0.0, ALPHA, applied_torque=0.0))
    # y = s = 0 -> x = 0, C = 0, D_hat = -f0 (as the explicit law on its first sample)
    assert first.disturbance_estimate == pytest.approx(105.359494, rel=1e-8)
    # v_r = -f0 - D_hat + R = R = -10.237193
    assert first.virtual_control == pytest.approx(-10.237193, rel=1e-6)
    second = controller.update(Measurement(1e-3, theta, 0.2, ALPHA, applied_torque=0.5))
    assert second.disturbance_prediction == 0.0
    assert second.disturbance_prediction_valid is False
    # z1 = Ts v_r = -0.010237193 for u0 = g0 v_r / (g0^2 + tau) = -0.073224683 N m; moved to
    # the 0.5 N m applied: + Ts g0 (0.5 + 0.073224683) = 0.080139763 -> z1 = 0.069902570;
    # s = z1 - 0.2 = -0.130097430 = y; band 0.115383336 ->
    # 2 r + 8e-4 r^(7/9) = 0.014714094, r^(7/9)(0.00734829) = 0.0218961 -> r = 0.00734829
    # C = (-0.00734829 + 0.130097430) / 1e-3 = 122.749142, D_hat = C - f1 = 228.132478
    assert second.observer_s == pytest.approx(-0.130097430, rel=1e-7)
    assert second.disturbance_estimate == pytest.approx(228.132478, rel=1e-7)


def test_prediction_is_dropped_after_a_missed_sample_and_a_reset():
    controller = TsmcController(MODEL, TsmcGains(), WIDE, 1e-3, discretization=IMPLICIT)
    theta = THETA_E
    for n in range(3):
        out = controller.update(Measurement(n * 1e-3, theta, 0.0, ALPHA, applied_torque=0.7))
    assert out.disturbance_prediction_valid is True
    skipped = controller.update(Measurement(4e-3, theta, 0.0, ALPHA, applied_torque=0.7))
    assert skipped.disturbance_prediction_valid is False  # sample 3 missing: step 2 Ts
    assert skipped.disturbance_prediction == 0.0
    unknown = controller.update(Measurement(5e-3, theta, 0.0, ALPHA))  # applied_torque nan
    assert unknown.disturbance_prediction_valid is False
    controller.reset()
    after = controller.update(Measurement(6e-3, theta, 0.0, ALPHA, applied_torque=0.7))
    assert after.observer_reset is True and after.disturbance_prediction_valid is False


def test_delayed_disturbance_is_the_velocity_balance():
    # theta_dot rose by 0.01 rad/s in 1 ms: 10 rad/s^2 observed; f = -100, g = 150,
    # u = 0.6 N m explain -100 + 90 = -10, so d_hat = 10 - (-10) = 20.
    assert delayed_disturbance(0.01, 0.0, -100.0, 150.0, 0.6, 1e-3)[0] == pytest.approx(20.0)


def test_smc_implicit_is_the_projection():
    controller = SmcController(MODEL, SmcGains(), WIDE, 1e-3, discretization=IMPLICIT)
    f = drift(MODEL, THETA_E + 5e-4, 0.0, ALPHA)
    out = controller.update(Measurement(0.0, THETA_E + 5e-4, 0.0, ALPHA))
    # s = lambda e = 10 * 5e-4 = 5e-3 < Ts K = 1e-2 -> x = 0, term = -s / Ts = -5 (= -K/2)
    assert out.s2 == pytest.approx(5e-3, rel=1e-9)
    assert out.virtual_control == pytest.approx(-f - 5.0, rel=1e-9)
    out = controller.update(Measurement(1e-3, THETA_E + 2e-3, 0.0, ALPHA))
    # s = 0.02 > Ts K: x = 0.01, term = (0.01 - 0.02) / Ts = -10 = -K
    f = drift(MODEL, THETA_E + 2e-3, 0.0, ALPHA)
    assert out.virtual_control == pytest.approx(-f - 10.0, rel=1e-9)
    assert out.disturbance_estimate == 0.0  # no estimate, by design


def test_explicit_ignores_applied_torque_bit_for_bit():
    outputs = []
    for applied in (math.nan, 0.3):
        controller = make_controller(ControllerConfig())
        outputs.append([controller.update(Measurement(n * 1e-3, THETA_E + 1e-3, 0.01 * n, ALPHA,
                                                      applied_torque=applied))
                        for n in range(5)])
    assert outputs[0] == outputs[1]


def test_parameters_select_and_validate_the_discretization():
    config = ControllerConfig.from_parameters({"discretization": "implicit",
                                               "implicit.disturbance_prediction": False})
    controller = make_controller(config)
    assert controller.discretization == Discretization("implicit", False)
    assert ControllerConfig().discretization.method == "explicit"  # the default: the paper
    with pytest.raises(ValueError, match="discretization"):
        ControllerConfig.from_parameters({"discretization": "trapezoidal"})
    with pytest.raises(ValueError, match=r"boundary_layer\.width"):
        ControllerConfig.from_parameters({"discretization": "implicit",
                                          "boundary_layer.width": 0.01})
    with pytest.raises(ValueError, match="run time"):
        update_parameters(controller, config, {"discretization": "explicit"})


def closed_loop(controller, period, duration, disturbance=5.0, alpha=ALPHA, theta0=0.0,
                lag=lambda n: 0, outputs=None):
    """theta_ddot = f + g u + d with the controller's own f, g (RK4, u held per period);
    the measurement reports the torque applied over the previous period. Over
    ``[t_n, t_{n+1}]`` the plant applies the command of sample ``n - lag(n)`` (a realtime
    plant holding the newest command it has: ``lag`` 1 is a command that came one period
    late). ``outputs``: a list that receives every ControlOutput."""
    theta, theta_dot, applied = theta0, 0.0, 0.0
    errors = []
    commands = []
    steps = 8
    h = period / steps
    for n in range(round(duration / period)):
        if not (abs(theta) < 10.0 and abs(theta_dot) < 1e4):
            errors.append(math.inf)
            break
        out = controller.update(Measurement(n * period, theta, theta_dot, alpha,
                                            applied_torque=applied))
        errors.append(theta - out.equilibrium)
        if outputs is not None:
            outputs.append(out)
        commands.append(out.torque)
        u = applied = commands[max(0, n - lag(n))]

        def acc(th, thd, u=u):
            return drift(MODEL, th, thd, alpha) + input_gain(MODEL, th) * u + disturbance

        for _ in range(steps):
            k1 = (theta_dot, acc(theta, theta_dot))
            k2 = (theta_dot + h / 2 * k1[1], acc(theta + h / 2 * k1[0], theta_dot + h / 2 * k1[1]))
            k3 = (theta_dot + h / 2 * k2[1], acc(theta + h / 2 * k2[0], theta_dot + h / 2 * k2[1]))
            k4 = (theta_dot + h * k3[1], acc(theta + h * k3[0], theta_dot + h * k3[1]))
            theta += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            theta_dot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return errors


@pytest.mark.parametrize(("rate_hz", "bound"), [(250.0, 1e-7), (100.0, 1e-4)])
def test_implicit_tsmc_is_stable_where_the_explicit_one_is_not(rate_hz, bound):
    period = 1.0 / rate_hz
    implicit = TsmcController(MODEL, TsmcGains(), OutputLimits(), period,
                              discretization=IMPLICIT)
    errors = closed_loop(implicit, period, 3.0, theta0=THETA_E + 0.05)
    late = [abs(e) for e in errors[round(2.0 / period):]]
    assert len(errors) == round(3.0 / period)
    # A constant disturbance is estimated one period late exactly; what is left at 100 Hz is
    # the explicit (sampled) s1 terms of the law at alpha1 Ts = 1.
    assert max(late) < bound
    explicit = TsmcController(MODEL, TsmcGains(), OutputLimits(), period)
    errors = closed_loop(explicit, period, 3.0, theta0=THETA_E + 0.05)
    # k Ts >= 2: the explicit observer is unstable; only the saturation bounds the error
    assert max(abs(e) for e in errors[round(2.0 / period):]) > 1e-3


def test_applied_torque_offset_moves_the_observer_to_the_applied_torque():
    # 1 ms, g = 150 rad/s^2 per N m, 0.6 N m commanded but 0.4 applied:
    # 1e-3 * 150 * (0.4 - 0.6) = -0.03 rad/s
    assert applied_torque_offset(0.4, 0.6, 150.0, 1e-3) == pytest.approx(-0.03, rel=1e-12)
    assert applied_torque_offset(0.6, 0.6, 150.0, 1e-3) == 0.0  # applied as sent: exactly 0
    assert applied_torque_offset(math.nan, 0.6, 150.0, 1e-3) == 0.0  # not reported


def _without_offset(monkeypatch):
    """The observer as before the offset: z advanced with the law's own command only."""
    monkeypatch.setattr(tsmc, "applied_torque_offset", lambda *args: 0.0)


def test_a_command_one_period_late_does_not_destabilise_the_observer(monkeypatch):
    # The realtime failure at 250 Hz: from t = 1 s the plant applies over [t_n, t_{n+1}] the
    # command of sample n - 1 (each answer arrives just after the next tick).
    period = 1.0 / 250.0
    late_from = round(1.0 / period)

    def one_late(n):
        return 1 if n >= late_from else 0

    def late_errors():
        controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), period,
                                    discretization=IMPLICIT)
        errors = closed_loop(controller, period, 3.0, theta0=THETA_E + 0.05, lag=one_late)
        assert len(errors) == round(3.0 / period)
        return max(abs(e) for e in errors[late_from:])

    # With z moved to the applied torque the delay costs only what one period of it costs
    # the tracking loop.
    assert late_errors() < 1e-4
    # Without it the observer takes the missing torque for a disturbance, the next command
    # adds it back a period late, and the loop oscillates between the limits (the mechanism
    # of the excursion: docs/implicit-discretization.md, "Late commands").
    _without_offset(monkeypatch)
    assert late_errors() > 1e-3


@pytest.mark.parametrize("rate_hz", [1000.0, 250.0])
def test_the_offset_changes_nothing_when_commands_are_applied_as_sent(monkeypatch, rate_hz):
    period = 1.0 / rate_hz

    def outputs():
        controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), period,
                                    discretization=IMPLICIT)
        collected = []
        closed_loop(controller, period, 0.5, theta0=THETA_E + 0.05, outputs=collected)
        return collected

    with_offset = outputs()
    _without_offset(monkeypatch)
    assert with_offset == outputs()  # bit for bit (the start saturates: limits included)


def test_implicit_smc_is_stable_at_100_hz():
    period = 0.01
    controller = SmcController(MODEL, SmcGains(), OutputLimits(), period,
                               discretization=IMPLICIT)
    errors = closed_loop(controller, period, 5.0, theta0=THETA_E + 0.05)
    # no disturbance estimate: the projection of K sign(s) leaves s ~ Ts d, e ~ Ts d / lambda
    late = [abs(e) for e in errors[round(3.0 / period):]]
    assert max(late) < 5.0 * period / SmcGains().lambda_


@pytest.mark.parametrize(("controller_name", "prediction", "sampled_surface"), [
    ("tsmc", True, False), ("tsmc", False, False), ("tsmc", True, True),
    ("smc", True, False), ("smc", False, False)])
def test_vector_law_equals_the_scalar_law_run_by_run(controller_name, prediction,
                                                     sampled_surface):
    pytest.importorskip("numpy")
    from vector_law_check import assert_vector_law_equals_scalar_laws, random_samples

    config = ControllerConfig.from_parameters({
        "controller": controller_name, "discretization": "implicit",
        "implicit.disturbance_prediction": prediction, "control_rate_hz": 250.0,
        "implicit.sampled_surface": sampled_surface})
    theta, theta_dot, applied, alpha = random_samples(7, THETA_E, ALPHA)
    assert_vector_law_equals_scalar_laws(
        config, theta, theta_dot, applied, alpha, ("torque_unsaturated", "s2", "observer_s",
        "disturbance_estimate", "disturbance_prediction", "virtual_control"))


@pytest.mark.parametrize("discretization", ["explicit", "implicit"])
def test_tsmc_surfaces_follow_their_definitions_on_a_moving_slope(discretization):
    """On a turning slope the reference moves (reference_dot, reference_ddot != 0), so the
    error rate is the measured rate minus the reference's: s1 = theta - theta_r,
    s1_dot = theta_dot - theta_r_dot, s2 = s1_dot + alpha1 s1 + beta1 sig(s1, p1/q1) + s
    (paper eqs 18 and 22 with the observer's s), checked on the outputs of a few samples."""
    from pdsr_control.sliding import sig

    gains = TsmcGains()
    controller = TsmcController(MODEL, gains, WIDE, 1e-3,
                                discretization=Discretization(discretization))
    for n, theta_dot in enumerate((0.0, 0.3, -0.2, 0.1)):
        theta = THETA_E + 0.02 - 0.004 * n
        out = controller.update(Measurement(n * 1e-3, theta, theta_dot, ALPHA + 0.01 * n,
                                            0.4, -0.3, applied_torque=0.1))
        assert abs(out.reference_dot) > 0.1 and out.reference_ddot != 0.0  # really moving
        assert out.error == pytest.approx(theta - out.reference, abs=1e-15)
        assert out.error_dot == pytest.approx(theta_dot - out.reference_dot, abs=1e-15)
        s1 = out.error
        expected = (out.error_dot + gains.alpha1 * s1
                    + gains.beta1 * sig(s1, gains.p1 / gains.q1) + out.observer_s)
        assert out.s2 == pytest.approx(expected, rel=1e-12, abs=1e-15)
