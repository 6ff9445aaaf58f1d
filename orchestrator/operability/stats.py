"""Statistics of an operability study (`mtaps operability`), on plain arrays, SI in.

Per run (one realisation of one sea state), over the evaluation window:

- most probable maximum (MPM) of a swing angle x(t): the narrow-band Gaussian / Rayleigh
  short-term extreme of DNV-RP-H103 (now DNV-RP-N103) and DNV-RP-C205: the individual maxima
  above the mean are Rayleigh distributed with the process's standard deviation sigma, and the
  most probable largest of N of them is sigma sqrt(2 ln N), N the number of zero up-crossings
  of x - mean in the record. With a non-zero mean mu the extreme of |x| is |mu| + sigma
  sqrt(2 ln N) (Flexcom theory manual, "Extreme value: Rayleigh"). `mpm_peaks` gives the same
  estimate from a Rayleigh fit of the cycle peaks (one per up-crossing period) instead of
  sigma; the two agree for a narrow-band process. Both are NaN when the record has fewer than
  `min_crossings` up-crossings: too short to estimate an extreme from.
- slack fraction: the share of the window during which any tagline's measured tension is at
  or below `slack_ratio` times its pretension F_s (0.1 by default; <= 0 is slack at any ratio).
- band-edge fraction: the share of the window during which any tagline's command sits at an
  edge of its band [F_s - delta, F_s + delta], within `tolerance` x delta (or beyond it): the
  controller is saturated there.
- outside-band fraction: the share during which any measured tension is outside the band by
  more than `tolerance` x delta.

Per cell (the seeds of one Hs, Tp, heading and controller): mean, P90, max, min, std of each
per-run value over the runs that completed. P90 is the empirical 90 % non-exceedance value
across seeds (numpy's linear interpolation between order statistics, Hyndman and Fan type 7).
`gumbel_mode` is the most probable largest value from the seeds' maxima by a Gumbel fit
(method of moments: beta = sqrt(6) s / pi, mode = mean - 0.5772 beta), the way repeated
time-domain simulations are condensed into one characteristic extreme.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

EULER_GAMMA = 0.5772156649015329
#: fewer zero up-crossings than this and the record is too short for an MPM (NaN)
MIN_CROSSINGS = 10


def zero_upcrossings(x: np.ndarray) -> int:
    """The number of up-crossings of x's mean level (x - mean going from < 0 to >= 0)."""
    d = np.asarray(x, dtype=float)
    d = d - np.mean(d)
    return int(np.count_nonzero((d[:-1] < 0.0) & (d[1:] >= 0.0)))


def mpm(x: np.ndarray, min_crossings: int = MIN_CROSSINGS) -> float:
    """Most probable maximum of |x| over the record: |mean| + sigma sqrt(2 ln N), N the zero
    up-crossings of x - mean; NaN for fewer than `min_crossings` up-crossings."""
    x = np.asarray(x, dtype=float)
    n = zero_upcrossings(x)
    if n < max(min_crossings, 2):
        return math.nan
    return abs(float(np.mean(x))) + float(np.std(x)) * math.sqrt(2.0 * math.log(n))


def cycle_peaks(x: np.ndarray) -> np.ndarray:
    """The largest value of x - mean between successive zero up-crossings (one per cycle)."""
    d = np.asarray(x, dtype=float)
    d = d - np.mean(d)
    up = np.nonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))[0] + 1
    if len(up) < 2:
        return np.empty(0)
    return np.maximum.reduceat(d[up[0] : up[-1]], up[:-1] - up[0])


def mpm_peaks(x: np.ndarray, min_crossings: int = MIN_CROSSINGS) -> float:
    """The MPM from a Rayleigh fit of the cycle peaks: the maximum-likelihood Rayleigh
    parameter s^2 = sum(p^2) / (2 n) of the n peaks, MPM = |mean| + s sqrt(2 ln n)."""
    x = np.asarray(x, dtype=float)
    p = cycle_peaks(x)
    if len(p) < max(min_crossings, 2):
        return math.nan
    s = math.sqrt(float(np.sum(p**2)) / (2.0 * len(p)))
    return abs(float(np.mean(x))) + s * math.sqrt(2.0 * math.log(len(p)))


def slack_fraction(tensions: np.ndarray, pretension: Sequence[float], slack_ratio: float) -> float:
    """Share of samples with any tagline (rows of `tensions`) at or below slack_ratio x F_s
    (and always at or below 0)."""
    t = np.atleast_2d(np.asarray(tensions, dtype=float))
    limit = np.maximum(slack_ratio * np.asarray(pretension, dtype=float), 0.0)[:, None]
    return float(np.mean(np.any(t <= limit, axis=0)))


def band_edge_fraction(
    commands: np.ndarray, pretension: Sequence[float], delta: Sequence[float], tolerance: float
) -> float:
    """Share of samples with any tagline's command within tolerance x delta of (or beyond) an
    edge of its band F_s +- delta."""
    c = np.atleast_2d(np.asarray(commands, dtype=float))
    fs = np.asarray(pretension, dtype=float)[:, None]
    d = np.asarray(delta, dtype=float)[:, None]
    tol = tolerance * d
    at_edge = (c <= fs - d + tol) | (c >= fs + d - tol)
    return float(np.mean(np.any(at_edge, axis=0)))


def outside_band_fraction(
    tensions: np.ndarray, pretension: Sequence[float], delta: Sequence[float], tolerance: float
) -> float:
    """Share of samples with any measured tension outside F_s +- delta by more than
    tolerance x delta."""
    t = np.atleast_2d(np.asarray(tensions, dtype=float))
    fs = np.asarray(pretension, dtype=float)[:, None]
    d = np.asarray(delta, dtype=float)[:, None]
    tol = tolerance * d
    outside = (t < fs - d - tol) | (t > fs + d + tol)
    return float(np.mean(np.any(outside, axis=0)))


def p90(values: Sequence[float]) -> float:
    """The 90 % non-exceedance value of the finite values (linear interpolation); NaN if none."""
    v = _finite(values)
    return float(np.percentile(v, 90.0)) if len(v) else math.nan


def gumbel_mode(maxima: Sequence[float]) -> float:
    """The most probable largest value from per-realisation maxima by a Gumbel (type I)
    method-of-moments fit; NaN for fewer than 3 finite values."""
    v = _finite(maxima)
    if len(v) < 3:
        return math.nan
    beta = math.sqrt(6.0) * float(np.std(v, ddof=1)) / math.pi
    return float(np.mean(v)) - EULER_GAMMA * beta


#: the statistics across seeds a criterion can name
STATISTICS = ("mean", "p90", "max", "min", "std", "gumbel_mode")


def cell_statistics(values: Sequence[float]) -> dict[str, float]:
    """mean, p90, max, min, std (ddof 1) and gumbel_mode of the finite values, and n."""
    v = _finite(values)
    if not len(v):
        return {**dict.fromkeys(STATISTICS, math.nan), "n": 0}
    return {
        "mean": float(np.mean(v)),
        "p90": p90(v),
        "max": float(np.max(v)),
        "min": float(np.min(v)),
        "std": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
        "gumbel_mode": gumbel_mode(v),
        "n": len(v),
    }


def _finite(values: Sequence[float]) -> np.ndarray:
    v = np.asarray([float(x) for x in values], dtype=float)
    return v[np.isfinite(v)]
