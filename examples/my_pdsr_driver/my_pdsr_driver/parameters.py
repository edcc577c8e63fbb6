"""my_driver's own parameters (``my_driver.*``), ROS-free.

The ``pdsr.parameters`` entry point names this module, not ``driver.py``: every tool that checks
a parameter file (``pdsr_offline`` too) loads the entry points of all installed packages, so a
module that imports rclpy there would be imported by each of them.
"""

from __future__ import annotations

from pdsr_common.parameter_spec import ParameterSpec

PARAMETER_SPECS = (
    ParameterSpec("my_driver.samples", 0, "stop after this many states (0: run until Ctrl-C)",
                  "samples", min_value=0, read_only=True),
    ParameterSpec("my_driver.initial_theta", 0.1, "stand-in plant: pendulum angle at start",
                  "rad", read_only=True),
    ParameterSpec("my_driver.gain", 0.5, "stand-in plant: steady angle per unit torque",
                  "rad/(N m)", min_value=0.0, min_exclusive=True, read_only=True),
    ParameterSpec("my_driver.time_constant", 0.2, "stand-in plant: time constant of the angle",
                  "s", min_value=0.0, min_exclusive=True, read_only=True),
)
"""The driver's own parameters (``my_driver.*``), declared with the base's."""
