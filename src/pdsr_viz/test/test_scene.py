"""The robot scene's geometry against positions computed by hand (docs/model-notes.md,
"Conventions": i uphill, j the plane normal, theta from j, x = x0 + rho phi)."""

from __future__ import annotations

import math

import pytest
from pdsr_viz.scene import (
    RobotPose,
    SceneBuilder,
    contact_point,
    pendulum_bob,
    plane_extent,
    plane_rotation,
    shell_centre,
    shell_mark,
    shell_rotation,
)

RHO = 0.1
R = 0.08
SQRT3_2 = math.sqrt(3.0) / 2.0


def close(a, b, tol=1e-12) -> bool:
    return all(abs(p - q) <= tol for p, q in zip(a, b, strict=True))


def rotate_about_y(q, v):
    """v rotated by the unit quaternion q = (0, s, 0, c) (a rotation about +y), by the
    quaternion product q v q* written out."""
    x, y, z, w = q
    assert x == 0.0 and z == 0.0
    angle = 2.0 * math.atan2(y, w)
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


def test_level_plane_at_rest():
    pose = RobotPose(alpha=0.0, phi=0.0, theta=0.0, x=1.0)
    assert close(contact_point(1.0, 0.0), (1.0, 0.0, 0.0))
    assert close(shell_centre(1.0, 0.0, RHO), (1.0, 0.0, 0.1))
    assert close(pendulum_bob(pose, RHO, R), (1.0, 0.0, 0.02))  # straight down by r
    assert close(shell_mark(pose, RHO), (1.0, 0.0, 0.2))  # the top of the shell


def test_thirty_degree_slope_shell_centre_and_uphill_axis():
    alpha = math.pi / 6  # i = (cos 30, 0, sin 30), j = (-sin 30, 0, cos 30)
    assert close(contact_point(2.0, alpha), (2 * SQRT3_2, 0.0, 1.0))
    assert close(shell_centre(2.0, alpha, RHO), (2 * SQRT3_2 - 0.05, 0.0, 1.0 + 0.1 * SQRT3_2))


def test_pendulum_hangs_plumb_at_theta_minus_alpha():
    # The pendulum hangs at alpha + theta from the vertical: theta = -alpha is plumb.
    alpha = math.pi / 6
    pose = RobotPose(alpha=alpha, phi=0.3, theta=-alpha, x=0.5)
    centre = shell_centre(0.5, alpha, RHO)
    assert close(pendulum_bob(pose, RHO, R), (centre[0], 0.0, centre[2] - R))


def test_pendulum_at_right_angle_lies_along_the_uphill_axis():
    alpha = math.pi / 6
    pose = RobotPose(alpha=alpha, phi=0.0, theta=math.pi / 2, x=0.0)
    centre = shell_centre(0.0, alpha, RHO)
    bob = pendulum_bob(pose, RHO, R)
    assert close(bob, (centre[0] + R * SQRT3_2, 0.0, centre[2] + R * 0.5))


def test_positive_theta_leans_uphill_on_a_level_plane():
    pose = RobotPose(alpha=0.0, phi=0.0, theta=0.1, x=0.0)
    bob = pendulum_bob(pose, RHO, R)
    assert bob[0] == pytest.approx(R * math.sin(0.1))
    assert bob[2] == pytest.approx(RHO - R * math.cos(0.1))


def test_rolling_uphill_turns_the_top_forward():
    # phi = pi/2 on a level plane: a quarter turn rolling towards +x brings the top mark to the
    # front of the shell (+x side).
    pose = RobotPose(alpha=0.0, phi=math.pi / 2, theta=0.0, x=RHO * math.pi / 2)
    centre = shell_centre(pose.x, 0.0, RHO)
    assert close(shell_mark(pose, RHO), (centre[0] + RHO, 0.0, centre[2]))


def test_shell_and_plane_rotations_match_the_drawn_marks():
    alpha, phi = 0.4, 1.1
    pose = RobotPose(alpha=alpha, phi=phi, theta=0.0, x=1.0)
    centre = shell_centre(1.0, alpha, RHO)
    top = rotate_about_y(shell_rotation(alpha, phi), (0.0, 0.0, RHO))
    assert close(shell_mark(pose, RHO), (centre[0] + top[0], 0.0, centre[2] + top[2]))
    # The plane frame's x axis is i, its z axis j.
    assert close(rotate_about_y(plane_rotation(alpha), (1.0, 0.0, 0.0)),
                 (math.cos(alpha), 0.0, math.sin(alpha)))
    assert close(rotate_about_y(plane_rotation(alpha), (0.0, 0.0, 1.0)),
                 (-math.sin(alpha), 0.0, math.cos(alpha)))


def test_plane_covers_the_trail_and_the_robot():
    assert plane_extent([1.0, 1.5, 0.8], 1.2) == pytest.approx((0.3, 2.0))
    assert plane_extent([], 1.0) == pytest.approx((0.5, 1.5))


def test_builder_makes_the_three_entities_and_two_frames_and_keeps_a_bounded_trail():
    builder = SceneBuilder(RHO, R, trail_length=3)
    for k in range(5):
        scene, transforms = builder.messages(RobotPose(0.1, 0.2 * k, 0.05, 1.0 + 0.1 * k),
                                             stamp_ns=1_500_000_000 + k)
    assert list(builder.trail) == pytest.approx([1.2, 1.3, 1.4])
    # The messages are opaque; their protobuf bytes carry the ids and frame names as written.
    scene_bytes, frame_bytes = scene.encode(), transforms.encode()
    for name in (b"plane", b"robot", b"trail", b"world"):
        assert name in scene_bytes
    for name in (b"world", b"plane", b"shell"):
        assert name in frame_bytes
