"""The window and the stability band judge the stored values exactly, whatever their dtype.

A series kept as float32 (a compact recording) must give the verdicts of the same values held
in float64: the comparisons are made in double precision, not in the input's precision (numpy
would otherwise round the threshold, or the band, to float32 before comparing).
"""

from __future__ import annotations

import math

import numpy as np

from orchestrator import metrics as m


def test_the_window_of_float32_times_is_the_window_of_their_values():
    """Times 0, 0.1, .., 1.0 s stored as float32, a 0.3 s window. float32(0.7) is
    0.699999988079071, 0.300000011920929 s before the end at 1.0: more than 0.3 s (and more
    than the 1e-12 s rounding grace), so the window is the last three samples 0.8, 0.9, 1.0.
    Computed in float32, 1.0 - 0.3 rounds to float32(0.7) itself and a fourth sample would
    slip in."""
    t32 = np.float32(np.arange(11) * 0.1)
    assert float(t32[7]) == 0.699999988079071  # the stored value, as float64 sees it
    w = m.window_mask(t32, 0.3)
    assert w.tolist() == [False] * 8 + [True] * 3
    np.testing.assert_array_equal(w, m.window_mask(t32.astype(float), 0.3))


def test_a_float32_angle_just_past_the_band_is_outside():
    """Band 1.5 deg = 0.026179938779914945 rad. The float32 nearest to it is
    0.02617993950843811 rad, 7.3e-10 rad past the band: an angle stored as that float32 is
    outside (|a| > band), like the same value in float64; rounding the band to float32 would
    make it equal to the band and call it inside. Outside for samples 0..3 of a 1 s grid over
    0..10 s, 0 afterwards: stable from t = 4 s (6 s before the end, more than the dwell)."""
    band = math.radians(1.5)
    just_past = np.float32(band)
    assert float(just_past) == 0.02617993950843811 > band
    t = np.linspace(0.0, 10.0, 11)
    a32 = np.where(np.arange(11) <= 3, just_past, np.float32(0.0)).astype(np.float32)
    assert m.stability_time(t, [a32], band_deg=1.5) == 4.0
    assert m.stability_time(t, [-a32], band_deg=1.5) == 4.0  # the band is +-1.5 deg
    assert m.stability_time(t, [a32.astype(float)], band_deg=1.5) == 4.0
    # the band's own value (in float64) is the edge, and the edge is inside
    assert m.stability_time(t, [np.full(11, band)], band_deg=1.5) == 0.0
