"""World-frame pose of the shell for viewers (geometry_msgs/PoseStamped, frame "world").

World frame: ``z`` is the tilt axis (parallel to the plane's ``k``), ``y`` up. The plane passes
through the world origin and is tilted about ``z`` by ``alpha``: its uphill axis is
``i = (cos alpha, sin alpha, 0)`` and its normal ``j = (-sin alpha, cos alpha, 0)``. The shell
centre is at ``x i + rho j``. The shell's angular velocity is ``(alpha_dot - phi_dot) k``
(paper), so its orientation is the rotation by ``alpha - phi`` about ``z`` (zero at
``alpha = phi = 0``).
"""

from __future__ import annotations

import math

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]
"""(x, y, z, w)."""


def shell_position(x: float, alpha: float, rho: float) -> Vector3:
    """World position [m] of the shell centre at plane position ``x`` [m] on slope ``alpha``."""
    c = math.cos(alpha)
    s = math.sin(alpha)
    return x * c - rho * s, x * s + rho * c, 0.0


def shell_orientation(alpha: float, phi: float) -> Quaternion:
    """Unit quaternion (x, y, z, w) of the rotation by ``alpha - phi`` [rad] about world z."""
    half = 0.5 * (alpha - phi)
    return 0.0, 0.0, math.sin(half), math.cos(half)


def shell_pose(x: float, alpha: float, phi: float, rho: float) -> tuple[Vector3, Quaternion]:
    """(position, orientation) of the shell in the world frame."""
    return shell_position(x, alpha, rho), shell_orientation(alpha, phi)
