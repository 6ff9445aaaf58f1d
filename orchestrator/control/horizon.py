"""The clairvoyant bound's horizon and its data: the settings, the time grid in run steps
(warm-up, window, command samples, angle grid), the linear plant as the LP takes it and the
optimum it returns."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orchestrator.control.bound_scenario import BoundError

START_KINDS = ("run", "rest", "free")

#: the largest LP accepted, in command samples per tagline over the horizon: 300 s at 0.05 s
#: (measured on the rig with the beam in the ASPD, 2 cores: 1501 samples (0.2 s) 35-65 s of
#: HiGHS, 3001 (0.1 s) 94 s; the time grows faster than the size); 300 s at the rig's 0.01 s
#: step would be 30 001
MAX_SAMPLES = 6001

#: the longest run whose ship record the bound takes, in steps: the record, the free response
#: and the linear uncontrolled run cover the whole run (our scenarios: 30 000 steps; 10^6 is
#: 10 000 s at the rig's 0.01 s, ~100 MB of arrays and about a minute)
MAX_RECORD_STEPS = 1_000_000

#: coarsest command spacing accepted, s: the rig's fastest pendulum mode has a 0.46 s period
MAX_CONTROL_DT = 1.0


@dataclass(frozen=True)
class HorizonSettings:
    """How the clairvoyant LP is set up (SI)."""

    #: the command samples' spacing (linearly interpolated), a whole number of run steps, s
    control_dt: float = 0.2
    #: spacing of the grid the angles are constrained on inside the window (rounded to a
    #: divisor of control_dt in run steps), s
    grid_dt: float = 0.05
    #: the horizon before the window; None: all of the run before it (the run's own start)
    warmup_s: float | None = None
    #: the state at the start of the horizon: one of START_KINDS
    start: str = "run"
    #: if set, the means over the window of theta1 and psi1 are held within +-max_offset_deg
    max_offset_deg: float | None = None
    method: str = "highs-ipm"
    #: HiGHS's own time limit, s
    time_limit_s: float = 1800.0
    verbose: bool = False


#: the default settings (the CLI's without options)
DEFAULT_HORIZON_SETTINGS = HorizonSettings()


@dataclass(frozen=True)
class Horizon:
    """The LP's time grid in run steps h: command samples every r_u steps from k_start to
    k_end (the run's last step), the angle grid every r_g steps, the window from k_window."""

    h: float
    k_start: int
    k_window: int
    k_end: int
    r_u: int
    r_g: int

    def __post_init__(self) -> None:
        if not (
            0 <= self.k_start <= self.k_window <= self.k_end
            and self.r_u >= 1
            and self.r_g >= 1
            and self.r_u % self.r_g == 0
            and (self.k_end - self.k_start) % self.r_u == 0
            and self.k_end > self.k_start
        ):
            raise ValueError(f"inconsistent horizon {self}")

    @property
    def n_intervals(self) -> int:
        return (self.k_end - self.k_start) // self.r_u

    @property
    def warmup_s(self) -> float:
        return (self.k_window - self.k_start) * self.h

    def split(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run steps -> (command interval c, steps j into it); the last step is (N, 0)."""
        return np.divmod(np.asarray(k) - self.k_start, self.r_u)


def _whole_steps(value: float, h: float, what: str) -> int:
    """value / h if it is a whole number (to 1e-9), else BoundError naming `what`."""
    ratio = value / h
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise BoundError(f"{what}={value:g} s: must be a whole multiple of the run's step {h:g} s")
    return steps


def make_horizon(sc: Any, settings: HorizonSettings) -> Horizon:
    """The horizon of a scenario: its window at the end of its run, the warm-up before it
    rounded up to whole command samples (and cut at the run's start), refused if too large."""
    h, K = float(sc.step), int(sc.n_steps)
    if K > MAX_RECORD_STEPS:
        raise BoundError(
            f"{sc.path}: [time] stop {sc.stop:g} s at step {h:g} s is {K} steps; the clairvoyant "
            f"bound takes at most {MAX_RECORD_STEPS} (a shorter stop, the window at its end)"
        )
    dt = settings.control_dt
    if not (math.isfinite(dt) and h <= dt + 1e-12 and dt <= MAX_CONTROL_DT):
        raise BoundError(f"control_dt={dt:g} s: must be in [{h:g}, {MAX_CONTROL_DT:g}] s")
    r_u = _whole_steps(dt, h, "control_dt")
    t = np.arange(K + 1) * h
    k_window = int(np.argmax(t >= t[-1] - sc.window_s - 1e-12))  # metrics.window_mask
    lead = k_window * h
    warmup = lead if settings.warmup_s is None else float(settings.warmup_s)
    if not (math.isfinite(warmup) and 0.0 <= warmup <= lead + 1e-9):
        raise BoundError(
            f"warmup_s={settings.warmup_s}: must be in [0, {lead:g}] s (the run before its "
            f"{sc.window_s:g} s window)"
        )
    n = min(K // r_u, math.ceil((K - k_window + round(warmup / h) - 1e-9) / r_u))
    if n < 1:
        raise BoundError(f"control_dt={dt:g} s: longer than the horizon")
    if n + 1 > MAX_SAMPLES:
        raise BoundError(
            f"{sc.path}: {n + 1} command samples per tagline (horizon {n * dt:g} s at control_dt "
            f"{dt:g} s): at most {MAX_SAMPLES}; use a coarser --control-dt, a shorter "
            "--warmup-s or a shorter [time] stop"
        )
    per = max(1, round(dt / settings.grid_dt)) if settings.grid_dt > 0 else 1
    divisors = [g for g in range(1, r_u + 1) if r_u % g == 0]
    g = min(divisors, key=lambda q: abs(q - per))
    return Horizon(h, K - n * r_u, k_window, K, r_u, r_u // g)


@dataclass(frozen=True)
class HorizonPlant:
    """The linear plant as the clairvoyant LP takes it (SI, deviations from the operating
    point y0, u0): x' = A x + B u + E d, y = C x (12 outputs in exudyn_model.linear.Y_NAMES'
    order, the measured tensions last), the bands F_s +- delta, the winch's time constant and
    rate limit (None: none)."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    y0: np.ndarray
    u0: np.ndarray
    F_s: np.ndarray
    delta: np.ndarray
    tau: float
    rate_limit: float | None = None


#: the rows of C that are the measured tensions (exudyn_model.linear.Y_NAMES)
TENSION_ROWS = np.arange(8, 12)


@dataclass
class HorizonOptimum:
    """The clairvoyant optimum (SI, absolute values) on the run's grid over the horizon."""

    t: np.ndarray  # (P,) run steps from the LP's start to the run's end
    window: slice  # the window within t
    command: np.ndarray  # (4, P) N
    tension: np.ndarray  # (4, P) N
    angles: dict[str, np.ndarray]  # rad, absolute
    pretension_angles: dict[str, np.ndarray]  # every command at F_s, rad
    grid_amplitude: dict[str, float]  # the LP's (max - min) / 2 per angle, rad
    objective: float
    status: str
    sizes: dict[str, float] = field(default_factory=dict)
