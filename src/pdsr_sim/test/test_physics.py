"""Physics facts: energy conservation, equilibrium, disturbance injection, RK4 order."""

from __future__ import annotations

import math

import pytest
from pdsr_sim.disturbances import DisturbanceConfig
from pdsr_sim.integrator import rk4_period
from pdsr_sim.plant_model import (
    MODEL_VARIANTS,
    drift,
    input_gain,
    make_accelerations,
    make_disturbance_force,
    total_energy,
)
from pdsr_sim.robot_parameters import ActuatorLimits, RobotParameters
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeSample

ENERGY_RELATIVE_TOLERANCE = 1e-6
ENERGY_DURATION = 10.0
NO_LIMITS = ActuatorLimits(torque_min=-1e6, torque_max=1e6)


@pytest.mark.parametrize("variant", MODEL_VARIANTS)
def test_energy_is_conserved_without_torque_on_constant_slope(variant):
    alpha = math.pi / 8
    config = PlantConfig(model_variant=variant, disturbance=DisturbanceConfig(type="none"),
                         actuator=NO_LIMITS, initial_theta=0.6, initial_theta_dot=-1.5,
                         initial_phi_dot=2.0, horizon=ENERGY_DURATION)
    sim = PlantSimulator(config)
    slope = SlopeSample(0.0, alpha, 0.0, 0.0)
    params = config.robot

    def energy() -> float:
        phi, theta, phi_dot, theta_dot = sim.state
        return total_energy(params, phi, theta, phi_dot, theta_dot, alpha)

    start = energy()
    worst = 0.0
    moved = 0.0
    while not sim.finished:
        sim.step(0.0, slope)
        if sim.seq % 100 == 0:
            worst = max(worst, abs(energy() - start))
            moved = max(moved, abs(sim.state[1] - config.initial_theta))
    assert moved > 0.5, "the pendulum should swing: the test must exercise the dynamics"
    assert worst <= ENERGY_RELATIVE_TOLERANCE * abs(start), (worst, start)


def test_energy_check_detects_a_wrong_model():
    """Sanity of the energy test itself: a slightly wrong gravity term breaks conservation."""
    params = RobotParameters()
    wrong = RobotParameters(gravity=params.gravity * 1.01)
    accel_wrong = make_accelerations(wrong, "full")
    alpha = math.pi / 8
    state = (0.0, 0.6, 2.0, -1.5)
    start = total_energy(params, *state, alpha)
    for _ in range(2000):
        state = rk4_period(accel_wrong, state, 0.0, 1e-3, 10, 0.0, alpha, 0.0, 0.0)
    assert abs(total_energy(params, *state, alpha) - start) > ENERGY_RELATIVE_TOLERANCE * start


@pytest.mark.parametrize("variant", MODEL_VARIANTS)
@pytest.mark.parametrize("alpha", [0.0, 0.2, math.pi / 8, -0.3, 0.7])
def test_holding_torque_at_theta_e_gives_zero_accelerations(variant, alpha):
    params = RobotParameters()
    theta_e = params.theta_equilibrium(alpha)
    tau = params.holding_torque(alpha)
    accel = make_accelerations(params, variant)
    for phi in (0.0, 3.0):
        phi_dd, theta_dd = accel(phi, theta_e, 0.0, 0.0, alpha, 0.0, 0.0, tau, tau)
        assert abs(phi_dd) < 1e-10 and abs(theta_dd) < 1e-10, (phi_dd, theta_dd)
    # Also the reduced-model f + g tau vanishes there, and it does not slightly off theta_e.
    assert abs(drift(params, theta_e, 0.0, alpha) + input_gain(params, theta_e) * tau) < 1e-10
    _, theta_dd_off = accel(0.0, theta_e + 0.01, 0.0, 0.0, alpha, 0.0, 0.0, tau, tau)
    assert abs(theta_dd_off) > 1e-3


def test_theta_e_matches_moment_balance():
    """Eq 14: r_G sin(alpha + theta_e) = rho sin(alpha)."""
    params = RobotParameters()
    for alpha in (0.1, 0.5, -0.4):
        theta_e = params.theta_equilibrium(alpha)
        assert math.isclose(params.mass_centre_radius * math.sin(alpha + theta_e),
                            params.shell_radius * math.sin(alpha), rel_tol=1e-12)


@pytest.mark.parametrize("injection", ["matched", "theta"])
def test_disturbance_adds_exactly_d_to_reduced_theta_ddot(injection):
    params = RobotParameters()
    accel = make_accelerations(params, "reduced")
    force = make_disturbance_force(params, injection)
    d = 3.7
    for theta in (-1.0, 0.0, 0.4, 2.5):
        state = (0.5, theta, 0.3, -0.2, 0.3, 0.0, 0.0)
        base_phi, base_theta = accel(*state, 0.4, 0.4)
        dq_phi, dq_theta = force(theta, d)
        new_phi, new_theta = accel(*state, 0.4 + dq_phi, 0.4 + dq_theta)
        assert math.isclose(new_theta - base_theta, d, rel_tol=1e-12)
        if injection == "matched":
            assert dq_phi == dq_theta
        else:
            assert dq_phi == 0.0
            # theta-only force: phi_dd changes by -a d / J (see DISTURBANCE_INJECTIONS)
            m_p_rho_r = params.pendulum_mass * params.shell_radius * params.pendulum_length
            a = m_p_rho_r * math.cos(theta)
            assert math.isclose(new_phi - base_phi, -a * d / params.phi_inertia, rel_tol=1e-9,
                                abs_tol=1e-12)


@pytest.mark.parametrize("injection", ["matched", "theta"])
def test_no_disturbance_is_no_force(injection):
    """d = 0 (e.g. a sinusoidal disturbance at a zero crossing) is no force at all, exactly."""
    force = make_disturbance_force(RobotParameters(), injection)
    for theta in (-1.0, 0.0, 0.4):
        assert force(theta, 0.0) == (0.0, 0.0)


@pytest.mark.parametrize("backend", ["python", "numba"])
def test_a_constant_disturbance_adds_d_ts_to_theta_dot_over_one_period(backend):
    """Both injections add exactly d to theta_ddot (the test above), so over one period
    Ts = 1 ms the disturbed plant's theta_dot gains d Ts = 1.5e-3 rad/s more than the
    undisturbed one from the same state, up to O(Ts^2) from the states drifting apart."""
    if backend == "numba":
        pytest.importorskip("numba")
    d = 1.5
    slope = SlopeSample(0.0, 0.3, 0.1, 0.0)
    finals = []
    for disturbance in (DisturbanceConfig(type="constant", offset=d),
                        DisturbanceConfig(type="none")):
        sim = PlantSimulator(PlantConfig(disturbance=disturbance, initial_theta=0.2,
                                         initial_phi_dot=0.5), backend=backend)
        sim.step(0.1, slope)
        finals.append(sim.state[3])
    gained = finals[0] - finals[1]
    assert abs(gained - d * 1e-3) <= 1e-2 * d * 1e-3, gained


def _final_state(substeps: int) -> tuple[float, ...]:
    """1 s of a moderate swing (0.05 s periods, time-varying slope, constant torque)."""
    accel = make_accelerations(RobotParameters(), "full")
    state = (0.0, 0.1, 0.0, 0.0)
    for n in range(20):
        state = rk4_period(accel, state, n * 0.05, 0.05, substeps, 0.3, 0.3, 0.2, -0.5)
    return state


def test_integrator_has_fourth_order_convergence():
    reference = _final_state(640)
    errors = [max(abs(a - b) for a, b in zip(_final_state(n), reference, strict=True))
              for n in (10, 20)]
    ratio = errors[0] / errors[1]
    assert 13.0 < ratio < 19.0, ratio  # 2^4 = 16 for RK4 (2 for Euler, 4 for a 2nd-order method)


def test_slope_is_held_as_quadratic_within_a_period():
    """With alpha_ddot != 0 the plant sees alpha + alpha_dot s + alpha_ddot s^2 / 2: a full
    model integrated with a constant-alpha slope differs."""
    accel = make_accelerations(RobotParameters(), "full")
    state = (0.0, 0.2, 0.0, 0.0)
    quadratic = rk4_period(accel, state, 0.0, 0.1, 100, 0.0, 0.3, 0.5, 2.0)
    # Same period split into 10 sub-periods, each restarted from the exact quadratic sample.
    split = state
    for k in range(10):
        s = 0.01 * k
        split = rk4_period(accel, split, s, 0.01, 10, 0.0, 0.3 + 0.5 * s + s * s, 0.5 + 2.0 * s,
                           2.0)
    assert max(abs(a - b) for a, b in zip(quadratic, split, strict=True)) < 1e-11


# A robot with round numbers for hand-computed energies: M = m_s + m_p = 2 kg, the pendulum's
# share of the mass centre r_G = m_p r / M = 1.5 * 0.1 / 2 = 0.075 m, x = x0 + rho phi.
ROUND_ROBOT = RobotParameters(shell_mass=0.5, pendulum_mass=1.5, shell_radius=0.2,
                              pendulum_length=0.1, shell_inertia=0.01, initial_position=1.0,
                              gravity=10.0)


def test_total_energy_at_rest_is_the_potential_of_the_mass_centre_by_hand():
    """At rest (all rates 0) T = 0 and V = M g h, h = height of the mass centre above the
    horizontal through the pivot: the shell centre sits at x = 1 m along the plane and
    rho = 0.2 m above it, the mass centre r_G = 0.075 m below the shell centre along the
    pendulum (theta = 0: along the plane's downward normal), so in the plane's axes it is at
    (1, 0.125) and h = 1 sin(alpha) + 0.125 cos(alpha)."""
    alpha = 0.3
    expected = 2.0 * 10.0 * (1.0 * math.sin(alpha) + 0.125 * math.cos(alpha))  # = 8.2987 J
    assert total_energy(ROUND_ROBOT, 0.0, 0.0, 0.0, 0.0, alpha) == pytest.approx(expected,
                                                                                 rel=1e-12)
    # theta = pi/2 turns the pendulum parallel to the plane, towards +x (a point (a, b) of the
    # plane's axes is at height a sin(alpha) + b cos(alpha)): the mass centre at
    # (1 + 0.075, 0.2) -> h = 1.075 sin(alpha) + 0.2 cos(alpha)
    swung = 2.0 * 10.0 * (1.075 * math.sin(alpha) + 0.2 * math.cos(alpha))
    assert total_energy(ROUND_ROBOT, 0.0, math.pi / 2, 0.0, 0.0, alpha) == pytest.approx(
        swung, rel=1e-12)


def test_total_energy_on_a_turning_plane_by_rigid_body_kinematics():
    """The plane turns at alpha_dot = 2 rad/s about its pivot, the robot is locked to it
    (phi_dot = theta_dot = 0) at alpha = 0, x = 1 m, theta = 0. Every point moves as
    omega x r: in the plane's axes (along, normal) a point at (a, b) has velocity
    2 (-b, a). Shell centre (1, 0.2) -> (-0.4, 2), pendulum mass (1, 0.1) -> (-0.2, 2); the
    shell spins with the plane at 2 rad/s.
    T = 0.5 0.5 (0.16 + 4) + 0.5 0.01 4 + 0.5 1.5 (0.04 + 4) = 1.04 + 0.02 + 3.03 = 4.09 J,
    V = M g (0.2 - 0.075) = 2.5 J (alpha = 0: only the heights above the plane count)."""
    assert total_energy(ROUND_ROBOT, 0.0, 0.0, 0.0, 0.0, 0.0, alpha_dot=2.0) == pytest.approx(
        4.09 + 2.5, rel=1e-12)
    # rolling at phi_dot = 2 with the plane: the shell's contact point is still on the plane,
    # the centre's velocity along the plane is rho (phi_dot - alpha_dot) = 0, the shell no
    # longer spins (alpha_dot - phi_dot = 0); the pendulum hangs still relative to the centre
    # but turns with the plane: its velocity is the centre's (0, 2) plus r w (1, 0) = (0.2, 2).
    # T = 0.5 0.5 4 + 0 + 0.5 1.5 (0.04 + 4) = 1 + 3.03 = 4.03 J
    assert total_energy(ROUND_ROBOT, 0.0, 0.0, 2.0, 0.0, 0.0, alpha_dot=2.0) == pytest.approx(
        4.03 + 2.5, rel=1e-12)
    # theta = pi/2 (pendulum along +x, its mass at (1.1, 0.2)), locked to the turning plane:
    # pendulum velocity 2 (-0.2, 1.1) = (-0.4, 2.2), shell centre (-0.4, 2) as above;
    # T = 1.04 + 0.02 + 0.5 1.5 (0.16 + 4.84) = 4.81 J, V = M g (0.2 - 0.075 cos(pi/2)) = 4 J
    assert total_energy(ROUND_ROBOT, 0.0, math.pi / 2, 0.0, 0.0, 0.0,
                        alpha_dot=2.0) == pytest.approx(4.81 + 4.0, rel=1e-12)


def test_an_unknown_model_variant_is_refused_naming_the_parameter():
    with pytest.raises(ValueError, match=r"plant\.model_variant"):
        make_accelerations(RobotParameters(), "fulll")
