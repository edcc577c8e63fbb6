"""Hand-checked cases of the scalar building blocks (fractional powers, regularisation, ...)."""

import math

import pytest
from pdsr_control.sliding import (
    check_odd_ratio,
    robust_inverse,
    saturate,
    sig,
    sig_rate,
    switch,
)


@pytest.mark.parametrize(
    ("x", "exponent", "expected"),
    [
        (-8.0, 1 / 3, -2.0),  # real cube root of -8
        (8.0, 1 / 3, 2.0),
        (-32.0, 3 / 5, -8.0),  # (-32)^(3/5) = ((-32)^(1/5))^3 = (-2)^3
        (32.0, 3 / 5, 8.0),
        (-1.0, 7 / 9, -1.0),
        (0.0, 3 / 5, 0.0),
        (-(2.0**9), 7 / 9, -(2.0**7)),
    ],
)
def test_fractional_power_is_the_real_odd_root(x, exponent, expected):
    assert sig(x, exponent) == pytest.approx(expected, rel=1e-12)


def test_fractional_power_of_negative_number_is_not_complex():
    # Python's (-8) ** (1/3) is complex; sig must give the real odd root.
    assert isinstance(sig(-8.0, 1 / 3), float)


def test_singular_derivative_term_is_regularised_at_zero():
    # exact term 0.6 |s1|^-0.4 s1_dot is infinite at s1 = 0; with eta = 1e-6 it is
    # 0.6 * (1e-6)^-0.4 = 0.6 * 10^2.4 = 150.7132 (times s1_dot = 1)
    assert sig_rate(0.0, 1.0, 3 / 5, 1e-6) == pytest.approx(0.6 * 10**2.4, rel=1e-12)
    assert sig_rate(0.0, 1.0, 3 / 5, 1e-6) == pytest.approx(150.7132, rel=1e-6)
    assert sig_rate(-1e-9, 2.0, 3 / 5, 1e-6) == pytest.approx(2 * 150.7132, rel=1e-6)


def test_derivative_term_is_exact_outside_the_regularisation():
    # 0.6 * (1e-3)^-0.4 * 1 = 0.6 * 10^1.2 = 9.50936
    assert sig_rate(1e-3, 1.0, 3 / 5, 1e-6) == pytest.approx(9.50936, rel=1e-5)
    assert sig_rate(-1e-3, 1.0, 3 / 5, 1e-6) == pytest.approx(9.50936, rel=1e-5)
    # it is the time derivative of sig: compare with a finite difference along x = t
    h = 1e-7
    numeric = (sig(0.2 + h, 3 / 5) - sig(0.2 - h, 3 / 5)) / (2 * h)
    assert sig_rate(0.2, 1.0, 3 / 5, 1e-6) == pytest.approx(numeric, rel=1e-7)


def test_switch_sign_and_boundary_layer():
    assert switch(2.0, 0.0) == 1.0
    assert switch(-1e-12, 0.0) == -1.0
    assert switch(0.0, 0.0) == 0.0
    assert switch(0.05, 0.1) == pytest.approx(0.5)
    assert switch(-0.3, 0.1) == -1.0
    assert switch(0.3, 0.1) == 1.0


def test_saturation():
    assert saturate(2.0, -1.0, 1.5) == 1.5
    assert saturate(-3.0, -1.0, 1.5) == -1.0
    assert saturate(0.3, -1.0, 1.5) == 0.3
    assert saturate(1.5, -1.0, 1.5) == 1.5


@pytest.mark.parametrize("gain", [0.0, 1e-3, 0.1, 2.0, 150.0])
def test_singularity_robust_inverse_identity(gain):
    tau = 0.01
    virtual_control = 4.01
    v = robust_inverse(gain, tau, virtual_control)
    # g v = g^2 / (g^2 + tau) v_r = (1 - tau / (g^2 + tau)) v_r
    assert gain * v == pytest.approx((1 - tau / (gain**2 + tau)) * virtual_control, abs=1e-12)
    assert math.isfinite(v)


def test_singularity_robust_inverse_hand_values():
    assert robust_inverse(2.0, 0.01, 4.01) == pytest.approx(2.0)  # 2 * 4.01 / 4.01
    assert robust_inverse(0.0, 0.01, 100.0) == 0.0  # bounded where g vanishes
    assert robust_inverse(0.1, 0.01, 1.0) == pytest.approx(5.0)  # 0.1 / 0.02


@pytest.mark.parametrize(("p", "q"), [(2, 5), (3, 4), (5, 3), (3, 3), (-3, 5), (0, 5)])
def test_exponents_must_be_odd_and_proper(p, q):
    with pytest.raises(ValueError, match="tsmc"):
        check_odd_ratio("tsmc.p1", p, "tsmc.q1", q)


def test_valid_exponent():
    assert check_odd_ratio("tsmc.p1", 3, "tsmc.q1", 5) == 0.6
    assert check_odd_ratio("tsmc.p1", 1, "tsmc.q1", 3) == 1 / 3  # 1 is the smallest odd


def test_implicit_root_of_no_right_side_is_zero():
    from pdsr_control.sliding import implicit_root

    # linear r + fractional r^p = rhs has the root 0 for rhs = 0; rhs < 0 has none >= 0: 0
    for rhs in (0.0, -1.0, -1e-300):
        assert implicit_root(rhs, 2.0, 1.0, 0.5) == 0.0
    # rhs = 3, linear 2, fractional 1, p = 1/2 (odd root exponent not needed here):
    # 2 r + sqrt(r) = 3 -> r = 1 exactly
    assert implicit_root(3.0, 2.0, 1.0, 0.5) == pytest.approx(1.0, rel=1e-15)
