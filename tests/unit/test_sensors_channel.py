"""One sensor channel's reading: delay, then bias, then seeded Gaussian noise, then
quantisation (rounded half up), with hand-computed values (orchestrator/sensors.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.sensors import SensorChannel, SensorSpec


def readings(spec: SensorSpec, values: list[float], signal: str = "crane.theta1", seed: int = 0):
    ch = SensorChannel(signal, spec, seed)
    return [ch.measure(v) for v in values]


def test_bias_is_added():
    assert readings(SensorSpec(bias=0.25), [1.0, -2.0]) == [1.25, -1.75]
    assert readings(SensorSpec(bias=-0.5), [0.0]) == [-0.5]


def test_quantisation_rounds_half_up_to_the_resolution():
    """floor(x / q + 1/2) q, as an encoder's count: 0.125 is half a count of 0.25 and goes up,
    -0.125 goes up too (to 0, not to -0.25 as rounding half away from zero would)."""
    q = SensorSpec(quantization=0.25)
    values = [0.1, 0.125, 0.3, 0.374, 0.375, -0.125, -0.2, -0.376]
    assert readings(q, values) == [0.0, 0.25, 0.25, 0.25, 0.5, 0.0, -0.25, -0.5]
    coarse = SensorSpec(quantization=2.0)  # a resolution above 1 works the same way
    assert readings(coarse, [2.9, 3.0, -1.0, -1.1]) == [2.0, 4.0, 0.0, -2.0]


def test_quantisation_passes_non_finite_values_through():
    """A NaN (a failed sensor, e.g. a scenario's NaN input event) or an infinity has no count:
    it reaches the controller as it is instead of crashing the run."""
    out = readings(SensorSpec(quantization=0.25), [math.nan, math.inf, -math.inf, 0.3])
    assert math.isnan(out[0]) and out[1:] == [math.inf, -math.inf, 0.25]


def test_the_stages_act_in_order_delay_bias_noise_quantisation():
    """Delay 1 step, bias 0.1, resolution 0.25 on 0, 1, 2: the delayed values 0, 0, 1 plus
    the bias are 0.1, 0.1, 1.1 and quantise to 0, 0, 1 (quantising before the bias would give
    0.1, 0.1, 1.1)."""
    spec = SensorSpec(bias=0.1, quantization=0.25, delay_steps=1)
    assert readings(spec, [0.0, 1.0, 2.0]) == [0.0, 0.0, 1.0]


def test_a_delay_of_three_steps_reports_the_first_value_until_it_has_three_behind_it():
    """delay_steps = 3 on true values 1, 2, .., 7: reading n is the true value of step n - 3;
    before three steps have passed the sensor reports the oldest sample it has, the first
    true value, not 0."""
    out = readings(SensorSpec(delay_steps=3), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert out == [1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 4.0]


def test_noise_is_gaussian_with_the_given_standard_deviation():
    """4000 readings of a constant 5.0 with noise_std 0.01 (seeded, so the figures are fixed):
    mean within 4 standard errors of 5.0, sample deviation within 5 % of 0.01, no reading
    beyond 6 sigma (a heavy-tailed or a missing noise would fail one of them)."""
    r = np.array(readings(SensorSpec(noise_std=0.01), [5.0] * 4000, seed=3)) - 5.0
    assert abs(r.mean()) < 4 * 0.01 / math.sqrt(4000)
    assert r.std() == pytest.approx(0.01, rel=0.05)
    assert np.abs(r).max() < 6 * 0.01


def test_noise_stream_is_the_same_in_every_version():
    """[sensors].seed makes a run reproducible: the first readings of a noisy channel are
    these numbers (numpy's default_rng seeded with (seed, crc32 of the signal name); the noise
    is added, scaled by noise_std). A change of generator, seeding or sign changes every noisy
    run and must be a deliberate, documented one."""
    z = [1.7404709479168703, -0.7910557017773918, 0.169089049917381]
    assert readings(SensorSpec(noise_std=1.0), [0.0] * 3) == z
    assert readings(SensorSpec(noise_std=0.5), [2.0] * 3) == [2.0 + 0.5 * v for v in z]
    other = readings(SensorSpec(noise_std=1.0), [0.0] * 3, signal="crane.psi1", seed=7)
    assert other == [0.01478241240323074, -1.774339783389421, -0.809609269708401]


def test_a_negative_count_is_refused_with_the_spec_in_the_message():
    with pytest.raises(ValueError, match=r"must be >= 0: SensorSpec\(.*delay_steps=-1"):
        SensorSpec(delay_steps=-1)
    with pytest.raises(ValueError, match=r"stuck_samples=-3"):
        SensorSpec(stuck_from=2, stuck_samples=-3)
