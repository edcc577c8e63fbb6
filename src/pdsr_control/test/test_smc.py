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
