"""Slope profiles alpha(t) of the inclined plane, with their first two derivatives.

Every profile is a callable ``profile(t) -> SlopeSample`` [s -> rad, rad/s, rad/s^2] with an
exact ``alpha_range(t_end)`` over ``[0, t_end]``, used to refuse impossible slopes at start.
Profiles (``PROFILE_TYPES``):

``constant``  alpha = offset
``sine``      alpha = offset + amplitude sin(angular_frequency t + phase) (paper default:
              pi/8 + pi/12 sin(pi t / 40))
``step``      alpha = offset for t < step_time, offset + amplitude from step_time on
              (derivatives 0: the impulse at the jump is not represented)
``ramp``      alpha = offset until ramp_start, then rises at ramp_rate until ramp_end, then holds
``piecewise`` linear interpolation of (t, alpha) rows of a CSV file; alpha_dot is the slope of
              the segment, alpha_ddot 0; held constant before the first and after the last row.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from pdsr_common.parameter_schema import (
    POSITIVE,
    check_fields,
    from_parameters,
    parameter,
    specs_of,
)
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.run_parameters import CONTROL_RATE_HZ, HORIZON, MODE, REALTIME_SPECS

from pdsr_sim.robot_parameters import PARAMETER_SPECS as ROBOT_AND_ACTUATOR_SPECS
from pdsr_sim.robot_parameters import ActuatorLimits, RobotParameters

PROFILE_TYPES: tuple[str, ...] = ("constant", "sine", "step", "ramp", "piecewise")

PAPER_SLOPE_OFFSET = math.pi / 8.0
"""Mean slope of the paper [rad] (22.5 deg)."""
PAPER_SLOPE_AMPLITUDE = math.pi / 12.0
"""Slope amplitude of the paper [rad] (15 deg)."""
PAPER_SLOPE_ANGULAR_FREQUENCY = math.pi / 40.0
"""Angular frequency of the paper's slope [rad/s] (period 80 s)."""
DEFAULT_STEP_TIME = 1.0
"""[s]."""
DEFAULT_RAMP_RATE = 0.01
"""[rad/s]."""
DEFAULT_RAMP_START = 0.0
"""[s]."""
DEFAULT_RAMP_END = 20.0
"""[s]."""


@dataclass(frozen=True)
class SlopeSample:
    """Slope at time ``t`` [s]: alpha [rad], alpha_dot [rad/s], alpha_ddot [rad/s^2]."""

    t: float
    alpha: float
    alpha_dot: float
    alpha_ddot: float


@dataclass(frozen=True)
class SlopeProfileConfig:
    """Selection and parameters of a slope profile (``profile.*`` parameters)."""

    PARAMETER_PREFIX: ClassVar[str] = "profile."

    type: str = parameter("sine", "slope profile", choices=PROFILE_TYPES)
    offset: float = parameter(PAPER_SLOPE_OFFSET,
                              "constant slope / sine offset / step and ramp initial slope", "rad")
    amplitude: float = parameter(PAPER_SLOPE_AMPLITUDE, "sine amplitude / step height", "rad")
    angular_frequency: float = parameter(PAPER_SLOPE_ANGULAR_FREQUENCY, "sine angular frequency",
                                         "rad/s")
    phase: float = parameter(0.0, "sine phase", "rad")
    step_time: float = parameter(DEFAULT_STEP_TIME, "time of the step", "s")
    ramp_rate: float = parameter(DEFAULT_RAMP_RATE, "ramp slope rate", "rad/s")
    ramp_start: float = parameter(DEFAULT_RAMP_START, "ramp start time", "s")
    ramp_end: float = parameter(DEFAULT_RAMP_END, "ramp end time", "s")
    file: str = parameter("", "CSV file of 't, alpha' rows for 'piecewise'")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.type == "ramp" and self.ramp_end < self.ramp_start:
            raise ValueError(
                f"parameter 'profile.ramp_end' ({self.ramp_end!r} s) must not be before "
                f"profile.ramp_start ({self.ramp_start!r} s)"
            )
        if self.type == "piecewise" and not self.file:
            raise ValueError("parameter 'profile.file' must name a CSV file for profile.type "
                             "'piecewise'")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> SlopeProfileConfig:
        """Build from a flat ``{"profile.type": ..., ...}`` mapping (missing -> defaults)."""
        return from_parameters(cls, values)


class SlopeProfile:
    """alpha(t) with derivatives; subclasses implement ``__call__`` and ``alpha_range``."""

    def __call__(self, t: float) -> SlopeSample:  # pragma: no cover - interface
        raise NotImplementedError

    def alpha_range(self, t_end: float) -> tuple[float, float]:  # pragma: no cover - interface
        """Exact (min, max) of alpha over ``[0, t_end]`` [rad]."""
        raise NotImplementedError


class ConstantProfile(SlopeProfile):
    """alpha = offset."""

    def __init__(self, offset: float) -> None:
        self.offset = offset

    def __call__(self, t: float) -> SlopeSample:
        return SlopeSample(t, self.offset, 0.0, 0.0)

    def alpha_range(self, t_end: float) -> tuple[float, float]:
        return self.offset, self.offset


class SineProfile(SlopeProfile):
    """alpha = offset + amplitude sin(angular_frequency t + phase)."""

    def __init__(self, offset: float, amplitude: float, angular_frequency: float,
                 phase: float) -> None:
        self.offset = offset
        self.amplitude = amplitude
        self.angular_frequency = angular_frequency
        self.phase = phase

    def __call__(self, t: float) -> SlopeSample:
        return SlopeSample(t, *sine_terms(self.offset, self.amplitude, self.angular_frequency,
                                          self.phase, t))

    def alpha_range(self, t_end: float) -> tuple[float, float]:
        # Extremes are at the ends or where the argument passes pi/2 + k pi.
        w = self.angular_frequency
        candidates = [0.0, t_end]
        if w != 0.0:
            lo, hi = sorted((self.phase, w * t_end + self.phase))
            k = math.ceil((lo - math.pi / 2.0) / math.pi)
            while math.pi / 2.0 + k * math.pi <= hi:
                candidates.append((math.pi / 2.0 + k * math.pi - self.phase) / w)
                k += 1
        values = [self(t).alpha for t in candidates]
        return min(values), max(values)


def sine_terms(offset, amplitude, angular_frequency, phase, t):
    """``(alpha, alpha_dot, alpha_ddot)`` of :class:`SineProfile` at ``t`` [s]: plain numbers
    (the batch binds ``math`` to numpy for arrays, the offline runner compiles it with numba)."""
    w = angular_frequency
    arg = w * t + phase
    s = amplitude * math.sin(arg)
    return offset + s, amplitude * w * math.cos(arg), -w * w * s


class StepProfile(SlopeProfile):
    """alpha = offset before ``step_time``, offset + amplitude from it on."""

    def __init__(self, offset: float, amplitude: float, step_time: float) -> None:
        self.offset = offset
        self.amplitude = amplitude
        self.step_time = step_time

    def __call__(self, t: float) -> SlopeSample:
        alpha = self.offset + (self.amplitude if t >= self.step_time else 0.0)
        return SlopeSample(t, alpha, 0.0, 0.0)

    def alpha_range(self, t_end: float) -> tuple[float, float]:
        values = [self(0.0).alpha, self(t_end).alpha]
        return min(values), max(values)


class PiecewiseLinearProfile(SlopeProfile):
    """Linear interpolation through ``(times[i], alphas[i])``, held outside the table."""

    def __init__(self, times: Sequence[float], alphas: Sequence[float]) -> None:
        if len(times) != len(alphas) or not times:
            raise ValueError("piecewise slope profile needs at least one (t, alpha) point")
        if any(t1 <= t0 for t0, t1 in itertools.pairwise(times)):
            raise ValueError("piecewise slope profile: times must be strictly increasing")
        self.times = list(times)
        self.alphas = list(alphas)

    def __call__(self, t: float) -> SlopeSample:
        times = self.times
        if t <= times[0]:
            return SlopeSample(t, self.alphas[0], 0.0, 0.0)
        if t >= times[-1]:
            return SlopeSample(t, self.alphas[-1], 0.0, 0.0)
        i = bisect.bisect_right(times, t) - 1
        rate = (self.alphas[i + 1] - self.alphas[i]) / (times[i + 1] - times[i])
        return SlopeSample(t, self.alphas[i] + rate * (t - times[i]), rate, 0.0)

    def alpha_range(self, t_end: float) -> tuple[float, float]:
        values = [self(0.0).alpha, self(t_end).alpha]
        values += [a for t, a in zip(self.times, self.alphas, strict=True) if 0.0 <= t <= t_end]
        return min(values), max(values)


def ramp_profile(offset: float, rate: float, start: float, end: float) -> PiecewiseLinearProfile:
    """alpha = offset until ``start``, rising at ``rate`` [rad/s] until ``end``, then held."""
    if end <= start:
        return PiecewiseLinearProfile([start], [offset])
    return PiecewiseLinearProfile([start, end], [offset, offset + rate * (end - start)])


def load_piecewise_file(path: str | Path) -> PiecewiseLinearProfile:
    """Read a CSV of ``t, alpha`` rows [s, rad]; ``#`` comments, blank lines and one header
    line (non-numeric first row) are allowed. Raises ``FileNotFoundError``/``ValueError`` with
    the path and line number."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"slope profile file '{path}' (parameter 'profile.file') not found")
    times: list[float] = []
    alphas: list[float] = []
    header_allowed = True
    for number, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")]
        try:
            if len(fields) != 2:
                raise ValueError(f"expected 2 columns 't, alpha', got {len(fields)}")
            t, alpha = float(fields[0]), float(fields[1])
        except ValueError as error:
            if header_allowed and len(fields) == 2 and not _is_float(fields[0]):
                header_allowed = False
                continue
            raise ValueError(f"{path}:{number}: {error}") from None
        header_allowed = False
        if not (math.isfinite(t) and math.isfinite(alpha)):
            raise ValueError(f"{path}:{number}: values must be finite")
        if times and t <= times[-1]:
            raise ValueError(f"{path}:{number}: time {t!r} s is not after the previous "
                             f"{times[-1]!r} s (times must increase)")
        times.append(t)
        alphas.append(alpha)
    if not times:
        raise ValueError(f"{path}: no (t, alpha) rows")
    return PiecewiseLinearProfile(times, alphas)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def make_slope_profile(config: SlopeProfileConfig) -> SlopeProfile:
    """Build the profile selected by ``config``."""
    if config.type == "constant":
        return ConstantProfile(config.offset)
    if config.type == "sine":
        return SineProfile(config.offset, config.amplitude, config.angular_frequency,
                           config.phase)
    if config.type == "step":
        return StepProfile(config.offset, config.amplitude, config.step_time)
    if config.type == "ramp":
        return ramp_profile(config.offset, config.ramp_rate, config.ramp_start, config.ramp_end)
    return load_piecewise_file(config.file)


def carry_slope(sample: SlopeSample, t: float) -> SlopeSample:
    """``sample`` carried from its own time ``sample.t`` to ``t`` [s] with its derivatives
    (``alpha_ddot`` held): ``alpha + alpha_dot dt + alpha_ddot dt^2 / 2``, ``alpha_dot +
    alpha_ddot dt``, ``dt = t - sample.t`` (also backwards, ``dt < 0``).

    Two samples of one smooth profile carried to the same ``t`` agree up to the third-order
    remainder, whenever each was taken: the realtime plant's slope has no jump when a new
    sample arrives.
    """
    dt = t - sample.t
    alpha_ddot = sample.alpha_ddot
    return SlopeSample(t, sample.alpha + (sample.alpha_dot + 0.5 * alpha_ddot * dt) * dt,
                       sample.alpha_dot + alpha_ddot * dt, alpha_ddot)


def check_slope(alpha: float, robot: RobotParameters) -> None:
    """Raise ``ValueError`` naming ``alpha`` and the climb limit if ``|alpha|`` exceeds it."""
    limit = robot.climb_limit
    if abs(alpha) > limit:
        raise ValueError(
            f"slope alpha = {alpha:.6f} rad ({math.degrees(alpha):.2f} deg) exceeds the climb "
            f"limit asin(r_G/rho) = {limit:.6f} rad ({math.degrees(limit):.2f} deg) of the "
            "configured robot (robot.*)"
        )


def validate_profile(profile: SlopeProfile, robot: RobotParameters, actuator: ActuatorLimits,
                     horizon: float) -> list[str]:
    """Refuse a profile that leaves the climbable range over ``[0, horizon]``.

    Raises ``ValueError`` naming the offending slope and the climb limit. Returns warning texts
    (empty if none) where the holding torque ``M g rho sin(alpha)`` leaves the actuator limits.
    """
    low, high = profile.alpha_range(horizon)
    for alpha in (low, high):
        check_slope(alpha, robot)
    warnings = []
    for alpha in (low, high):
        torque = robot.holding_torque(alpha)
        if not actuator.contains(torque):
            warnings.append(
                f"holding torque M g rho sin(alpha) = {torque:.4f} N m at alpha = {alpha:.4f} rad "
                f"({math.degrees(alpha):.2f} deg) is outside the actuator limits "
                f"[{actuator.torque_min}, {actuator.torque_max}] N m: the robot cannot be held "
                "there"
            )
    return warnings


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(SlopeProfileConfig)
"""Specs of the ``profile.*`` parameters (config/slope.yaml)."""

ProfileFunction = Callable[[float], SlopeSample]


DEFAULT_REALTIME_RATE_HZ = 100.0
"""Default realtime publishing rate of the slope [Hz] (a tenth of the usual control rate)."""


@dataclass(frozen=True)
class SlopeSchedulerOptions:
    """Parameters of slope_scheduler_node alone (``slope.*``)."""

    PARAMETER_PREFIX: ClassVar[str] = "slope."

    realtime_rate_hz: float = parameter(
        DEFAULT_REALTIME_RATE_HZ,
        "realtime mode: publishing rate of slope_state (capped at control_rate_hz; lockstep "
        "sends one sample per step)", "Hz", **POSITIVE)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> SlopeSchedulerOptions:
        """Build from a flat parameter mapping (missing keys take the defaults)."""
        return from_parameters(cls, values)


SLOPE_SCHEDULER_SPECS: tuple[ParameterSpec, ...] = (
    PARAMETER_SPECS + ROBOT_AND_ACTUATOR_SPECS + (CONTROL_RATE_HZ, MODE, HORIZON,
                                                  *REALTIME_SPECS)
    + specs_of(SlopeSchedulerOptions))
"""What slope_scheduler_node declares: the profile, the robot (for the checks), the time base
and its own options (registered as the component ``slope_scheduler``)."""
