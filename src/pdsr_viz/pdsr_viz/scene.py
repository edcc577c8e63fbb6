"""The robot as a Foxglove 3D scene (ROS-free): geometry as pure functions, then the messages.

World frame ``world``: ``z`` up, the plane tilts about ``y`` (docs/architecture.md, "pdsr_viz").
The plane's uphill axis is ``i = (cos alpha, 0, sin alpha)`` and its normal
``j = (-sin alpha, 0, cos alpha)`` (docs/model-notes.md, "Conventions"), so ``k = i x j = -y``.
The contact point is at ``x i``, the shell centre at ``x i + rho j``, the pendulum mass at
``centre + r (sin theta i - cos theta j)`` (theta from the plane normal: the pendulum hangs at
``alpha + theta`` from the vertical), and the shell is turned by ``phi - alpha`` about ``+y``
(angular velocity ``(alpha_dot - phi_dot) k``, as in :mod:`pdsr_sim.pose`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]
"""(x, y, z, w)."""

WORLD_FRAME = "world"
PLANE_FRAME = "plane"
SHELL_FRAME = "shell"
PLANE_MARGIN = 0.5
"""Plane drawn this far beyond the trail at each end [m]."""
PLANE_WIDTH = 0.6
PLANE_THICKNESS = 0.01
"""[m]."""
BOB_RADIUS = 0.015
ROD_THICKNESS = 0.006
TRAIL_THICKNESS = 0.004
"""[m]."""
SHELL_COLOR = (0.3, 0.6, 1.0, 0.35)
PLANE_COLOR = (0.6, 0.6, 0.6, 0.8)
PENDULUM_COLOR = (0.9, 0.2, 0.1, 1.0)
MARK_COLOR = (0.1, 0.1, 0.6, 1.0)
TRAIL_COLOR = (0.1, 0.7, 0.2, 1.0)
"""RGBA in [0, 1]."""


@dataclass(frozen=True)
class RobotPose:
    """The four numbers that place the robot: slope ``alpha``, shell angle ``phi``, pendulum
    angle ``theta`` [rad] and the position ``x`` along the plane [m]."""

    alpha: float
    phi: float
    theta: float
    x: float


def plane_axes(alpha: float) -> tuple[Vector3, Vector3]:
    """``(i, j)``: the plane's uphill axis and its normal in the world frame."""
    c, s = math.cos(alpha), math.sin(alpha)
    return (c, 0.0, s), (-s, 0.0, c)


def _add(a: Vector3, b: Vector3, scale: float = 1.0) -> Vector3:
    return a[0] + scale * b[0], a[1] + scale * b[1], a[2] + scale * b[2]


def contact_point(x: float, alpha: float) -> Vector3:
    """Where the shell touches the plane [m]."""
    i, _j = plane_axes(alpha)
    return x * i[0], 0.0, x * i[2]


def shell_centre(x: float, alpha: float, rho: float) -> Vector3:
    """The shell centre [m]: ``x i + rho j``."""
    _i, j = plane_axes(alpha)
    return _add(contact_point(x, alpha), j, rho)


def pendulum_bob(pose: RobotPose, rho: float, r: float) -> Vector3:
    """The pendulum mass [m]: ``centre + r (sin theta i - cos theta j)``."""
    i, j = plane_axes(pose.alpha)
    centre = shell_centre(pose.x, pose.alpha, rho)
    s, c = math.sin(pose.theta), math.cos(pose.theta)
    return _add(centre, (s * i[0] - c * j[0], 0.0, s * i[2] - c * j[2]), r)


def shell_rotation(alpha: float, phi: float) -> Quaternion:
    """The shell's orientation: the rotation by ``phi - alpha`` [rad] about world ``+y``."""
    half = 0.5 * (phi - alpha)
    return 0.0, math.sin(half), 0.0, math.cos(half)


def plane_rotation(alpha: float) -> Quaternion:
    """The plane frame's orientation: the rotation by ``-alpha`` about world ``+y`` (its
    ``x`` axis is ``i``, its ``z`` axis ``j``)."""
    half = -0.5 * alpha
    return 0.0, math.sin(half), 0.0, math.cos(half)


def shell_mark(pose: RobotPose, rho: float) -> Vector3:
    """The point of the shell that is on top (along ``j``) at ``phi = 0``: shows the rolling.
    ``centre + rho (sin(phi - alpha), 0, cos(phi - alpha))``."""
    angle = pose.phi - pose.alpha
    centre = shell_centre(pose.x, pose.alpha, rho)
    return _add(centre, (math.sin(angle), 0.0, math.cos(angle)), rho)


def plane_extent(trail_x: list[float] | tuple[float, ...], x: float) -> tuple[float, float]:
    """Plane span along ``i`` [m]: the trail and the robot, with :data:`PLANE_MARGIN` each end."""
    low = min(min(trail_x, default=x), x)
    high = max(max(trail_x, default=x), x)
    return low - PLANE_MARGIN, high + PLANE_MARGIN


class SceneBuilder:
    """The robot scene's messages for one pose, with the path trail (``trail_length`` points,
    one per scene update) kept here."""

    def __init__(self, shell_radius: float, pendulum_length: float, trail_length: int) -> None:
        self.rho = float(shell_radius)
        self.r = float(pendulum_length)
        self.trail: deque[float] = deque(maxlen=int(trail_length))

    def messages(self, pose: RobotPose, stamp_ns: int) -> tuple[object, object]:
        """``(SceneUpdate, FrameTransforms)`` for ``pose`` at ``stamp_ns`` [ns]; appends the
        pose's ``x`` to the trail."""
        from foxglove.messages import (
            Color,
            CubePrimitive,
            FrameTransform,
            FrameTransforms,
            LinePrimitive,
            Point3,
            Pose,
            SceneEntity,
            SceneUpdate,
            SpherePrimitive,
            Timestamp,
        )
        from foxglove.messages import Quaternion as FQuaternion
        from foxglove.messages import Vector3 as FVector3

        def color(rgba: tuple[float, float, float, float]) -> Color:
            return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])

        def at(position: Vector3, rotation: Quaternion = (0.0, 0.0, 0.0, 1.0)) -> Pose:
            return Pose(position=FVector3(x=position[0], y=position[1], z=position[2]),
                        orientation=FQuaternion(x=rotation[0], y=rotation[1], z=rotation[2],
                                                w=rotation[3]))

        def point(p: Vector3) -> Point3:
            return Point3(x=p[0], y=p[1], z=p[2])

        self.trail.append(pose.x)
        stamp = Timestamp(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
        rho, r = self.rho, self.r
        centre = shell_centre(pose.x, pose.alpha, rho)
        rotation = shell_rotation(pose.alpha, pose.phi)
        bob = pendulum_bob(pose, rho, r)
        low, high = plane_extent(tuple(self.trail), pose.x)
        plane = SceneEntity(
            timestamp=stamp, frame_id=PLANE_FRAME, id="plane",
            cubes=[CubePrimitive(
                pose=at((0.5 * (low + high), 0.0, -0.5 * PLANE_THICKNESS)),
                size=FVector3(x=high - low, y=PLANE_WIDTH, z=PLANE_THICKNESS),
                color=color(PLANE_COLOR))])
        robot = SceneEntity(
            timestamp=stamp, frame_id=WORLD_FRAME, id="robot",
            spheres=[
                SpherePrimitive(pose=at(centre, rotation),
                                size=FVector3(x=2 * rho, y=2 * rho, z=2 * rho),
                                color=color(SHELL_COLOR)),
                SpherePrimitive(pose=at(bob), size=FVector3(x=2 * BOB_RADIUS, y=2 * BOB_RADIUS,
                                                           z=2 * BOB_RADIUS),
                                color=color(PENDULUM_COLOR)),
            ],
            lines=[
                LinePrimitive(points=[point(centre), point(bob)], thickness=ROD_THICKNESS,
                              color=color(PENDULUM_COLOR)),
                LinePrimitive(points=[point(centre), point(shell_mark(pose, rho))],
                              thickness=ROD_THICKNESS, color=color(MARK_COLOR)),
            ])
        trail = SceneEntity(
            timestamp=stamp, frame_id=PLANE_FRAME, id="trail",
            lines=[LinePrimitive(points=[point((x, 0.0, 0.0)) for x in self.trail],
                                 thickness=TRAIL_THICKNESS, color=color(TRAIL_COLOR))])
        transforms = FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME,
                           child_frame_id=PLANE_FRAME, translation=FVector3(x=0.0, y=0.0, z=0.0),
                           rotation=FQuaternion(**_quat(plane_rotation(pose.alpha)))),
            FrameTransform(timestamp=stamp, parent_frame_id=WORLD_FRAME,
                           child_frame_id=SHELL_FRAME,
                           translation=FVector3(x=centre[0], y=centre[1], z=centre[2]),
                           rotation=FQuaternion(**_quat(rotation))),
        ])
        return SceneUpdate(entities=[plane, robot, trail]), transforms


def _quat(q: Quaternion) -> dict[str, float]:
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}
