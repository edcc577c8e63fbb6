"""Scalar building blocks of the sliding mode laws (pure functions, ``math`` only).

- :func:`sig`: the paper's fractional power ``x^(p/q)`` with odd ``p, q``, read as the real
  odd root ``sign(x) |x|^(p/q)`` (docs/model-notes.md#fractional-powers).
- :func:`sig_rate`: ``d/dt sig(x, p/q) = (p/q) |x|^(p/q - 1) x_dot``, singular at ``x = 0`` for
  ``p < q``; regularised with ``max(|x|, eta)``.
- :func:`switch`: ``sign(x)`` or, with a boundary layer, ``sat(x / width)``.
- :func:`robust_inverse`: the singularity-robust inverse ``v = g (g^2 + tau)^-1 v_r``.
- :func:`saturate`: clamp to ``[low, high]``.
- :func:`implicit_step`: one backward-Euler step of ``x_dot = -a x - b sig(x)^p - c Sgn(x)``
  (the implicit discretization of a sliding-mode term, docs/implicit-discretization.md).
- :func:`signed_root`: the odd solution ``w`` of ``a w + b sig(w)^p = rhs``.
- :func:`sampled_error_acceleration`: the error acceleration of the sample-consistent surface
  (``implicit.sampled_surface``, docs/implicit-discretization.md).
- :func:`low_pass`, :func:`low_pass_coefficient`: the first-order discrete low-pass of the
  implicit laws' measurement filters (``implicit.*_filter_hz``).
"""

from __future__ import annotations

import math


def sig(x: float, exponent: float) -> float:
    """``sign(x) |x|^exponent`` (real odd root for ``exponent = p/q`` with odd ``p, q``).

    ``sig(-8, 1/3) = -2``; ``sig(0, e) = 0`` for ``e > 0``.
    """
    if x > 0.0:
        return x**exponent
    if x < 0.0:
        return -((-x) ** exponent)
    return 0.0


def sig_rate(x: float, x_dot: float, exponent: float, eta: float) -> float:
    """Regularised time derivative of ``sig(x, exponent)``.

    Exact value ``exponent |x|^(exponent - 1) x_dot``; for ``exponent < 1`` it diverges as
    ``x -> 0`` while ``x_dot != 0``. Here ``|x|`` is replaced by ``max(|x|, eta)``, so the
    factor is bounded by ``exponent eta^(exponent - 1)``.

    Args:
        x: the variable (e.g. ``s1`` [rad]).
        x_dot: its time derivative (e.g. ``s1_dot`` [rad/s]).
        exponent: ``p/q`` (> 0).
        eta: regularisation floor for ``|x|`` (> 0, same unit as ``x``).
    """
    magnitude = abs(x)
    if magnitude < eta:
        magnitude = eta
    return exponent * magnitude ** (exponent - 1.0) * x_dot


def switch(x: float, width: float) -> float:
    """``sign(x)`` for ``width == 0``; else the boundary layer ``sat(x / width)`` in ``[-1, 1]``."""
    if width > 0.0:
        ratio = x / width
        if ratio > 1.0:
            return 1.0
        if ratio < -1.0:
            return -1.0
        return ratio
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def robust_inverse(gain: float, tau: float, virtual_control: float) -> float:
    """Singularity-robust inverse ``v = g (g^2 + tau)^-1 v_r``.

    With it ``g v = v_r - tau (g^2 + tau)^-1 v_r``, because
    ``g^2 / (g^2 + tau) = 1 - tau / (g^2 + tau)``; the second term is part of the paper's
    compound disturbance. ``tau > 0`` keeps ``v`` bounded where ``g`` vanishes.

    Args:
        gain: input gain ``g`` [rad/s^2 per N m].
        tau: regularisation ``tau`` [(rad/s^2 per N m)^2], > 0.
        virtual_control: ``v_r`` [rad/s^2].

    Returns:
        the torque ``v`` [N m].
    """
    return gain * virtual_control / (gain * gain + tau)


def saturate(value: float, low: float, high: float) -> float:
    """Clamp ``value`` to ``[low, high]`` (``low <= high``)."""
    if value > high:
        return high
    if value < low:
        return low
    return value


def is_odd_positive(number: int) -> bool:
    """True for a positive odd integer (the exponents ``p_i, q_i`` of the paper)."""
    return (
        isinstance(number, int) and not isinstance(number, bool) and number > 0 and number % 2 == 1
    )


def check_odd_ratio(name_p: str, p: int, name_q: str, q: int) -> float:
    """Validate a paper exponent ``p/q`` (positive odd integers, ``p < q``) and return ``p/q``.

    Raises:
        ValueError: naming the offending parameter.
    """
    if not is_odd_positive(p):
        raise ValueError(f"parameter '{name_p}' must be a positive odd integer, got {p!r}")
    if not is_odd_positive(q):
        raise ValueError(f"parameter '{name_q}' must be a positive odd integer, got {q!r}")
    if p >= q:
        raise ValueError(f"parameters '{name_p}' < '{name_q}' required, got {p}/{q}")
    return p / q


IMPLICIT_MAX_ITERATIONS = 60
"""Cap of the Newton iterations of :func:`implicit_root` (convergence takes < 10; the cap
only guards against a non-finite input)."""
LOG_LARGEST_FLOAT = math.log(1.7976931348623157e308)
"""``ln`` of the largest float: ``x ** (1 / p)`` is finite while ``ln x < p`` times it."""
IMPLICIT_RELATIVE_TOLERANCE = 4e-16
"""Newton stops when its step is below this share of the root."""


def implicit_root(rhs: float, linear: float, fractional: float, exponent: float) -> float:
    """The root ``r >= 0`` of ``linear r + fractional r^exponent = rhs``.

    ``linear > 0``, ``fractional >= 0``, ``0 < exponent < 1``; 0 for ``rhs <= 0``. The left
    side is strictly increasing and concave in ``r``, so Newton started at a point left of the
    root increases monotonically to it and cannot overshoot; the start
    ``min(rhs / (2 linear), (rhs / (2 fractional))^(1/exponent))`` is left of the root (each
    term is at most ``rhs / 2`` there). Iterates are clamped to ``rhs / linear`` (an upper
    bound), so the result always lies in the bracket. A root below the smallest float is 0;
    a huge ``rhs`` (a diverged loop) gives a finite root, never an OverflowError.
    """
    if not rhs > 0.0:
        return 0.0
    upper = rhs / linear
    r = 0.5 * upper
    if fractional > 0.0:
        ratio = 0.5 * rhs / fractional
        if ratio == 0.0:  # the root is below the smallest float (rhs ~ 1e-300)
            return 0.0
        if math.log(ratio) < exponent * LOG_LARGEST_FLOAT:  # else the bound is not a float
            r = min(r, ratio ** (1.0 / exponent))
            if r == 0.0:
                return 0.0
    for _ in range(IMPLICIT_MAX_ITERATIONS):
        power = r**exponent
        residual = linear * r + fractional * power - rhs
        slope = linear + fractional * exponent * power / r
        step = residual / slope
        new = r - step
        if new > upper:
            new = upper
        if not new > r:  # converged: Newton from the left no longer moves right
            break
        converged = new - r <= IMPLICIT_RELATIVE_TOLERANCE * new
        r = new
        if converged:
            break
    return r


def implicit_step(
    y: float, period: float, linear: float, fractional: float, exponent: float,
    switching: float,
) -> tuple[float, float]:
    """One backward-Euler step of ``x_dot = -a x - b sig(x)^p - c Sgn(x)`` from ``y``.

    Solves the inclusion ``x = y - Ts (a x + b sig(x, p) + c Sgn(x))`` (unique solution):
    ``x = 0`` when ``|y| <= Ts c`` (the multiplier of ``Sgn`` is then ``y / (Ts c)``), else
    ``x = sign(y) r`` with ``(1 + Ts a) r + Ts b r^p = |y| - Ts c``.

    Args:
        y: the predicted value of the sliding variable (unit U).
        period: ``Ts`` [s], > 0.
        linear: ``a`` [1/s], >= 0.
        fractional: ``b`` [U^(1-p)/s], >= 0.
        exponent: ``p``, 0 < p < 1 (not used when ``fractional == 0``).
        switching: ``c`` [U/s], >= 0.

    Returns:
        ``(x, (x - y) / Ts)``: the next value [U] and the term's value [U/s], an element of
        ``-a x - b sig(x, p) - c Sgn(x)``; for ``a = b = 0`` it is ``-c sat(y / (Ts c))``.
    """
    band = period * switching
    magnitude = abs(y)
    if magnitude <= band:
        return 0.0, -y / period
    r = implicit_root(magnitude - band, 1.0 + period * linear, period * fractional, exponent)
    x = r if y > 0.0 else -r
    return x, (x - y) / period


def signed_root(rhs: float, linear: float, fractional: float, exponent: float) -> float:
    """The solution ``w`` of ``linear w + fractional sig(w, exponent) = rhs``.

    ``linear > 0``, ``fractional >= 0``, ``0 < exponent < 1``: the left side is odd and
    strictly increasing, so ``w`` is unique and has the sign of ``rhs``
    (:func:`implicit_root` of ``|rhs|``).
    """
    r = implicit_root(abs(rhs), linear, fractional, exponent)
    return r if rhs > 0.0 else -r


def sampled_error_acceleration(
    error: float, error_rate: float, observer_next: float, surface_next: float,
    alpha1: float, beta1: float, exponent: float, period: float,
) -> float:
    """Error acceleration [rad/s^2] to hold over the period so that the sampled surface lands
    on ``surface_next`` (the implicit reaching-law value of ``s2``).

    With the acceleration ``A`` held over ``[t_n, t_n + Ts]`` the error moves exactly as
    ``e+ = e + Ts e' + Ts^2 A / 2``, ``e'+ = e' + Ts A``; ``A`` solves
    ``e'+ + alpha1 e+ + beta1 sig(e+, exponent) + x = surface_next`` with ``x`` the observer
    variable's implicit next value. In ``w = e+`` that is
    ``(2 / Ts + alpha1) w + beta1 sig(w) = surface_next - x + e' + 2 e / Ts``
    (:func:`signed_root`, one monotone solve). Derivation: docs/implicit-discretization.md.

    Args:
        error: ``e = s1 = theta - reference`` [rad].
        error_rate: ``e' = theta_dot - reference_dot`` [rad/s].
        observer_next: the observer variable's implicit next value ``x`` [rad/s].
        surface_next: the implicit reaching-law value ``x2`` of ``s2`` [rad/s].
        alpha1: linear surface gain [1/s], > 0.
        beta1: fractional surface gain, >= 0.
        exponent: ``p1/q1`` in ``(0, 1)``.
        period: ``Ts`` [s], > 0.
    """
    next_error = signed_root(
        surface_next - observer_next + error_rate + 2.0 * error / period,
        2.0 / period + alpha1, beta1, exponent)
    return 2.0 * (next_error - error - period * error_rate) / (period * period)


def low_pass_coefficient(cutoff_hz: float, period: float) -> float:
    """Pole ``a = exp(-2 pi f Ts)`` of the sampled first-order lag with cutoff ``f`` [Hz] at
    the period ``Ts`` [s]: in ``(0, 1)`` for every ``f, Ts > 0`` (stable at any rate)."""
    return math.exp(-2.0 * math.pi * cutoff_hz * period)


def low_pass(previous, value, coefficient):
    """One step of the first-order low-pass ``y_n = a y_{n-1} + (1 - a) x_n``, computed as
    ``x_n + a (y_{n-1} - x_n)`` (a constant input is kept exactly: DC gain 1).

    ``previous`` is ``y_{n-1}``, ``value`` is ``x_n`` (any unit; floats or numpy arrays),
    ``coefficient`` is the pole ``a`` (:func:`low_pass_coefficient`). From ``y_0 = 0`` with
    ``x = 1`` the output is ``1 - a^n``.
    """
    return value + coefficient * (previous - value)

