"""`mtaps bound`: the best average reduction ANY controller can reach inside the tension bands.

What is bounded. The paper's ship motions are regular: roll and pitch are sines whose periods
have a common multiple T (13/6 s -> 78 s, 14/6 s -> 42 s, rig 6/10 s -> 30 s, 8/12 s -> 24 s).
On the linearisation of our plant (exudyn_model/linear.py, about the static equilibrium with
every tagline at its pretension F_s) every controller, however clever, produces tagline commands
u(t); after the transients the swing it leaves is the plant's response to the ship plus u. For an
LTI plant under a T-periodic disturbance and a convex objective, the optimum over a long horizon
can be taken T-periodic (the average of the T-shifted copies of an optimal command is periodic,
feasible, since the bands are convex, and no worse, since the objective is convex). So the
bound is one periodic optimisation over one common period (an irregular sea has none: its
bound is the finite-horizon clairvoyant one, clairvoyant.py, which reuses this module's
scenario handling, references and tagline summary):

- unknowns: the four tension commands as periodic samples `control_dt` apart (default 0.2 s,
  10 per rig pendulum period), linearly interpolated (so a sample inside the band keeps the
  whole command inside it: the bands are plain variable bounds); plus, per angle, a max and a
  min auxiliary;
- the steady-state response of every angle and every measured (lagged) tension is linear in the
  samples: the Fourier coefficients of one interpolation hat times frequency_response(plant,
  k omega0) at every harmonic k of the grid, by inverse FFT, and shifted per sample (a
  circulant map); the ship's response through the disturbance columns at the roll and pitch
  harmonics (the linear plant has no intermodulation);
- constraints: every command inside [F_s - delta, F_s + delta] (bounds); the winch's rate
  limit on the actual tension, |T(t + 10 ms) - T(t)| <= winch.rate_limit * 10 ms (the Exudyn
  winch limits each co-simulation step's change); the actual tension is a first-order lag of
  the command, a positive unit-gain filter, so it stays inside the band by itself (checked);
- objective: the average over the case's angles (theta1, psi1, and theta2, psi2 with a slender
  beam) of (max - min) / 2 of the angle divided by the uncontrolled half peak-to-peak: the
  tables' reduction ratio, so minimising it maximises the average reduction. A linear
  programme, solved by scipy.optimize.linprog(method="highs").

Sampling. The angles' max and min are constrained on a grid `grid_dt` apart (default 50 ms)
by cutting planes: the LP starts from a coarse uniform subset of the grid, the solution is
evaluated on the whole grid, the local maxima of every violated constraint (and their
neighbours) are added, until nothing on the grid is violated by more than `tol` (1e-3) of its
scale (the angle's reference amplitude: 0.1 point of reduction; the rate limit). The optimum
is then re-evaluated on a grid 4x finer with 4x the harmonics: `amplitude_rel_error` (how far
the grid's half peak-to-peak falls short of the near-continuous one, relative) and
`band_violation_N` are reported (rig cond. 1: 0.4 % and 1 mN). The command basis was checked on
a hand-checkable plant (tests/control/test_bound_lp.py): samples 0.05 s and 0.1 s apart held, and
0.2 s apart interpolated, give the same bound within 0.1 point.

Uncontrolled reference (the denominator). By default the same metric the tables use: the
Exudyn run of the scenario's "without" case (taglines detached, same plant and ship, the
scenario's [time] and [evaluation] window, 120 s / last 60 s for the paper's scenarios). The
linear model's own uncontrolled response (linearised with the taglines slack, F_s = 0) is
reported beside it, and the reduction against it too (`reduction_linear`): the first is the
figure comparable with `mtaps tables`, the second is free of the linearisation's error in the
uncontrolled amplitude. The pretension-only response (every command at F_s) is reported for
comparison; with zero band width the bound is exactly that.

What it leaves out: the co-simulation's one-step delay (a periodic command can be issued a step
early, so it costs a periodic optimum nothing), and whatever the linear model leaves out
(gripper slip, the Exudyn plant's roll x pitch intermodulation and other nonlinear terms,
exudyn_model/linear.py). A controller must also find the optimum causally from measurements;
the bound assumes the whole periodic command is known, so no controller does better on the
linear plant.

Positioning (`max_offset_deg`, CLI --max-offset-deg). The optimum above keeps whatever mean
offset suits it (rig cond. 1: theta1 +2.68 deg, the pretensions' pull); a positioning controller
must also hold the mean of theta1 and psi1 near the crane-frame vertical, which costs damping
authority. With max_offset_deg = X the mean over the period of theta1 and of psi1 (absolute:
the operating point y0 plus the commands' DC response; the ship adds no mean) is held in
[-X, +X]: 4 more rows, linear in the commands. The fair reference for a positioning controller.

Reported per angle: uncontrolled amplitude (Exudyn, linear), pretension-only amplitude, bound
amplitude (deg), reduction, the optimum's mean offset (operating point + the periodic mean) and
peak |angle|; per tagline the fraction of the period the command spends at a band edge.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.signals import ANGLES, TAGLINES, TENSIONS

ANGLE_INDEX = {a: k for k, a in enumerate(ANGLES)}
#: longest common period accepted: beyond it the "periodic" optimum needs more harmonics than
#: the LP can hold and the motion is, for practical purposes, not periodic
MAX_PERIOD_S = 600.0

FrequencyResponse = Callable[[float], tuple[np.ndarray, np.ndarray]]


class BoundError(ValueError):
    """A bound that cannot be computed as asked (bad key or value, not periodic, ...)."""


# ---- the ship's period and its harmonics -----------------------------------------------------


@dataclass(frozen=True)
class ShipHarmonics:
    """A regular ship motion as harmonics of one common period: d(t) = Re sum D_k e^{i k w0 t}."""

    period: float
    phasors: tuple[tuple[int, np.ndarray], ...]  # (k, D (6,) complex) over d = [r, p, r', p', ..]

    @property
    def omega0(self) -> float:
        return 2.0 * math.pi / self.period


def common_period(periods: Sequence[float], max_period: float = MAX_PERIOD_S) -> float:
    """The least common multiple of `periods` (s), if their ratios are rational with small terms;
    BoundError otherwise (the motion is then not periodic over any usable horizon)."""
    periods = [float(p) for p in periods]
    if not periods or not all(math.isfinite(p) and p > 0 for p in periods):
        raise BoundError(f"ship periods must be finite and > 0, got {periods}")
    total = periods[0]
    for p in periods[1:]:
        ratio = Fraction(total / p).limit_denominator(1000)
        if abs(ratio.numerator * p - ratio.denominator * total) > 1e-6 * max(total, p):
            raise BoundError(
                f"ship periods {total:g} s and {p:g} s are incommensurate: the motion is not "
                "periodic, so the periodic bound does not apply"
            )
        total = ratio.denominator * total
        if total > max_period:
            raise BoundError(
                f"ship periods {periods} s have a common period of {total:g} s, longer than the "
                f"{max_period:g} s the bound handles: treat the motion as not periodic"
            )
    return total


def ship_harmonics(ship: Mapping[str, float]) -> ShipHarmonics:
    """Roll and pitch (ShipMotion: a sin(2 pi t / T + phase)) as phasors of the common period."""
    parts = []
    for j, name in enumerate(("roll", "pitch")):
        amp = float(ship.get(f"{name}_amplitude", 0.0))
        if amp != 0.0:
            parts.append(
                (j, amp, float(ship[f"{name}_period"]), float(ship.get(f"{name}_phase", 0)))
            )
    if not parts:
        raise BoundError("calm sea (roll and pitch amplitudes 0): there is no swing to reduce")
    period = common_period([p[2] for p in parts])
    phasors = []
    for j, amp, per, phase in parts:
        k = round(period / per)
        w = 2.0 * math.pi / per
        x = -1j * amp * np.exp(1j * phase)  # a sin(w t + phase) = Re(x e^{i w t})
        d = np.zeros(6, dtype=complex)
        d[j], d[2 + j], d[4 + j] = x, 1j * w * x, -(w**2) * x
        phasors.append((k, d))
    return ShipHarmonics(period=period, phasors=tuple(phasors))


# ---- the periodic LP -----------------------------------------------------------------------------


@dataclass(frozen=True)
class LPSettings:
    #: the commands are samples this far apart, linearly interpolated (the co-simulation's 10 ms
    #: would make the LP's dense rows too long; see the module docstring for the check), s
    control_dt: float = 0.2
    #: spacing of the grid the angles, tensions and rates are constrained on, s
    grid_dt: float = 0.05
    #: the winch rate limit is imposed on tension differences over this step (the co-simulation
    #: step: the Exudyn winch limits each step's change), s
    rate_dt: float = 0.01
    #: constraint violation accepted on the grid, relative to each family's scale
    tol: float = 1e-3
    max_rounds: int = 30
    #: local maxima added per violated constraint family per round
    add_per_round: int = 100
    method: str = "highs"
    #: if set, the mean over the period of theta1 and of psi1 (absolute, crane frame: operating
    #: point included) is held within +-max_offset_deg, the positioning controller's requirement;
    #: None: no constraint on the offset, deg
    max_offset_deg: float | None = None
    #: print each round's size and time to stderr
    verbose: bool = False


@dataclass
class PeriodicOptimum:
    """The periodic steady state optimum on the linear plant (SI, absolute values)."""

    period: float
    samples: int  # command samples per tagline over the period
    t: np.ndarray  # (N,) the constraint grid over one period
    command: np.ndarray  # (4, N) N
    tension: np.ndarray  # (4, N) N, actual (lagged)
    angles: dict[str, np.ndarray]  # optimum, rad, absolute (operating point included)
    pretension_angles: dict[str, np.ndarray]  # every command at F_s
    objective: float
    status: str
    n_variables: int
    n_rows: int
    rounds: int
    solve_s: float
    check: dict[str, float] = field(default_factory=dict)


def _synth(coef: np.ndarray, n: int) -> np.ndarray:
    """x(t_m) = Re sum_k X_k e^{i k w0 t_m} on n uniform samples of one period (last axis k;
    harmonics at or above n / 2 are dropped)."""
    c = np.zeros((*coef.shape[:-1], n // 2 + 1), dtype=complex)
    kk = min(coef.shape[-1], n // 2)
    c[..., :kk] = coef[..., :kk] * (n / 2.0)
    c[..., 0] = coef[..., 0].real * n
    return np.fft.irfft(c, n)


def _local_maxima(v: np.ndarray, tol: float, limit: int) -> np.ndarray:
    """Indices of the `limit` largest periodic local maxima of v above tol."""
    peaks = (v >= np.roll(v, 1)) & (v >= np.roll(v, -1)) & (v > tol)
    idx = np.nonzero(peaks)[0]
    if len(idx) > limit:
        idx = idx[np.argsort(v[idx])[-limit:]]
    return idx


class _Responses:
    """Every output's response on an n-point grid to the ship and to one command pulse."""

    def __init__(
        self, response: FrequencyResponse, ship: ShipHarmonics, n: int, m: int, h: float
    ) -> None:
        T, w0 = ship.period, ship.omega0
        K = n // 2 - 1
        self.n, self.m, self.r = n, m, n // m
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
        self.base = _synth(Yd, n)  # (12, n)
        self.impulse = _synth(Gu * pulse, n)  # (12, 4, n): output o, pulse of tagline j at 0
        self.base_rate = _synth(Yd * self.diff, n)
        self.impulse_rate = _synth(Gu * pulse * self.diff, n)

    def rows(self, kernel: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """d signal(t_idx) / d u_{j,s}: kernel (4, n) the response to a pulse at sample 0."""
        shift = (idx[:, None] - self.r * np.arange(self.m)[None, :]) % self.n
        return np.hstack([kernel[j][shift] for j in range(4)])

    def signal(self, kernel: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The response (n,) to commands u (4, m) through kernel (4, n), by circular convolution."""
        up = np.zeros((4, self.n))
        up[:, :: self.r] = u
        return np.fft.irfft(np.sum(np.fft.rfft(kernel) * np.fft.rfft(up), axis=0), self.n)


def _offset_infeasible(
    resp: _Responses,
    y0: np.ndarray,
    u0: np.ndarray,
    lo_t: np.ndarray,
    hi_t: np.ndarray,
    m: int,
    settings: LPSettings,
) -> str:
    """The message for a max_offset_deg the bands cannot reach: each mean's reachable range."""
    ranges = []
    for a in ("theta1", "psi1"):
        o = ANGLE_INDEX[a]
        g = resp.impulse[o].mean(axis=1) * m  # DC gain of a constant command, rad/N
        mean0 = y0[o] + float(np.mean(resp.base[o]))
        ends = (lo_t - u0) * g, (hi_t - u0) * g
        lo = mean0 + float(np.sum(np.minimum(*ends)))
        hi = mean0 + float(np.sum(np.maximum(*ends)))
        ranges.append(f"{a} {math.degrees(lo):+.3f}..{math.degrees(hi):+.3f} deg")
    return (
        f"max_offset_deg={settings.max_offset_deg:g}: infeasible, the bands cannot hold the mean "
        f"of theta1 and psi1 within +-{settings.max_offset_deg:g} deg (reachable means, each on "
        f"its own: {', '.join(ranges)})"
    )


@dataclass
class _Family:
    """One family of constraints on the grid, on signal = base + the response (kernel) to the
    command samples: an angle's max or min (`extreme` = ("M" or "m", angle number): the signal
    stays below that angle's max variable, or above its min variable), or a tension's rate
    inside [lower, upper]. Rows are divided by `scale`; `active` holds the grid points whose
    rows are in the LP (the cutting planes add to it)."""

    kernel: np.ndarray  # (4, n): the response to a pulse of each tagline at sample 0
    base: np.ndarray  # (n,): the response to the ship alone
    scale: float
    extreme: tuple[str, int] | None = None
    lower: float | None = None
    upper: float | None = None
    active: set[int] = field(default_factory=set)


@dataclass(frozen=True)
class _Unknowns:
    """The LP's unknowns z: the command samples of each tagline in units of their band's reach
    (bounded by the band itself), then the max and the min of every angle in units of its
    reference amplitude; x = z * vs is in SI."""

    n_u: int  # 4 m command samples
    n_a: int  # angles in the objective
    vs: np.ndarray  # (n_u + 2 n_a,): the unit of each unknown
    bounds: list  # (low, high) per unknown
    c: np.ndarray  # the objective: mean over the angles of (max - min) / 2, in references

    @property
    def n_var(self) -> int:
        return self.n_u + 2 * self.n_a


def _unknowns(
    lo_t: np.ndarray, hi_t: np.ndarray, u0: np.ndarray, F_s: np.ndarray, scale: np.ndarray, m: int
) -> _Unknowns:
    n_u, n_a = 4 * m, len(scale)
    cap = np.maximum(np.maximum(np.abs(lo_t - u0), np.abs(hi_t - u0)), 1e-9 * np.maximum(F_s, 1))
    vs = np.concatenate([np.full(m, cap[j]) for j in range(4)] + [scale, scale])
    bounds = [
        ((lo_t[j] - u0[j]) / cap[j], (hi_t[j] - u0[j]) / cap[j]) for j in range(4) for _ in range(m)
    ] + [(None, None)] * (2 * n_a)
    c = np.zeros(n_u + 2 * n_a)
    c[n_u : n_u + n_a] = 1.0 / (2.0 * n_a)
    c[n_u + n_a :] = -1.0 / (2.0 * n_a)
    return _Unknowns(n_u, n_a, vs, bounds, c)


def _families(
    resp: _Responses,
    angle_idx: Sequence[int],
    scale: np.ndarray,
    tension_rows: Sequence[int],
    rate_limit: float | None,
) -> list[_Family]:
    """Every angle's max and min, then (with a rate limit) every tension's rate."""
    families = []
    for i, o in enumerate(angle_idx):
        for kind in ("M", "m"):
            families.append(_Family(resp.impulse[o], resp.base[o], scale[i], extreme=(kind, i)))
    for j in range(4):
        o = tension_rows[j]
        if rate_limit is not None:
            families.append(
                _Family(
                    resp.impulse_rate[o],
                    resp.base_rate[o],
                    rate_limit,
                    lower=-rate_limit,
                    upper=rate_limit,
                )
            )
    return families


def _offset_rows(
    resp: _Responses, y0: np.ndarray, z: _Unknowns, m: int, settings: LPSettings
) -> tuple[np.ndarray, np.ndarray]:
    """The positioning requirement: |mean of theta1|, |mean of psi1| <= max_offset_deg (no
    rows without it). The mean over the period is y0 + the ship's mean (0: harmonics k >= 1
    only) + the DC response to the commands: every sample of tagline j adds mean(kernel_j),
    whatever its position (circulant)."""
    if settings.max_offset_deg is None:
        return np.zeros((0, z.n_var)), np.zeros(0)
    X = float(settings.max_offset_deg)
    if not (math.isfinite(X) and X >= 0):
        raise BoundError(f"max_offset_deg must be finite and >= 0, got {X!r}")
    X_rad, pos_scale = math.radians(X), math.radians(1.0)
    rows, rhs = [], []
    for o in (ANGLE_INDEX["theta1"], ANGLE_INDEX["psi1"]):
        g = np.zeros(z.n_var)
        g[: z.n_u] = np.repeat(resp.impulse[o].mean(axis=1), m) * z.vs[: z.n_u] / pos_scale
        mean0 = (y0[o] + float(np.mean(resp.base[o]))) / pos_scale
        rows += [g, -g]  # mean0 + g z <= X  and  -(mean0 + g z) <= X
        rhs += [X_rad / pos_scale - mean0, X_rad / pos_scale + mean0]
    return np.vstack(rows), np.array(rhs)


def _grid_rows(
    families: Sequence[_Family], resp: _Responses, z: _Unknowns, scale: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The rows (A, b of A z <= b) of every family at its active grid points."""
    A_rows, b_rows = [], []
    for f in families:
        if not f.active:
            continue
        sel = np.array(sorted(f.active))
        R = np.hstack([resp.rows(f.kernel, sel), np.zeros((len(sel), 2 * z.n_a))]) * z.vs / f.scale
        b = f.base[sel] / f.scale
        if f.extreme is not None:  # base + R x <= M  and  base + R x >= m
            kind, i = f.extreme
            R[:, z.n_u + i + (0 if kind == "M" else z.n_a)] = -scale[i] / f.scale
            A_rows.append(R if kind == "M" else -R)
            b_rows.append(-b if kind == "M" else b)
        else:
            A_rows += [R, -R]
            b_rows += [f.upper / f.scale - b, b - f.lower / f.scale]
    return A_rows, b_rows


def _linprog(z: _Unknowns, A_ub: np.ndarray, b_ub: np.ndarray, settings: LPSettings, rounds: int):
    """HiGHS on one round's LP, another HiGHS method on numerical trouble."""
    from scipy.optimize import linprog

    t_lp = time.perf_counter()
    res = linprog(z.c, A_ub=A_ub, b_ub=b_ub, bounds=z.bounds, method=settings.method)
    for fallback in ("highs-ipm", "highs-ds"):
        if res.status != 4:  # 4: numerical trouble (degenerate optimum): try another
            break
        res = linprog(z.c, A_ub=A_ub, b_ub=b_ub, bounds=z.bounds, method=fallback)
    if settings.verbose:
        print(
            f"bound LP round {rounds}: {A_ub.shape[0]} rows x {A_ub.shape[1]} columns, "
            f"{res.message[:40]}, {time.perf_counter() - t_lp:.2f} s",
            file=sys.stderr,
        )
    return res


def _add_violated(
    families: Sequence[_Family],
    resp: _Responses,
    x: np.ndarray,
    z: _Unknowns,
    settings: LPSettings,
) -> int:
    """Add to each family the grid points around the local maxima of its violation by the
    solution x (SI); returns how many points were added."""
    u = x[: z.n_u].reshape(4, -1)
    added = 0
    for f in families:
        y = f.base + resp.signal(f.kernel, u)
        if f.extreme is not None:
            kind, i = f.extreme
            v = x[z.n_u + i + (0 if kind == "M" else z.n_a)]
            viol = (y - v) if kind == "M" else (v - y)
        else:
            viol = np.maximum(y - f.upper, f.lower - y)
        peaks = _local_maxima(viol, settings.tol * f.scale, settings.add_per_round)
        # with each peak its neighbours: the peaks drift a sample or so between rounds
        new = set(((peaks[:, None] + np.arange(-1, 2)[None, :]) % resp.n).ravel().tolist())
        new -= f.active
        f.active |= new
        added += len(new)
    return added


def _fine_check(
    fine: _Responses,
    u: np.ndarray,
    y: np.ndarray,
    y0: np.ndarray,
    angle_idx: Sequence[int],
    scale: np.ndarray,
    tension_rows: Sequence[int],
    band: tuple[np.ndarray, np.ndarray],
) -> dict[str, float]:
    """The optimum re-evaluated on a grid 4x finer with 4x the harmonics (`fine`): how far
    the grid's extremes fall short of the (near-)continuous ones, the band violation and the
    peak winch rate there."""
    lo_t, hi_t = band
    y4 = fine.base + np.stack([fine.signal(fine.impulse[o], u) for o in range(12)])
    rate4 = np.stack(
        [fine.base_rate[o] + fine.signal(fine.impulse_rate[o], u) for o in tension_rows]
    )
    amp = [0.5 * float(np.ptp(y[o])) for o in angle_idx]
    amp4 = [0.5 * float(np.ptp(y4[o])) for o in angle_idx]
    ten4 = y4[list(tension_rows)] + y0[list(tension_rows), None]
    return {
        "grid_points": y.shape[1],
        "amplitude_rel_error": max(
            (a4 - a) / max(a4, 1e-12) for a, a4 in zip(amp, amp4, strict=True)
        ),
        # the same shortfall in points of reduction (relative to the reference amplitude):
        # meaningful where the bound amplitude itself is near zero
        "reduction_error": max((a4 - a) / ref for a, a4, ref in zip(amp, amp4, scale, strict=True)),
        "band_violation_N": max(
            0.0, float(np.max(np.maximum(ten4 - hi_t[:, None], lo_t[:, None] - ten4)))
        ),
        "rate_max_N_s": float(np.max(np.abs(rate4))),
    }


def _cutting_planes(
    families: Sequence[_Family],
    resp: _Responses,
    z: _Unknowns,
    scale: np.ndarray,
    offset: tuple[np.ndarray, np.ndarray],
    settings: LPSettings,
    infeasible: Callable[[], str],
) -> tuple[Any, np.ndarray, int, int, int]:
    """Solve on the active grid points, add the points where the solution violates the rest,
    until none does or max_rounds: (the last LP result, its x in SI, rounds, points still
    pending, the last LP's rows). `infeasible()` explains an infeasible offset requirement."""
    A_pos, b_pos = offset
    rounds, added = 0, 0
    while True:
        rounds += 1
        A_rows, b_rows = _grid_rows(families, resp, z, scale)
        A_ub, b_ub = np.vstack([*A_rows, A_pos]), np.concatenate([*b_rows, b_pos])
        res = _linprog(z, A_ub, b_ub, settings, rounds)
        if res.status == 2 and settings.max_offset_deg is not None:
            raise BoundError(infeasible())
        if res.status != 0:
            raise BoundError(f"the bound's LP failed: {res.message}")
        x = res.x * z.vs
        added = _add_violated(families, resp, x, z, settings)
        if added == 0 or rounds >= settings.max_rounds:
            return res, x, rounds, added, int(A_ub.shape[0])


def _grid(ship: ShipHarmonics, settings: LPSettings) -> tuple[int, int, int]:
    """(m, r, n): m command samples per tagline over the period, r grid points per sample,
    n = m r grid points; refused if the grid cannot carry the ship's harmonics."""
    m = max(8, round(ship.period / settings.control_dt))
    r = max(1, round(ship.period / m / settings.grid_dt))
    n = m * r
    if n // 2 - 1 < max(k for k, _ in ship.phasors):
        raise BoundError("the grid is too coarse for the ship's harmonics")
    return m, r, n


def _interpolated(u: np.ndarray, r: int) -> np.ndarray:
    """The commands (4, m samples) on the grid, r points per sample: linear interpolation
    between the samples, periodic."""
    m = u.shape[1]
    ramp = np.arange(r) / r
    return (u[:, :, None] * (1 - ramp) + np.roll(u, -1, axis=1)[:, :, None] * ramp).reshape(
        4, m * r
    )


@dataclass(frozen=True)
class LPPlant:
    """The linear plant as the bound's LP takes it (SI): `response(omega)` gives (G_u (12, 4),
    G_d (12, 6)); the outputs y0 (12) and commands u0 (4) at the operating point; the bands
    F_s +- delta (4 each); the winch rate limit on the actual tension (None: none), N/s."""

    response: FrequencyResponse
    y0: Sequence[float]
    u0: Sequence[float]
    F_s: Sequence[float]
    delta: Sequence[float]
    rate_limit: float | None = None


def _reference_scale(reference: Mapping[str, float], angles: Sequence[str]) -> np.ndarray:
    """The angles' reference amplitudes (the objective's units), refused unless all > 0."""
    scale = np.array([float(reference[a]) for a in angles])
    if not np.all(scale > 0):
        raise BoundError(f"uncontrolled amplitudes must be > 0 for {list(angles)}, got {scale}")
    return scale


def _start_active(families: Sequence[_Family], n: int) -> None:
    """The first round's grid points: every angle on a coarse uniform subset; tensions and
    rates only once violated."""
    start = np.arange(0, n, max(1, n // 150))
    for f in families:
        if f.extreme is not None:
            f.active = set(start.tolist())


def solve_periodic(
    plant: LPPlant,
    ship: ShipHarmonics,
    angles: Sequence[str],
    reference: Mapping[str, float],
    settings: LPSettings = LPSettings(),
) -> PeriodicOptimum:
    """Minimise the average over `angles` of half p-p / reference[angle] (rad) over periodic
    commands inside the bands (samples settings.control_dt apart, linearly interpolated
    between them) on `plant`.

    Phases: the grid and the responses on it; the unknowns and the constraint families; the
    cutting-plane rounds (solve on the active grid points, add where the solution violates
    the rest); the optimum's signals and its check on a 4x finer grid."""
    from exudyn_model.linear import Y_NAMES

    t_start = time.perf_counter()
    tension_rows = tuple(Y_NAMES.index(name) for name in TENSIONS)  # the plant's tension rows
    F_s, delta = np.asarray(plant.F_s, float), np.asarray(plant.delta, float)
    y0, u0 = np.asarray(plant.y0, float), np.asarray(plant.u0, float)
    if np.any(delta < 0) or not np.all(np.isfinite(delta)):
        raise BoundError(f"band half-widths must be finite and >= 0, got {delta.tolist()}")
    m, r, n = _grid(ship, settings)
    resp = _Responses(plant.response, ship, n, m, settings.rate_dt)
    angle_idx = [ANGLE_INDEX[a] for a in angles]
    scale = _reference_scale(reference, angles)
    lo_t, hi_t = F_s - delta, F_s + delta
    z = _unknowns(lo_t, hi_t, u0, F_s, scale, m)
    families = _families(resp, angle_idx, scale, tension_rows, plant.rate_limit)
    _start_active(families, n)
    res, x, rounds, added, n_rows = _cutting_planes(
        families,
        resp,
        z,
        scale,
        _offset_rows(resp, y0, z, m, settings),
        settings,
        lambda: _offset_infeasible(resp, y0, u0, lo_t, hi_t, m, settings),
    )
    u = x[: z.n_u].reshape(4, m)
    status = "optimal" if added == 0 else f"stopped after {rounds} rounds ({added} rows pending)"
    solve_s = time.perf_counter() - t_start
    y = resp.base + np.stack([resp.signal(resp.impulse[o], u) for o in range(12)])
    fine = _Responses(plant.response, ship, 4 * n, m, settings.rate_dt)
    return PeriodicOptimum(
        period=ship.period,
        samples=m,
        t=np.arange(n) * (ship.period / n),
        command=_interpolated(u, r) + u0[:, None],
        tension=y[list(tension_rows)] + y0[list(tension_rows), None],
        angles={a: y[o] + y0[o] for a, o in ANGLE_INDEX.items()},
        pretension_angles={a: resp.base[o] + y0[o] for a, o in ANGLE_INDEX.items()},
        objective=float(res.fun),
        status=status,
        n_variables=z.n_var,
        n_rows=n_rows,
        rounds=rounds,
        solve_s=solve_s,
        check=_fine_check(fine, u, y, y0, angle_idx, scale, tension_rows, (lo_t, hi_t)),
    )


# ---- a scenario's bound ----------------------------------------------------------------------

#: --set keys that change the ship (the Scenario's ShipMotion parameters), besides `ship.preset`
SHIP_SET_KEYS = {
    "ship.roll_amplitude_deg": ("roll_amplitude", math.pi / 180.0),
    "ship.roll_period": ("roll_period", 1.0),
    "ship.roll_phase_deg": ("roll_phase", math.pi / 180.0),
    "ship.pitch_amplitude_deg": ("pitch_amplitude", math.pi / 180.0),
    "ship.pitch_period": ("pitch_period", 1.0),
    "ship.pitch_phase_deg": ("pitch_phase", math.pi / 180.0),
}
BAND_SET_KEYS = {f"{k}_{j}" for k in ("F_s", "delta") for j in TAGLINES} | {"band_scale"}
#: how close to a band edge (fraction of delta) a command counts as "at the edge"
EDGE_FRACTION = 1e-3


def case_angles(payload: str) -> tuple[str, ...]:
    """The angles a case's average runs over (as the paper's tables): hook and beam with a
    slender beam, the hook alone with a regular payload."""
    return tuple(ANGLE_INDEX) if payload == "sbp" else ("theta1", "psi1")


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise BoundError(f"--set {key}: must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise BoundError(f"--set {key}: must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise BoundError(f"--set {key}: must be finite, got {value!r}")
    return out


def _preset_ship(sc: Any, overrides: Mapping[str, Any]) -> dict[str, float]:
    """The scenario's ship, or the preset `ship.preset` names."""
    from orchestrator.system import SHIP_PRESETS

    if "ship.preset" not in overrides:
        return dict(sc.ship)
    preset = overrides["ship.preset"]
    if preset not in SHIP_PRESETS:
        raise BoundError(
            f"--set ship.preset: must be one of {sorted(SHIP_PRESETS)}, got {preset!r}"
        )
    return dict(SHIP_PRESETS[preset])


#: the largest seed ShipMotion takes (its `seed` is an FMI Integer)
MAX_SEED = 2**31 - 1


def _seed_value(key: str, value: Any) -> int:
    """An irregular sea's seed what-if: an integer in [0, MAX_SEED]."""
    v = _number(key, value)
    if v != int(v) or not 0 <= v <= MAX_SEED:
        raise BoundError(f"--set {key}: must be an integer in [0, {MAX_SEED}], got {value!r}")
    return int(v)


def _ship_overrides(
    sc: Any, overrides: Mapping[str, Any]
) -> tuple[dict[str, float], dict[str, Any] | None]:
    """The ship's what-ifs: (ShipMotion parameters, the irregular sea as stated or None).
    ship.preset replaces the whole ship with a regular preset; then, or in a regular sea,
    ship.<roll|pitch>_<amplitude_deg|period|phase_deg> change it; in an irregular sea
    ship.seed draws another realisation. A key of the other kind of sea is refused."""
    ship = _preset_ship(sc, overrides)
    sea = None if "ship.preset" in overrides else (dict(sc.sea) if sc.sea else None)
    kind = "irregular ([ship] spectrum)" if sea is not None else "regular"
    for key, value in overrides.items():
        if key == "ship.preset" or not key.startswith("ship."):
            continue
        if key == "ship.seed":
            if sea is None:
                raise BoundError(f"--set {key}: only for an irregular sea; this sea is regular")
            ship["seed"] = sea["seed"] = _seed_value(key, value)
        elif key in SHIP_SET_KEYS:
            if sea is not None:
                raise BoundError(
                    f"--set {key}: a regular-sea key, but this sea is {kind}: use ship.seed, "
                    "or ship.preset for a regular sea"
                )
            name, v = _ship_value(key, value)
            ship[name] = v
        else:
            known = ", ".join(["ship.preset", "ship.seed", *sorted(SHIP_SET_KEYS)])
            raise BoundError(f"--set {key}: unknown ship key (known: {known})")
    return ship, sea


def _ship_value(key: str, value: Any) -> tuple[str, float]:
    """A ship what-if (SHIP_SET_KEYS) as (ShipMotion parameter, SI value)."""
    name, factor = SHIP_SET_KEYS[key]
    v = _number(key, value)
    if name.endswith("period") and not v > 0:
        raise BoundError(f"--set {key}: must be > 0, got {value!r}")
    return name, v * factor


def _band_value(key: str, value: Any) -> float:
    """A band what-if (BAND_SET_KEYS): a number >= 0."""
    v = _number(key, value)
    if v < 0:
        raise BoundError(f"--set {key}: must be >= 0, got {value!r}")
    return v


def _leaf(key: str, leaves: list[str]) -> str:
    """The crane parameter a what-if key names: dotted, or a unique leaf name."""
    name = key.removeprefix("plant.")
    matches = [p for p in leaves if p == name or p.rsplit(".", 1)[-1] == name]
    if len(matches) != 1:
        import difflib

        near = difflib.get_close_matches(name, leaves + sorted(BAND_SET_KEYS), n=1)
        hint = (
            f"ambiguous, use one of {matches}"
            if matches
            else f"unknown key{f' (did you mean {near[0]!r}?)' if near else ''}"
        )
        raise BoundError(f"--set {key}: {hint}")
    return matches[0]


def _plant_value(key: str, value: Any, base: Any, leaves: list[str]) -> tuple[str, Any]:
    """A crane-parameter what-if as (dotted path, value of the parameter's type)."""
    path = _leaf(key, leaves)
    current: Any = base
    for part in path.split("."):
        current = getattr(current, part)
    if isinstance(current, str):
        return path, str(value)
    if isinstance(current, bool) or isinstance(current, int):
        v = _number(key, value)
        if v != int(v):
            raise BoundError(f"--set {key}: must be an integer, got {value!r}")
        return path, int(v)
    if isinstance(current, tuple):
        raise BoundError(f"--set {key}: a vector parameter cannot be set here")
    return path, _number(key, value)


def apply_overrides(sc: Any, overrides: Mapping[str, Any]) -> tuple[Any, dict[str, float], float]:
    """The scenario with the what-ifs applied: (scenario, controller band overrides, band
    scale). Keys: the ship's (_ship_overrides); F_s_j, delta_j, band_scale; anything else is
    a crane parameter (exudyn_model.params.override: dotted, e.g. hook.tagline_drop, or a
    unique leaf name, e.g. tagline_drop)."""
    from exudyn_model.params import leaf_paths, override
    from orchestrator.system import plant_params

    plant = dict(sc.plant_overrides)
    bands: dict[str, float] = {}
    band_scale = 1.0
    base = plant_params(sc)
    leaves = list(leaf_paths(base))
    ship, sea = _ship_overrides(sc, overrides)
    for key, value in overrides.items():
        if key.startswith("ship."):
            continue
        if key == "band_scale":
            band_scale = _band_value(key, value)
        elif key in BAND_SET_KEYS:
            bands[key] = _band_value(key, value)
        else:
            path, v = _plant_value(key, value, base, leaves)
            plant[path] = v
    try:
        override(base, {k: v for k, v in plant.items() if k not in sc.plant_overrides})
        new = dataclasses.replace(sc, ship=ship, sea=sea, plant_overrides=plant)
        plant_params(new)
    except (KeyError, ValueError, TypeError) as exc:
        raise BoundError(f"--set: {exc}") from None
    return new, bands, band_scale


_REFERENCE_CACHE: dict[str, dict[str, dict[str, float]]] = {}


def exudyn_uncontrolled_stats(sc: Any) -> dict[str, dict[str, float]]:
    """The window's statistics (metrics.json's angles_deg: amplitude = half p-p, mean,
    max_abs, rms; deg) of every angle in the Exudyn run of the scenario's "without" case:
    taglines detached, controller off, same plant, ship (an irregular sea: the same seed),
    [time] and window. Cached per process."""
    from orchestrator.run import run_scenario
    from orchestrator.system import CONTROLLER_FMUS

    key = json.dumps(
        [
            sc.plant_config,
            sc.payload,
            sc.suspension,
            sc.plant_overrides,
            sc.ship,
            sc.stop,
            sc.step,
            sc.window_s,
            sc.initial,
            sc.algorithm,
            str(sc.ship_fmu),
            [(c.source, c.target) for c in sc.connections],
        ],
        sort_keys=True,
        default=str,
    )
    if key not in _REFERENCE_CACHE:
        # The "without" case runs MtapsController off whatever the scenario's controller is
        # (a positioning scenario names MtapsPositioner.fmu, which has no `mode`).
        without = dataclasses.replace(
            sc,
            controller_mode="off",
            controller_fmu=sc.controller_fmu.with_name(CONTROLLER_FMUS["off"]),
            controller_params={},
            taglines=False,
            events=[],
            checks=[],
            sensors={},
        )
        with tempfile.TemporaryDirectory(prefix="mtaps-bound-") as tmp:
            res = run_scenario(without, Path(tmp), progress=False)
        if res.error is not None or res.metrics is None:
            raise BoundError(f"the uncontrolled Exudyn run failed: {res.error}")
        _REFERENCE_CACHE[key] = {a: dict(res.metrics["angles_deg"][a]) for a in ANGLE_INDEX}
    return {a: dict(v) for a, v in _REFERENCE_CACHE[key].items()}


def exudyn_uncontrolled(sc: Any) -> dict[str, float]:
    """Half peak-to-peak (rad) of every angle in the Exudyn run of the scenario's "without"
    case (exudyn_uncontrolled_stats)."""
    stats = exudyn_uncontrolled_stats(sc)
    return {a: math.radians(stats[a]["amplitude"]) for a in ANGLE_INDEX}


def linear_uncontrolled(params: Any, ship: ShipHarmonics, n: int = 4096) -> dict[str, float]:
    """Half peak-to-peak (rad) of every angle of the linear model with the taglines slack."""
    from exudyn_model.linear import frequency_response, linearize

    plant = linearize(params, np.zeros(4), np.zeros(4))
    Y = np.zeros((12, max(k for k, _ in ship.phasors) + 1), dtype=complex)
    for k, d in ship.phasors:
        Y[:, k] = frequency_response(plant, k * ship.omega0)[1] @ d
    y = _synth(Y, n)
    return {a: 0.5 * float(np.ptp(y[o])) for a, o in ANGLE_INDEX.items()}


@dataclass
class BoundResult:
    """The bound of one scenario (what-ifs applied); `summary` is what bound.json holds."""

    scenario: str
    overrides: dict[str, Any]
    reference: str
    summary: dict[str, Any]
    optimum: PeriodicOptimum

    @property
    def average_reduction(self) -> float:
        """Average bound reduction over the case's angles, 0..1 (against `reference`)."""
        return self.summary["average"]["reduction"]

    def to_json(self) -> str:
        return json.dumps(self.summary, indent=2, allow_nan=True)


def scenario_bands(
    p: Any, sc: Any, bands: Mapping[str, float], band_scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """F_s and delta (4 each, N): the controller's defaults, the scenario's and the what-ifs'
    values, delta times band_scale."""
    from orchestrator.system import controller_params

    cp = controller_params(p, {**sc.controller_params, **bands})
    F_s = np.array([cp[f"F_s_{j}"] for j in TAGLINES])
    delta = band_scale * np.array([cp[f"delta_{j}"] for j in TAGLINES])
    return F_s, delta


def _angle_summary(
    opt: PeriodicOptimum,
    angles: Sequence[str],
    exu_ref: Mapping[str, float] | None,
    lin_ref: Mapping[str, float],
    ref: Mapping[str, float],
) -> dict[str, dict[str, float]]:
    """Per angle: the uncontrolled references, the pretension-only and the bound amplitudes
    (deg), their reductions, the optimum's mean and peak."""
    deg = math.degrees
    per_angle = {}
    for a in angles:
        y, y_pre = opt.angles[a], opt.pretension_angles[a]
        amp, amp_pre = 0.5 * float(np.ptp(y)), 0.5 * float(np.ptp(y_pre))
        entry = {
            "uncontrolled_exudyn_deg": deg(exu_ref[a]) if exu_ref else math.nan,
            "uncontrolled_linear_deg": deg(lin_ref[a]),
            "pretension_deg": deg(amp_pre),
            "pretension_reduction": 1.0 - amp_pre / ref[a],
            "pretension_mean_deg": deg(float(np.mean(y_pre))),
            "pretension_max_abs_deg": deg(float(np.max(np.abs(y_pre)))),
            "bound_deg": deg(amp),
            "reduction": 1.0 - amp / ref[a],
            "reduction_linear": 1.0 - amp / lin_ref[a],
            "mean_deg": deg(float(np.mean(y))),
            "max_abs_deg": deg(float(np.max(np.abs(y)))),
        }
        per_angle[a] = entry
    return per_angle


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


def _tagline_summary(
    opt: PeriodicOptimum, F_s: np.ndarray, delta: np.ndarray
) -> list[dict[str, float]]:
    """Per tagline: its band, the fraction of the period at each edge, the tension's range."""
    return tagline_summary(opt.command, opt.tension, F_s, delta)


def _average(
    per_angle: Mapping[str, Mapping[str, float]], angles: Sequence[str]
) -> dict[str, float]:
    """The reductions averaged over the case's angles."""

    def avg(field_: str) -> float:
        return float(np.mean([per_angle[a][field_] for a in angles]))

    return {
        "reduction": avg("reduction"),
        "reduction_linear": avg("reduction_linear"),
        "pretension_reduction": avg("pretension_reduction"),
    }


def _offset_summary(opt: PeriodicOptimum, settings: LPSettings) -> dict[str, Any]:
    """The positioning requirement, if applied, and the optimum's mean offsets."""
    deg = math.degrees
    return {
        "applied": settings.max_offset_deg is not None,
        "max_offset_deg": settings.max_offset_deg,
        # the optimum's means over the period (crane frame, operating point included)
        "theta1_mean_deg": deg(float(np.mean(opt.angles["theta1"]))),
        "psi1_mean_deg": deg(float(np.mean(opt.angles["psi1"]))),
    }


def _lp_summary(opt: PeriodicOptimum, linearize_s: float) -> dict[str, Any]:
    """The LP's size, rounds, times and its check on the finer grid."""
    return {
        "status": opt.status,
        "command_samples_per_tagline": opt.samples,
        "control_dt_s": opt.period / opt.samples,
        "variables": opt.n_variables,
        "rows": opt.n_rows,
        "rounds": opt.rounds,
        "solve_s": opt.solve_s,
        "linearize_s": linearize_s,
        "objective": opt.objective,
        **opt.check,
    }


def load_for_bound(
    scenario: Any, overrides: Mapping[str, Any], fmu_dir: str | Path
) -> tuple[Any, dict[str, float], float]:
    """The Scenario (read if a file) with the what-ifs applied, either sea: (scenario, band
    overrides, band scale) as apply_overrides gives them."""
    from orchestrator.scenario.reader import ScenarioError, load_scenario

    if isinstance(scenario, str | Path):
        try:
            scenario = load_scenario(scenario, fmu_dir)
        except ScenarioError as exc:
            raise BoundError(str(exc)) from None
    return apply_overrides(scenario, overrides)


def _load_for_bound(
    scenario: Any, overrides: Mapping[str, Any], fmu_dir: str | Path
) -> tuple[Any, dict[str, float], float]:
    """load_for_bound, refused for an irregular sea (the clairvoyant bound's)."""
    sc, bands, band_scale = load_for_bound(scenario, overrides, fmu_dir)
    if sc.sea is not None:
        raise BoundError(
            f"{sc.path}: [ship] spectrum: the periodic bound is for a regular (periodic) sea; "
            "an irregular sea has the clairvoyant bound (orchestrator/control/clairvoyant.py, "
            "which `mtaps bound` runs for it)"
        )
    return sc, bands, band_scale


def compute_bound(
    scenario: Any,
    overrides: Mapping[str, Any] | None = None,
    *,
    reference: str = "exudyn",
    settings: LPSettings = LPSettings(),
    fmu_dir: str | Path = "build/fmus",
) -> BoundResult:
    """The bound for a Scenario (or a scenario file) with what-ifs `overrides` (see
    apply_overrides). reference: "exudyn" (the tables' uncontrolled run, default) or "linear"
    (the linear model with the taglines slack): the denominator of the reductions the LP
    maximises; both are reported.

    Phases: the scenario and its what-ifs; the plant, its bands and linearisation; the
    uncontrolled references; the periodic LP; the summary (bound.json)."""
    from exudyn_model.linear import frequency_response, linearize
    from orchestrator.system import plant_params

    if reference not in ("exudyn", "linear"):
        raise BoundError(f"reference must be 'exudyn' or 'linear', got {reference!r}")
    overrides = dict(overrides or {})
    sc, bands, band_scale = _load_for_bound(scenario, overrides, fmu_dir)
    p = plant_params(sc)
    ship = ship_harmonics(sc.ship)
    F_s, delta = scenario_bands(p, sc, bands, band_scale)
    angles = case_angles(sc.payload)
    t0 = time.perf_counter()
    plant = linearize(p, F_s, delta)
    linearize_s = time.perf_counter() - t0
    lin_ref = linear_uncontrolled(p, ship)
    exu_ref = exudyn_uncontrolled(sc) if reference == "exudyn" else None
    ref = exu_ref if exu_ref is not None else lin_ref
    lp_plant = LPPlant(
        lambda w: frequency_response(plant, w),
        plant.y0,
        plant.u0,
        F_s,
        delta,
        rate_limit=p.winch.rate_limit,
    )
    opt = solve_periodic(lp_plant, ship, angles, ref, settings=settings)
    per_angle = _angle_summary(opt, angles, exu_ref, lin_ref, ref)
    summary = {
        "scenario": sc.name,
        "scenario_file": str(sc.path),
        "overrides": {k: v for k, v in overrides.items()},
        "reference": reference,
        "period_s": opt.period,
        "ship": dict(sc.ship),
        "angles": per_angle,
        "average": _average(per_angle, angles),
        "taglines": _tagline_summary(opt, F_s, delta),
        "offset_constraint": _offset_summary(opt, settings),
        "lp": _lp_summary(opt, linearize_s),
    }
    return BoundResult(sc.name, overrides, reference, summary, opt)


def format_md(result: BoundResult) -> str:
    """The bound as Markdown: per angle and on average, per tagline, the LP's size."""
    s = result.summary

    def f(x: float, d: int = 2) -> str:
        return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"

    what = ", ".join(f"{k}={v}" for k, v in s["overrides"].items()) or "none"
    lines = [
        f"### Bound: {s['scenario']} (period {s['period_s']:g} s; what-ifs: {what})",
        "",
        f"Half peak-to-peak / deg; reductions against the {s['reference']} uncontrolled run "
        "(and against the linear model's own); mean and peak of the optimum in the crane frame.",
        "",
        "| angle | uncontrolled (Exudyn) | uncontrolled (linear) | pretension only | bound | "
        "reduction % | reduction % (linear ref.) | mean | peak abs |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for a, e in s["angles"].items():
        lines.append(
            f"| {a} | {f(e['uncontrolled_exudyn_deg'])} | {f(e['uncontrolled_linear_deg'])} | "
            f"{f(e['pretension_deg'])} | {f(e['bound_deg'])} | {f(100 * e['reduction'], 1)} | "
            f"{f(100 * e['reduction_linear'], 1)} | {f(e['mean_deg'])} | {f(e['max_abs_deg'])} |"
        )
    av = s["average"]
    lines += [
        f"| **average** | | | {f(100 * av['pretension_reduction'], 1)} % | | "
        f"**{f(100 * av['reduction'], 1)}** | {f(100 * av['reduction_linear'], 1)} | | |",
        "",
        "| tagline | F_s / N | delta / N | at upper edge | at lower edge | tension min..max / N |",
        "| --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for t in s["taglines"]:
        lines.append(
            f"| {t['tagline']} | {f(t['F_s_N'], 1)} | {f(t['delta_N'], 1)} | "
            f"{f(100 * t['at_upper_edge'], 1)} % | {f(100 * t['at_lower_edge'], 1)} % | "
            f"{f(t['tension_min_N'], 1)}..{f(t['tension_max_N'], 1)} |"
        )
    lp = s["lp"]
    oc = s.get("offset_constraint", {})
    if oc.get("applied"):
        lines += [
            "",
            f"Positioning: the means of theta1 and psi1 held within +-{oc['max_offset_deg']:g} "
            f"deg (optimum: theta1 {oc['theta1_mean_deg']:+.3f}, psi1 {oc['psi1_mean_deg']:+.3f} "
            "deg).",
        ]
    lines += [
        "",
        f"LP ({lp['status']}): {lp['variables']} variables ({lp['command_samples_per_tagline']} "
        f"command samples per tagline, {lp['control_dt_s'] * 1000:.0f} ms apart, linearly "
        f"interpolated), {lp['rows']} rows after "
        f"{lp['rounds']} cutting-plane rounds, {lp['solve_s']:.1f} s (linearisation "
        f"{lp['linearize_s']:.1f} s); on a 4x finer grid the amplitudes are within "
        f"{100 * lp['amplitude_rel_error']:.2f} % ({100 * lp['reduction_error']:.2f} points of "
        f"reduction) and the tensions within "
        f"{lp['band_violation_N']:.3g} N of the bands; peak winch rate "
        f"{lp['rate_max_N_s']:.3g} N/s.",
    ]
    return "\n".join(lines)
