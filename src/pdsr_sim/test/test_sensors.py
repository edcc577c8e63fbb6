"""The sensor model: noise statistics, determinism, quantization, delay, validation (no ROS)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pdsr_sim.sensors import CHANNELS, Sensor, SensorBank, SensorConfig, quantize

# A constant true sample (theta, theta_dot, phi, phi_dot): the readings' deviations from it are
# the noise alone.
TRUE = (0.1, -0.2, 3.0, 1.5)
STDS = dict(theta_noise_std=1e-3, theta_dot_noise_std=2e-2, phi_noise_std=3e-3,
            phi_dot_noise_std=4e-2)
SAMPLES = 20_000
SIGMAS = 5.0  # bounds at 5 standard errors: a false failure has probability ~6e-7 per check


def _stream(config: SensorConfig, samples: int, true=TRUE, **kwargs) -> np.ndarray:
    """(samples, 4) readings of the constant sample ``true``; with ``true`` a callable, of the
    sample ``true(n)``."""
    sensor = Sensor(config, **kwargs)
    rows = [sensor.read(*(true(n) if callable(true) else true)) for n in range(samples)]
    return np.array(rows)


def _ramp(n: int) -> tuple[float, float, float, float]:
    """A true sample that differs at every step (so a shift is visible)."""
    return (0.01 * n, 0.5 - 0.003 * n, -0.02 * n, 0.007 * n)


def test_noise_has_the_configured_mean_and_std():
    config = SensorConfig(seed=3, **STDS)
    deviations = _stream(config, SAMPLES) - np.array(TRUE)
    for i, std in enumerate(config.noise_std):
        column = deviations[:, i]
        # Standard error of the mean: std / sqrt(N); of the sample std (normal data):
        # std / sqrt(2 (N - 1)).
        assert abs(column.mean()) <= SIGMAS * std / math.sqrt(SAMPLES), CHANNELS[i]
        assert abs(column.std(ddof=1) - std) <= SIGMAS * std / math.sqrt(2 * (SAMPLES - 1)), \
            CHANNELS[i]
    # Independent channels: correlation coefficients have standard error ~1 / sqrt(N).
    correlation = np.corrcoef(deviations.T)
    off_diagonal = correlation[~np.eye(4, dtype=bool)]
    assert np.max(np.abs(off_diagonal)) <= SIGMAS / math.sqrt(SAMPLES)
    # ... and independent in time: the lag-1 autocorrelation of each channel.
    for i in range(4):
        column = deviations[:, i] - deviations[:, i].mean()
        lag1 = np.dot(column[:-1], column[1:]) / np.dot(column, column)
        assert abs(lag1) <= SIGMAS / math.sqrt(SAMPLES), CHANNELS[i]


def test_noise_is_gaussian_in_its_tails():
    """Share of |z| > 2 of a normal distribution: 2 (1 - Phi(2)) = 0.0455; a binomial share's
    standard error is sqrt(p (1 - p) / N)."""
    config = SensorConfig(seed=11, theta_noise_std=1e-3)
    z = (_stream(config, SAMPLES)[:, 0] - TRUE[0]) / 1e-3
    p = math.erfc(2.0 / math.sqrt(2.0))
    share = np.mean(np.abs(z) > 2.0)
    assert abs(share - p) <= SIGMAS * math.sqrt(p * (1 - p) / SAMPLES)


def test_same_seed_same_stream_other_seed_other_stream():
    config = SensorConfig(seed=7, **STDS)
    first, second = _stream(config, 500), _stream(config, 500)
    assert np.array_equal(first, second)
    other = _stream(SensorConfig(seed=8, **STDS), 500)
    assert not np.any(other == first)  # every draw differs (continuous distribution)
    sensor = Sensor(config)
    before = [sensor.read(*TRUE) for _ in range(300)]
    sensor.reset()
    assert [sensor.read(*TRUE) for _ in range(300)] == before


def test_stream_does_not_depend_on_the_draw_block():
    config = SensorConfig(seed=5, **STDS)
    reference = _stream(config, 700, block=1)  # one generator call per reading
    for block in (7, 256, 1000):
        assert np.array_equal(_stream(config, 700, block=block), reference), block


def test_noise_is_seeded_numpy_default_rng_in_channel_order():
    """An independent reconstruction: reading n = true + std * rng.standard_normal(4)[i]
    of ``numpy.random.default_rng(seed)``, channels theta, theta_dot, phi, phi_dot."""
    config = SensorConfig(seed=42, **STDS)
    rng = np.random.default_rng(42)
    expected = [tuple(v + s * z for v, s, z in zip(TRUE, config.noise_std,
                                                    rng.standard_normal(4), strict=True))
                for _ in range(50)]
    assert [tuple(row) for row in _stream(config, 50)] == expected


def test_switching_one_channel_leaves_the_other_streams_alone():
    both = _stream(SensorConfig(seed=2, theta_noise_std=1e-3, phi_dot_noise_std=1e-2), 300)
    theta_only = _stream(SensorConfig(seed=2, theta_noise_std=1e-3), 300)
    assert np.array_equal(both[:, 0], theta_only[:, 0])
    # Channels without noise are passed through to the bit.
    assert np.all(theta_only[:, 1:] == np.array(TRUE[1:]))


@pytest.mark.parametrize(("value", "step", "expected"), [
    # step 0.25 = 2^-2 and these values are exact in binary, so value / step is exact:
    (0.3, 0.25, 0.25),     # 1.2 + 0.5 = 1.7 -> floor 1 -> 0.25
    (0.375, 0.25, 0.5),    # 1.5 + 0.5 = 2.0 -> 2 -> 0.5 (half-way: the upper count)
    (0.37, 0.25, 0.25),    # 1.48 + 0.5 = 1.98 -> 1
    (-0.3, 0.25, -0.25),   # -1.2 + 0.5 = -0.7 -> floor -1 -> -0.25
    (-0.375, 0.25, -0.25),  # -1.5 + 0.5 = -1.0 -> -1 -> -0.25 (half-way: the upper count)
    (-0.38, 0.25, -0.5),   # -1.52 + 0.5 = -1.02 -> -2 -> -0.5
    (0.0, 0.25, 0.0),
    (1.0, 0.25, 1.0),
    (3.1, 0.5, 3.0),       # 6.2 + 0.5 = 6.7 -> 6 -> 3.0
    (0.123, 0.0, 0.123),   # step 0: unchanged
])
def test_quantize_hand_values(value, step, expected):
    assert quantize(value, step) == expected


def test_quantization_applies_to_the_angles_only_after_the_noise():
    step = 2.0 ** -10  # ~1e-3 rad, exact in binary
    config = SensorConfig(seed=1, theta_noise_std=5e-3, theta_dot_noise_std=1e-2,
                          phi_noise_std=5e-3, quantization_step=step)
    readings = _stream(config, 1000)
    for channel in (0, 2):  # theta, phi: whole counts
        counts = readings[:, channel] / step
        assert np.array_equal(counts, np.round(counts)), CHANNELS[channel]
    # The noise acts before the encoder: the counts vary over many values, not just the one
    # of the true value (a noise std of 5 counts).
    assert len(np.unique(readings[:, 0])) > 10
    # The rates are not quantized.
    assert not np.array_equal(readings[:, 1] / step, np.round(readings[:, 1] / step))
    # Quantization error of a noise-free reading: at most half a step.
    exact = _stream(SensorConfig(quantization_step=0.01), 200, true=_ramp)
    truth = np.array([_ramp(n) for n in range(200)])
    assert np.max(np.abs(exact[:, [0, 2]] - truth[:, [0, 2]])) <= 0.005 + 1e-15
    assert np.array_equal(exact[:, [1, 3]], truth[:, [1, 3]])


@pytest.mark.parametrize("delay", [1, 3, 10])
def test_delay_shifts_the_stream_by_exactly_k_samples(delay):
    """Reading reported at n = undelayed reading of max(n - k, 0), noise included."""
    base = dict(seed=9, theta_noise_std=1e-3, phi_dot_noise_std=1e-2, quantization_step=1e-3)
    undelayed = _stream(SensorConfig(**base), 60, true=_ramp)
    delayed = _stream(SensorConfig(**base, delay_periods=delay), 60, true=_ramp)
    assert np.array_equal(delayed[delay:], undelayed[:-delay])
    # Before the first reading is k steps old, the first reading is reported.
    assert np.array_equal(delayed[:delay], np.repeat(undelayed[:1], delay, axis=0))
    # Noise-free: the true samples shifted.
    plain = _stream(SensorConfig(delay_periods=delay), 30, true=_ramp)
    assert [tuple(r) for r in plain[delay:]] == [_ramp(n) for n in range(30 - delay)]


def test_default_is_off_and_passes_values_unchanged():
    config = SensorConfig()
    assert not config.enabled and not config.noisy
    assert not SensorConfig(seed=123).enabled  # a seed alone changes nothing
    assert SensorConfig(delay_periods=1).enabled and SensorConfig(quantization_step=1e-3).enabled
    assert [tuple(r) for r in _stream(config, 5, true=_ramp)] == [_ramp(n) for n in range(5)]


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"theta_noise_std": -1e-3}, "sensor.theta_noise_std"),
    ({"phi_dot_noise_std": math.nan}, "sensor.phi_dot_noise_std"),
    ({"theta_dot_noise_std": math.inf}, "sensor.theta_dot_noise_std"),
    ({"quantization_step": -0.1}, "sensor.quantization_step"),
    ({"delay_periods": -1}, "sensor.delay_periods"),
    ({"delay_periods": 1.5}, "sensor.delay_periods"),
    ({"seed": -3}, "sensor.seed"),
    ({"seed": True}, "sensor.seed"),
])
def test_bad_configs_are_refused_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        SensorConfig(**kwargs)


@pytest.mark.parametrize(("values", "name"), [
    ({"sensor.theta_noise_std": -1e-4}, "sensor.theta_noise_std"),
    ({"sensor.delay_periods": 2.5}, "sensor.delay_periods"),
    ({"sensor.seed": "one"}, "sensor.seed"),
    ({"sensor.quantization_step": -1e-3}, "sensor.quantization_step"),
])
def test_bad_parameters_are_refused_naming_them(values, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        SensorConfig.from_parameters(values)


def test_from_parameters():
    config = SensorConfig.from_parameters({"sensor.seed": 4, "sensor.theta_noise_std": 2e-4,
                                           "sensor.delay_periods": 2.0, "tsmc.k": 1})
    assert config == SensorConfig(seed=4, theta_noise_std=2e-4, delay_periods=2)
    assert SensorConfig.from_parameters({}) == SensorConfig()


def test_bank_gives_each_run_the_bits_of_its_scalar_sensor():
    configs = [SensorConfig(seed=1, **STDS),
               SensorConfig(seed=2, theta_noise_std=1e-3, delay_periods=3),
               SensorConfig(),  # a perfect sensor in the same bank
               SensorConfig(seed=1, phi_noise_std=1e-2, quantization_step=2e-3, delay_periods=1)]
    samples = 40
    bank = SensorBank(configs, samples=samples, block=16)
    runs = len(configs)
    # Run r's true sample at n: _ramp(n) scaled per run, so the runs differ.
    got = np.empty((samples, 4, runs))
    for n in range(samples):
        true = np.array([[v * (1 + r) for r in range(runs)] for v in _ramp(n)])
        got[n] = np.array(bank.read(*true))
    for r, config in enumerate(configs):
        expected = _stream(config, samples, true=lambda n, r=r: tuple(v * (1 + r)
                                                                      for v in _ramp(n)))
        assert np.array_equal(got[:, :, r], expected), r


def test_bank_delay_longer_than_the_run():
    bank = SensorBank([SensorConfig(delay_periods=1000)], samples=5)
    first = bank.read(np.array([1.0]), np.array([2.0]), np.array([3.0]), np.array([4.0]))
    for n in range(4):
        later = bank.read(*(np.array([v + n + 1.0]) for v in (1.0, 2.0, 3.0, 4.0)))
        assert [float(a[0]) for a in later] == [float(a[0]) for a in first] == [1, 2, 3, 4]


def test_the_smallest_draw_block_is_one_reading():
    """block = 1 (one generator call per reading) is allowed for the bank as for the scalar
    sensor and gives the same bits; 0 readings per block is refused for both."""
    config = SensorConfig(seed=4, **STDS)
    bank = SensorBank([config], block=1)
    rows = [tuple(float(a[0]) for a in bank.read(*(np.array([v]) for v in TRUE)))
            for _ in range(30)]
    assert rows == [tuple(row) for row in _stream(config, 30, block=1)]
    for make in (lambda: Sensor(config, block=0), lambda: SensorBank([config], block=0)):
        with pytest.raises(ValueError, match="block must be >= 1"):
            make()
