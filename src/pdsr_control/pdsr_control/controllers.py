"""Factory and run-time reconfiguration of the controllers (ROS-free)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pdsr_control.controller_base import Controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.plugins import ignored_parameters, load_plugin

__all__ = ["ControllerConfig", "apply_config", "make_controller", "update_parameters"]


def make_controller(config: ControllerConfig) -> Controller:
    """The controller selected by ``config.controller`` (a registered name:
    :mod:`pdsr_control.plugins`)."""
    return load_plugin(config.controller).make(config, config.gains)


def apply_config(controller: Controller, config: ControllerConfig) -> None:
    """Give a running controller new model, gains, limits and options; its state is kept.

    ``config.controller``, ``config.control_rate_hz`` and ``config.discretization`` must not
    differ from the ones the controller was made with (make a new controller for that).
    """
    if config.controller != controller.name:
        raise ValueError(
            f"parameter 'controller' cannot change at run time ({controller.name!r} running)"
        )
    plugin = load_plugin(config.controller)
    if plugin.configure is not None:
        plugin.configure(controller, config, config.gains)
    elif hasattr(controller, "configure"):
        controller.configure(config, config.gains)
    else:
        raise ValueError(f"controller {controller.name!r} takes no parameter changes at run "
                         "time")


def update_parameters(
    controller: Controller, config: ControllerConfig, changes: Mapping[str, Any]
) -> ControllerConfig:
    """Validate ``changes`` against ``config``, apply them to ``controller``, return the new config.

    Raises ``ValueError`` (naming the parameter) and leaves the controller untouched when any
    change is refused, e.g. a negative gain, or a gain of a law that is not running (which
    would be stored and never read: ``tsmc.k`` on an SMC node).
    """
    ignored = ignored_parameters(config, changes)
    if ignored:
        names = ", ".join(f"'{name}'" for name in ignored)
        raise ValueError(f"parameter {names} is not read by the running {config.controller!r} "
                         "controller (the law is fixed at start: set its own gains)")
    new_config = config.with_parameters(changes)
    if new_config.control_rate_hz != config.control_rate_hz:
        raise ValueError("parameter 'control_rate_hz' cannot change at run time")
    apply_config(controller, new_config)
    return new_config
