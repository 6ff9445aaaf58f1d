"""Metrics on synthetic signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator import metrics as m


def test_sine_amplitude_rms_and_offset_is_not_swing():
    t = np.linspace(0, 60, 60001)
    x = np.radians(3.0) * np.sin(2 * np.pi * t / 6.0)
    stats = m.angle_stats_deg(x)
    assert stats["amplitude"] == pytest.approx(3.0, abs=1e-6)
    assert stats["max_abs"] == pytest.approx(3.0, abs=1e-6)
    assert stats["rms"] == pytest.approx(3.0 / math.sqrt(2), rel=1e-4)
    shifted = m.angle_stats_deg(x + math.radians(5.0))  # steady offset of 5 deg
    assert shifted["amplitude"] == pytest.approx(3.0, abs=1e-6)
    assert shifted["rms"] == pytest.approx(stats["rms"], rel=1e-9)
    assert shifted["max_abs"] == pytest.approx(8.0, abs=1e-6)


def test_square_path_area_and_degenerate_paths():
    s = np.linspace(0, 1, 101)
    x = np.concatenate([s, np.ones_like(s), 1 - s, np.zeros_like(s)]) * 2.0
    y = np.concatenate([np.zeros_like(s), s, np.ones_like(s), 1 - s]) * 2.0
    assert m.projected_area(x, y) == pytest.approx(4.0, abs=1e-12)
    theta = np.linspace(0, 2 * np.pi, 2001)
    assert m.projected_area(np.cos(theta), np.sin(theta)) == pytest.approx(np.pi, rel=1e-5)
    assert m.projected_area(s, 2 * s) == 0.0  # a straight line has no area


def test_stability_time_and_window():
    t = np.linspace(0, 20, 2001)
    decay = np.radians(10.0) * np.exp(-t / 2.0) * np.cos(2 * np.pi * t)
    st = m.stability_time(t, [decay, 0 * t], band_deg=0.5)
    # |10 e^{-t/2} cos| <= 0.5 for good once 10 e^{-t/2} < 0.5 (t > 5.99), at the last peak
    assert 5.0 < st <= 6.0
    assert math.isnan(m.stability_time(t, [np.radians(1.0) * np.sin(t)], band_deg=0.5))
    assert m.stability_time(t, [0 * t], band_deg=0.5) == 0.0
    w = m.window_mask(t, 5.0)
    assert t[w][0] == pytest.approx(15.0)


def test_reduction_ratio():
    assert m.reduction_ratio(0.95, 6.52) == pytest.approx(1 - 0.95 / 6.52)
    assert math.isnan(m.reduction_ratio(1.0, 0.0))
