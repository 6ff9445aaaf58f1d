"""The operability statistics (orchestrator/operability/stats.py) with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.operability import stats as st


def narrow_band(sigma: float, f0: float, duration: float, seed: int, dt: float = 0.05):
    """A zero-mean narrow-band Gaussian process with standard deviation sigma (its maxima
    are Rayleigh(sigma)): equal random-phase harmonics at the record's own frequencies k / T
    within +-10 % of f0, so the record's variance is exactly sigma^2."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    k = np.arange(math.ceil(0.9 * f0 * duration), math.floor(1.1 * f0 * duration) + 1)
    f = k / duration
    a = sigma * math.sqrt(2.0 / len(k))
    phase = rng.uniform(0, 2 * math.pi, len(k))
    return t, (a * np.cos(2 * math.pi * f[:, None] * t[None, :] + phase[:, None])).sum(axis=0)


def test_mpm_of_a_narrow_band_process_is_sigma_sqrt_2_ln_n():
    sigma, f0, duration = 2.0, 0.1, 3600.0  # 360 cycles
    expected = sigma * math.sqrt(2.0 * math.log(f0 * duration))
    records = [narrow_band(sigma, f0, duration, seed)[1] for seed in range(8)]
    for x in records:
        assert abs(st.zero_upcrossings(x) - f0 * duration) <= 0.05 * f0 * duration
        assert st.mpm_peaks(x) == pytest.approx(st.mpm(x), rel=0.03)
        assert np.std(x) == pytest.approx(sigma, rel=1e-6)
        assert st.mpm(x) == pytest.approx(expected, rel=0.01)
        assert st.mpm_peaks(x) == pytest.approx(expected, rel=0.03)
    x = records[0]
    # a steady offset adds to the extreme of |x|, whatever its sign
    assert st.mpm(x - 3.0) == pytest.approx(st.mpm(x) + 3.0 - abs(np.mean(x)), rel=1e-9)


def test_mpm_is_the_mode_of_the_largest_of_n_rayleigh_maxima():
    """The MPM sigma sqrt(2 ln N) is (asymptotically) the mode of the largest of N Rayleigh
    maxima; the Gumbel fit of simulated maxima finds that mode."""
    sigma, n = 1.5, 500
    x = np.linspace(0.01, 8.0 * sigma, 200_001)
    cdf = 1.0 - np.exp(-(x**2) / (2 * sigma**2))
    pdf = x / sigma**2 * np.exp(-(x**2) / (2 * sigma**2))
    log_density = (n - 1) * np.log(cdf) + np.log(pdf)
    exact_mode = x[np.argmax(log_density)]
    assert exact_mode == pytest.approx(sigma * math.sqrt(2 * math.log(n)), rel=0.03)
    rng = np.random.default_rng(7)
    maxima = rng.rayleigh(sigma, size=(4000, n)).max(axis=1)
    assert st.gumbel_mode(maxima) == pytest.approx(exact_mode, rel=0.02)
    assert math.isnan(st.gumbel_mode([1.0, 2.0]))


def test_a_short_record_has_no_mpm():
    _, x = narrow_band(1.0, 0.1, 60.0, seed=2)  # about 6 cycles
    assert math.isnan(st.mpm(x)) and math.isnan(st.mpm_peaks(x))
    assert math.isfinite(st.mpm(x, min_crossings=3))
    assert math.isnan(st.mpm(np.zeros(1000)))


def test_p90_and_cell_statistics():
    assert st.p90(range(1, 11)) == pytest.approx(9.1)  # linear between order statistics
    s = st.cell_statistics([1.0, 2.0, 3.0, math.nan])
    assert s["n"] == 3 and s["mean"] == 2.0 and s["max"] == 3.0 and s["min"] == 1.0
    assert s["p90"] == pytest.approx(2.8) and s["std"] == pytest.approx(1.0)
    empty = st.cell_statistics([math.nan])
    assert empty["n"] == 0 and math.isnan(empty["p90"])


def test_slack_and_band_fractions():
    fs, delta = [100.0, 100.0], [50.0, 50.0]
    tensions = np.array([[100.0, 9.0, 100.0, 100.0], [100.0, 100.0, 0.0, 100.0]])
    assert st.slack_fraction(tensions, fs, 0.1) == pytest.approx(0.5)
    assert st.slack_fraction(tensions, fs, 0.0) == pytest.approx(0.25)  # only the 0
    commands = np.array([[100.0, 150.0, 100.0, 50.2], [100.0, 100.0, 120.0, 100.0]])
    assert st.band_edge_fraction(commands, fs, delta, 0.01) == pytest.approx(0.5)
    assert st.band_edge_fraction(commands, fs, delta, 0.0) == pytest.approx(0.25)
    assert st.outside_band_fraction(tensions, fs, delta, 0.01) == pytest.approx(0.5)
