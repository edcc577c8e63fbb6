"""Derived forms of a function from one source: the same code object with other globals.

The plant kernels, the vector (numpy) controllers and the numba-compiled laws are copies of the
scalar functions whose module globals (``sin``, ``cos``, helper functions) are rebound, so the
arithmetic is written once (e.g. :mod:`pdsr_sim.kernels`, :mod:`pdsr_control.vector`).
"""

from __future__ import annotations

import types
from collections.abc import Callable
from typing import Any


def rebind(function: Callable, name: str, **bindings: Any) -> Callable:
    """A copy of ``function`` (same code object, defaults, closure and docstring) named
    ``name`` whose global names in ``bindings`` are replaced; the original is untouched."""
    scope = dict(function.__globals__)
    scope.update(bindings)
    copy = types.FunctionType(function.__code__, scope, name, function.__defaults__,
                              function.__closure__)
    copy.__qualname__ = name
    copy.__doc__ = function.__doc__
    return copy
