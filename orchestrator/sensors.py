"""Sensor stage: what the rig's encoders and load cells make of the true signals.

Each channel takes a true signal ("crane.theta1") and yields the measured value: delayed by
a whole number of communication steps, offset by a bias, with seeded Gaussian noise, then
quantised to the sensor's resolution. The master applies channels to a source signal before
feeding it to any input, so an ideal channel adds no delay of its own.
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


class SensorChannel:
    def __init__(self, signal: str, spec: SensorSpec, seed: int) -> None:
        self.signal = signal
        self.spec = spec
        # one independent, reproducible stream per signal
        self._rng = np.random.default_rng([seed, zlib.crc32(signal.encode())])
        self._history: deque[float] = deque(maxlen=spec.delay_steps + 1)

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
        return value
