"""Sensor model of the simulated plant: what the robot's sensors report of its state (ROS-free).

The plant integrates the true state; ``plant_state`` carries a *reading* of it. A reading of the
true sample ``(theta, theta_dot, phi, phi_dot)`` at ``t_m`` is, channel by channel:

1. **Noise**: ``value + std * z`` with ``z`` standard normal. The draws come from
   ``numpy.random.default_rng(sensor.seed)``, four per reading, always in the order
   ``CHANNELS`` (theta, theta_dot, phi, phi_dot), also for channels whose std is 0 (so switching
   one channel's noise on or off never changes another channel's stream). A channel with std 0
   is passed through unchanged.
2. **Encoder quantization** of the angles theta and phi (not of the rates): the nearest multiple
   of the step ``q``, ``q * floor(value / q + 1/2)`` (a value exactly half-way between two counts
   goes to the upper one, also for negative values). Quantization acts on the noisy value: the
   encoder counts what the shaft does, so a reported angle is always a whole number of counts.
3. **Delay** of ``k = sensor.delay_periods`` whole periods: the sample published at step ``n``
   reports the reading taken at step ``n - k``; before that (``n < k``) the sensor has nothing
   newer than its first reading and reports the reading of ``t_0``. So the stream with delay
   ``k`` is the undelayed stream of readings shifted by exactly ``k`` samples, its first
   reading repeated ``k`` times in front.

Everything 0 (the default) is off: no draw, no arithmetic, the reading is the true sample.
Units: angles [rad], rates [rad/s]. One reading per sample, in seq order: the noise stream is a
function of the seed and the seq alone, so the node graph in lockstep and ``pdsr_offline`` see
the same readings. :class:`Sensor` is one robot (floats), :class:`SensorBank` many (numpy
arrays over runs, ``pdsr_offline --batch``); both give the same bits for the same config.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pdsr_common.parameter_schema import check_fields, from_parameters, parameter, specs_of
from pdsr_common.parameter_spec import ParameterSpec

CHANNELS: tuple[str, ...] = ("theta", "theta_dot", "phi", "phi_dot")
"""Order of the four channels in a reading and of the four normal draws per reading."""
NOISE_BLOCK = 256
"""Readings' worth of normal draws taken from the generator at once (the stream does not
depend on it: a block of ``B x 4`` draws equals ``B`` draws of 4)."""

@dataclass(frozen=True)
class SensorConfig:
    """Parameters of the sensor model (module docstring); all 0 = a perfect sensor."""

    PARAMETER_PREFIX: ClassVar[str] = "sensor."

    seed: int = parameter(0, "seed of the measurement noise (numpy default_rng)", min_value=0)
    theta_noise_std: float = parameter(
        0.0, "std of the Gaussian noise on the reported theta (0: none)", "rad", min_value=0.0)
    theta_dot_noise_std: float = parameter(
        0.0, "std of the Gaussian noise on the reported theta_dot (0: none)", "rad/s",
        min_value=0.0)
    phi_noise_std: float = parameter(
        0.0, "std of the Gaussian noise on the reported phi (0: none)", "rad", min_value=0.0)
    phi_dot_noise_std: float = parameter(
        0.0, "std of the Gaussian noise on the reported phi_dot (0: none)", "rad/s",
        min_value=0.0)
    quantization_step: float = parameter(
        0.0, "encoder resolution: reported theta and phi are the nearest multiple (0: none)",
        "rad", min_value=0.0)
    delay_periods: int = parameter(
        0, "the state published at step n is the reading of step n - k (the first reading "
        "before that; 0: none)", "periods", min_value=0)

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def noise_std(self) -> tuple[float, float, float, float]:
        """The stds in ``CHANNELS`` order [rad, rad/s, rad, rad/s]."""
        return (float(self.theta_noise_std), float(self.theta_dot_noise_std),
                float(self.phi_noise_std), float(self.phi_dot_noise_std))

    @property
    def noisy(self) -> bool:
        """True when any channel has noise."""
        return any(std > 0.0 for std in self.noise_std)

    @property
    def enabled(self) -> bool:
        """True unless the sensor is perfect (no noise, no quantization, no delay); the seed
        alone changes nothing."""
        return self.noisy or self.quantization_step > 0.0 or self.delay_periods > 0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> SensorConfig:
        """From a flat mapping (``sensor.*``); missing keys take the defaults."""
        return from_parameters(cls, values)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(SensorConfig)
"""The sensor model's parameters (config/plant.yaml, ``sensor.*``; plant_node declares them)."""


def quantize(value: float, step: float) -> float:
    """The nearest multiple of ``step`` [rad] to ``value`` [rad], ties to the upper one;
    ``step = 0`` returns ``value`` unchanged."""
    if step <= 0.0:
        return value
    return math.floor(value / step + 0.5) * step


class Sensor:
    """The sensors of one robot: :meth:`read` once per sample, in seq order."""

    def __init__(self, config: SensorConfig, block: int = NOISE_BLOCK) -> None:
        if block < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self.config = config
        self._block = block
        self._std = config.noise_std
        self._noisy = config.noisy
        self._step = float(config.quantization_step)
        self.reset()

    def reset(self) -> None:
        """Back to before the first reading (the noise stream restarts from the seed)."""
        self._rng = np.random.default_rng(self.config.seed)
        self._draws: list[list[float]] = []
        self._next_draw = 0
        self._pipeline: deque[tuple[float, float, float, float]] = deque(
            maxlen=self.config.delay_periods + 1)

    def _normals(self) -> list[float]:
        if self._next_draw == len(self._draws):
            self._draws = self._rng.standard_normal((self._block, len(CHANNELS))).tolist()
            self._next_draw = 0
        row = self._draws[self._next_draw]
        self._next_draw += 1
        return row

    def sense(self, theta: float, theta_dot: float, phi: float, phi_dot: float
              ) -> tuple[float, float, float, float]:
        """The undelayed reading of a true sample (draws the noise of one reading)."""
        values = [theta, theta_dot, phi, phi_dot]
        if self._noisy:
            for i, z in enumerate(self._normals()):
                if self._std[i] > 0.0:
                    values[i] = values[i] + self._std[i] * z
        if self._step > 0.0:
            values[0] = quantize(values[0], self._step)
            values[2] = quantize(values[2], self._step)
        return values[0], values[1], values[2], values[3]

    def read(self, theta: float, theta_dot: float, phi: float, phi_dot: float
             ) -> tuple[float, float, float, float]:
        """Sense the true sample of the next step; return what is reported for that step
        ``(theta, theta_dot, phi, phi_dot)`` (the reading ``delay_periods`` steps old)."""
        self._pipeline.append(self.sense(theta, theta_dot, phi, phi_dot))
        return self._pipeline[0]


class SensorBank:
    """The sensors of ``len(configs)`` robots at once (arrays over runs); run ``i`` gives the
    same readings as ``Sensor(configs[i])``. ``samples`` (optional): readings the run will take,
    which bounds the delay line's memory."""

    def __init__(self, configs: Sequence[SensorConfig], samples: int | None = None,
                 block: int = NOISE_BLOCK) -> None:
        if not configs:
            raise ValueError("a SensorBank needs at least one run")
        if block < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self.configs = tuple(configs)
        self.runs = len(self.configs)
        self._block = block
        self._std = np.array([c.noise_std for c in self.configs], dtype=float).T  # (4, runs)
        self._has_noise = self._std > 0.0
        self._noisy_runs = [i for i, c in enumerate(self.configs) if c.noisy]
        step = np.array([float(c.quantization_step) for c in self.configs])
        self._quantized = step > 0.0
        self._step = np.where(self._quantized, step, 1.0)  # 1.0: never used, avoids x / 0
        self._delay = np.array([c.delay_periods for c in self.configs], dtype=np.int64)
        longest = int(self._delay.max())
        self._ring_length = 1 + (longest if samples is None else min(longest, samples))
        self.reset()

    def reset(self) -> None:
        """Back to before the first reading."""
        self._rngs = [np.random.default_rng(c.seed) for c in self.configs]
        self._draws = np.zeros((self._block, len(CHANNELS), self.runs))
        self._next_draw = self._block
        self._ring = np.empty((self._ring_length, len(CHANNELS), self.runs))
        self._n = 0

    def _normals(self) -> np.ndarray:
        if self._next_draw == self._block:
            for i in self._noisy_runs:
                self._draws[:, :, i] = self._rngs[i].standard_normal(
                    (self._block, len(CHANNELS)))
            self._next_draw = 0
        row = self._draws[self._next_draw]
        self._next_draw += 1
        return row

    def read(self, theta: np.ndarray, theta_dot: np.ndarray, phi: np.ndarray,
             phi_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`Sensor.read` of every run (new arrays; the inputs are not kept)."""
        values = np.array(np.broadcast_arrays(theta, theta_dot, phi, phi_dot), dtype=float)
        if self._noisy_runs:
            values = np.where(self._has_noise, values + self._std * self._normals(), values)
        for channel in (0, 2):
            values[channel] = np.where(
                self._quantized, np.floor(values[channel] / self._step + 0.5) * self._step,
                values[channel])
        self._ring[self._n % self._ring_length] = values
        source = np.maximum(self._n - self._delay, 0) % self._ring_length
        reported = self._ring[source, :, np.arange(self.runs)].T  # (4, runs)
        self._n += 1
        return reported[0], reported[1], reported[2], reported[3]
