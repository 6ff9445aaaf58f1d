"""The periodic bound's LP in state-space form, solved once: sparse rows instead of dense ones.

The dense form (periodic_lp.py's cutting planes) writes every angle at every grid point as a row
over all the command samples (the periodic response to each), 600 nonzeros a row on the rig:
HiGHS spent 5-10 s a round on 2 000 such rows, over 16 cutting-plane rounds. Here the unknowns
also hold the plant's state at every command sample, in real modal coordinates
(horizon_maps.modal_form, as the clairvoyant LP): the dynamics between samples are short
equality rows exact for the interpolated command (first-order-hold maps), closed around the
period (x_m = x_0), and each angle at a grid point is C (Phi_s x_c + G0_s u_c + G1_s u_(c+1))
plus the ship's periodic response (from its harmonics, as before): about 25 nonzeros a row, so
every grid point goes in at once and HiGHS runs once (twice if the optimum breaks the winch's
rate limit, which adds the rate rows); each angle's max and min has one copy per sample, chained
equal, so that no column is dense either. The rows are exact where the dense form drops the
harmonics above the grid's Nyquist frequency and accepts violations below its tolerance: on the
shipped cases the two differ by 0.002-0.043 points (tests/control/test_bound_lp.py compares them
on a hand plant).

It needs a plant whose A is invertible (a unique periodic response to a constant command: no
free mode) and no feedthrough from the commands; otherwise the dense form runs.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.control.horizon_maps import Maps, foh_maps, modal_form, output_weights
from orchestrator.control.horizon_rows import Rows
from orchestrator.control.periodic_response import Responses

#: an A this badly conditioned (near a free mode) is left to the dense form
MAX_A_CONDITION = 1e10


@dataclass(frozen=True)
class StateSpace:
    """The linear plant's x' = A x + B u + E d, y = C x (deviations, SI; d the ship's drive,
    which the LP takes as its periodic response instead)."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class SparseLP:
    """What the sparse LP is built on: the plant in modal coordinates, the grid (m command
    samples, r grid points each, period T), the unknowns' units and the command columns'
    bounds and units (`vs`, `bounds` of the dense form's unknowns, commands first)."""

    modal: Any  # horizon_maps.Modal
    m: int
    r: int
    period: float
    vs: np.ndarray  # (4 m + 2 na,) units of the commands, then of the angles' max and min
    bounds: list
    cost: np.ndarray  # over the dense form's unknowns
    n_a: int
    x_scale: np.ndarray  # (nx,)

    @property
    def nx(self) -> int:
        return self.modal.A.shape[0]

    @property
    def n_var(self) -> int:
        return 4 * self.m + self.nx * self.m + 2 * self.n_a * self.m

    def u(self, c: Any, j: Any) -> Any:
        """Column of tagline j's command at sample c (periodic)."""
        return np.asarray(j) * self.m + np.asarray(c) % self.m

    def x(self, c: Any, i: Any) -> Any:
        """Column of modal state i at sample c (periodic)."""
        return 4 * self.m + self.nx * (np.asarray(c) % self.m) + np.asarray(i)

    def extreme(self, kind: str, a: int, c: Any = 0) -> Any:
        """Column of angle a's max ("M") or min ("m"), its copy at sample c: one copy per
        sample, chained equal (extreme_rows), so that no column is in every grid row of the
        angle (with one, HiGHS's interior point took 1.8x as long on sea state 4, measured)."""
        first = 4 * self.m + self.nx * self.m
        return first + ((0 if kind == "M" else self.n_a) + a) * self.m + np.asarray(c)


def applies(ss: StateSpace | None, rate_dt: float, grid_dt: float) -> bool:
    """Whether the sparse form can take this plant and grid: an invertible A (no free mode)
    and rate steps no longer than the grid's spacing (each rate step inside one interval)."""
    if ss is None or rate_dt > grid_dt + 1e-12:
        return False
    A = np.asarray(ss.A, float)
    return bool(np.all(np.isfinite(A)) and np.linalg.cond(A) < MAX_A_CONDITION)


def sparse_lp(
    ss: StateSpace, m: int, r: int, period: float, dense: tuple[np.ndarray, list, np.ndarray]
) -> SparseLP:
    """The sparse LP's frame from the dense form's unknowns `dense` = (vs, bounds, cost)."""
    vs, bounds, cost = dense
    modal = modal_form(ss)
    n_a = (len(vs) - 4 * m) // 2
    cap = vs[::m][:4]
    static = np.abs(np.linalg.solve(modal.A, modal.B)) @ cap
    scale = np.maximum(static, static[modal.pairs])
    scale = np.maximum(scale, 1e-9 * max(float(np.max(scale)), 1e-12))
    return SparseLP(modal, m, r, period, vs, bounds, cost, n_a, scale)


def _interval_maps(lp: SparseLP, offsets: np.ndarray) -> Maps:
    """The first-order-hold maps to the times `offsets` (s) into a command interval."""
    dt = lp.period / lp.m
    parts = [foh_maps(lp.modal.A, lp.modal.B, dt, float(s)) for s in offsets]
    return Maps(*(np.stack([p[q] for p in parts]) for q in range(3)))


def _terms(
    lp: SparseLP, c: np.ndarray, W: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Columns and coefficients (scaled to the unknowns' units), one row per entry of c, of
    w_x x_c + w_0 u_c + w_1 u_(c+1) for the row weights W = (w_x (P, nx), w_0, w_1 (P, 4))."""
    w_x, w_0, w_1 = W
    c = np.asarray(c)[:, None]
    ix, iu = np.arange(lp.nx)[None], np.arange(4)[None]
    cols = np.hstack([lp.x(c, ix), lp.u(c, iu), lp.u(c + 1, iu)])
    cap = lp.vs[:: lp.m][:4]
    vals = np.hstack([w_x * lp.x_scale, w_0 * cap, w_1 * cap])
    return cols, vals


def dynamics(eq: Rows, lp: SparseLP) -> None:
    """x_(c+1) - Phi x_c - G0 u_c - G1 u_(c+1) = 0 around the period, in each state's unit."""
    dt = lp.period / lp.m
    phi, g0, g1 = foh_maps(lp.modal.A, lp.modal.B, dt, dt)
    c = np.repeat(np.arange(lp.m), lp.nx)
    i = np.tile(np.arange(lp.nx), lp.m)
    cols, vals = _terms(lp, c, (-phi[i], -g0[i], -g1[i]))
    cols = np.hstack([lp.x(c + 1, i)[:, None], cols])
    vals = np.hstack([lp.x_scale[i][:, None], vals]) / lp.x_scale[i][:, None]
    eq.add(cols, vals, np.zeros(len(c)))


def _grid_terms(lp: SparseLP, maps: Maps, c_row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns and coefficients of one output (c_row: its row of C in modal coordinates) at
    every grid point k = c r + j (rows in k's order)."""
    k = np.arange(lp.m * lp.r)
    c, j = np.divmod(k, lp.r)
    return _terms(lp, c, output_weights(maps, c_row, j, np.zeros(len(k), bool)))


def angle_rows(
    ub: Rows, lp: SparseLP, base: np.ndarray, angle_idx: Sequence[int], scale: np.ndarray
) -> None:
    """Every angle below its max and above its min at every grid point, in reference units:
    base (12, n) is the ship's response on the grid."""
    maps = _interval_maps(lp, np.arange(lp.r) * (lp.period / (lp.m * lp.r)))
    ones = np.ones((lp.m * lp.r, 1))
    c = (np.arange(lp.m * lp.r) // lp.r)[:, None]
    for a, o in enumerate(angle_idx):
        cols, vals = _grid_terms(lp, maps, lp.modal.C[o])
        vals, y = vals / scale[a], base[o] / scale[a]
        top, bottom = lp.extreme("M", a, c), lp.extreme("m", a, c)
        ub.add(np.hstack([cols, top]), np.hstack([vals, -ones]), -y)  # y <= max
        ub.add(np.hstack([cols, bottom]), np.hstack([-vals, ones]), y)  # y >= min


def extreme_rows(eq: Rows, lp: SparseLP) -> None:
    """Each angle's max (and min) the same at every sample: copy c + 1 - copy c = 0."""
    c = np.arange(lp.m - 1)[:, None]
    ones = np.ones((lp.m - 1, 1))
    for kind in ("M", "m"):
        for a in range(lp.n_a):
            cols = np.hstack([lp.extreme(kind, a, c + 1), lp.extreme(kind, a, c)])
            eq.add(cols, np.hstack([ones, -ones]), np.zeros(lp.m - 1))


def rate_rows(
    ub: Rows,
    lp: SparseLP,
    base_rate: np.ndarray,
    tension_rows: Sequence[int],
    limits: tuple[float, float],
) -> None:
    """|T(t + h) - T(t)| / h <= rate_limit for every tension at every grid point: base_rate
    (12, n) is the ship's part; limits = (rate_limit, h)."""
    limit, h = limits
    s = np.arange(lp.r) * (lp.period / (lp.m * lp.r))
    now, later = _interval_maps(lp, s), _interval_maps(lp, s + h)
    for o in tension_rows:
        cols, v0 = _grid_terms(lp, now, lp.modal.C[o])
        _, v1 = _grid_terms(lp, later, lp.modal.C[o])
        vals = (v1 - v0) / (h * limit)
        b = base_rate[o] / limit
        ub.add(cols, vals, 1.0 - b)
        ub.add(cols, -vals, 1.0 + b)


def offset_block(ub: Rows, lp: SparseLP, offset: tuple[np.ndarray, np.ndarray]) -> None:
    """The positioning rows of the dense form (over its unknowns: commands, then the angles'
    max and min, which they do not hold), moved to the sparse form's columns."""
    A_pos, b_pos = offset
    if not len(b_pos):
        return
    n_u = 4 * lp.m
    cols = np.broadcast_to(np.arange(n_u), (len(b_pos), n_u))
    ub.add(cols, A_pos[:, :n_u], b_pos)


#: HiGHS's options for the interior point: no crossover to a vertex (on sea state 4 with 0.2 s
#: samples the crossover ran for over 10 minutes after an interior point of 30 s; the interior
#: optimum's objective agreed with its own rows' evaluation to 1e-8, measured)
IPM_OPTIONS = {"run_crossover": "off"}


def solve(
    lp: SparseLP, ub: Rows, eq: Rows, method: str
) -> tuple[Any, np.ndarray, dict[str, float]]:
    """HiGHS on the sparse LP: (result, the dense form's unknowns in SI (commands, max, min),
    what was solved: nonzeros, seconds)."""
    import warnings

    from scipy.optimize import OptimizeWarning, linprog

    cost = np.zeros(lp.n_var)
    n_u = 4 * lp.m
    first = [lp.extreme(k, a) for k in ("M", "m") for a in range(lp.n_a)]  # the copies at 0
    cost[:n_u] = lp.cost[:n_u]
    cost[first] = lp.cost[n_u:]
    bounds = [*lp.bounds[:n_u], *[(None, None)] * (lp.n_var - n_u)]
    A_ub, b_ub = ub.matrix(lp.n_var)
    A_eq, b_eq = eq.matrix(lp.n_var)
    t0 = time.perf_counter()
    options = IPM_OPTIONS if method == "highs-ipm" else {}
    with warnings.catch_warnings():
        # run_crossover is passed to HiGHS as it is, which scipy warns about
        warnings.filterwarnings("ignore", "Unrecognized options", OptimizeWarning)
        res = linprog(
            cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method,
            options=options,
        )  # fmt: skip
    info = {
        "nonzeros": int(sum(a.nnz for a in (A_ub, A_eq) if a is not None)),
        "lp_s": time.perf_counter() - t0,
    }
    if res.x is None:
        return res, np.zeros(0), info
    x = np.concatenate([res.x[:n_u], res.x[first]]) * lp.vs
    return res, x, info


def grid_outputs(lp: SparseLP, z: np.ndarray) -> np.ndarray:
    """The commands' part (12, n) of every output at every grid point from the LP's solution
    z (its own units): the rows' exact values, where the dense form's Fourier series would
    smooth the interpolated command's corners."""
    n_u = 4 * lp.m
    x = z[n_u : n_u + lp.nx * lp.m].reshape(lp.m, lp.nx) * lp.x_scale
    u = z[:n_u].reshape(4, lp.m).T * lp.vs[:: lp.m][:4]
    maps = _interval_maps(lp, np.arange(lp.r) * (lp.period / (lp.m * lp.r)))
    c, j = np.divmod(np.arange(lp.m * lp.r), lp.r)
    none = np.zeros(len(c), bool)
    out = np.empty((lp.modal.C.shape[0], len(c)))
    for o, c_row in enumerate(lp.modal.C):
        w_x, w_0, w_1 = output_weights(maps, c_row, j, none)
        out[o] = (
            np.sum(w_x * x[c], axis=1)
            + np.sum(w_0 * u[c], axis=1)
            + np.sum(w_1 * u[(c + 1) % lp.m], axis=1)
        )
    return out


def rate_violated(
    resp: Responses, u: np.ndarray, tension_rows: Sequence[int], limit: float, tol: float
) -> bool:
    """Whether the commands u (4, m) break the rate limit on the grid by more than tol of it."""
    for o in tension_rows:
        rate = resp.base_rate[o] + resp.signal(resp.impulse_rate[o], u)
        if float(np.max(np.abs(rate))) > limit * (1.0 + tol):
            return True
    return False
