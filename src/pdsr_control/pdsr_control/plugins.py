"""Controllers as plug-ins: the entry-point group ``pdsr_control.controllers`` (ROS-free).

A package adds a control law by registering a :class:`ControllerPlugin` in its setup.py::

    entry_points={
        "pdsr_control.controllers": ["pd_example = pdsr_pd_controller.pd:PLUGIN"],
        "pdsr.parameters": ["pd_example = pdsr_pd_controller.pd:PARAMETER_SPECS"],
    }

``controller: NAME`` then selects it in tsmc_node, the container, ``pdsr_offline`` and
``--batch``. The TSMC and the SMC are registered the same way (pdsr_control's setup.py). The
interface, the rules and a worked example: docs/controllers.md.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

from pdsr_common.parameter_registry import known_parameters
from pdsr_common.parameter_schema import specs_of

from pdsr_control.controller_base import Controller
from pdsr_control.smc import SmcController, SmcGains
from pdsr_control.tsmc import TsmcController, TsmcGains

ENTRY_POINT_GROUP = "pdsr_control.controllers"
BUILT_IN = ("tsmc", "smc")
"""The paper's law and its baseline: listed first, ``tsmc`` is the default."""
OPTIONS = ("discretization", "boundary_layer.width", "position_hold.enabled",
           "delay_compensation.periods")
"""Options of ``ControllerConfig`` that a law must implement to accept a non-default value."""


@dataclass(frozen=True)
class ControllerPlugin:
    """One registered control law.

    Attributes:
        name: the ``controller`` value that selects it (= the entry point's name and the
            ``name`` of the controllers it makes).
        config_class: its gains, a config dataclass of :mod:`pdsr_common.parameter_schema`
            (``PARAMETER_PREFIX`` + ``parameter()`` fields).
        make: ``make(config, gains) -> Controller`` (``config``: the
            :class:`pdsr_control.parameters.ControllerConfig` of the run: model, limits,
            control period, ...; ``gains``: a ``config_class`` instance).
        configure: ``configure(controller, config, gains)``: run-time changes of the
            parameters marked ``read_only=False``, keeping the law's state; None: the
            controller's ``configure(config, gains)`` method if it has one, else refused.
        make_vector: ``make_vector(config, gains)``: one controller whose ``update`` takes
            measurements whose fields are arrays over runs (batch studies); None: a batch
            runs one scalar controller per run (:class:`ScalarPerRun`).
        options: the :data:`OPTIONS` the law implements; any other set to a non-default
            value is refused at start.
    """

    name: str
    config_class: type
    make: Callable[[Any, Any], Controller]
    configure: Callable[[Controller, Any, Any], None] | None = None
    make_vector: Callable[[Any, Any], Any] | None = None
    options: frozenset[str] = field(default_factory=frozenset)

    @property
    def parameter_names(self) -> frozenset[str]:
        """The names of its own parameters."""
        return frozenset(spec.name for spec in specs_of(self.config_class))


@functools.cache
def controller_names() -> tuple[str, ...]:
    """The registered names: ``tsmc``, ``smc``, then the others sorted (entry points are not
    loaded)."""
    names = {point.name for point in entry_points(group=ENTRY_POINT_GROUP)}
    return BUILT_IN + tuple(sorted(names - set(BUILT_IN)))


@functools.cache
def load_plugin(name: str) -> ControllerPlugin:
    """The registered plug-in ``name``; ValueError (one line, listing the registered names)
    when there is none or it breaks the interface."""
    points = [point for point in entry_points(group=ENTRY_POINT_GROUP) if point.name == name]
    if not points:
        raise ValueError(f"parameter 'controller' = {name!r}: no such controller is registered "
                         f"(registered: {', '.join(controller_names())}; docs/controllers.md)")
    try:
        plugin = points[0].load()
    except Exception as error:  # a broken third-party package must not crash with a traceback
        raise ValueError(f"controller {name!r}: its plug-in {points[0].value} cannot be loaded: "
                         f"{type(error).__name__}: {error}") from None
    if not isinstance(plugin, ControllerPlugin) or plugin.name != name:
        raise ValueError(f"controller {name!r}: {points[0].value} is not a ControllerPlugin "
                         f"named {name!r} (docs/controllers.md)")
    unregistered = sorted(plugin.parameter_names - known_parameters())
    if unregistered:
        raise ValueError(f"controller {name!r}: its parameters ({', '.join(unregistered)}) are "
                         "not registered in the 'pdsr.parameters' entry points "
                         "(docs/controllers.md)")
    return plugin


def refuse_options(config: Any, plugin: ControllerPlugin, defaults: Any) -> None:
    """ValueError naming the first :data:`OPTIONS` parameter that ``config`` sets away from
    ``defaults`` (a ControllerConfig) and that ``plugin`` does not implement."""
    values, default_values = config.to_parameters(), defaults.to_parameters()
    for name in OPTIONS:
        if name not in plugin.options and values[name] != default_values[name]:
            raise ValueError(f"parameter '{name}' = {values[name]!r}: controller "
                             f"{plugin.name!r} does not implement it (keep the default "
                             f"{default_values[name]!r})")


def ignored_parameters(config: Any, names: Iterable[str]) -> list[str]:
    """The ``names`` that are gains of a built-in law other than the running one (sorted):
    declared by the node, read by nobody in this run."""
    running = load_plugin(config.controller).parameter_names
    others = frozenset().union(*(load_plugin(name).parameter_names for name in BUILT_IN))
    return sorted(set(names) & (others - running))


class ScalarPerRun:
    """The vector form of a law without one: one scalar controller per run.

    ``update`` takes a measurement whose fields are arrays over ``runs`` (or scalars shared by
    all runs) and returns a ``ControlOutput`` of arrays; run ``i`` is exactly the scalar
    controller on run ``i``'s measurement.
    """

    def __init__(self, make: Callable[[], Controller], runs: int) -> None:
        self._controllers = [make() for _ in range(runs)]
        self.name = self._controllers[0].name
        self._runs = runs

    def reset(self) -> None:
        """Reset every run's controller."""
        for controller in self._controllers:
            controller.reset()

    def update(self, measurement: Any) -> Any:
        """One sample of every run (fields broadcast to ``runs``)."""
        import dataclasses

        import numpy as np

        from pdsr_control.controller_base import ControlOutput, Measurement

        names = [f.name for f in dataclasses.fields(Measurement)]
        columns = [np.broadcast_to(np.asarray(getattr(measurement, n)), (self._runs,))
                   for n in names]
        outputs = []
        for i, controller in enumerate(self._controllers):
            values = {n: c[i].item() for n, c in zip(names, columns, strict=True)}
            outputs.append(controller.update(Measurement(**values)))
        return ControlOutput(**{f.name: np.array([getattr(o, f.name) for o in outputs])
                                for f in dataclasses.fields(ControlOutput)})


def make_vector_controller(config: Any, runs: int) -> Any:
    """The vector form of ``config``'s law for ``runs`` runs: the plug-in's own, else
    :class:`ScalarPerRun`."""
    plugin = load_plugin(config.controller)
    if plugin.make_vector is not None:
        return plugin.make_vector(config, config.gains)
    return ScalarPerRun(lambda: plugin.make(config, config.gains), runs)


# -- the built-in laws ---------------------------------------------------------------------------
def _make_tsmc(config: Any, gains: Any) -> Controller:
    return TsmcController(config.model, gains, config.limits, config.control_period,
                          config.boundary_width, config.position_hold, config.discretization,
                          config.delay_compensation)


def _make_smc(config: Any, gains: Any) -> Controller:
    return SmcController(config.model, gains, config.limits, config.control_period,
                         config.boundary_width, config.position_hold, config.discretization)


def _configure_sliding(controller: Any, config: Any, gains: Any) -> None:
    if config.discretization != controller.discretization:
        raise ValueError("parameters 'discretization' and 'implicit.*' cannot change at run "
                         "time")
    controller.configure(config.model, gains, config.limits, config.boundary_width,
                         config.position_hold)


def _vector_sliding(config: Any, gains: Any) -> Any:
    from pdsr_control.vector import make_vector_controller as sliding_vector

    return sliding_vector(config)


TSMC = ControllerPlugin("tsmc", TsmcGains, _make_tsmc, _configure_sliding, _vector_sliding,
                        frozenset(OPTIONS))
"""The paper's TSMC with disturbance observer (:mod:`pdsr_control.tsmc`)."""
SMC = ControllerPlugin("smc", SmcGains, _make_smc, _configure_sliding, _vector_sliding,
                       frozenset(OPTIONS) - {"delay_compensation.periods"})
"""The SMC baseline (:mod:`pdsr_control.smc`)."""
