"""A regular ship motion as harmonics of one common period (the periodic bound's sea)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from orchestrator.control.bound_scenario import BoundError

#: longest common period accepted: beyond it the "periodic" optimum needs more harmonics than
#: the LP can hold and the motion is, for practical purposes, not periodic
MAX_PERIOD_S = 600.0


@dataclass(frozen=True)
class ShipHarmonics:
    """A regular ship motion as harmonics of one common period: d(t) = Re sum D_k e^{i k w0 t}."""

    period: float
    phasors: tuple[tuple[int, np.ndarray], ...]  # (k, D (6,) complex) over d = [r, p, r', p', ..]

    @property
    def omega0(self) -> float:
        return 2.0 * math.pi / self.period


def common_period(periods: Sequence[float], max_period: float = MAX_PERIOD_S) -> float:
    """The least common multiple of `periods` (s), if their ratios are rational with small terms;
    BoundError otherwise (the motion is then not periodic over any usable horizon)."""
    periods = [float(p) for p in periods]
    if not periods or not all(math.isfinite(p) and p > 0 for p in periods):
        raise BoundError(f"ship periods must be finite and > 0, got {periods}")
    total = periods[0]
    for p in periods[1:]:
        ratio = Fraction(total / p).limit_denominator(1000)
        if abs(ratio.numerator * p - ratio.denominator * total) > 1e-6 * max(total, p):
            raise BoundError(
                f"ship periods {total:g} s and {p:g} s are incommensurate: the motion is not "
                "periodic, so the periodic bound does not apply"
            )
        total = ratio.denominator * total
        if total > max_period:
            raise BoundError(
                f"ship periods {periods} s have a common period of {total:g} s, longer than the "
                f"{max_period:g} s the bound handles: treat the motion as not periodic"
            )
    return total


def ship_harmonics(ship: Mapping[str, float]) -> ShipHarmonics:
    """Roll and pitch (ShipMotion: a sin(2 pi t / T + phase)) as phasors of the common period."""
    parts = []
    for j, name in enumerate(("roll", "pitch")):
        amp = float(ship.get(f"{name}_amplitude", 0.0))
        if amp != 0.0:
            parts.append(
                (j, amp, float(ship[f"{name}_period"]), float(ship.get(f"{name}_phase", 0)))
            )
    if not parts:
        raise BoundError("calm sea (roll and pitch amplitudes 0): there is no swing to reduce")
    period = common_period([p[2] for p in parts])
    phasors = []
    for j, amp, per, phase in parts:
        k = round(period / per)
        w = 2.0 * math.pi / per
        x = -1j * amp * np.exp(1j * phase)  # a sin(w t + phase) = Re(x e^{i w t})
        d = np.zeros(6, dtype=complex)
        d[j], d[2 + j], d[4 + j] = x, 1j * w * x, -(w**2) * x
        phasors.append((k, d))
    return ShipHarmonics(period=period, phasors=tuple(phasors))
