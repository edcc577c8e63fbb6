"""The coded accelerations against an independent symbolic Lagrangian derivation (sympy).

``full``: positions written in the fixed world frame (plane tilted about z by alpha(t), shell
centre at x i + rho j, pendulum mass at r(sin(theta) i - cos(theta) j) from it) and
differentiated there, so the rotating-frame terms come out by themselves.
``paper``: the paper's printed kinematics (V_A = rho phi_dot i + x alpha_dot j, V_p/A =
r theta_dot (cos(theta) i + sin(theta) j)).
``reduced``: the Lagrangian with a constant slope, and the printed eqs 34-35 themselves.
Shell: point mass m_s at A plus I_A (alpha_dot - phi_dot)^2 / 2; gravity potential eq 9.
"""

from __future__ import annotations

import math
import random

import pytest
import sympy as sp
from pdsr_sim.plant_model import drift, input_gain, make_accelerations
from pdsr_sim.robot_parameters import RobotParameters

RELATIVE_TOLERANCE = 1e-9
RANDOM_STATES = 40
SEED = 20240603

t = sp.Symbol("t")
m_s, m_p, rho, r, i_a, x0, g = sp.symbols("m_s m_p rho r I_A x0 g", positive=True)
q_phi, q_theta = sp.symbols("Q_phi Q_theta")
phi = sp.Function("phi")(t)
theta = sp.Function("theta")(t)
alpha = sp.Function("alpha")(t)
SYMBOLS = sp.symbols("phi theta phi_d theta_d alpha alpha_d alpha_dd")


def _substitute_state(expr: sp.Expr) -> sp.Expr:
    """Replace the functions of t and their derivatives by plain symbols (highest order first)."""
    ph, th, ph_d, th_d, al, al_d, al_dd = SYMBOLS
    replacements = [
        (alpha.diff(t, 2), al_dd), (alpha.diff(t), al_d), (alpha, al),
        (phi.diff(t), ph_d), (theta.diff(t), th_d), (phi, ph), (theta, th),
    ]
    for old, new in replacements:
        expr = expr.subs(old, new)
    return expr


def _solve_lagrangian(kinetic: sp.Expr, potential: sp.Expr):
    lagrangian = kinetic - potential
    equations = []
    for q, force in ((phi, q_phi), (theta, q_theta)):
        equations.append(sp.diff(sp.diff(lagrangian, q.diff(t)), t) - sp.diff(lagrangian, q)
                         - force)
    phi_dd, theta_dd = sp.symbols("phi_dd theta_dd")
    equations = [e.subs({phi.diff(t, 2): phi_dd, theta.diff(t, 2): theta_dd}) for e in equations]
    equations = [_substitute_state(e) for e in equations]
    return _solve_linear(equations, phi_dd, theta_dd)


def _solve_linear(equations, phi_dd: sp.Symbol, theta_dd: sp.Symbol):
    """Cramer's rule on the (linear in the accelerations) equations, without simplification."""
    matrix, rhs = sp.linear_eq_to_matrix([sp.expand(e) for e in equations], [phi_dd, theta_dd])
    det = matrix[0, 0] * matrix[1, 1] - matrix[0, 1] * matrix[1, 0]
    solution_phi = (rhs[0] * matrix[1, 1] - matrix[0, 1] * rhs[1]) / det
    solution_theta = (matrix[0, 0] * rhs[1] - matrix[1, 0] * rhs[0]) / det
    return _lambdify(solution_phi), _lambdify(solution_theta)


def _lambdify(expr: sp.Expr):
    return sp.lambdify((m_s, m_p, rho, r, i_a, x0, g, *SYMBOLS, q_phi, q_theta), expr, "math")


def _potential() -> sp.Expr:
    """Paper eq 9."""
    big_m = m_s + m_p
    r_g = m_p * r / big_m
    x = x0 + rho * phi
    return big_m * g * (x * sp.sin(alpha) + rho * sp.cos(alpha) - r_g * sp.cos(alpha + theta))


def _full_model():
    x = x0 + rho * phi
    i_w = sp.Matrix([sp.cos(alpha), sp.sin(alpha)])
    j_w = sp.Matrix([-sp.sin(alpha), sp.cos(alpha)])
    centre = x * i_w + rho * j_w
    pendulum = centre + r * (sp.sin(theta) * i_w - sp.cos(theta) * j_w)
    v_a = centre.diff(t)
    v_p = pendulum.diff(t)
    kinetic = (m_s * v_a.dot(v_a) / 2 + i_a * (alpha.diff(t) - phi.diff(t)) ** 2 / 2
               + m_p * v_p.dot(v_p) / 2)
    # Gravity from the world-frame heights (y components), independent of eq 9.
    potential = g * (m_s * centre[1] + m_p * pendulum[1])
    return _solve_lagrangian(kinetic, potential)


def _paper_model(constant_slope: bool = False):
    x = x0 + rho * phi
    alpha_dot = 0 if constant_slope else alpha.diff(t)
    v_a = sp.Matrix([rho * phi.diff(t), x * alpha_dot])
    v_p = v_a + r * theta.diff(t) * sp.Matrix([sp.cos(theta), sp.sin(theta)])
    kinetic = (m_s * v_a.dot(v_a) / 2 + i_a * (alpha_dot - phi.diff(t)) ** 2 / 2
               + m_p * v_p.dot(v_p) / 2)
    return _solve_lagrangian(kinetic, _potential())


def _printed_reduced_model():
    """Eqs 34-35 exactly as printed, solved for the accelerations."""
    _, th, _, th_d, al, _, _ = SYMBOLS
    phi_dd, theta_dd = sp.symbols("phi_dd theta_dd")
    big_m = m_s + m_p
    r_g = m_p * r / big_m
    i_c = i_a + m_s * rho**2
    eq34 = ((i_c + m_p * rho**2) * phi_dd
            + m_p * rho * r * (theta_dd * sp.cos(th) - th_d**2 * sp.sin(th))
            + big_m * g * rho * sp.sin(al) - q_phi)
    eq35 = (m_p * r * (r * theta_dd + rho * phi_dd * sp.cos(th))
            + big_m * g * r_g * sp.sin(al + th) - q_theta)
    return _solve_linear([eq34, eq35], phi_dd, theta_dd)


@pytest.fixture(scope="module")
def symbolic_models():
    return {
        "full": _full_model(),
        "paper": _paper_model(),
        "reduced_lagrangian": _paper_model(constant_slope=True),
        "reduced_printed": _printed_reduced_model(),
    }


PARAMETER_SETS = [
    RobotParameters(),
    RobotParameters(shell_mass=1.3, pendulum_mass=0.9, shell_radius=0.25, pendulum_length=0.19,
                    shell_inertia=0.031, initial_position=-2.5, gravity=9.81),
]


def _random_states(rng: random.Random, with_slope_rates: bool):
    for _ in range(RANDOM_STATES):
        yield (rng.uniform(-20.0, 20.0), rng.uniform(-math.pi, math.pi), rng.uniform(-5.0, 5.0),
               rng.uniform(-8.0, 8.0), rng.uniform(-0.7, 0.7),
               rng.uniform(-0.5, 0.5) if with_slope_rates else 0.0,
               rng.uniform(-0.5, 0.5) if with_slope_rates else 0.0,
               rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0))


def _params_tuple(p: RobotParameters):
    return (p.shell_mass, p.pendulum_mass, p.shell_radius, p.pendulum_length, p.shell_inertia,
            p.initial_position, p.gravity)


def _assert_close(coded: float, expected: float, what: str) -> None:
    scale = max(abs(expected), 1e-6)
    assert abs(coded - expected) <= RELATIVE_TOLERANCE * scale, (
        f"{what}: coded {coded!r} vs symbolic {expected!r}")


@pytest.mark.parametrize("params", PARAMETER_SETS, ids=["reference", "other"])
@pytest.mark.parametrize("variant,symbolic,with_rates", [
    ("full", "full", True),
    ("paper", "paper", True),
    ("reduced", "reduced_lagrangian", False),
    ("reduced", "reduced_printed", False),
])
def test_accelerations_match_symbolic_lagrangian(symbolic_models, params, variant, symbolic,
                                                  with_rates):
    coded = make_accelerations(params, variant)
    sym_phi, sym_theta = symbolic_models[symbolic]
    rng = random.Random(SEED)
    for state in _random_states(rng, with_rates):
        args = (*_params_tuple(params), *state)
        phi_dd, theta_dd = coded(*state)
        _assert_close(phi_dd, sym_phi(*args), f"{variant} phi_dd at {state}")
        _assert_close(theta_dd, sym_theta(*args), f"{variant} theta_dd at {state}")


def test_reduced_variant_ignores_slope_rates_and_full_does_not():
    params = RobotParameters()
    state = (0.3, 0.2, 0.1, -0.4, 0.35)
    reduced = make_accelerations(params, "reduced")
    full = make_accelerations(params, "full")
    assert reduced(*state, 0.3, 0.2, 0.5, 0.5) == reduced(*state, 0.0, 0.0, 0.5, 0.5)
    assert full(*state, 0.3, 0.2, 0.5, 0.5) != full(*state, 0.0, 0.0, 0.5, 0.5)


def test_corrected_drift_and_gain_reproduce_reduced_model(symbolic_models):
    """Model-notes item 2: theta_dd of eqs 34-35 == f + g tau with the corrected f."""
    params = PARAMETER_SETS[0]
    _, sym_theta = symbolic_models["reduced_printed"]
    rng = random.Random(SEED + 1)
    for _ in range(RANDOM_STATES):
        phi_, theta_, phi_d, theta_d = (rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi),
                                        rng.uniform(-3, 3), rng.uniform(-6, 6))
        alpha_, tau = rng.uniform(-0.7, 0.7), rng.uniform(-2, 2)
        expected = sym_theta(*_params_tuple(params), phi_, theta_, phi_d, theta_d, alpha_, 0.0,
                             0.0, tau, tau)
        coded = drift(params, theta_, theta_d, alpha_) + input_gain(params, theta_) * tau
        _assert_close(coded, expected, "f + g tau")
        assert input_gain(params, theta_) > 0.0
