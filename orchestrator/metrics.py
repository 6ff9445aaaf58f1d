"""Swing metrics of design.md section 7, on plain arrays (SI in, degrees only at the edges).

- amplitude: half the peak-to-peak range over the evaluation window (a steady offset from
  the tagline geometry is not swing); max_abs and rms (about the mean) alongside;
- reduction ratio: 1 - amplitude_controlled / amplitude_uncontrolled;
- projected area: area of the convex hull of a horizontal trajectory over the window;
- stability time: first time after which every angle stays inside a band to the end.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np


def window_mask(t: np.ndarray, window_s: float) -> np.ndarray:
    """The last `window_s` seconds of the run (the whole run if it is shorter)."""
    t = np.asarray(t, dtype=float)
    return t >= t[-1] - window_s - 1e-12


def amplitude(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return 0.5 * float(np.max(x) - np.min(x))


def angle_stats_deg(x_rad: np.ndarray) -> dict[str, float]:
    x = np.degrees(np.asarray(x_rad, dtype=float))
    return {
        "amplitude": amplitude(x),
        "max_abs": float(np.max(np.abs(x))),
        "rms": float(np.sqrt(np.mean((x - x.mean()) ** 2))),
    }


def reduction_ratio(controlled: float, uncontrolled: float) -> float:
    if not uncontrolled > 0:
        return math.nan
    return 1.0 - controlled / uncontrolled


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain; returns the hull vertices counter-clockwise."""
    pts = np.unique(np.asarray(points, dtype=float), axis=0)
    if len(pts) < 3:
        return pts
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[np.ndarray] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[np.ndarray] = []
    for p in pts[::-1]:
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def projected_area(x: np.ndarray, y: np.ndarray) -> float:
    """Area of the convex hull of the horizontal trajectory (x, y), m^2."""
    hull = convex_hull(np.column_stack([x, y]))
    if len(hull) < 3:
        return 0.0
    hx, hy = hull[:, 0], hull[:, 1]
    return 0.5 * abs(float(np.dot(hx, np.roll(hy, -1)) - np.dot(hy, np.roll(hx, -1))))


def stability_time(t: np.ndarray, angles_rad: Sequence[np.ndarray], band_deg: float) -> float:
    """First time after which every angle stays within +-band to the end; NaN if never."""
    t = np.asarray(t, dtype=float)
    band = math.radians(band_deg)
    outside = np.zeros(len(t), dtype=bool)
    for a in angles_rad:
        outside |= np.abs(np.asarray(a, dtype=float)) > band
    if outside[-1]:
        return math.nan
    idx = np.nonzero(outside)[0]
    return float(t[0]) if len(idx) == 0 else float(t[idx[-1] + 1])


def compute_metrics(
    series: Mapping[str, np.ndarray], window_s: float, band_deg: float, crane: str = "crane"
) -> dict:
    """metrics.json content (exactly the keys of design.md section 7)."""
    t = np.asarray(series["time"], dtype=float)
    w = window_mask(t, window_s)
    angles = ("theta1", "psi1", "theta2", "psi2")
    out: dict = {
        "angles_deg": {a: angle_stats_deg(np.asarray(series[f"{crane}.{a}"])[w]) for a in angles}
    }
    out["projected_area_m2"] = {
        "hook": projected_area(
            np.asarray(series[f"{crane}.hook_x"])[w], np.asarray(series[f"{crane}.hook_y"])[w]
        ),
        "beam": projected_area(
            np.asarray(series[f"{crane}.beam_x"])[w], np.asarray(series[f"{crane}.beam_y"])[w]
        ),
    }
    tensions = [np.asarray(series[f"{crane}.tension_meas_{j}"]) for j in range(1, 5)]
    out["tension_N"] = {
        "min": [float(np.min(x)) for x in tensions],
        "max": [float(np.max(x)) for x in tensions],
    }
    out["stability_time_s"] = stability_time(t, [series[f"{crane}.{a}"] for a in angles], band_deg)
    return out
