"""Array forms of the control laws: the same source as the scalar controllers, over N runs.

:class:`VectorTsmcController` and :class:`VectorSmcController` run the code objects of
``TsmcController.update`` / ``SmcController.update`` (and of ``tsmc_law``/
``tsmc_implicit_law``/``smc_law``/``smc_implicit_law``, ``drift``, ``input_gain``,
``equilibrium_reference``, ``PositionHold.shape``) with their globals rebound to numpy
equivalents of the scalar helpers: ``math.*`` -> numpy ufuncs, ``sig``/``sig_rate``/
``switch``/``saturate``/``implicit_step``/``delayed_disturbance``/``filter_disturbance``/
``estimate_velocity``/``applied_torque_offset`` -> elementwise versions with the same
arithmetic. Each measurement field may be an array over runs; the controller's model and gains
are shared by all runs. The scalar path (the node's) is untouched and pays nothing for this.

The implicit TSMC keeps this sample's ``theta_dot`` array for the next update: a caller must
not modify a measurement's arrays in place afterwards (pass copies).

numpy's ``sin``/``cos`` give the same bits as ``math``'s, but its ``power`` and ``arcsin`` may
differ from libm's by one ulp, so a vector run equals the scalar run to rounding, not bit for
bit (the tests bound the difference).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numpy as np
from pdsr_common.rebinding import rebind

from pdsr_control import controller_base, controller_model, position_hold, sliding, smc, tsmc

SCALAR_ONLY = ("delay_compensation.periods != 0 runs in the scalar controller only (tsmc_node, "
               "pdsr_offline without --batch/--sweep)")
"""Why a batch refuses delay compensation."""

_NP_MATH = types.SimpleNamespace(sin=np.sin, cos=np.cos, asin=np.arcsin, sqrt=np.sqrt,
                                 degrees=np.degrees, isfinite=np.isfinite)


def _rebind(function: Callable, **bindings: Any) -> Callable:
    """The vector form of ``function``: its globals in ``bindings`` replaced."""
    return rebind(function, function.__qualname__ + "_vector", **bindings)


def sig(x, exponent):
    """Elementwise :func:`pdsr_control.sliding.sig`: ``sign(x) |x|^exponent``."""
    return np.sign(x) * np.abs(x) ** exponent


def sig_rate(x, x_dot, exponent, eta):
    """Elementwise :func:`pdsr_control.sliding.sig_rate`."""
    return exponent * np.maximum(np.abs(x), eta) ** (exponent - 1.0) * x_dot


def switch(x, width):
    """Elementwise :func:`pdsr_control.sliding.switch`."""
    if width > 0.0:
        return np.clip(x / width, -1.0, 1.0)
    return np.sign(x)


def saturate(value, low, high):
    """Elementwise :func:`pdsr_control.sliding.saturate`."""
    return np.minimum(np.maximum(value, low), high)


def implicit_root(rhs, linear, fractional, exponent):
    """Elementwise :func:`pdsr_control.sliding.implicit_root` (same iteration; an element
    stops where the scalar loop would stop, so each element takes the scalar path)."""
    rhs = np.asarray(rhs, dtype=float)
    positive = rhs > 0.0
    safe_rhs = np.where(positive, rhs, 1.0)
    linear = np.broadcast_to(linear, rhs.shape)
    upper = safe_rhs / linear
    r = 0.5 * upper
    fractional = np.broadcast_to(np.asarray(fractional, dtype=float), rhs.shape)
    has_fraction = fractional > 0.0
    if np.any(has_fraction):
        with np.errstate(divide="ignore"):
            bound = (0.5 * safe_rhs / np.where(has_fraction, fractional, 1.0)) ** (1.0 / exponent)
        r = np.where(has_fraction, np.minimum(r, bound), r)
    positive &= r > 0.0  # a root below the smallest float is 0, as in the scalar form
    r = np.where(positive, r, 1.0)
    active = positive.copy()
    for _ in range(sliding.IMPLICIT_MAX_ITERATIONS):
        if not active.any():
            break
        power = r**exponent
        residual = linear * r + fractional * power - safe_rhs
        slope = linear + fractional * exponent * power / r
        new = np.minimum(r - residual / slope, upper)
        moves = active & (new > r)
        converged = new - r <= sliding.IMPLICIT_RELATIVE_TOLERANCE * new
        r = np.where(moves, new, r)
        active = moves & ~converged
    return np.where(positive, r, 0.0)


def implicit_step(y, period, linear, fractional, exponent, switching):
    """Elementwise :func:`pdsr_control.sliding.implicit_step`."""
    y = np.asarray(y, dtype=float)
    band = period * switching
    magnitude = np.abs(y)
    r = implicit_root(magnitude - band, 1.0 + period * linear, period * fractional, exponent)
    x = np.where(magnitude <= band, 0.0, np.where(y > 0.0, r, -r))
    return x, (x - y) / period


def signed_root(rhs, linear, fractional, exponent):
    """Elementwise :func:`pdsr_control.sliding.signed_root`."""
    r = implicit_root(np.abs(rhs), linear, fractional, exponent)
    return np.where(rhs > 0.0, r, -r)


sampled_error_acceleration = _rebind(sliding.sampled_error_acceleration,
                                     signed_root=signed_root)
"""Elementwise :func:`pdsr_control.sliding.sampled_error_acceleration` (the same source)."""


def delayed_disturbance(theta_dot, previous_theta_dot, previous_drift, previous_gain,
                        applied_torque, period):
    """Elementwise :func:`pdsr_control.tsmc.delayed_disturbance` (validity per run)."""
    reported = np.isfinite(applied_torque)
    value = ((theta_dot - previous_theta_dot) / period - previous_drift
             - previous_gain * np.where(reported, applied_torque, 0.0))
    return np.where(reported, value, 0.0), reported


def filter_disturbance(state, raw, raw_valid, coefficient):
    """Elementwise :func:`pdsr_control.tsmc.filter_disturbance` (per run: NaN = no state;
    the filter step itself is :func:`pdsr_control.sliding.low_pass`, shared)."""
    empty = np.isnan(state)
    stepped = np.where(empty, raw, sliding.low_pass(np.where(empty, 0.0, state), raw, coefficient))
    state = np.where(raw_valid, stepped, state)
    valid = ~np.isnan(state)
    return state, np.where(valid, state, 0.0), valid


def estimate_velocity(theta_dot, previous_estimate, previous_drift, previous_gain,
                      previous_disturbance, previous_valid, applied_torque, period,
                      coefficient):
    """Elementwise :func:`pdsr_control.tsmc.estimate_velocity` (per run: the measured rate
    where the previous estimate is not valid or the torque is not reported)."""
    usable = np.isfinite(applied_torque) & previous_valid
    predicted = previous_estimate + period * (
        previous_drift + previous_gain * np.where(usable, applied_torque, 0.0)
        + previous_disturbance)
    return np.where(usable, sliding.low_pass(predicted, theta_dot, coefficient), theta_dot)


def applied_torque_offset(applied_torque, commanded_torque, previous_gain, period):
    """Elementwise :func:`pdsr_control.tsmc.applied_torque_offset` (0 where not reported)."""
    reported = np.isfinite(applied_torque)
    return np.where(reported, period * previous_gain
                    * (np.where(reported, applied_torque, 0.0) - commanded_torque), 0.0)


def _any_below(value, limit) -> bool:
    return bool(np.any(value < limit))


_HELPERS = {"sig": sig, "sig_rate": sig_rate, "switch": switch, "saturate": saturate,
            "implicit_step": implicit_step, "delayed_disturbance": delayed_disturbance,
            "filter_disturbance": filter_disturbance, "estimate_velocity": estimate_velocity,
            "applied_torque_offset": applied_torque_offset,
            "sampled_error_acceleration": sampled_error_acceleration}
_MODEL = {
    "drift": _rebind(controller_model.drift, math=_NP_MATH),
    "input_gain": _rebind(controller_model.input_gain, math=_NP_MATH),
    "equilibrium_reference": _rebind(
        controller_model.equilibrium_reference, math=_NP_MATH, _any_below=_any_below,
        equilibrium_terms=_rebind(controller_model.equilibrium_terms, math=_NP_MATH)),
}
_LAW = {**_HELPERS, **_MODEL,
        "tsmc_law": _rebind(tsmc.tsmc_law, **_HELPERS),
        "tsmc_implicit_law": _rebind(tsmc.tsmc_implicit_law, **_HELPERS),
        "smc_law": _rebind(smc.smc_law, **_HELPERS),
        "smc_implicit_law": _rebind(smc.smc_implicit_law, **_HELPERS)}


class _VectorPositionHold(position_hold.PositionHold):
    shape = _rebind(position_hold.PositionHold.shape, saturate=saturate)


class VectorTsmcController(tsmc.TsmcController):
    """:class:`pdsr_control.tsmc.TsmcController` over arrays of runs (same update source)."""

    update = _rebind(tsmc.TsmcController.update, **_LAW)
    _reference = _rebind(controller_base.SlidingModeController._reference, **_LAW)
    _update_implicit = _rebind(tsmc.TsmcController._update_implicit, **_LAW)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hold.__class__ = _VectorPositionHold


class VectorSmcController(smc.SmcController):
    """:class:`pdsr_control.smc.SmcController` over arrays of runs (same update source)."""

    update = _rebind(smc.SmcController.update, **_LAW)
    _reference = _rebind(controller_base.SlidingModeController._reference, **_LAW)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hold.__class__ = _VectorPositionHold


def make_vector_controller(config) -> tsmc.TsmcController | smc.SmcController:
    """The vector form of the controller ``config`` selects (like ``make_controller``);
    ValueError for ``delay_compensation`` (scalar controller only)."""
    if config.delay_compensation.enabled:
        raise ValueError(SCALAR_ONLY)
    cls = {"tsmc": VectorTsmcController, "smc": VectorSmcController}[config.controller]
    gains = config.tsmc if config.controller == "tsmc" else config.smc
    return cls(config.model, gains, config.limits, config.control_period, config.boundary_width,
               config.position_hold, config.discretization)
