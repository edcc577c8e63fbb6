"""Array forms of the control laws: the same source as the scalar controllers, over N runs.

:class:`VectorTsmcController` and :class:`VectorSmcController` run the code objects of
``TsmcController.update`` / ``SmcController.update`` (and of ``tsmc_law``/``smc_law``,
``drift``, ``input_gain``, ``equilibrium_reference``, ``PositionHold.shape``) with their globals
rebound to numpy equivalents of the scalar helpers: ``math.*`` -> numpy ufuncs,
``sig``/``sig_rate``/``switch``/``saturate`` -> elementwise versions with the same arithmetic.
Each measurement field may be an array over runs; the controller's model and gains are shared
by all runs. The scalar path (the node's) is untouched and pays nothing for this.

numpy's ``sin``/``cos`` give the same bits as ``math``'s, but its ``power`` and ``arcsin`` may
differ from libm's by one ulp, so a vector run equals the scalar run to rounding, not bit for
bit (the tests bound the difference).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any

import numpy as np

from pdsr_control import controller_model, position_hold, smc, tsmc

_NP_MATH = types.SimpleNamespace(sin=np.sin, cos=np.cos, asin=np.arcsin, sqrt=np.sqrt,
                                 degrees=np.degrees, isfinite=np.isfinite)


def _rebind(function: Callable, **bindings: Any) -> Callable:
    scope = dict(function.__globals__)
    scope.update(bindings)
    copy = types.FunctionType(function.__code__, scope, function.__name__,
                              function.__defaults__, function.__closure__)
    copy.__qualname__ = function.__qualname__ + "_vector"
    copy.__doc__ = function.__doc__
    return copy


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


def _any_below(value, limit) -> bool:
    return bool(np.any(value < limit))


_HELPERS = {"sig": sig, "sig_rate": sig_rate, "switch": switch, "saturate": saturate}
_MODEL = {
    "drift": _rebind(controller_model.drift, math=_NP_MATH),
    "input_gain": _rebind(controller_model.input_gain, math=_NP_MATH),
    "equilibrium_reference": _rebind(
        controller_model.equilibrium_reference, math=_NP_MATH, _any_below=_any_below,
        equilibrium_terms=_rebind(controller_model.equilibrium_terms, math=_NP_MATH)),
}
_LAW = {**_HELPERS, **_MODEL,
        "tsmc_law": _rebind(tsmc.tsmc_law, **_HELPERS),
        "smc_law": _rebind(smc.smc_law, **_HELPERS)}


class _VectorPositionHold(position_hold.PositionHold):
    shape = _rebind(position_hold.PositionHold.shape, saturate=saturate)


class VectorTsmcController(tsmc.TsmcController):
    """:class:`pdsr_control.tsmc.TsmcController` over arrays of runs (same update source)."""

    update = _rebind(tsmc.TsmcController.update, **_LAW)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hold.__class__ = _VectorPositionHold


class VectorSmcController(smc.SmcController):
    """:class:`pdsr_control.smc.SmcController` over arrays of runs (same update source)."""

    update = _rebind(smc.SmcController.update, **_LAW)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._hold.__class__ = _VectorPositionHold


def make_vector_controller(config) -> tsmc.TsmcController | smc.SmcController:
    """The vector form of the controller ``config`` selects (like ``make_controller``)."""
    cls = {"tsmc": VectorTsmcController, "smc": VectorSmcController}[config.controller]
    gains = config.tsmc if config.controller == "tsmc" else config.smc
    return cls(config.model, gains, config.limits, config.control_period, config.boundary_width,
               config.position_hold)
