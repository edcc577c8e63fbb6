"""Scalar building blocks of the sliding mode laws (pure functions, ``math`` only).

- :func:`sig`: the paper's fractional power ``x^(p/q)`` with odd ``p, q``, read as the real
  odd root ``sign(x) |x|^(p/q)`` (model-notes item 6).
- :func:`sig_rate`: ``d/dt sig(x, p/q) = (p/q) |x|^(p/q - 1) x_dot``, singular at ``x = 0`` for
  ``p < q``; regularised with ``max(|x|, eta)``.
- :func:`switch`: ``sign(x)`` or, with a boundary layer, ``sat(x / width)``.
- :func:`robust_inverse`: the singularity-robust inverse ``v = g (g^2 + tau)^-1 v_r``.
- :func:`saturate`: clamp to ``[low, high]``.
"""

from __future__ import annotations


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
