"""Factory and run-time reconfiguration of the controllers (ROS-free)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pdsr_control.controller_base import Controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.smc import SmcController
from pdsr_control.tsmc import TsmcController

__all__ = ["ControllerConfig", "apply_config", "make_controller", "update_parameters"]


def make_controller(config: ControllerConfig) -> Controller:
    """The controller selected by ``config.controller`` (``"tsmc"`` or ``"smc"``)."""
    if config.controller == "tsmc":
        return TsmcController(
            config.model,
            config.tsmc,
            config.limits,
            config.control_period,
            config.boundary_width,
            config.position_hold,
            config.discretization,
            config.delay_compensation,
        )
    if config.controller == "smc":
        return SmcController(
            config.model,
            config.smc,
            config.limits,
            config.control_period,
            config.boundary_width,
            config.position_hold,
            config.discretization,
        )
    raise ValueError(f"unknown controller {config.controller!r}")


def apply_config(controller: Controller, config: ControllerConfig) -> None:
    """Give a running controller new model, gains, limits and options; its state is kept.

    ``config.controller``, ``config.control_rate_hz`` and ``config.discretization`` must not
    differ from the ones the controller was made with (make a new controller for that).
    """
    if config.controller != controller.name:
        raise ValueError(
            f"parameter 'controller' cannot change at run time ({controller.name!r} running)"
        )
    if config.discretization != controller.discretization:  # type: ignore[attr-defined]
        raise ValueError("parameters 'discretization' and 'implicit.*' cannot change at run "
                         "time")
    gains = config.tsmc if config.controller == "tsmc" else config.smc
    controller.configure(  # type: ignore[attr-defined]
        config.model, gains, config.limits, config.boundary_width, config.position_hold
    )


def update_parameters(
    controller: Controller, config: ControllerConfig, changes: Mapping[str, Any]
) -> ControllerConfig:
    """Validate ``changes`` against ``config``, apply them to ``controller``, return the new config.

    Raises ``ValueError`` (naming the parameter) and leaves the controller untouched when any
    change is refused, e.g. a negative gain.
    """
    new_config = config.with_parameters(changes)
    if new_config.control_rate_hz != config.control_rate_hz:
        raise ValueError("parameter 'control_rate_hz' cannot change at run time")
    apply_config(controller, new_config)
    return new_config
