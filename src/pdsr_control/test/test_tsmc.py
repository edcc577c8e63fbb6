"""TSMC + observer: hand-checked first sample, observer convergence, sampled-loop facts."""

import itertools
import math
import statistics

import pytest
from pdsr_control.controller_base import Controller, Measurement, OutputLimits
from pdsr_control.controller_model import ControllerModel, drift, equilibrium_angle, input_gain
from pdsr_control.controllers import make_controller, update_parameters
from pdsr_control.parameters import ControllerConfig
from pdsr_control.tsmc import TsmcController, TsmcGains
from pdsr_control_test_plant import (
    ReferencePlant,
    ReferenceRobot,
    constant_slope,
    paper_disturbance,
)

MODEL = ControllerModel()
ALPHA = math.pi / 8
WIDE = OutputLimits(-1e6, 1e6)


def exact_plant_run(controller, disturbance, duration, alpha=ALPHA, period=1e-3):
    """theta_ddot = f + g u + d with the controller's own f, g (RK4, u held per period)."""
    theta, theta_dot = 0.0, 0.0
    outputs = []
    steps = 4
    h = period / steps
    for n in range(round(duration / period)):
        if not (abs(theta) < 1e3 and abs(theta_dot) < 1e6):
            break  # diverged; the caller sees fewer outputs
        out = controller.update(Measurement(n * period, theta, theta_dot, alpha))
        outputs.append(out)
        u = out.torque

        def acc(th, thd, u=u):
            return drift(MODEL, th, thd, alpha) + input_gain(MODEL, th) * u + disturbance

        for _ in range(steps):
            k1 = (theta_dot, acc(theta, theta_dot))
            k2 = (theta_dot + h / 2 * k1[1], acc(theta + h / 2 * k1[0], theta_dot + h / 2 * k1[1]))
            k3 = (theta_dot + h / 2 * k2[1], acc(theta + h / 2 * k2[0], theta_dot + h / 2 * k2[1]))
            k4 = (theta_dot + h * k3[1], acc(theta + h * k3[0], theta_dot + h * k3[1]))
            theta += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            theta_dot += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return outputs


def test_tsmc_is_a_controller():
    assert isinstance(make_controller(ControllerConfig()), Controller)


def test_first_sample_hand_checked():
    controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), 1e-3)
    theta_e = equilibrium_angle(MODEL, ALPHA)
    out = controller.update(Measurement(0.0, theta_e + 0.001, 0.0, ALPHA))
    # z(0) = theta_dot(0) -> s = 0, sign(0) = 0, so D_hat = -f
    assert out.observer_reset is True
    assert out.observer_z == 0.0 and out.observer_s == 0.0
    assert out.disturbance_estimate == pytest.approx(-out.drift)
    # s1 = 1e-3, s1_dot = 0: s2 = 100 * 1e-3 + 0.7 * (1e-3)^0.6 = 0.1 + 0.7 * 0.0158489
    assert out.s1 == pytest.approx(1e-3)
    assert out.s2 == pytest.approx(0.1110943, rel=1e-6)
    # v_r = -delta s2 - mu s2^0.6 = -11.10943 - 0.6 * 0.111094^0.6 (= 0.267552)
    assert out.virtual_control == pytest.approx(-11.26996, rel=1e-5)
    g = out.input_gain
    assert out.torque_unsaturated == pytest.approx(g * -11.26996 / (g * g + 0.01), rel=1e-5)
    # explicit Euler of z_dot = (observer terms = 0) + v_r over 1 ms
    assert controller.observer_state == pytest.approx(-0.01126996, rel=1e-5)
    second = controller.update(Measurement(0.001, theta_e + 0.001, 0.0, ALPHA))
    assert second.observer_reset is False
    assert second.observer_z == pytest.approx(-0.01126996, rel=1e-5)


def test_output_is_saturated_but_the_law_is_not():
    controller = TsmcController(MODEL, TsmcGains(), OutputLimits(-1.0, 1.5), 1e-3)
    out = controller.update(Measurement(0.0, 0.0, 0.0, ALPHA))  # 0.2 rad below theta_e
    assert out.torque_unsaturated > 1.5
    assert out.torque == 1.5
    controller.reset()
    out = controller.update(Measurement(0.0, 0.6, 0.0, ALPHA))  # far above theta_e
    assert out.torque_unsaturated < -1.0
    assert out.torque == -1.0


@pytest.mark.parametrize("disturbance", [2.0, -4.0])
def test_observer_estimate_converges_to_a_constant_disturbance(disturbance):
    # wide limits: Delta u = 0 and tau/(g^2+tau) v_r ~ 1e-4, so D ~ d
    controller = TsmcController(MODEL, TsmcGains(), WIDE, 1e-3)
    outputs = exact_plant_run(controller, disturbance, duration=2.0)
    tail = outputs[-500:]  # last 0.5 s
    estimate = statistics.fmean(o.disturbance_estimate for o in tail)
    assert estimate == pytest.approx(disturbance, abs=0.02)
    assert max(abs(o.error) for o in tail) < 1e-3
    # sampled observer: s chatters with about Ts (gamma + |f|) = 1e-3 (10 + ~110) rad/s
    assert max(abs(o.observer_s) for o in tail) < 0.3


def test_tsmc_tracks_theta_e_on_the_full_plant_with_paper_disturbance_and_limits():
    config = ControllerConfig()
    controller = make_controller(config)
    plant = ReferencePlant(ReferenceRobot(), constant_slope(ALPHA), paper_disturbance)
    errors = []
    for n in range(3000):
        phi, theta, phi_dot, theta_dot = plant.state
        out = controller.update(Measurement(n * 1e-3, theta, theta_dot, ALPHA, 0, 0, phi, phi_dot))
        errors.append(out.error)
        plant.step(out.torque)
    assert abs(errors[0]) == pytest.approx(0.2050, abs=1e-3)  # starts at theta = 0
    assert max(abs(e) for e in errors[2000:]) < 2e-3  # model-notes.md#sampled-loop: 1e-3 rad


WIDE_PARAMETERS = {"output.torque_min": -1e6, "output.torque_max": 1e6}


def test_sampled_loop_is_unstable_when_k_times_period_reaches_two():
    # docs/model-notes.md#sampled-loop: k = 1000 at 500 Hz (k Ts = 2) diverges without saturation
    config = ControllerConfig.from_parameters({"control_rate_hz": 500.0, **WIDE_PARAMETERS})
    outputs = exact_plant_run(make_controller(config), 0.0, duration=2.0, period=1 / 500)
    assert len(outputs) < 1000 or max(abs(o.error) for o in outputs[-100:]) > 1.0
    # the same at 1 kHz (k Ts = 1) tracks
    config = ControllerConfig.from_parameters(WIDE_PARAMETERS)
    outputs = exact_plant_run(make_controller(config), 0.0, duration=2.0)
    assert len(outputs) == 2000
    assert max(abs(o.error) for o in outputs[-100:]) < 2e-3


def test_boundary_layer_reduces_chattering():
    def variation(width):
        controller = TsmcController(MODEL, TsmcGains(), OutputLimits(), 1e-3, boundary_width=width)
        outputs = exact_plant_run(controller, 3.0, duration=2.0)
        torques = [o.torque for o in outputs[1000:]]
        return sum(abs(b - a) for a, b in itertools.pairwise(torques))

    # s chatters by ~0.2 rad/s in the sampled loop: a 0.2 rad/s layer makes u smooth
    assert variation(0.2) < 0.1 * variation(0.0)


def test_reset_reinitialises_the_observer():
    controller = make_controller(ControllerConfig())
    controller.update(Measurement(0.0, 0.1, 0.5, ALPHA))
    controller.update(Measurement(0.001, 0.1, 0.5, ALPHA))
    controller.reset()
    out = controller.update(Measurement(0.002, 0.1, -0.25, ALPHA))
    assert out.observer_reset is True
    assert out.observer_z == -0.25 and out.observer_s == 0.0


def test_gains_change_at_run_time_and_negative_gains_are_refused():
    config = ControllerConfig()
    controller = make_controller(config)
    controller.update(Measurement(0.0, 0.1, 0.5, ALPHA))
    state = controller.observer_state
    new_config = update_parameters(controller, config, {"tsmc.k": 500.0})
    assert controller.gains.k == 500.0 and new_config.tsmc.k == 500.0
    assert controller.observer_state == state  # state kept
    with pytest.raises(ValueError, match=r"tsmc\.gamma"):
        update_parameters(controller, new_config, {"tsmc.gamma": -1.0})
    with pytest.raises(ValueError, match=r"tsmc\.q1"):
        update_parameters(controller, new_config, {"tsmc.q1": 4})
    with pytest.raises(ValueError, match="controller"):
        update_parameters(controller, new_config, {"controller": "smc"})
    assert controller.gains.gamma == 10.0 and controller.gains.q1 == 5


def test_tsmc_law_with_every_term_by_hand():
    """The explicit law (module docstring) on a sample where every term acts (s != 0, a
    moving reference): z = 1, theta_dot = 0.5 -> s = 0.5; theta = 0.3, reference 0.1 (rate
    -0.1, acceleration 0.5) -> s1 = 0.2, s1_dot = 0.6; f = -3, g = 4; k = 10, gamma = 2,
    eps = 0.8, p0/q0 = 7/9, alpha1 = 5, beta1 = 0.7, p1/q1 = 0.6, delta = 2, mu = 0.5,
    p2/q2 = 0.6, tau = 1, eta = 1e-3, Ts = 1 ms, limits [-1, 1.5].
      sig(0.5, 7/9) = 0.583265, sig(0.2, 0.6) = 0.380731
      observer terms = -10 0.5 - 2 1 - 0.8 0.583265 - 3 1 = -10.466612
      D_hat = -10.466612 - (-3) = -7.466612
      s2 = 0.6 + 5 0.2 + 0.7 0.380731 + 0.5 = 2.366512, sig(s2, 0.6) = 1.676709
      d/dt sig(s1) = 0.6 0.2^-0.4 0.6 = 0.685316
      v_r = 3 + 0.5 - 5 0.6 - 0.7 0.685316 + 7.466612 - 2 2.366512 - 0.5 1.676709 = 1.915512
      u = 4 1.915512 / (16 + 1) = 0.450709, z_next = 1 + 1e-3 (-10.466612 + 1.915512)
    With a boundary layer of width 1 every sign(s) becomes sat(0.5) = 0.5: the observer
    terms rise by (2 + 3) 0.5 = 2.5, so D_hat = -4.966612 and v_r = 1.915512 - 2.5."""
    from pdsr_control.tsmc import tsmc_law

    def law(width):
        return tsmc_law(1.0, 0.3, 0.5, 0.1, -0.1, 0.5, -3.0, 4.0, 10.0, 2.0, 0.8, 7 / 9, 5.0,
                        0.7, 0.6, 2.0, 0.5, 0.6, 1.0, 1e-3, width, 1e-3, -1.0, 1.5)

    torque, unsaturated, z_next, s, s1, s1_dot, s2, d_hat, v_r = law(0.0)
    assert (s, s1, s1_dot) == pytest.approx((0.5, 0.2, 0.6), rel=1e-12)
    assert s2 == pytest.approx(2.366512, rel=1e-6)
    assert d_hat == pytest.approx(-7.466612, rel=1e-6)
    assert v_r == pytest.approx(1.915512, rel=1e-4)  # the hand value's rounding: 1e-5
    assert unsaturated == pytest.approx(4 * v_r / 17, rel=1e-12) == torque
    assert torque == pytest.approx(0.450709, rel=1e-4)
    assert z_next == pytest.approx(1.0 + 1e-3 * (-10.466612 + v_r), rel=1e-8)
    _t, layer_unsaturated, layer_z, *_, layer_d_hat, layer_v_r = law(1.0)
    assert layer_d_hat == pytest.approx(-4.966612, rel=1e-6)
    assert layer_v_r == pytest.approx(v_r - 2.5, rel=1e-9)
    assert layer_unsaturated == pytest.approx(4 * (v_r - 2.5) / 17, rel=1e-9)
    # v_r contains -D_hat = -(observer terms) + f, so z_dot = observer terms + v_r does not
    # depend on the observer terms (the module docstring's note): the same z_next
    assert layer_z == pytest.approx(z_next, rel=1e-12)
