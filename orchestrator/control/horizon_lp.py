"""The clairvoyant LP solved: the problem set up (modal coordinates, free response, units),
HiGHS through its attempts, the rate rows added only if the optimum needs them, the optimum on
the run's grid (the method: clairvoyant.py's docstring)."""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from orchestrator.control.bound_progress import Heartbeat
from orchestrator.control.bound_scenario import (
    ANGLE_INDEX,
    BoundError,
    check_band_widths,
    check_max_offset,
    reference_scale,
)
from orchestrator.control.horizon import (
    DEFAULT_HORIZON_SETTINGS,
    START_KINDS,
    TENSION_ROWS,
    Horizon,
    HorizonOptimum,
    HorizonPlant,
    HorizonSettings,
)
from orchestrator.control.horizon_maps import Modal, modal_form, ship_response, step_maps
from orchestrator.control.horizon_record import ShipRecord
from orchestrator.control.horizon_rows import (
    OFFSET_ANGLES,
    STATE_BOX,
    Layout,
    Problem,
    Rows,
    assemble,
    rate_rows,
)

#: HiGHS's interior point without presolve and crossover, then with looser optimality
#: tolerances if it reports numerical trouble (status 4): presolve's eliminations along the
#: chains and the simplex lost these LPs to round-off, and the default tolerance (1e-8) once
#: failed where 1e-7 solved (measured); the relative gap left is far below 0.01 point
SOLVER_ATTEMPTS = (
    {"presolve": False, "run_crossover": "off"},
    {"presolve": False, "run_crossover": "off", "ipm_optimality_tolerance": 1e-7},
    {"presolve": False, "run_crossover": "on", "ipm_optimality_tolerance": 1e-6},
)


def _solve_lp(
    cost: np.ndarray, ub: Rows, eq: Rows, bounds: np.ndarray, s: HorizonSettings
) -> tuple[Any, dict[str, Any]]:
    """HiGHS on the assembled LP through SOLVER_ATTEMPTS, a heartbeat on stderr once it runs
    long; (result, what was solved: nonzeros, the attempt that answered)."""
    from scipy.optimize import OptimizeWarning, linprog

    n_var = len(cost)
    A_ub, b_ub = ub.matrix(n_var)
    A_eq, b_eq = eq.matrix(n_var)
    nnz = sum(m.nnz for m in (A_ub, A_eq) if m is not None)
    what = f"HiGHS on {n_var} unknowns, {ub.n + eq.n} rows, {nnz} nonzeros"
    if s.verbose:
        print(f"clairvoyant bound: {what}", file=sys.stderr)
    attempts = 0
    for options in SOLVER_ATTEMPTS:
        attempts += 1
        with Heartbeat(what), warnings.catch_warnings():
            # run_crossover is passed to HiGHS as it is, which scipy warns about
            warnings.filterwarnings("ignore", "Unrecognized options", OptimizeWarning)
            res = linprog(
                cost,
                A_ub=A_ub,
                b_ub=b_ub,
                A_eq=A_eq,
                b_eq=b_eq,
                bounds=bounds,
                method=s.method,
                options={"time_limit": s.time_limit_s, **options},
            )
        if res.status != 4:
            break
        if s.verbose:
            print(f"clairvoyant bound: {res.message}; again with {options}", file=sys.stderr)
    return res, {"nonzeros": nnz, "solver_attempt": attempts}


def _evaluate(pb: Problem, samples: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, ...]:
    """The modal states' controlled part (P, nx) and the commands' deviations (P, 4) at every
    run step of the horizon, from the samples (states (N + 1, nx), commands (N + 1, 4))."""
    x, u = samples
    maps, n, r = pb.maps, pb.hz.n_intervals, pb.hz.r_u
    X = np.empty((n * r + 1, x.shape[1]))
    U = np.empty((n * r + 1, 4))
    for j in range(r):
        X[j : n * r : r] = x[:-1] @ maps.phi[j].T + u[:-1] @ maps.g0[j].T + u[1:] @ maps.g1[j].T
        U[j : n * r : r] = (1.0 - j / r) * u[:-1] + (j / r) * u[1:]
    X[-1], U[-1] = x[-1], u[-1]
    return X, U


def _scales(md: Modal, cap: np.ndarray, x_free: np.ndarray) -> np.ndarray:
    """Each modal coordinate's unit: the larger of its peak in the free response and its
    static reach from the bands, shared by the two coordinates of a mode."""
    static = np.abs(np.linalg.pinv(md.A) @ md.B) @ cap
    scale = np.maximum(np.max(np.abs(x_free), axis=0), static)
    scale = np.maximum(scale, scale[md.pairs])
    return np.maximum(scale, 1e-9 * max(float(np.max(scale)), 1e-12))


def _check_inputs(
    settings: HorizonSettings,
    angles: Sequence[str],
    reference: Mapping[str, float],
    plant: HorizonPlant,
) -> np.ndarray:
    """The reference amplitudes (the objective's units), refused unless the start kind, the
    references and the bands are valid."""
    if settings.start not in START_KINDS:
        raise BoundError(f"start must be one of {START_KINDS}, got {settings.start!r}")
    check_max_offset(settings.max_offset_deg)
    ref = reference_scale(reference, angles)
    check_band_widths(plant.delta)
    return ref


def _problem(
    plant: HorizonPlant,
    record: ShipRecord,
    hz: Horizon,
    ref: np.ndarray,
    x_start: np.ndarray,
    settings: HorizonSettings,
) -> tuple[Problem, np.ndarray]:
    """Modal coordinates, the free response (ship and start, every command at u0) over the
    horizon, the maps of a command interval and the unknowns' units: (problem, free states)."""
    md = modal_form(plant)
    free_start = settings.start == "free"
    x0 = np.zeros(md.A.shape[0]) if free_start else md.T_inv @ np.asarray(x_start, float)
    x_free = ship_response(md.A, md.E, record.drive[hz.k_start :], hz.h, x0)
    y_free = np.full((hz.k_end + 1, 12), np.nan)
    y_free[hz.k_start :] = x_free @ md.C.T + plant.y0
    cap = np.maximum(np.asarray(plant.delta, float), 1e-9 * np.maximum(np.abs(plant.F_s), 1.0))
    n_means = 0 if settings.max_offset_deg is None else len(OFFSET_ANGLES)
    lay = Layout(
        hz.n_intervals + 1, md.A.shape[0], len(ref), cap, _scales(md, cap, x_free), ref, n_means
    )
    return Problem(lay, hz, step_maps(md.A, md.B, hz), md, y_free), x_free


def _rate_exceeded(pb: Problem, plant: HorizonPlant, x_free: np.ndarray, res: Any) -> bool:
    """Whether the LP's optimum without rate rows breaks the winch's per-step rule at some
    run step (then the rows go in and the LP is solved again)."""
    if plant.rate_limit is None:
        return False
    X, U = _evaluate(pb, _samples(pb.lay, res.x))
    tension = (X + x_free) @ pb.md.C[TENSION_ROWS].T + plant.y0[TENSION_ROWS]
    step = np.abs(U + plant.u0 - tension) * (1.0 - math.exp(-pb.hz.h / plant.tau))
    return bool(np.max(step) > plant.rate_limit * pb.hz.h * (1.0 + 1e-6))


def solve_horizon(
    plant: HorizonPlant,
    record: ShipRecord,
    hz: Horizon,
    angles: Sequence[str],
    reference: Mapping[str, float],
    x_start: np.ndarray,
    settings: HorizonSettings = DEFAULT_HORIZON_SETTINGS,
) -> HorizonOptimum:
    """Minimise the average over `angles` of half p-p over the window / reference[angle]
    (rad) over interpolated commands inside the bands on `plant`, the ship `record` known in
    advance, from the state deviation x_start at the horizon's start (ignored if the start is
    free).

    Phases: the problem (modal coordinates, free response, maps, units); the rows; HiGHS;
    the winch's rate rows only if the optimum breaks the rate limit (never on the rig, where
    leaving them out saves a quarter of the rows, measured), then HiGHS again; the optimum
    on the run's grid."""
    t_start = time.perf_counter()
    ref = _check_inputs(settings, angles, reference, plant)
    pb, x_free = _problem(plant, record, hz, ref, x_start, settings)
    lp = assemble(pb, plant, angles, settings)
    t_rows = time.perf_counter()
    res, solved = _solve_lp(lp.cost, lp.ub, lp.eq, lp.bounds, settings)
    solves = 1
    if res.status == 0 and res.x is not None and _rate_exceeded(pb, plant, x_free, res):
        rate_rows(lp.ub, pb, plant)
        res, solved = _solve_lp(lp.cost, lp.ub, lp.eq, lp.bounds, settings)
        solves = 2
    t_lp = time.perf_counter()
    if res.status == 2 and settings.max_offset_deg is not None:
        raise BoundError(_offset_infeasible(pb.y_free, hz, settings.max_offset_deg))
    if res.status != 0 or res.x is None:
        raise BoundError(f"the clairvoyant LP failed: {res.message}")
    sizes = {
        "command_samples_per_tagline": pb.lay.n_s,
        "control_dt_s": hz.r_u * hz.h,
        "grid_dt_s": hz.r_g * hz.h,
        "warmup_s": hz.warmup_s,
        "variables": pb.lay.n_var,
        "rows": lp.ub.n + lp.eq.n,
        **solved,
        "solves": solves,
        "rate_rows": solves == 2,
        "setup_s": t_rows - t_start,
        "solve_s": t_lp - t_rows,
    }
    return _optimum(pb, angles, plant, x_free, res, sizes)


def _samples(lay: Layout, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The LP's unknowns as (modal states (N + 1, nx), commands (N + 1, 4)) in SI."""
    n_s = lay.n_s
    u = z[: 4 * n_s].reshape(n_s, 4) * lay.cap
    x = z[4 * n_s : (4 + lay.nx) * n_s].reshape(n_s, lay.nx) * lay.x_scale
    return x, u


def _optimum(
    pb: Problem,
    angles: Sequence[str],
    plant: HorizonPlant,
    x_free: np.ndarray,
    res: Any,
    sizes: dict[str, Any],
) -> HorizonOptimum:
    """The LP's solution on the run's grid: commands, tensions, angles (absolute); refused
    if a state reached its box (the box would then have cut the optimum)."""
    lay, hz = pb.lay, pb.hz
    z = res.x
    states = z[4 * lay.n_s : (4 + lay.nx) * lay.n_s]
    if np.max(np.abs(states)) > 0.5 * STATE_BOX:
        raise BoundError("the clairvoyant LP's states reached their box: its optimum is not valid")
    X, U = _evaluate(pb, _samples(lay, z))
    y = (X + x_free) @ pb.md.C.T + plant.y0
    top = z[lay.top(0) : lay.top(0) + lay.na] * lay.ref
    bottom = z[lay.bottom(0) : lay.bottom(0) + lay.na] * lay.ref
    sizes["state_peak_of_box"] = float(np.max(np.abs(states)) / STATE_BOX)
    return HorizonOptimum(
        t=np.arange(hz.k_start, hz.k_end + 1) * hz.h,
        window=slice(hz.k_window - hz.k_start, hz.k_end - hz.k_start + 1),
        command=(U + plant.u0).T,
        tension=y[:, TENSION_ROWS].T,
        angles={a: y[:, o] for a, o in ANGLE_INDEX.items()},
        pretension_angles={a: pb.y_free[hz.k_start :, o] for a, o in ANGLE_INDEX.items()},
        grid_amplitude={a: 0.5 * float(top[i] - bottom[i]) for i, a in enumerate(angles)},
        objective=float(res.fun),
        status="optimal",
        sizes=sizes,
    )


def _offset_infeasible(y_free: np.ndarray, hz: Horizon, X: float) -> str:
    """The message for a max_offset_deg the bands cannot reach over the window."""
    k = slice(hz.k_window, hz.k_end + 1)
    means = ", ".join(
        f"{a} {math.degrees(float(np.mean(y_free[k, ANGLE_INDEX[a]]))):+.3f} deg"
        for a in ("theta1", "psi1")
    )
    return (
        f"max_offset_deg={X:g}: infeasible, the bands cannot hold the means of theta1 and psi1 "
        f"within +-{X:g} deg over the window (with every command at F_s: {means})"
    )
