"""``pdsr_plot BAG --animate``: the robot on its tilting plane, as a GIF (and an MP4 where
matplotlib finds ffmpeg).

Side view in the world frame (``z`` up; the plane tilted by ``alpha`` about the tilt axis): the
plane's uphill axis is ``i = (cos alpha, sin alpha)``, its normal ``j = (-sin alpha, cos alpha)``;
the shell centre is at ``x i + rho j``, the pendulum mass at ``centre + r (sin theta i -
cos theta j)`` (docs/model-notes.md, "Conventions"), and a spoke of the shell turned by
``phi - alpha`` from the vertical shows the rolling. Below it theta, alpha and the applied
torque are traced up to the frame's time. The true state (``plant_truth``) is drawn when the
bag has it, else ``plant_state``. Frame ``k`` of ``n = round(duration * fps)`` shows the sample
nearest ``t0 + k (t_end - t0) / (n - 1)``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pdsr_bag.bag_io import BagError, BagReader

PLANT = "pdsr_msgs/msg/PlantState"
TRUTH_TOPIC = "plant_truth"
GIF_NAME = "robot.gif"
MP4_NAME = "robot.mp4"
DEFAULT_FPS = 15.0
DEFAULT_SHELL_RADIUS = 0.10
DEFAULT_PENDULUM_LENGTH = 0.08
"""[m]: the reference robot (pdsr_sim.robot_parameters), used when the bag has no parameters."""
VIEW_MARGIN = 0.25
"""Space around the robot's path in the side view [m]."""
SHELL_COLOR = "#4a90d9"
PENDULUM_COLOR = "#d62728"
PLANE_COLOR = "0.35"
DPI = 80
FIGURE_SIZE = (6.4, 6.4)
"""[inch]."""
MAX_FRAMES = 5000
TRAIL_POINTS = 200
"""Most points of the drawn path."""


@dataclass
class Motion:
    """The robot's samples from a bag: time [s], angles [rad], position [m], torque [N m]."""

    t: np.ndarray
    theta: np.ndarray
    alpha: np.ndarray
    phi: np.ndarray
    x: np.ndarray
    torque: np.ndarray
    shell_radius: float
    pendulum_length: float


def _robot_size(reader: BagReader) -> tuple[float, float]:
    try:
        parameters = json.loads(reader.custom_data.get("pdsr_bag.parameters") or "{}")
        return (float(parameters.get("robot.shell_radius", DEFAULT_SHELL_RADIUS)),
                float(parameters.get("robot.pendulum_length", DEFAULT_PENDULUM_LENGTH)))
    except (TypeError, ValueError, AttributeError):
        return DEFAULT_SHELL_RADIUS, DEFAULT_PENDULUM_LENGTH


def load_motion(path: str | Path) -> Motion:
    """The ``PlantState`` samples of the bag (``plant_truth`` if present), in seq order."""
    reader = BagReader(path)
    measured: dict[int, object] = {}
    truth: dict[int, object] = {}
    for item in reader.messages():
        if item.msgtype == PLANT:
            by_seq = truth if item.topic.rsplit("/", 1)[-1] == TRUTH_TOPIC else measured
            by_seq[int(item.message.seq)] = item.message
    chosen = truth or measured
    if len(chosen) < 2:
        raise BagError(f"{path}: fewer than two PlantState samples (nothing to animate)")
    samples = [chosen[seq] for seq in sorted(chosen)]

    def arr(name: str) -> np.ndarray:
        return np.asarray([float(getattr(m, name)) for m in samples])

    t = np.asarray([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in samples])
    rho, r = _robot_size(reader)
    return Motion(t=t, theta=arr("theta"), alpha=arr("alpha"), phi=arr("phi"), x=arr("x"),
                  torque=arr("applied_torque"), shell_radius=rho, pendulum_length=r)


def robot_points(x: float, alpha: float, phi: float, theta: float, rho: float,
                 r: float) -> dict[str, tuple[float, float]]:
    """Side-view points [m]: ``contact``, shell ``centre``, pendulum ``bob``, the shell's
    ``spoke`` end (on the shell, along ``j`` at ``phi = 0``)."""
    ci, si = math.cos(alpha), math.sin(alpha)
    i, j = (ci, si), (-si, ci)
    contact = (x * i[0], x * i[1])
    centre = (contact[0] + rho * j[0], contact[1] + rho * j[1])
    st, ct = math.sin(theta), math.cos(theta)
    bob = (centre[0] + r * (st * i[0] - ct * j[0]), centre[1] + r * (st * i[1] - ct * j[1]))
    turn = phi - alpha  # the shell's rotation, clockwise seen with i to the right
    spoke = (centre[0] + rho * math.sin(turn), centre[1] + rho * math.cos(turn))
    return {"contact": contact, "centre": centre, "bob": bob, "spoke": spoke}


def frame_indices(t: np.ndarray, frames: int) -> np.ndarray:
    """The sample shown in each of ``frames`` frames spread evenly over ``t``'s span."""
    targets = np.linspace(t[0], t[-1], frames) if frames > 1 else t[:1]
    index = np.searchsorted(t, targets).clip(0, t.size - 1)
    earlier = (index - 1).clip(0, t.size - 1)
    closer = np.abs(t[earlier] - targets) < np.abs(t[index] - targets)
    return np.where(closer, earlier, index)


def frame_count(duration_s: float, fps: float) -> int:
    """Frames of an animation of ``duration_s`` [s] at ``fps`` [1/s] (at least 2)."""
    return max(2, round(duration_s * fps))


def animate(motion: Motion, out: Path, fps: float = DEFAULT_FPS,
            duration_s: float | None = None) -> list[Path]:
    """Write ``out/robot.gif`` (and ``robot.mp4`` with ffmpeg); returns the files written.

    ``duration_s``: the animation's length [s]; default the run's (real time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.patches import Circle

    span = float(motion.t[-1] - motion.t[0])
    duration = span if duration_s is None else float(duration_s)
    frames = frame_count(duration, fps)
    if frames > MAX_FRAMES:
        raise ValueError(f"{frames} frames (duration x fps) is more than {MAX_FRAMES}")
    shown = frame_indices(motion.t, frames)
    rho, r = motion.shell_radius, motion.pendulum_length
    fig = plt.figure(figsize=FIGURE_SIZE, dpi=DPI)
    grid = fig.add_gridspec(3, 1, height_ratios=(2.2, 1, 1), hspace=0.45)
    side = fig.add_subplot(grid[0])
    angles = fig.add_subplot(grid[1])
    torque_axes = fig.add_subplot(grid[2], sharex=angles)
    contacts = np.array([robot_points(x, a, 0.0, 0.0, rho, r)["contact"]
                         for x, a in zip(motion.x, motion.alpha, strict=True)])
    low = float(contacts[:, 0].min()) - VIEW_MARGIN
    high = float(contacts[:, 0].max()) + VIEW_MARGIN
    mid_y = float(contacts[:, 1].mean())
    half = max(high - low, 4 * rho + 2 * VIEW_MARGIN) / 2
    centre_x = 0.5 * (low + high)
    side.set_xlim(centre_x - half, centre_x + half)
    side.set_ylim(mid_y - 0.5 * half, mid_y + 0.7 * half)
    side.set_aspect("equal")
    side.set_xlabel("horizontal [m]")
    side.set_ylabel("up [m]")
    (plane_line,) = side.plot([], [], color=PLANE_COLOR, lw=3)
    (trail_line,) = side.plot([], [], color="tab:green", lw=1)
    shell = Circle((0.0, 0.0), rho, facecolor=SHELL_COLOR, alpha=0.35, edgecolor=SHELL_COLOR,
                   lw=2)
    side.add_patch(shell)
    (spoke_line,) = side.plot([], [], color="navy", lw=1.5)
    (rod_line,) = side.plot([], [], color=PENDULUM_COLOR, lw=2.5)
    (bob_marker,) = side.plot([], [], "o", color=PENDULUM_COLOR, ms=9)
    title = side.set_title("")
    t = motion.t
    angles.plot(t, motion.theta, color="0.85", lw=1)
    angles.plot(t, motion.alpha, color="0.85", lw=1)
    (theta_line,) = angles.plot([], [], color=PENDULUM_COLOR, lw=1.2, label="theta")
    (alpha_line,) = angles.plot([], [], color=PLANE_COLOR, lw=1.2, label="alpha")
    angles.set_ylabel("angle [rad]")
    angles.legend(loc="upper right", fontsize=8)
    torque_axes.plot(t, motion.torque, color="0.85", lw=1)
    (torque_line,) = torque_axes.plot([], [], color="tab:purple", lw=1.2)
    torque_axes.set_ylabel("torque [N m]")
    torque_axes.set_xlabel("t [s]")
    angles.set_xlim(t[0], t[-1])

    def draw(frame: int):
        n = int(shown[frame])
        x, a, p, th = motion.x[n], motion.alpha[n], motion.phi[n], motion.theta[n]
        points = robot_points(x, a, p, th, rho, r)
        ends = (robot_points(centre_x - half * 2, a, 0, 0, rho, r)["contact"],
                robot_points(centre_x + half * 2, a, 0, 0, rho, r)["contact"])
        plane_line.set_data([ends[0][0], ends[1][0]], [ends[0][1], ends[1][1]])
        step = max(1, n // TRAIL_POINTS)
        trail = np.array([robot_points(xx, a, 0, 0, rho, r)["contact"]
                          for xx in motion.x[: n + 1: step]])
        trail_line.set_data(trail[:, 0], trail[:, 1])
        shell.center = points["centre"]
        spoke_line.set_data(*zip(points["centre"], points["spoke"], strict=True))
        rod_line.set_data(*zip(points["centre"], points["bob"], strict=True))
        bob_marker.set_data([points["bob"][0]], [points["bob"][1]])
        title.set_text(f"t = {t[n] - t[0]:5.2f} s   alpha = {a:+.3f}   theta = {th:+.3f} rad")
        theta_line.set_data(t[: n + 1], motion.theta[: n + 1])
        alpha_line.set_data(t[: n + 1], motion.alpha[: n + 1])
        torque_line.set_data(t[: n + 1], motion.torque[: n + 1])
        return ()

    movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / GIF_NAME]
    movie.save(written[0], writer=animation.PillowWriter(fps=fps), dpi=DPI)
    if animation.writers.is_available("ffmpeg"):
        written.append(out / MP4_NAME)
        movie.save(written[1], writer=animation.FFMpegWriter(fps=fps), dpi=DPI)
    plt.close(fig)
    return written


def main_from_options(bag: str, out: Path, fps: float, duration_s: float | None) -> int:
    """The ``--animate`` path of pdsr_plot: exit code, one error line on failure."""
    import sys

    if not (fps > 0 and math.isfinite(fps)):
        print("pdsr_plot: error: --fps must be positive", file=sys.stderr)
        return 2
    if duration_s is not None and not (duration_s > 0 and math.isfinite(duration_s)):
        print("pdsr_plot: error: --animate-duration must be positive", file=sys.stderr)
        return 2
    try:
        motion = load_motion(bag)
        written = animate(motion, out, fps=fps, duration_s=duration_s)
    except BagError as error:
        print(f"pdsr_plot: error: {error}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as error:
        print(f"pdsr_plot: error: --animate: {error}", file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0
