"""The periodic bound's LP: the command samples over one common period, the angles' max and
min and the winch rate as cutting planes on the grid, HiGHS on each round, the optimum checked
on a 4x finer grid (the method: bound.py's docstring)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orchestrator.control import periodic_sparse as sparse
from orchestrator.control.bound_progress import Heartbeat
from orchestrator.control.bound_report import band_violation
from orchestrator.control.bound_scenario import (
    ANGLE_INDEX,
    BoundError,
    check_band_widths,
    check_max_offset,
    reference_scale,
)
from orchestrator.control.horizon_rows import Rows
from orchestrator.control.periodic_response import FrequencyResponse, Responses
from orchestrator.control.periodic_ship import ShipHarmonics
from orchestrator.control.periodic_sparse import StateSpace
from orchestrator.signals import TENSIONS


@dataclass(frozen=True)
class LPSettings:
    #: the commands are samples this far apart, linearly interpolated (the co-simulation's 10 ms
    #: would make the LP's dense rows too long; see the module docstring for the check), s
    control_dt: float = 0.2
    #: spacing of the grid the angles, tensions and rates are constrained on, s: 25 ms, where
    #: the state-space form's optimum on a 50 ms grid peaked between the grid points by up to
    #: 6 % of an amplitude (0.07 points of reduction; rig cond. 1, 0.2 s samples) and 25 ms
    #: holds that to 1.5 % (0.02 points) for 1.6x the LP's time (measured)
    grid_dt: float = 0.025
    #: the winch rate limit is imposed on tension differences over this step (the co-simulation
    #: step: the Exudyn winch limits each step's change), s
    rate_dt: float = 0.01
    #: constraint violation accepted on the grid, relative to each family's scale
    tol: float = 1e-3
    max_rounds: int = 30
    #: local maxima added per violated constraint family per round
    add_per_round: int = 100
    method: str = "highs"
    #: the state-space form's HiGHS method (periodic_sparse.py): its interior point took 5 s
    #: where the dual simplex took 31 s on rig cond. 1, 0.2 s samples (measured, load 8)
    sparse_method: str = "highs-ipm"
    #: "auto": the state-space form where it applies (periodic_sparse.applies), else the dense
    #: form's cutting planes; "dense": the cutting planes always
    form: str = "auto"
    #: if set, the mean over the period of theta1 and of psi1 (absolute, crane frame: operating
    #: point included) is held within +-max_offset_deg, the positioning controller's requirement;
    #: None: no constraint on the offset, deg
    max_offset_deg: float | None = None
    #: print each round's size and time to stderr
    verbose: bool = False


#: the default settings (the CLI's without options)
DEFAULT_LP_SETTINGS = LPSettings()


@dataclass(frozen=True)
class LPPlant:
    """The linear plant as the bound's LP takes it (SI): `response(omega)` gives (G_u (12, 4),
    G_d (12, 6)); the outputs y0 (12) and commands u0 (4) at the operating point; the bands
    F_s +- delta (4 each); the winch rate limit on the actual tension (None: none), N/s; the
    state space behind `response` (None: the dense form only)."""

    response: FrequencyResponse
    y0: Sequence[float]
    u0: Sequence[float]
    F_s: Sequence[float]
    delta: Sequence[float]
    rate_limit: float | None = None
    state_space: StateSpace | None = None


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
    #: which LP: "state-space" (periodic_sparse.py, solved once or twice) or "dense" (the
    #: cutting planes); its nonzeros
    form: str = "dense"
    nonzeros: int = 0


def _local_maxima(v: np.ndarray, tol: float, limit: int) -> np.ndarray:
    """Indices of the `limit` largest periodic local maxima of v above tol."""
    peaks = (v >= np.roll(v, 1)) & (v >= np.roll(v, -1)) & (v > tol)
    idx = np.nonzero(peaks)[0]
    if len(idx) > limit:
        idx = idx[np.argsort(v[idx])[-limit:]]
    return idx


def _offset_infeasible(
    resp: Responses,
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
    resp: Responses,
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
    resp: Responses, y0: np.ndarray, z: _Unknowns, m: int, settings: LPSettings
) -> tuple[np.ndarray, np.ndarray]:
    """The positioning requirement: |mean of theta1|, |mean of psi1| <= max_offset_deg (no
    rows without it). The mean over the period is y0 + the ship's mean (0: harmonics k >= 1
    only) + the DC response to the commands: every sample of tagline j adds mean(kernel_j),
    whatever its position (circulant)."""
    if settings.max_offset_deg is None:
        return np.zeros((0, z.n_var)), np.zeros(0)
    X = float(settings.max_offset_deg)
    check_max_offset(X)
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
    families: Sequence[_Family], resp: Responses, z: _Unknowns, scale: np.ndarray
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
    resp: Responses,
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
    fine: Responses,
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
        "band_violation_N": band_violation(ten4, lo_t, hi_t),
        "rate_max_N_s": float(np.max(np.abs(rate4))),
    }


def _cutting_planes(
    families: Sequence[_Family],
    resp: Responses,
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


def _start_active(families: Sequence[_Family], n: int) -> None:
    """The first round's grid points: every angle on a coarse uniform subset; tensions and
    rates only once violated."""
    start = np.arange(0, n, max(1, n // 150))
    for f in families:
        if f.extreme is not None:
            f.active = set(start.tolist())


@dataclass
class _Solved:
    """One form's answer: the LP result, the dense form's unknowns in SI, rounds (or
    solves), rows, variables, nonzeros, and what is still pending (0: optimal)."""

    res: Any
    x: np.ndarray
    rounds: int
    n_rows: int
    n_var: int
    nonzeros: int = 0
    pending: int = 0
    form: str = "dense"
    #: the state-space form's exact response of every output to the commands on the grid
    #: (12, n); None: the dense form's (its Fourier series)
    y_u: np.ndarray | None = None


def _raise_failed(res: Any, settings: LPSettings, infeasible: Callable[[], str]) -> None:
    """BoundError unless HiGHS found the optimum (an infeasible offset explained)."""
    if res.status == 2 and settings.max_offset_deg is not None:
        raise BoundError(infeasible())
    if res.status != 0 or res.x is None:
        raise BoundError(f"the bound's LP failed: {res.message}")


def _sparse_solve(lp: Any, ub: Rows, eq: Rows, settings: LPSettings) -> tuple[Any, np.ndarray, int]:
    """HiGHS on the state-space form (the dual simplex on numerical trouble), a heartbeat on
    stderr once it runs long: (result, the dense form's unknowns in SI, nonzeros)."""
    what = f"HiGHS on {lp.n_var} unknowns, {ub.n + eq.n} rows"
    for method in (settings.sparse_method, "highs-ds"):
        t0 = time.perf_counter()
        with Heartbeat(what, who="bound"):
            res, x, info = sparse.solve(lp, ub, eq, method)
        if settings.verbose:
            print(
                f"bound LP (state-space form, {method}): {what}, {info['nonzeros']} nonzeros, "
                f"{res.message[:40]}, {time.perf_counter() - t0:.2f} s",
                file=sys.stderr,
            )
        if res.status != 4:
            break
    return res, x, int(info["nonzeros"])


@dataclass(frozen=True)
class _Problem:
    """What either form's LP is built from: the plant, the responses on the grid, the
    unknowns, the angles' outputs and reference amplitudes, the tensions' outputs, the
    positioning rows, the settings and the explanation of an infeasible offset."""

    plant: LPPlant
    resp: Responses
    z: _Unknowns
    angle_idx: Sequence[int]
    scale: np.ndarray
    tension_rows: Sequence[int]
    offset: tuple[np.ndarray, np.ndarray]
    settings: LPSettings
    infeasible: Callable[[], str]


def _state_space_form(pb: _Problem) -> _Solved:
    """Every grid point at once on the sparse form; the rate rows too, and HiGHS again, only
    if the optimum breaks the winch's rate limit on the grid."""
    resp, z, settings = pb.resp, pb.z, pb.settings
    lp = sparse.sparse_lp(pb.plant.state_space, resp.m, resp.r, resp.period, (z.vs, z.bounds, z.c))
    ub, eq = Rows(), Rows()
    sparse.dynamics(eq, lp)
    sparse.extreme_rows(eq, lp)
    sparse.angle_rows(ub, lp, resp.base, pb.angle_idx, pb.scale)
    sparse.offset_block(ub, lp, pb.offset)
    res, x, nnz = _sparse_solve(lp, ub, eq, settings)
    _raise_failed(res, settings, pb.infeasible)
    solves, rate = 1, pb.plant.rate_limit
    u = x[: z.n_u].reshape(4, -1)
    if rate is not None and sparse.rate_violated(resp, u, pb.tension_rows, rate, settings.tol):
        sparse.rate_rows(ub, lp, resp.base_rate, pb.tension_rows, (rate, settings.rate_dt))
        res, x, nnz = _sparse_solve(lp, ub, eq, settings)
        _raise_failed(res, settings, pb.infeasible)
        solves = 2
    y_u = sparse.grid_outputs(lp, res.x)
    return _Solved(res, x, solves, ub.n + eq.n, lp.n_var, nnz, form="state-space", y_u=y_u)


def _dense_form(pb: _Problem) -> _Solved:
    """The cutting planes on the dense form."""
    resp = pb.resp
    families = _families(resp, pb.angle_idx, pb.scale, pb.tension_rows, pb.plant.rate_limit)
    _start_active(families, resp.n)
    res, x, rounds, added, n_rows = _cutting_planes(
        families, resp, pb.z, pb.scale, pb.offset, pb.settings, pb.infeasible
    )
    return _Solved(res, x, rounds, n_rows, pb.z.n_var, pending=added)


def _solve_form(pb: _Problem) -> _Solved:
    """The LP in the form settings.form asks for: "auto", the state-space form where it
    applies (periodic_sparse.applies), else the dense one; "dense", the dense one."""
    form, spacing = pb.settings.form, pb.resp.period / pb.resp.n
    if form not in ("auto", "dense"):
        raise BoundError(f"form must be 'auto' or 'dense', got {form!r}")
    if form == "auto" and sparse.applies(pb.plant.state_space, pb.settings.rate_dt, spacing):
        return _state_space_form(pb)
    return _dense_form(pb)


def _optimum(pb: _Problem, out: _Solved, ship: ShipHarmonics, solve_s: float) -> PeriodicOptimum:
    """The optimum's signals on the grid (absolute: operating point included) and its check
    on a 4x finer grid."""
    plant, resp, settings, tension_rows = pb.plant, pb.resp, pb.settings, pb.tension_rows
    m, r, n = resp.m, resp.r, resp.n
    y0, u0 = np.asarray(plant.y0, float), np.asarray(plant.u0, float)
    F_s, delta = np.asarray(plant.F_s, float), np.asarray(plant.delta, float)
    res, rounds, added = out.res, out.rounds, out.pending
    u = out.x[: pb.z.n_u].reshape(4, m)
    status = "optimal" if added == 0 else f"stopped after {rounds} rounds ({added} rows pending)"
    if out.y_u is None:
        y = resp.base + np.stack([resp.signal(resp.impulse[o], u) for o in range(12)])
    else:
        y = resp.base + out.y_u
    fine = Responses(plant.response, ship, 4 * n, m, settings.rate_dt)
    band = (F_s - delta, F_s + delta)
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
        n_variables=out.n_var,
        n_rows=out.n_rows,
        rounds=rounds,
        solve_s=solve_s,
        check=_fine_check(fine, u, y, y0, pb.angle_idx, pb.scale, tension_rows, band),
        form=out.form,
        nonzeros=out.nonzeros,
    )


def solve_periodic(
    plant: LPPlant,
    ship: ShipHarmonics,
    angles: Sequence[str],
    reference: Mapping[str, float],
    settings: LPSettings = DEFAULT_LP_SETTINGS,
) -> PeriodicOptimum:
    """Minimise the average over `angles` of half p-p / reference[angle] (rad) over periodic
    commands inside the bands (samples settings.control_dt apart, linearly interpolated
    between them) on `plant`.

    Phases: the grid and the responses on it; the unknowns; the LP: the state-space form
    where it applies (every grid point at once, HiGHS once), else the dense form's
    cutting-plane rounds (solve on the active grid points, add where the solution violates
    the rest); the optimum's signals and its check on a 4x finer grid."""
    from exudyn_model.linear import Y_NAMES

    t_start = time.perf_counter()
    tension_rows = tuple(Y_NAMES.index(name) for name in TENSIONS)  # the plant's tension rows
    F_s, delta = np.asarray(plant.F_s, float), np.asarray(plant.delta, float)
    y0, u0 = np.asarray(plant.y0, float), np.asarray(plant.u0, float)
    check_band_widths(delta)
    m, _, n = _grid(ship, settings)
    resp = Responses(plant.response, ship, n, m, settings.rate_dt)
    angle_idx = [ANGLE_INDEX[a] for a in angles]
    scale = reference_scale(reference, angles)
    lo_t, hi_t = F_s - delta, F_s + delta
    z = _unknowns(lo_t, hi_t, u0, F_s, scale, m)
    pb = _Problem(
        plant,
        resp,
        z,
        angle_idx,
        scale,
        tension_rows,
        _offset_rows(resp, y0, z, m, settings),
        settings,
        lambda: _offset_infeasible(resp, y0, u0, lo_t, hi_t, m, settings),
    )
    out = _solve_form(pb)
    return _optimum(pb, out, ship, time.perf_counter() - t_start)
