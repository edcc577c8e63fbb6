"""Parameters of pdsr_viz (``viz.*``), ROS-free.

Declared once, on the fields of :class:`VizConfig` (:mod:`pdsr_common.parameter_schema`); the
node declares :data:`PARAMETER_SPECS` and the project's unknown-key check knows them. The
command-line options ``--host``, ``--port``, ``--allow-remote`` and ``--scene-rate`` set the
same parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pdsr_common.parameter_schema import check_fields, parameter, shared, specs_of
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_sim.robot_parameters import ROBOT_PARAMETER_SPECS

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
"""The Foxglove WebSocket port that Foxglove and PlotJuggler offer by default."""



def _robot_spec(name: str) -> ParameterSpec:
    """The plant's own spec of ``robot.NAME`` (the scene is drawn at the run's size)."""
    return next(spec for spec in ROBOT_PARAMETER_SPECS if spec.name == name)


@dataclass(frozen=True)
class VizConfig:
    """Where the viewer listens and how much it sends."""

    PARAMETER_PREFIX: ClassVar[str] = "viz."

    host: str = parameter(
        DEFAULT_HOST, "address the WebSocket server binds to; an address other than loopback "
        "(127.0.0.0/8, ::1, localhost) needs viz.allow_remote")
    port: int = parameter(DEFAULT_PORT, "TCP port of the WebSocket server (0: any free port)",
                          min_value=0, max_value=65535)
    allow_remote: bool = parameter(
        False, "allow a non-loopback viz.host: anyone who reaches the address sees every topic")
    scene_rate_hz: float = parameter(
        30.0, "most robot-scene updates per second (SceneUpdate + FrameTransforms)", "Hz",
        min_value=0.1, max_value=1000.0)
    trail_length: int = parameter(600, "points of the path trail kept in the scene",
                                  min_value=2, max_value=100000)
    discovery_period: float = parameter(1.0, "period of the search for new topics", "s",
                                        min_value=0.01, max_value=60.0)
    queue_depth: int = parameter(1000, "history depth of the viewer's (best-effort) "
                                 "subscriptions", min_value=1, max_value=1000000)
    shell_radius: float = shared(_robot_spec("robot.shell_radius"))
    pendulum_length: float = shared(_robot_spec("robot.pendulum_length"))

    def __post_init__(self) -> None:
        check_fields(self)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(VizConfig)
"""What pdsr_viz declares (registered as the component ``viz``)."""
