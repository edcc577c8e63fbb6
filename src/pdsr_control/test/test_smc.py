"""SMC baseline: the law on a hand-checked sample and tracking on the exact reduced plant."""

import math

import pytest
from pdsr_control.controller_base import Measurement, OutputLimits
from pdsr_control.controller_model import equilibrium_angle
from pdsr_control.smc import SmcController, SmcGains
from test_tsmc import MODEL, exact_plant_run

ALPHA = math.pi / 8


def test_smc_law_hand_checked():
    controller = SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3)
    theta_e = equilibrium_angle(MODEL, ALPHA)
    out = controller.update(Measurement(0.0, theta_e + 0.01, 0.2, ALPHA))
    # s = 0.2 + 10 * 0.01 = 0.3 > 0: v_r = -f + 0 - 10 * 0.2 - 10 * 1 = -f - 12
    assert out.s2 == pytest.approx(0.3)
    assert out.virtual_control == pytest.approx(-out.drift - 12.0)
    assert out.observer_z == 0.0 and out.disturbance_estimate == 0.0
    g = out.input_gain
    assert out.torque_unsaturated == pytest.approx(g * (-out.drift - 12.0) / (g * g + 0.01))


def test_smc_rejects_a_disturbance_below_its_switching_gain():
    controller = SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3)
    outputs = exact_plant_run(controller, 5.0, duration=2.0)
    assert max(abs(o.error) for o in outputs[-500:]) < 2e-3
    assert max(abs(o.s2) for o in outputs[-500:]) < 0.05


def test_smc_boundary_layer_is_continuous():
    controller = SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3, boundary_width=0.1)
    theta_e = equilibrium_angle(MODEL, ALPHA)
    a = controller.update(Measurement(0.0, theta_e, 0.01, ALPHA))  # s = 0.01 -> sat = 0.1
    b = controller.update(Measurement(0.0, theta_e, -0.01, ALPHA))  # s = -0.01 -> -0.1
    # difference of v_r: -lambda (0.01 - -0.01) - K (0.1 - -0.1) = -0.2 - 2.0
    assert a.virtual_control - b.virtual_control == pytest.approx(-2.2, rel=1e-6)


def test_negative_smc_gains_are_refused():
    with pytest.raises(ValueError, match=r"smc\.lambda"):
        SmcGains(lambda_=-1.0)
    with pytest.raises(ValueError, match=r"smc\.switching_gain"):
        SmcGains(switching_gain=0.0)


# Every term of the law nonzero (the sample above has a still reference): theta = 0.3,
# theta_dot = 0.2, reference 0.1, its rate -0.1 and acceleration 0.5, f = 2, g = 4,
# lambda = 10, K = 3, tau = 1, limits [-1, 1.5].
# e = 0.3 - 0.1 = 0.2, e_dot = 0.2 + 0.1 = 0.3, s = 0.3 + 10 * 0.2 = 2.3
LAW_SAMPLE = (0.3, 0.2, 0.1, -0.1, 0.5, 2.0, 4.0, 10.0, 3.0, 1.0)


def test_smc_law_with_every_term_by_hand():
    from pdsr_control.smc import smc_law

    torque, unsaturated, error, error_dot, surface, v_r = smc_law(*LAW_SAMPLE, 5.0, -1.0, 1.5)
    assert (error, error_dot, surface) == pytest.approx((0.2, 0.3, 2.3), rel=1e-12)
    # width 5: sat(2.3 / 5) = 0.46; v_r = -2 + 0.5 - 10 * 0.3 - 3 * 0.46 = -5.88
    assert v_r == pytest.approx(-5.88, rel=1e-12)
    # u = g v_r / (g^2 + tau) = 4 * -5.88 / 17 = -1.3835294 -> the lower limit -1
    assert unsaturated == pytest.approx(-23.52 / 17.0, rel=1e-12)
    assert torque == -1.0
    # a reference that decelerates instead (-0.5): v_r = -2 - 0.5 - 3 - 1.38 = -6.88
    negative_ddot = (*LAW_SAMPLE[:4], -0.5, *LAW_SAMPLE[5:])
    assert smc_law(*negative_ddot, 5.0, -1.0, 1.5)[5] == pytest.approx(-6.88, rel=1e-12)


def test_smc_implicit_law_with_every_term_by_hand():
    from pdsr_control.smc import smc_implicit_law

    # Ts = 0.01: band Ts K = 0.03 < s = 2.3, so the switching term is -K sign(s) = -3:
    # v_r = -2 + 0.5 - 3 - 3 = -7.5, u = 4 * -7.5 / 17 = -1.7647059 (limits wide open)
    _t, unsaturated, _e, _ed, surface, v_r = smc_implicit_law(*LAW_SAMPLE, 0.01, -9.0, 9.0)
    assert surface == pytest.approx(2.3, rel=1e-12)
    assert v_r == pytest.approx(-7.5, rel=1e-12)
    assert unsaturated == pytest.approx(-30.0 / 17.0, rel=1e-12)
    # Ts = 1: band 3 > 2.3: the switching term is the projection -s / Ts = -2.3,
    # v_r = -2 + 0.5 - 3 - 2.3 = -6.8
    assert smc_implicit_law(*LAW_SAMPLE, 1.0, -9.0, 9.0)[5] == pytest.approx(-6.8, rel=1e-12)


def test_control_period_and_discretization_are_validated():
    from pdsr_control.controller_base import Discretization

    for period in (0.0, -1e-3, math.inf, math.nan):
        with pytest.raises(ValueError, match="control period must be > 0 s"):
            SmcController(MODEL, SmcGains(), OutputLimits(), period)
    with pytest.raises(ValueError, match="discretization"):
        Discretization("trapezoid")
    assert Discretization("implicit").implicit and not Discretization().implicit


def test_boundary_layer_width_is_validated_and_excludes_the_implicit_law():
    from pdsr_control.controller_base import Discretization

    for width in (-0.1, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"boundary_layer\.width must be >= 0"):
            SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3, boundary_width=width)
    implicit = Discretization("implicit")
    with pytest.raises(ValueError, match="exclude each other"):
        SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3, boundary_width=0.05,
                      discretization=implicit)
    # no boundary layer (width 0) is what the implicit law needs: accepted
    assert SmcController(MODEL, SmcGains(), OutputLimits(), 1e-3, boundary_width=0.0,
                         discretization=implicit).boundary_width == 0.0
