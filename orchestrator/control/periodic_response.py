"""The periodic steady state on a grid over one common period: every output's response to the
ship and to one interpolated command pulse (from the plant's frequency response at the
harmonics, by inverse FFT), and the linear model's own uncontrolled amplitudes."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from orchestrator.control.bound_scenario import ANGLE_INDEX, BoundError
from orchestrator.control.periodic_ship import ShipHarmonics

FrequencyResponse = Callable[[float], tuple[np.ndarray, np.ndarray]]


def synth(coef: np.ndarray, n: int) -> np.ndarray:
    """x(t_m) = Re sum_k X_k e^{i k w0 t_m} on n uniform samples of one period (last axis k;
    harmonics at or above n / 2 are dropped)."""
    c = np.zeros((*coef.shape[:-1], n // 2 + 1), dtype=complex)
    kk = min(coef.shape[-1], n // 2)
    c[..., :kk] = coef[..., :kk] * (n / 2.0)
    c[..., 0] = coef[..., 0].real * n
    return np.fft.irfft(c, n)


class Responses:
    """Every output's response on an n-point grid to the ship and to one command pulse."""

    def __init__(
        self, response: FrequencyResponse, ship: ShipHarmonics, n: int, m: int, h: float
    ) -> None:
        T, w0 = ship.period, ship.omega0
        K = n // 2 - 1
        self.n, self.m, self.r = n, m, n // m
        self.period = T
        k = np.arange(K + 1)
        Gu = np.zeros((12, 4, K + 1), dtype=complex)
        Yd = np.zeros((12, K + 1), dtype=complex)
        ship_k = dict(ship.phasors)
        for i in range(K + 1):
            # at k = 0 a plant with a free mode (e.g. yaw) may have no finite DC gain: take
            # the limit a hair above zero (its imaginary part is then ~0)
            g_u, g_d = response(i * w0 if i else 1e-9 * w0)
            Gu[:, :, i] = g_u if i else g_u.real
            if i in ship_k:
                Yd[:, i] = g_d @ ship_k[i]
        if not (np.all(np.isfinite(Gu)) and np.all(np.isfinite(Yd))):
            raise BoundError("the linear plant's frequency response is not finite")
        dt_u = T / m
        # Fourier coefficients of the hat of half-width dt_u about t = 0 (linear interpolation
        # between the command samples)
        pulse = np.empty(K + 1, dtype=complex)
        pulse[0] = dt_u / T
        wk = w0 * k[1:]
        pulse[1:] = (2.0 / T) * dt_u * np.sinc(wk * dt_u / (2.0 * math.pi)) ** 2
        #: finite difference over h: the winch's rate limit acts per co-simulation step
        self.diff = np.concatenate([[0.0], (np.exp(1j * wk * h) - 1.0) / h])
        self.Gu, self.Yd, self.pulse = Gu, Yd, pulse
        self.base = synth(Yd, n)  # (12, n)
        self.impulse = synth(Gu * pulse, n)  # (12, 4, n): output o, pulse of tagline j at 0
        self.base_rate = synth(Yd * self.diff, n)
        self.impulse_rate = synth(Gu * pulse * self.diff, n)

    def rows(self, kernel: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """d signal(t_idx) / d u_{j,s}: kernel (4, n) the response to a pulse at sample 0."""
        shift = (idx[:, None] - self.r * np.arange(self.m)[None, :]) % self.n
        return np.hstack([kernel[j][shift] for j in range(4)])

    def signal(self, kernel: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The response (n,) to commands u (4, m) through kernel (4, n), by circular convolution."""
        up = np.zeros((4, self.n))
        up[:, :: self.r] = u
        return np.fft.irfft(np.sum(np.fft.rfft(kernel) * np.fft.rfft(up), axis=0), self.n)


def linear_uncontrolled(params: Any, ship: ShipHarmonics, n: int = 4096) -> dict[str, float]:
    """Half peak-to-peak (rad) of every angle of the linear model with the taglines slack."""
    from exudyn_model.linear import frequency_response, linearize

    plant = linearize(params, np.zeros(4), np.zeros(4))
    Y = np.zeros((12, max(k for k, _ in ship.phasors) + 1), dtype=complex)
    for k, d in ship.phasors:
        Y[:, k] = frequency_response(plant, k * ship.omega0)[1] @ d
    y = synth(Y, n)
    return {a: 0.5 * float(np.ptp(y[o])) for a, o in ANGLE_INDEX.items()}
