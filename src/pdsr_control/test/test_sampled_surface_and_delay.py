"""implicit.sampled_surface and delay_compensation.*: the solve against its definition, the
prediction against an independent integrator and an equilibrium, the measured delay, and the
closed loop at 50 Hz and with whole periods of loop delay (docs/implicit-discretization.md,
docs/delay-compensation.md)."""

import itertools
import math
from dataclasses import replace

import pytest
from pdsr_control.controller_base import Discretization, Measurement, OutputLimits
from pdsr_control.controller_model import ControllerModel, drift, equilibrium_angle, input_gain
from pdsr_control.controllers import make_controller
from pdsr_control.delay_compensation import (
    CommandsInFlight,
    DelayEstimator,
    loop_delay,
    predict_state,
)
from pdsr_control.parameters import ControllerConfig
from pdsr_control.sliding import sampled_error_acceleration, sig, signed_root

MODEL = ControllerModel()
ALPHA = math.pi / 8
THETA_E = equilibrium_angle(MODEL, ALPHA)
ALPHA1, BETA1, E1 = 100.0, 0.7, 3 / 5  # the paper's surface gains


def bisect(function, low, high, steps=200):
    for _ in range(steps):
        middle = 0.5 * (low + high)
        if function(middle) > 0.0:
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


@pytest.mark.parametrize("rhs", [-3.0, -1e-3, -1e-9, 0.0, 2e-7, 0.5, 40.0])
def test_signed_root_is_the_odd_root_found_by_bisection(rhs):
    linear, fractional = 2.0 / 0.02 + ALPHA1, BETA1
    w = signed_root(rhs, linear, fractional, E1)
    assert signed_root(-rhs, linear, fractional, E1) == -w
    expected = bisect(lambda v: linear * v + fractional * sig(v, E1) - rhs, -abs(rhs) - 1,
                      abs(rhs) + 1)
    assert w == pytest.approx(expected, rel=1e-12, abs=1e-40)  # bisection: 2^-199 wide


@pytest.mark.parametrize("period", [1e-3, 0.01, 0.02, 0.04])
@pytest.mark.parametrize(("error", "rate", "observer_next", "surface_next"), [
    (1e-3, -0.2, 0.0, 0.0), (-0.05, 0.3, 0.01, -0.02), (2e-7, 0.0, 0.0, 1e-6),
    (0.2, 1.5, -0.3, 0.4)])
def test_the_held_acceleration_lands_the_sampled_surface_on_its_target(
        period, error, rate, observer_next, surface_next):
    a = sampled_error_acceleration(error, rate, observer_next, surface_next, ALPHA1, BETA1, E1,
                                   period)
    # constant acceleration over the period: the exact sampled motion of the error
    next_error = error + period * rate + 0.5 * period**2 * a
    next_rate = rate + period * a
    surface = next_rate + ALPHA1 * next_error + BETA1 * sig(next_error, E1) + observer_next
    assert surface == pytest.approx(surface_next, abs=1e-10 * (1 + abs(rate) + abs(a) * period))


@pytest.mark.parametrize("period", [0.01, 0.02, 0.04])
def test_on_the_surface_the_sampled_error_follows_the_trapezoidal_rule(period):
    # x = x2 = 0: e+ = e + Ts (e' + e'+) / 2 with e'+ = -alpha1 e+ - beta1 sig(e+), the
    # A-stable trapezoidal step of the surface dynamics (no rate limit from alpha1 Ts)
    error, rate = 3e-4, -0.01
    a = sampled_error_acceleration(error, rate, 0.0, 0.0, ALPHA1, BETA1, E1, period)
    next_error = error + period * rate + 0.5 * period**2 * a
    next_rate = rate + period * a
    assert next_error - error == pytest.approx(0.5 * period * (rate + next_rate), rel=1e-9)
    assert next_rate == pytest.approx(-ALPHA1 * next_error - BETA1 * sig(next_error, E1),
                                      rel=1e-9)
    # contraction at alpha1 Ts = 4 (25 Hz), where the explicit surface term is unstable
    assert abs(next_error) < abs(error)


def closed_loop(config, duration, lag=0, lost=(), theta0=THETA_E + 0.05, disturbance=5.0,
                measurements=None):
    """theta_ddot = f + g u + d(t) with the controller's own f, g (RK4, 16 steps a period) and
    ``d(t) = disturbance (1 + 0.2 sin t)``. The command answering state ``k`` acts from period
    ``k + lag`` on (the plant holds the newest command it has); commands answering a state in
    ``lost`` never arrive. Returns ``(errors, outputs)``; ``measurements``: a list that
    receives every Measurement."""
    period = config.control_period
    controller = make_controller(config)
    theta, theta_dot = theta0, 0.0
    applied, applied_seq = 0.0, -1
    sent = {}
    errors, outputs = [], []
    h = period / 16
    for n in range(round(duration / period)):
        if not (abs(theta) < 10.0 and abs(theta_dot) < 1e4):
            errors.append(math.inf)
            break
        measurement = Measurement(n * period, theta, theta_dot, ALPHA, applied_torque=applied,
                                  applied_state_seq=applied_seq, seq=n)
        if measurements is not None:
            measurements.append(measurement)
        out = controller.update(measurement)
        errors.append(theta - out.equilibrium)
        outputs.append(out)
        if n not in lost:
            sent[n] = out.torque
        if n - lag in sent:
            applied, applied_seq = sent[n - lag], n - lag

        def acc(th, thd, t, u=applied):
            return (drift(MODEL, th, thd, ALPHA) + input_gain(MODEL, th) * u
                    + disturbance * (1.0 + 0.2 * math.sin(t)))

        t = n * period
        for _ in range(16):
            k1 = (theta_dot, acc(theta, theta_dot, t))
            k2 = (theta_dot + h / 2 * k1[1], acc(theta + h / 2 * k1[0],
                                                 theta_dot + h / 2 * k1[1], t + h / 2))
            k3 = (theta_dot + h / 2 * k2[1], acc(theta + h / 2 * k2[0],
                                                 theta_dot + h / 2 * k2[1], t + h / 2))
            k4 = (theta_dot + h * k3[1], acc(theta + h * k3[0], theta_dot + h * k3[1], t + h))
            theta += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            theta_dot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t += h
    return errors, outputs


def late_error(errors, period, after=2.0):
    return max(abs(e) for e in errors[round(after / period):])


def config(rate_hz, sampled_surface=True, periods=0):
    return ControllerConfig.from_parameters({
        "discretization": "implicit", "control_rate_hz": rate_hz,
        "implicit.sampled_surface": sampled_surface, "delay_compensation.periods": periods,
        "output.torque_min": -1e6, "output.torque_max": 1e6})


def test_the_sampled_surface_holds_50_hz_where_the_surface_at_the_sample_does_not():
    # alpha1 Ts = 2: the surface terms evaluated at the sample are at explicit Euler's edge
    without = config(50.0, sampled_surface=False)
    errors, _ = closed_loop(without, 4.0)
    assert len(errors) < 200 or late_error(errors, without.control_period) > 1e-3
    with_surface = config(50.0)
    errors, outputs = closed_loop(with_surface, 4.0)
    assert len(errors) == 200
    # the disturbance estimate is one period late: what is left is one period of d's change
    assert late_error(errors, with_surface.control_period) < 1e-5
    # no chattering: the command varies only with the slowly varying disturbance
    late = [o.torque for o in outputs[100:]]
    assert max(abs(b - a) for a, b in itertools.pairwise(late)) < 1e-3


def test_the_sampled_surface_holds_25_hz():
    errors, _ = closed_loop(config(25.0), 6.0)
    assert len(errors) == 150 and late_error(errors, 0.04, after=4.0) < 1e-4


@pytest.mark.parametrize(("rate_hz", "lag", "bound"), [
    (250.0, 2, 2e-5), (250.0, 3, 2e-5), (50.0, 1, 1e-4)])
def test_delay_compensation_holds_whole_periods_of_loop_delay(rate_hz, lag, bound):
    # what is left: d(t) moves while the prediction holds d_hat over lag + 1 periods
    period = 1.0 / rate_hz
    errors, _ = closed_loop(config(rate_hz), 3.0, lag=lag)
    assert len(errors) < round(3.0 / period) or late_error(errors, period) > 1e-3
    for periods in (lag, -1):
        errors, outputs = closed_loop(config(rate_hz, periods=periods), 3.0, lag=lag)
        assert len(errors) == round(3.0 / period)
        assert late_error(errors, period) < bound
        assert outputs[-1].compensated_delay == lag
        assert outputs[-1].measured_delay == (lag if periods == -1 else -1)


def test_the_measured_delay_ignores_a_lost_command():
    lag, lost = 2, {300, 301, 500}
    _, outputs = closed_loop(config(250.0, periods=-1), 3.0, lag=lag, lost=lost)
    # before the first report (start) the delay is 0; afterwards it never leaves 2
    measured = [o.measured_delay for o in outputs]
    first = measured.index(lag)
    assert first <= lag + 2 and set(measured[first:]) == {lag}


def test_delay_compensation_off_reports_no_delay_and_ignores_the_seqs():
    base = config(250.0, periods=0)
    measurements = []
    _, outputs = closed_loop(base, 1.0, lag=2, measurements=measurements)
    assert all(o.compensated_delay == 0 and o.measured_delay == -1 for o in outputs)
    # the same measurements without seq and applied_state_seq: the same commands
    replay = make_controller(base)
    again = [replay.update(replace(m, seq=-1, applied_state_seq=-1)).torque
             for m in measurements]
    assert again == [o.torque for o in outputs]


def test_loop_delay_reads_applied_state_seq():
    assert loop_delay(10, 9) == 0  # the command of state 9 acted over [t_9, t_10]
    assert loop_delay(10, 7) == 2
    assert loop_delay(10, -1) is None  # safe torque / none applied
    assert loop_delay(-1, 3) is None  # seq not known
    assert loop_delay(10, 10) is None  # the command of a state not yet taken: impossible


def test_the_delay_estimator_takes_the_most_frequent_delay():
    estimator = DelayEstimator(window=5)
    assert estimator.update(0, -1) == 0  # nothing known yet
    reports = [(10, 7), (11, 8), (12, 8), (13, 10), (14, 11)]  # delays 2, 2, 3, 2, 2
    assert [estimator.update(*r) for r in reports] == [2, 2, 2, 2, 2]
    for seq in range(15, 18):  # the link slows down: 3 periods, a majority after 3 reports
        estimator.update(seq, seq - 4)
    assert estimator.delay == 3
    estimator.reset()
    assert estimator.delay == 3  # a reset keeps what the link does
    tie = DelayEstimator(window=2)
    tie.update(10, 9)
    assert tie.update(11, 9) == 1  # 0 and 1 once each: the larger


def test_commands_in_flight_fill_the_delay_with_sent_commands():
    commands = CommandsInFlight(history=4)
    for seq, torque in zip(range(10, 15), (0.1, 0.2, 0.3, 0.4, 0.5), strict=True):
        commands.record(seq, torque)
    # at sample 15 with 2 periods of delay: periods 15 and 16 get the commands of 13 and 14
    assert commands.torques(15, 2, held=9.0) == [0.4, 0.5]
    # state 10 fell out of the history: held, then the known ones
    assert commands.torques(15, 5, held=9.0) == [9.0, 0.2, 0.3, 0.4, 0.5]
    commands.reset()
    assert commands.torques(15, 2, held=-0.3) == [-0.3, -0.3]


def test_prediction_stays_at_the_equilibrium_under_the_holding_torque():
    hold = MODEL.holding_torque(ALPHA)
    predicted = predict_state(MODEL, THETA_E, 0.0, ALPHA, 0.0, 0.0, [hold] * 5, 0.0, 0.004)
    assert abs(predicted.theta - THETA_E) < 1e-13 and abs(predicted.theta_dot) < 1e-11
    assert predicted.horizon == pytest.approx(0.02, rel=1e-12)


def test_prediction_agrees_with_a_fine_independent_integration():
    theta, theta_dot, alpha, alpha_dot, alpha_ddot = 0.1, -0.4, 0.3, 0.02, -0.01
    torques, d, period = [0.5, 0.9, -0.2], 1.5, 0.02
    predicted = predict_state(MODEL, theta, theta_dot, alpha, alpha_dot, alpha_ddot, torques,
                              d, period)
    steps = 20000  # semi-implicit Euler, 1e-6 s
    h = period / steps
    t = 0.0
    for torque in torques:
        for _ in range(steps):
            slope = alpha + alpha_dot * t + 0.5 * alpha_ddot * t * t
            theta_dot += h * (drift(MODEL, theta, theta_dot, slope)
                              + input_gain(MODEL, theta) * torque + d)
            theta += h * theta_dot
            t += h
    assert predicted.theta == pytest.approx(theta, abs=1e-6)
    assert predicted.theta_dot == pytest.approx(theta_dot, abs=1e-4)
    assert predicted.alpha == pytest.approx(alpha + alpha_dot * t + 0.5 * alpha_ddot * t * t)
    assert predicted.alpha_dot == pytest.approx(alpha_dot + alpha_ddot * t)


@pytest.mark.parametrize(("values", "match"), [
    ({"delay_compensation.periods": 17}, r"delay_compensation\.periods.*history"),
    ({"delay_compensation.periods": 4, "delay_compensation.history": 3},
     r"delay_compensation\.periods"),
    ({"delay_compensation.periods": -2}, r"delay_compensation\.periods"),
    ({"delay_compensation.history": 0}, r"delay_compensation\.history"),
    ({"delay_compensation.periods": 2, "discretization": "explicit"},
     r"delay_compensation\.periods.*implicit"),
    ({"delay_compensation.periods": -1, "controller": "smc"}, r"delay_compensation\.periods"),
    ({"delay_compensation.periods": 1, "position_hold.enabled": True}, "position_hold"),
    ({"implicit.sampled_surface": True, "discretization": "explicit"},
     r"implicit\.sampled_surface"),
    ({"implicit.sampled_surface": True, "controller": "smc"}, r"implicit\.sampled_surface"),
    ({"implicit.sampled_surface": True, "implicit.disturbance_prediction": False},
     r"implicit\.sampled_surface"),
])
def test_bad_options_are_refused_naming_the_parameter(values, match):
    with pytest.raises(ValueError, match=match):
        ControllerConfig.from_parameters({"discretization": "implicit", **values})


def test_the_batch_forms_refuse_delay_compensation():
    pytest.importorskip("numpy")
    from pdsr_control.vector import make_vector_controller

    from pdsr_control import compiled

    compensated = config(250.0, periods=2)
    with pytest.raises(ValueError, match="scalar controller only"):
        make_vector_controller(compensated)
    with pytest.raises(ValueError, match="scalar controller only"):
        compiled.CompiledController(compensated, 2, python=True)


def test_the_defaults_are_the_law_as_before():
    assert Discretization("implicit") == Discretization("implicit", sampled_surface=False)
    assert ControllerConfig().delay_compensation.periods == 0
    controller = make_controller(ControllerConfig())
    assert controller.limits == OutputLimits()
