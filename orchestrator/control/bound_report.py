"""What both bounds report alike: the result (bound.json's summary), the per-tagline band use,
the band check, the averages, the positioning requirement, and the Markdown pieces."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: how close to a band edge (fraction of delta) a command counts as "at the edge"
EDGE_FRACTION = 1e-3


@dataclass
class BoundReport:
    """The bound of one scenario (what-ifs applied); `summary` is what bound.json holds."""

    scenario: str
    overrides: dict[str, Any]
    reference: str
    summary: dict[str, Any]
    optimum: Any

    @property
    def average_reduction(self) -> float:
        """Average bound reduction over the case's angles, 0..1 (against `reference`)."""
        return self.summary["average"]["reduction"]

    def to_json(self) -> str:
        return json.dumps(self.summary, indent=2, allow_nan=True)


def tagline_summary(
    command: np.ndarray, tension: np.ndarray, F_s: np.ndarray, delta: np.ndarray
) -> list[dict[str, float]]:
    """Per tagline: its band, the fraction of the samples of `command` (4, n) at each edge,
    the range of `tension` (4, n) (N)."""
    taglines = []
    for j in range(4):
        cmd = command[j]
        tol = EDGE_FRACTION * max(delta[j], 1e-9)
        taglines.append(
            {
                "tagline": j + 1,
                "F_s_N": float(F_s[j]),
                "delta_N": float(delta[j]),
                "at_upper_edge": float(np.mean(cmd >= F_s[j] + delta[j] - tol)),
                "at_lower_edge": float(np.mean(cmd <= F_s[j] - delta[j] + tol)),
                "tension_min_N": float(np.min(tension[j])),
                "tension_max_N": float(np.max(tension[j])),
            }
        )
    return taglines


def band_violation(tension: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """How far `tension` (4, n) leaves the bands [lo, hi] (4 each) at worst, N (0 inside)."""
    return max(0.0, float(np.max(np.maximum(tension - hi[:, None], lo[:, None] - tension))))


def average(per_angle: Mapping[str, Mapping[str, float]], keys: Sequence[str]) -> dict[str, float]:
    """The figures `keys` (reductions) averaged over the case's angles."""
    return {k: float(np.mean([e[k] for e in per_angle.values()])) for k in keys}


def offset_summary(
    max_offset_deg: float | None, theta1_mean_deg: float, psi1_mean_deg: float
) -> dict[str, Any]:
    """The positioning requirement, if applied, and the optimum's mean offsets (crane frame,
    operating point included, deg)."""
    return {
        "applied": max_offset_deg is not None,
        "max_offset_deg": max_offset_deg,
        "theta1_mean_deg": theta1_mean_deg,
        "psi1_mean_deg": psi1_mean_deg,
    }


def md_number(x: Any, d: int = 2) -> str:
    """A figure with d decimals, "—" for None or NaN."""
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def md_taglines(taglines: Sequence[Mapping[str, float]]) -> list[str]:
    """The per-tagline table: band, time at each edge, tension range."""
    f = md_number
    lines = [
        "| tagline | F_s / N | delta / N | at upper edge | at lower edge | tension min..max / N |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for t in taglines:
        lines.append(
            f"| {t['tagline']} | {f(t['F_s_N'], 1)} | {f(t['delta_N'], 1)} | "
            f"{f(100 * t['at_upper_edge'], 1)} % | {f(100 * t['at_lower_edge'], 1)} % | "
            f"{f(t['tension_min_N'], 1)}..{f(t['tension_max_N'], 1)} |"
        )
    return lines


def md_positioning(oc: Mapping[str, Any], over: str) -> list[str]:
    """The positioning requirement's line (with a blank line before it), none if not applied;
    `over`: what the means are taken over, e.g. " over the window" (or "")."""
    if not oc.get("applied"):
        return []
    return [
        "",
        f"Positioning: the means of theta1 and psi1{over} held within "
        f"+-{oc['max_offset_deg']:g} deg (optimum: theta1 {oc['theta1_mean_deg']:+.3f}, "
        f"psi1 {oc['psi1_mean_deg']:+.3f} deg).",
    ]
