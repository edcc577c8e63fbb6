"""The implicit (backward-Euler) step of a sliding-mode term against brute force and limits."""

import itertools
import math
import random

import numpy as np
import pytest
from pdsr_control.sliding import implicit_root, implicit_step, sig

from pdsr_control import vector


def bisection_root(rhs, linear, fractional, exponent, iterations=2000):
    """Plain bisection of ``linear r + fractional r^p = rhs`` on [0, rhs / linear]: slow, but
    it only uses the sign of the residual, so it cannot share a bug with Newton."""
    low, high = 0.0, rhs / linear
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if linear * middle + fractional * middle**exponent - rhs > 0.0:
            high = middle
        else:
            low = middle
    return 0.5 * (low + high)


CASES = [
    # (Ts [s], a [1/s], b, p, c)
    (1e-3, 1000.0, 0.8, 7 / 9, 10.0),  # the observer at 1 kHz (c = gamma, |f| = 0)
    (1e-2, 1000.0, 0.8, 7 / 9, 125.0),  # the observer at 100 Hz, c = gamma + |f|
    (4e-3, 100.0, 0.6, 3 / 5, 0.0),  # the reaching law at 250 Hz (no Sgn term)
    (1e-3, 0.0, 5.0, 3 / 5, 0.0),  # fractional term alone
    (0.5, 0.0, 0.0, 3 / 5, 2.0),  # projection alone
]


@pytest.mark.parametrize(("period", "a", "b", "p", "c"), CASES)
def test_root_equals_bisection(period, a, b, p, c):
    rng = random.Random(11)
    for _ in range(200):
        rhs = 10.0 ** rng.uniform(-12, 3)
        newton = implicit_root(rhs, 1.0 + period * a, period * b, p)
        brute = bisection_root(rhs, 1.0 + period * a, period * b, p)
        assert newton == pytest.approx(brute, rel=1e-13, abs=0.0)


@pytest.mark.parametrize(("period", "a", "b", "p", "c"), CASES)
def test_step_solves_the_inclusion(period, a, b, p, c):
    # x = y - Ts (a x + b sig(x)^p + c Sgn(x)): for x != 0 the residual vanishes with
    # Sgn(x) = sign(x); for x = 0 the multiplier y / (Ts c) lies in [-1, 1].
    for y in np.linspace(-3.0, 3.0, 601):
        x, term = implicit_step(float(y), period, a, b, p, c)
        assert term == pytest.approx((x - y) / period, rel=1e-15, abs=1e-300)
        if x == 0.0:
            assert abs(y) <= period * c
        else:
            assert math.copysign(1.0, x) == math.copysign(1.0, y)
            residual = x - y + period * (a * x + b * sig(x, p) + c * math.copysign(1.0, x))
            assert abs(residual) <= 1e-14 * max(1.0, abs(y))


@pytest.mark.parametrize(("period", "a", "b", "p", "c"), CASES)
def test_monotone_in_y(period, a, b, p, c):
    # x(y) is nondecreasing, the term's value (x - y)/Ts nonincreasing (a dense grid over
    # both signs, through the projection band).
    grid = np.linspace(-1.0, 1.0, 20001)
    xs, terms = zip(*(implicit_step(float(y), period, a, b, p, c) for y in grid), strict=True)
    assert all(later >= earlier for earlier, later in itertools.pairwise(xs))
    assert all(later <= earlier * (1 - 1e-15) + 1e-12 for earlier, later
               in itertools.pairwise(terms))


def test_exact_projection_band():
    period, c = 1e-3, 10.0  # band Ts c = 0.01
    band = period * c
    for y in (0.0, 0.5 * band, band, -band, -0.999 * band):
        x, term = implicit_step(y, period, 1000.0, 0.8, 7 / 9, c)
        assert x == 0.0  # exactly zero, not a small number
        assert term == -y / period  # the equivalent value, |term| <= c
    x, _ = implicit_step(band * (1 + 1e-9), period, 1000.0, 0.8, 7 / 9, c)
    assert x > 0.0
    x, _ = implicit_step(-band * (1 + 1e-9), period, 1000.0, 0.8, 7 / 9, c)
    assert x < 0.0


@pytest.mark.parametrize("c", [0.5, 10.0, 1e4])
def test_projection_alone_is_a_saturation(c):
    # a = b = 0: the term is -c sat(y / (Ts c)), a boundary layer of width Ts c picked by
    # the period, not by hand.
    period = 2e-3
    for y in np.linspace(-5 * period * c, 5 * period * c, 1001):
        _, term = implicit_step(float(y), period, 0.0, 0.0, 0.5, c)
        expected = -c * max(-1.0, min(1.0, y / (period * c)))
        assert term == pytest.approx(expected, rel=1e-12, abs=1e-12 * c)


def test_no_switching_term_has_no_band():
    # c = 0: x = 0 only for y = 0 and x has the sign of y, even for tiny y.
    assert implicit_step(0.0, 1e-3, 100.0, 0.6, 0.6, 0.0) == (0.0, 0.0)
    x, _ = implicit_step(1e-30, 1e-3, 100.0, 0.6, 0.6, 0.0)
    assert x > 0.0
    # (the root of 1.1 r + 6e-4 r^0.6 = 1e-300 is below the smallest float: 0, not an error)
    assert implicit_step(1e-300, 1e-3, 100.0, 0.6, 0.6, 0.0)[0] == 0.0


def test_large_linear_gain_is_a_contraction():
    # k Ts = 10 (k = 1000 at 100 Hz): the explicit step y - Ts k y = -9 y would diverge;
    # the implicit one gives |x| <= |y| / (1 + k Ts).
    for y in (1e-6, 1e-2, 1.0, 100.0):
        x, _ = implicit_step(y, 1e-2, 1000.0, 0.8, 7 / 9, 0.0)
        assert 0.0 < x <= y / 11.0


def test_vector_step_equals_scalar_step():
    rng = np.random.default_rng(3)
    y = np.concatenate([rng.normal(0.0, 0.05, 500), [0.0, 0.01, -0.01, 1e-30, 1e-300]])
    switching = np.abs(rng.normal(10.0, 3.0, y.size))
    for period, a, b, p in ((1e-3, 1000.0, 0.8, 7 / 9), (1e-2, 100.0, 0.6, 3 / 5),
                            (4e-3, 0.0, 0.0, 0.5)):
        x_vec, term_vec = vector.implicit_step(y, period, a, b, p, switching)
        for i in range(y.size):
            x, term = implicit_step(float(y[i]), period, a, b, p, float(switching[i]))
            # numpy's power may differ from libm's by one ulp
            assert x_vec[i] == pytest.approx(x, rel=1e-14, abs=0.0)
            assert term_vec[i] == pytest.approx(term, rel=1e-10, abs=1e-12)


def test_a_huge_right_side_gives_a_finite_root_not_an_overflow():
    # (rhs / (2 b))^(1/p) is beyond the floats for rhs ~ 1e300 and p = 0.6: a diverged loop
    # must still get a number (the bracket's bound), not an OverflowError in the node
    r = implicit_root(1e300, 1.0, 0.6, 0.6)
    assert math.isfinite(r) and 1.0 * r + 0.6 * r**0.6 == pytest.approx(1e300, rel=1e-12)
    x, term = implicit_step(-1e300, 0.02, 100.0, 0.6, 0.6, 0.0)
    assert x == pytest.approx(-1e300 / 3.0, rel=1e-12) and math.isfinite(term)
