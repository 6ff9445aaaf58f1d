"""Swing figures over the last stretch of a run: what `mtaps rig-sim` and `mtaps gateway`
print at the end (and every `--status` seconds), so whoever runs them sees whether the loop
damped anything without opening a log.

Per angle over the window: the amplitude (half peak-to-peak), the offset (the mean) and the
peak |angle|; per tagline tension its lowest and highest value and the samples below
SLACK_N (slack). The mean is the offset without knowing the sea: over a window that is a
whole number of the ship's periods (the default 30 s is 5 roll and 3 pitch periods of the rig
conditions, 6 s and 10 s) it carries none of the swing. Samples that are not finite (a NaN
sensor, a failed read) are left out. SI inside; `format_figures` prints deg and N.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence

from orchestrator.signals import ANGLES, TENSIONS

#: a measured tension below this is slack: the rig file's min_tension (under 5 N the 3 mm
#: line sags off its sheave)
SLACK_N = 5.0
DEFAULT_WINDOW_S = 30.0


class SwingWindow:
    """The last `window_s` of samples (one per `period`) of the angles and tensions found in
    `names`; `figures()` summarises them."""

    def __init__(self, names: Sequence[str], window_s: float, period: float) -> None:
        n = max(1, round(window_s / period))
        self.period = period
        self.window_s = n * period
        self.angles = [a for a in ANGLES if a in names]
        self.tensions = [m for m in TENSIONS if m in names]
        self._data = {name: deque(maxlen=n) for name in (*self.angles, *self.tensions)}
        self._times: deque[float] = deque(maxlen=n)
        self.samples = 0

    @property
    def covered_s(self) -> float:
        """The time the samples held span, one period each (the window once it is full of
        consecutive samples; less when cycles were skipped or failed to read)."""
        if not self._times:
            return 0.0
        return self._times[-1] - self._times[0] + self.period

    def add(self, values: Mapping[str, float], t: float | None = None) -> None:
        """One sample (SI) taken at time t (s; default: one period after the last);
        names it does not track are ignored, missing ones count as NaN."""
        if t is None:
            t = self._times[-1] + self.period if self._times else 0.0
        self._times.append(t)
        self.samples += 1
        for name, data in self._data.items():
            data.append(values.get(name, math.nan))

    def figures(self) -> dict[str, dict[str, float]]:
        """{"angles": {name: {amplitude, offset, peak}} in rad, "tensions": {name: {min, max,
        slack}} in N and samples}; an angle or tension without a finite sample is left out."""
        out: dict[str, dict] = {"angles": {}, "tensions": {}}
        for a in self.angles:
            x = [v for v in self._data[a] if math.isfinite(v)]
            if x:
                out["angles"][a] = {
                    "amplitude": (max(x) - min(x)) / 2.0,
                    "offset": sum(x) / len(x),
                    "peak": max(abs(v) for v in x),
                }
        for m in self.tensions:
            x = [v for v in self._data[m] if math.isfinite(v)]
            if x:
                out["tensions"][m] = {
                    "min": min(x),
                    "max": max(x),
                    "slack": sum(1 for v in x if v < SLACK_N),
                }
        return out


def format_figures(figures: Mapping[str, Mapping], window_s: float) -> str:
    """One line: 'swing over the last 30 s (half p-p/offset/peak): theta1 1.79/+6.41/8.09
    deg, ...; tensions min..max: 1 20.1..40.3 N, ...; slack (< 5 N) 0 samples'."""
    angles = ", ".join(
        f"{a} {math.degrees(f['amplitude']):.2f}/{math.degrees(f['offset']):+.2f}/"
        f"{math.degrees(f['peak']):.2f} deg"
        for a, f in figures["angles"].items()
    )
    tensions = ", ".join(
        f"{m.rsplit('_', 1)[-1]} {f['min']:.1f}..{f['max']:.1f} N"
        for m, f in figures["tensions"].items()
    )
    slack = sum(f["slack"] for f in figures["tensions"].values())
    text = f"swing over the last {window_s:g} s (half p-p/offset/peak): {angles or 'no readings'}"
    if tensions:
        text += f"; tensions min..max: {tensions}; slack (< {SLACK_N:g} N) {slack} samples"
    return text
