"""``pdsr_plot BAG --animate``: the side-view geometry against positions computed by hand, the
frame choice, and a GIF of a short pdsr_offline run (frame count, the robot drawn)."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from pdsr_bag_testing import executable, tool_env
from pdsr_common.testing import executable_path
from pdsr_studies.animation import frame_count, frame_indices, robot_points

RHO = 0.1
R = 0.08


def close(a, b, tol=1e-12) -> bool:
    return all(abs(p - q) <= tol for p, q in zip(a, b, strict=True))


def test_level_plane_at_rest():
    points = robot_points(1.0, 0.0, 0.0, 0.0, RHO, R)
    assert close(points["contact"], (1.0, 0.0))
    assert close(points["centre"], (1.0, 0.1))
    assert close(points["bob"], (1.0, 0.02))
    assert close(points["spoke"], (1.0, 0.2))


def test_slope_of_thirty_degrees():
    alpha = math.pi / 6
    s3 = math.sqrt(3) / 2
    # theta = -alpha: the pendulum hangs plumb below the centre
    points = robot_points(2.0, alpha, 0.0, -alpha, RHO, R)
    assert close(points["contact"], (2 * s3, 1.0))
    assert close(points["centre"], (2 * s3 - 0.05, 1.0 + 0.1 * s3))
    assert close(points["bob"], (2 * s3 - 0.05, 1.0 + 0.1 * s3 - R))
    # phi = 0 on a slope: the spoke points along the plane normal j
    assert close(points["spoke"], (2 * s3 - 0.05 - 0.05, 1.0 + 0.2 * s3))


def test_rolling_a_quarter_turn_uphill_brings_the_spoke_forward():
    points = robot_points(0.0, 0.0, math.pi / 2, 0.0, RHO, R)
    assert close(points["spoke"], (RHO, RHO))


def test_frames_spread_over_the_run():
    t = np.arange(0.0, 2.0005, 0.001)
    assert frame_count(2.0, 10) == 20
    index = frame_indices(t, 5)
    assert list(t[index]) == pytest.approx([0.0, 0.5, 1.0, 1.5, 2.0])


@pytest.mark.slow  # pdsr_offline and pdsr_plot processes (numba, matplotlib)
def test_gif_of_a_short_offline_run(tmp_path):
    from PIL import Image

    offline = subprocess.run(
        [str(executable_path("pdsr_studies", "pdsr_offline")), "--scenario",
         "variable_slope", "--duration", "2", "--bag", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=300, env=tool_env())
    assert offline.returncode == 0, offline.stderr
    out = tmp_path / "anim"
    plot = subprocess.run(
        [executable("pdsr_plot"), str(tmp_path / "run" / "bag"), "--animate", "--out", str(out),
         "--fps", "8", "--animate-duration", "1.5"],
        capture_output=True, text=True, timeout=300, env=tool_env())
    assert plot.returncode == 0, plot.stderr
    with Image.open(out / "robot.gif") as gif:
        assert gif.n_frames == 12  # 1.5 s at 8 frames/s
        gif.seek(6)
        pixels = np.asarray(gif.convert("RGB"), dtype=int)
    # In the side view (the top part of the figure): the pendulum's red (#d62728) and the
    # shell, 35 % of #4a90d9 over white = (192, 216, 242), a disc of radius rho (~30 px here).
    side_view = pixels[: pixels.shape[0] // 2]
    red = np.abs(side_view - (214, 39, 40)).sum(axis=2) < 60
    shell = np.abs(side_view - (192, 216, 242)).sum(axis=2) < 30
    assert red.sum() > 30
    assert shell.sum() > 1000


def test_bad_options_are_one_line(tmp_path):
    result = subprocess.run([executable("pdsr_plot"), str(tmp_path), "--animate", "--fps", "0"],
                            capture_output=True, text=True, timeout=120, env=tool_env())
    assert result.returncode == 2
    assert result.stderr.strip() == "pdsr_plot: error: --fps must be positive"
