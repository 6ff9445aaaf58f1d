"""Sensor stage: what the rig's encoders and load cells make of the true signals.

Each channel takes a true signal ("crane.theta1") and yields the measured value: delayed by
a whole number of communication steps, offset by a bias, with seeded Gaussian noise, then
quantised to the sensor's resolution. The master applies channels to a source signal before
feeding it to any input, so an ideal channel adds no delay of its own.

A dropout (a sensor stuck at its last value, as a frozen encoder or a lost fieldbus frame
looks to the controller) is given in readings: reading n is the one the master takes after
step n (n = 0 at t0). Readings stuck_from .. stuck_from + stuck_samples - 1 repeat the last
reading before them; the noise stream advances as usual, so the readings after a dropout are
the ones the sensor would have given without it.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorSpec:
    noise_std: float = 0.0
    bias: float = 0.0
    quantization: float = 0.0
    delay_steps: int = 0
    stuck_from: int = 0  # first stuck reading (see the module docstring)
    stuck_samples: int = 0  # how many readings stay stuck (0: no dropout)

    def __post_init__(self) -> None:
        if self.delay_steps < 0 or self.stuck_from < 0 or self.stuck_samples < 0:
            raise ValueError(f"sensor delay and dropout counts must be >= 0: {self}")


class SensorChannel:
    def __init__(self, signal: str, spec: SensorSpec, seed: int) -> None:
        self.signal = signal
        self.spec = spec
        # one independent, reproducible stream per signal
        self._rng = np.random.default_rng([seed, zlib.crc32(signal.encode())])
        self._history: deque[float] = deque(maxlen=spec.delay_steps + 1)
        self._readings = 0  # readings taken so far
        self._held: float | None = None  # the last reading reported

    def measure(self, true_value: float) -> float:
        """Push the newest true value; return the measurement the sensor reports now."""
        s = self.spec
        self._history.append(true_value)
        value = self._history[0] + s.bias  # oldest kept sample: delay_steps old once full
        if s.noise_std > 0.0:
            value += s.noise_std * float(self._rng.standard_normal())
        if s.quantization > 0.0 and math.isfinite(value):
            # round half up, as an encoder's count would (not Python's half-to-even)
            value = math.floor(value / s.quantization + 0.5) * s.quantization
        n = self._readings
        self._readings += 1
        stuck = s.stuck_from <= n < s.stuck_from + s.stuck_samples
        if stuck and self._held is not None:
            return self._held  # a dropout from reading 0 holds that first reading
        self._held = value
        return value
