"""The controller's reduced model: constants, the corrected sign of f, theta_e and derivatives."""

import math

import pytest
from pdsr_control.controller_model import (
    ControllerModel,
    drift,
    equilibrium_angle,
    equilibrium_reference,
    input_gain,
)
from pdsr_control_test_plant import ReferencePlant, ReferenceRobot, constant_slope

MODEL = ControllerModel()


def printed_drift(model: ControllerModel, theta: float, theta_dot: float, alpha: float) -> float:
    """f(x) exactly as printed in the paper (both gravity terms with the wrong sign)."""
    mp, rho, r = model.pendulum_mass, model.shell_radius, model.pendulum_length
    ic, big_m, grav = model.inertia_contact, model.total_mass, model.gravity
    r_g = model.mass_centre_radius
    den = ic * mp * r**2 + mp**2 * rho**2 * r**2 * math.sin(theta) ** 2
    return (
        -(mp**2) * rho**2 * r**2 * math.sin(theta) * math.cos(theta) * theta_dot**2 / den
        + big_m * grav * r_g * (ic + mp * rho**2) * math.sin(alpha + theta) / den
        - big_m * mp * grav * rho**2 * r * math.sin(alpha) * math.cos(theta) / den
    )


def test_derived_constants_of_the_reference_robot():
    # docs/model-notes.md: M = 2 kg, r_G = 0.068 m, I_C = 0.002 + 0.3*0.01, J = I_C + 1.7*0.01
    assert MODEL.total_mass == pytest.approx(2.0)
    assert MODEL.mass_centre_radius == pytest.approx(0.068)
    assert MODEL.inertia_contact == pytest.approx(0.005)
    assert MODEL.inertia_j == pytest.approx(0.022)
    assert math.degrees(MODEL.climb_limit) == pytest.approx(42.8436, abs=1e-3)  # asin(0.68)
    assert MODEL.holding_torque(math.pi / 8) == pytest.approx(2 * 9.81 * 0.1 * 0.3826834, rel=1e-6)


@pytest.mark.parametrize("alpha", [0.0, 0.1, math.pi / 8, 0.5, math.pi / 8 + math.pi / 12])
def test_equilibrium_angle_satisfies_the_equilibrium_condition(alpha):
    theta_e = equilibrium_angle(MODEL, alpha)
    # eq 14: r_G sin(alpha + theta_e) = rho sin(alpha)
    assert 0.068 * math.sin(alpha + theta_e) == pytest.approx(0.1 * math.sin(alpha), abs=1e-14)


def test_equilibrium_angle_hand_value():
    # alpha = 22.5 deg: asin(0.1/0.068 * 0.3826834) = asin(0.5627697) = 34.2470 deg
    assert math.degrees(equilibrium_angle(MODEL, math.pi / 8)) == pytest.approx(11.7470, abs=1e-3)


@pytest.mark.parametrize("alpha", [0.05, math.pi / 8, 0.6])
def test_corrected_sign_makes_theta_e_an_equilibrium(alpha):
    theta_e = equilibrium_angle(MODEL, alpha)
    tau_eq = 2.0 * 9.81 * 0.1 * math.sin(alpha)  # M g rho sin(alpha), docs/model-notes.md#limits
    g = input_gain(MODEL, theta_e)
    assert drift(MODEL, theta_e, 0.0, alpha) + g * tau_eq == pytest.approx(0.0, abs=1e-9)
    # with the printed sign the same point is far from an equilibrium (tens of rad/s^2)
    assert abs(printed_drift(MODEL, theta_e, 0.0, alpha) + g * tau_eq) > 10.0


def test_drift_restores_a_tilted_pendulum_on_flat_ground():
    # alpha = 0, pendulum tilted forward, no torque: gravity pulls it back (theta_ddot < 0)
    assert drift(MODEL, 0.2, 0.0, 0.0) < 0.0
    assert drift(MODEL, -0.2, 0.0, 0.0) > 0.0
    assert printed_drift(MODEL, 0.2, 0.0, 0.0) > 0.0  # the printed f pushes it over


def test_input_gain_is_positive_everywhere():
    for k in range(-32, 33):
        assert input_gain(MODEL, k * math.pi / 16) > 0.0


@pytest.mark.parametrize(("theta", "theta_dot", "torque"), [(0.2, 0.0, 0.7), (-0.4, 3.0, -0.5)])
def test_f_and_g_match_an_independent_two_dof_plant_without_plane_rotation(
    theta, theta_dot, torque
):
    alpha = 0.3
    plant = ReferencePlant(ReferenceRobot(), constant_slope(alpha), lambda t: 0.0)
    _, theta_ddot = plant.accelerations(0.0, [0.4, theta, 1.0, theta_dot], torque)
    expected = drift(MODEL, theta, theta_dot, alpha) + input_gain(MODEL, theta) * torque
    assert theta_ddot == pytest.approx(expected, rel=1e-12)


def test_reference_derivatives_match_finite_differences():
    def alpha_of(t):
        return math.pi / 8 + math.pi / 12 * math.sin(math.pi * t / 40) + 0.05 * math.sin(3 * t)

    def alpha_dot_of(t):
        return math.pi / 12 * math.pi / 40 * math.cos(math.pi * t / 40) + 0.15 * math.cos(3 * t)

    def alpha_ddot_of(t):
        return -math.pi / 12 * (math.pi / 40) ** 2 * math.sin(math.pi * t / 40) - 0.45 * math.sin(
            3 * t
        )

    h = 1e-4
    for t in (0.0, 7.0, 19.0, 33.0):
        theta_e, theta_e_dot, theta_e_ddot = equilibrium_reference(
            MODEL, alpha_of(t), alpha_dot_of(t), alpha_ddot_of(t)
        )
        plus = equilibrium_angle(MODEL, alpha_of(t + h))
        minus = equilibrium_angle(MODEL, alpha_of(t - h))
        assert theta_e == pytest.approx(equilibrium_angle(MODEL, alpha_of(t)))
        assert theta_e_dot == pytest.approx((plus - minus) / (2 * h), rel=1e-6, abs=1e-10)
        assert theta_e_ddot == pytest.approx(
            (plus - 2 * theta_e + minus) / h**2, rel=1e-4, abs=1e-7
        )


def test_reference_beyond_climb_limit_is_refused():
    with pytest.raises(ValueError, match="climb limit"):
        equilibrium_angle(MODEL, math.radians(45.0))
    with pytest.raises(ValueError, match="climb limit"):
        equilibrium_reference(MODEL, math.radians(45.0), 0.0, 0.0)
    with pytest.raises(ValueError, match="climb limit"):
        equilibrium_reference(MODEL, MODEL.climb_limit, 0.0, 0.0)
    equilibrium_reference(MODEL, math.radians(42.0), 0.01, 0.0)  # just below: fine


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"shell_mass": -0.3}, "model.shell_mass"),
        ({"pendulum_mass": 0.0}, "model.pendulum_mass"),
        ({"pendulum_length": 0.1}, "model.pendulum_length"),
        ({"gravity": float("nan")}, "model.gravity"),
    ],
)
def test_model_validation_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        ControllerModel(**kwargs)
