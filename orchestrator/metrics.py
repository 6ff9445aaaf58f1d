"""Swing metrics of docs/design.md section 7, on plain arrays (SI in, degrees only at the edges).

Per angle, over the evaluation window (the target of every angle is 0, the vertical):
- amplitude: half the peak-to-peak range: the oscillation; blind to a steady offset;
- mean: the offset from the target, the positioning error;
- max_abs: the peak |angle|, what an engineer checks against a limit;
- rms: root mean square about the TARGET 0 (not about the mean), so it holds offset and
  oscillation together: rms^2 = mean^2 + (rms about the mean)^2.
The same statistics come twice: `angles_deg` in the crane frame (the Eq. 10 angles the
sensors and the controller see, the frame tilts with the ship) and `angles_inertial_deg`
against a non-tilting vertical (heading kept, roll and pitch removed: what the payload does in
the world).
- reduction ratio: 1 - controlled / uncontrolled (of amplitude, or of max_abs);
- projected area: area of the convex hull of a horizontal trajectory over the window;
- stability time: first time after which every angle stays inside a band to the end, and
  stays there for at least a dwell (DEFAULT_DWELL_S) before the run ends.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from orchestrator.signals import ANGLES, TENSIONS


def window_mask(t: np.ndarray, window_s: float) -> np.ndarray:
    """The last `window_s` seconds of the run (the whole run if it is shorter)."""
    t = np.asarray(t, dtype=float)
    return t >= t[-1] - window_s - 1e-12


def amplitude(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return 0.5 * float(np.max(x) - np.min(x))


def angle_stats_deg(x_rad: np.ndarray) -> dict[str, float]:
    """amplitude (half p-p), mean (offset), max_abs (peak |x|), rms (about 0), in degrees."""
    x = np.degrees(np.asarray(x_rad, dtype=float))
    return {
        "amplitude": amplitude(x),
        "mean": float(np.mean(x)),
        "max_abs": float(np.max(np.abs(x))),
        "rms": float(np.sqrt(np.mean(x**2))),
    }


def inertial_angles(
    theta: np.ndarray, psi: np.ndarray, roll: np.ndarray, pitch: np.ndarray, slew: float
) -> tuple[np.ndarray, np.ndarray]:
    """Crane-frame Eq. 10 angles (theta, psi) -> the same angles against a non-tilting vertical.

    The direction swing_vector(theta, psi) in the crane frame is rotated to the inertial frame
    by crane_attitude(roll, pitch, slew) = Rx(roll) Ry(pitch) Rz(slew) and expressed in the
    frame Rz(slew) (the crane's heading, no roll or pitch); theta = atan2(x, -z),
    psi = asin(-y) there. With roll = pitch = 0 the angles are unchanged.
    """
    th, ps = np.asarray(theta, dtype=float), np.asarray(psi, dtype=float)
    r, p = np.asarray(roll, dtype=float), np.asarray(pitch, dtype=float)
    # swing_vector, vectorised: [cos psi sin theta, -sin psi, -cos psi cos theta]
    v = np.stack([np.cos(ps) * np.sin(th), -np.sin(ps), -np.cos(ps) * np.cos(th)])
    cs, ss = math.cos(slew), math.sin(slew)
    # Rz(slew) v
    v = np.stack([cs * v[0] - ss * v[1], ss * v[0] + cs * v[1], v[2]])
    # Ry(pitch) v
    cp, sp = np.cos(p), np.sin(p)
    v = np.stack([cp * v[0] + sp * v[2], v[1], -sp * v[0] + cp * v[2]])
    # Rx(roll) v
    cr, sr = np.cos(r), np.sin(r)
    v = np.stack([v[0], cr * v[1] - sr * v[2], sr * v[1] + cr * v[2]])
    # Rz(slew)^T v: into the non-tilting frame
    v = np.stack([cs * v[0] + ss * v[1], -ss * v[0] + cs * v[1], v[2]])
    return np.arctan2(v[0], -v[2]), np.arcsin(np.clip(-v[1], -1.0, 1.0))


def reduction_ratio(controlled: float, uncontrolled: float) -> float:
    """1 - controlled / uncontrolled; NaN when the uncontrolled value is not positive."""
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


#: How long (s) every angle must have stayed inside the band before the run ends for the run to
#: count as settled ([evaluation] stability_dwell_s). A run that enters the band shortly before
#: it ends has not shown that it stays: 5 s is at least one period of the slowest free swing
#: (ASPD + beam under the pretensions, exudyn_model.linear's eigenvalues: rig 2.6 s, full scale
#: 4.4 s), so a dip between two swing peaks is not called stable. Without it the stability
#: time of a run inside the band at its last sample only would be that sample's time.
DEFAULT_DWELL_S = 5.0


def stability_time(
    t: np.ndarray,
    angles_rad: Sequence[np.ndarray],
    band_deg: float,
    dwell_s: float = DEFAULT_DWELL_S,
) -> float:
    """First time after which every angle stays within +-band to the end of the run, if that
    is at least `dwell_s` before the end; NaN if never (or too late to tell)."""
    t = np.asarray(t, dtype=float)
    band = math.radians(band_deg)
    outside = np.zeros(len(t), dtype=bool)
    for a in angles_rad:
        outside |= np.abs(np.asarray(a, dtype=float)) > band
    if outside[-1]:
        return math.nan
    idx = np.nonzero(outside)[0]
    settled = float(t[0]) if len(idx) == 0 else float(t[idx[-1] + 1])
    # 1e-9 s: a dwell of whole steps is met on the grid despite the times' rounding
    return settled if float(t[-1]) - settled >= dwell_s - 1e-9 else math.nan


def compute_metrics(
    series: Mapping[str, np.ndarray],
    window_s: float,
    band_deg: float,
    crane: str = "crane",
    slew: float = 0.0,
    ship: str = "ship",
    dwell_s: float = DEFAULT_DWELL_S,
) -> dict:
    """metrics.json content (the keys of docs/design.md section 7).

    `slew` (rad) is the crane's slew angle of the plant parameters; the ship's attitude comes
    from the series (`ship.roll`, `ship.pitch`; taken as 0 if the run has no ship). Without a
    beam (both crane-frame beam angles identically 0) the inertial beam angles are 0 as well.
    """
    t = np.asarray(series["time"], dtype=float)
    w = window_mask(t, window_s)
    angles = ANGLES
    out: dict = {
        "angles_deg": {a: angle_stats_deg(np.asarray(series[f"{crane}.{a}"])[w]) for a in angles}
    }
    zero = np.zeros_like(t)
    roll = np.asarray(series.get(f"{ship}.roll", zero), dtype=float)
    pitch = np.asarray(series.get(f"{ship}.pitch", zero), dtype=float)
    inertial: dict = {}
    for body in ("1", "2"):
        th, ps = (
            np.asarray(series[f"{crane}.theta{body}"]),
            np.asarray(series[f"{crane}.psi{body}"]),
        )
        if body == "1" or np.any(th != 0) or np.any(ps != 0):
            # no beam (a regular payload): the crane reports 0 for both beam angles; keep 0
            th, ps = inertial_angles(th, ps, roll, pitch, slew)
        inertial[f"theta{body}"] = angle_stats_deg(th[w])
        inertial[f"psi{body}"] = angle_stats_deg(ps[w])
    out["angles_inertial_deg"] = {a: inertial[a] for a in angles}
    out["projected_area_m2"] = {
        "hook": projected_area(
            np.asarray(series[f"{crane}.hook_x"])[w], np.asarray(series[f"{crane}.hook_y"])[w]
        ),
        "beam": projected_area(
            np.asarray(series[f"{crane}.beam_x"])[w], np.asarray(series[f"{crane}.beam_y"])[w]
        ),
    }
    tensions = [np.asarray(series[f"{crane}.{m}"]) for m in TENSIONS]
    out["tension_N"] = {
        "min": [float(np.min(x)) for x in tensions],
        "max": [float(np.max(x)) for x in tensions],
    }
    out["stability_time_s"] = stability_time(
        t, [series[f"{crane}.{a}"] for a in angles], band_deg, dwell_s
    )
    return out


def summary_line(name: str, metrics: Mapping) -> str:
    """One line per run (what `mtaps run` and `mtaps run-osp` print): half p-p (the swing),
    peak |angle| and offset (the position)."""
    a = metrics["angles_deg"]

    def stat(key: str) -> str:
        return " ".join(f"{k}={a[k][key]:.2f}" for k in ANGLES)

    area = metrics["projected_area_m2"]
    st = metrics["stability_time_s"]
    st_text = "never" if st != st else f"{st:.1f} s"
    return (
        f"{name}: amplitude/deg {stat('amplitude')}; peak/deg {stat('max_abs')}; "
        f"offset/deg {stat('mean')}; area/m2 hook={area['hook']:.3g} "
        f"beam={area['beam']:.3g}; stable after {st_text}"
    )
