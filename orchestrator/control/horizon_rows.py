"""The clairvoyant LP's rows as sparse triplets: where each unknown sits (Layout), the dynamics
between samples, the angles' max and min on the window's grid, the winch's rate, a free start's
tensions, the positioning requirement's running means, and the unknowns' bounds."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from orchestrator.control.bound_scenario import ANGLE_INDEX
from orchestrator.control.horizon import TENSION_ROWS, Horizon, HorizonPlant, HorizonSettings
from orchestrator.control.horizon_maps import Maps, Modal, foh_maps, output_weights

#: coefficients below this (rows are scaled to O(1)) are dropped, as HiGHS would drop them
#: (its small_matrix_value)
TINY = 1e-9

#: every modal state is boxed to +-STATE_BOX of its unit (its free or static reach): free
#: variables made HiGHS's interior point 3x slower (measured); the optimum is checked to stay
#: well inside the box
STATE_BOX = 1e3


class Rows:
    """Sparse rows (COO triplets) of one constraint block A z <= b or A z = b."""

    def __init__(self) -> None:
        self.r: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.n = 0

    def add(self, cols: np.ndarray, vals: np.ndarray, rhs: np.ndarray) -> None:
        """One row per line of cols/vals (2-D, same shape), appended after the ones there."""
        rhs = np.asarray(rhs, dtype=float).ravel()
        rows = np.broadcast_to(np.arange(len(rhs))[:, None], cols.shape)
        keep = np.abs(vals) > TINY
        self.r.append(rows[keep] + self.n)
        self.c.append(cols[keep])
        self.v.append(vals[keep])
        self.b.append(rhs)
        self.n += len(rhs)

    def matrix(self, n_var: int) -> tuple[Any, np.ndarray | None]:
        """(CSR matrix, right-hand side), or (None, None) without rows."""
        from scipy.sparse import coo_matrix

        if not self.n:
            return None, None
        A = coo_matrix(
            (np.concatenate(self.v), (np.concatenate(self.r), np.concatenate(self.c))),
            shape=(self.n, n_var),
        ).tocsr()
        return A, np.concatenate(self.b)


@dataclass(frozen=True)
class Layout:
    """Where each unknown sits in z and its unit: commands (N + 1) x 4 in units of the band's
    reach, modal states (N + 1) x nx in their own scale, then a max and a min per angle in
    units of its reference amplitude."""

    n_s: int  # samples N + 1
    nx: int
    na: int
    cap: np.ndarray  # (4,)
    x_scale: np.ndarray  # (nx,)
    ref: np.ndarray  # (na,)
    #: angles whose window mean is constrained (theta1, psi1 with max_offset_deg; else 0):
    #: each has a running sum over the samples, N + 2 unknowns in deg
    n_means: int = 0

    def u(self, c: Any, j: Any) -> Any:
        return 4 * np.asarray(c) + j

    def x(self, c: Any, i: Any) -> Any:
        return 4 * self.n_s + self.nx * np.asarray(c) + i

    def top(self, i: int) -> int:
        return (4 + self.nx) * self.n_s + i

    def bottom(self, i: int) -> int:
        return (4 + self.nx) * self.n_s + self.na + i

    def mean(self, m: int, c: Any) -> Any:
        """Running sum m (0: theta1, 1: psi1) after c samples, c = 0..N + 1."""
        return (4 + self.nx) * self.n_s + 2 * self.na + m * (self.n_s + 1) + np.asarray(c)

    @property
    def n_var(self) -> int:
        return (4 + self.nx) * self.n_s + 2 * self.na + self.n_means * (self.n_s + 1)


def _sample_terms(
    lay: Layout, c: np.ndarray, W: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Columns and coefficients, one row per entry of c, of w_x x_c + w_0 u_c + w_1 u_(c+1)
    for the row weights W = (w_x (P, nx), w_0 (P, 4), w_1 (P, 4)) in SI, scaled to z."""
    w_x, w_0, w_1 = W
    c = np.asarray(c)[:, None]
    ix, iu = np.arange(lay.nx)[None], np.arange(4)[None]
    c1 = np.minimum(c + 1, lay.n_s - 1)  # the last sample has no u_(c+1) term (w_1 = 0)
    cols = np.hstack([lay.x(c, ix), lay.u(c, iu), lay.u(c1, iu)])
    vals = np.hstack([w_x * lay.x_scale, w_0 * lay.cap, w_1 * lay.cap])
    return cols, vals


def _dynamics(rows: Rows, lay: Layout, phi: np.ndarray, g0: np.ndarray, g1: np.ndarray) -> None:
    """x_(c+1) - Phi x_c - G0 u_c - G1 u_(c+1) = 0, each state's row in its own scale."""
    n, nx = lay.n_s - 1, lay.nx
    c = np.repeat(np.arange(n), nx)
    i = np.tile(np.arange(nx), n)
    cols, vals = _sample_terms(lay, c, (-phi[i], -g0[i], -g1[i]))
    cols = np.hstack([lay.x(c + 1, i)[:, None], cols])
    vals = np.hstack([lay.x_scale[i][:, None], vals]) / lay.x_scale[i][:, None]
    rows.add(cols, vals, np.zeros(len(c)))


@dataclass(frozen=True)
class Problem:
    """What the rows are built from: the layout, the horizon, the maps, the plant in modal
    coordinates and the outputs with every command at u0 (K + 1, 12; NaN before the
    horizon)."""

    lay: Layout
    hz: Horizon
    maps: Maps
    md: Modal
    y_free: np.ndarray


def _window_grid(hz: Horizon) -> np.ndarray:
    """The run steps of the angle grid in the window (k_end is a sample, so on the grid)."""
    return np.arange(hz.k_end, hz.k_window - 1, -hz.r_g)[::-1]


def _angle_rows(rows: Rows, pb: Problem, angle_idx: Sequence[int]) -> None:
    """Every angle below its max and above its min at every grid point of the window."""
    lay, hz = pb.lay, pb.hz
    k = _window_grid(hz)
    c, j = hz.split(k)
    last = c == lay.n_s - 1
    ones = np.ones((len(k), 1))
    for a, o in enumerate(angle_idx):
        cols, vals = _sample_terms(lay, c, output_weights(pb.maps, pb.md.C[o], j, last))
        vals = vals / lay.ref[a]
        y = pb.y_free[k, o] / lay.ref[a]
        top, bottom = ones * lay.top(a), ones * lay.bottom(a)
        rows.add(np.hstack([cols, top]), np.hstack([vals, -ones]), -y)  # y <= max
        rows.add(np.hstack([cols, bottom]), np.hstack([-vals, ones]), y)  # y >= min


def _tension_terms(pb: Problem, c: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Columns and coefficients of tagline j's tension deviation at samples c."""
    lay = pb.lay
    w_x = np.repeat(pb.md.C[TENSION_ROWS[j]][None], len(c), axis=0)
    zero = np.zeros((len(c), 4))
    return _sample_terms(lay, c, (w_x, zero, zero))


def rate_rows(rows: Rows, pb: Problem, plant: HorizonPlant) -> None:
    """|command - tension| (1 - exp(-h / tau)) <= rate_limit h at every sample (the Exudyn
    winch's per-step rule, which then never clips)."""
    if plant.rate_limit is None:
        return
    lay, hz = pb.lay, pb.hz
    limit = plant.rate_limit * hz.h / (1.0 - math.exp(-hz.h / plant.tau))
    c = np.arange(lay.n_s)
    k = hz.k_start + c * hz.r_u
    for j in range(4):
        cols, vals = _tension_terms(pb, c, j)
        cols = np.hstack([lay.u(c, j)[:, None], cols])
        vals = np.hstack([np.full((len(c), 1), lay.cap[j]), -vals]) / limit
        free = (pb.y_free[k, TENSION_ROWS[j]] - plant.u0[j]) / limit
        rows.add(cols, vals, 1.0 + free)
        rows.add(cols, -vals, 1.0 - free)


def _start_rows(rows: Rows, pb: Problem, plant: HorizonPlant) -> None:
    """A free start: each tension inside its band at the first sample."""
    c = np.zeros(1, dtype=int)
    for j in range(4):
        cols, vals = _tension_terms(pb, c, j)
        rows.add(cols, vals, [plant.delta[j] + plant.F_s[j] - plant.u0[j]])
        rows.add(cols, -vals, [plant.delta[j] - plant.F_s[j] + plant.u0[j]])


#: the angles whose window mean max_offset_deg holds
OFFSET_ANGLES = ("theta1", "psi1")


def _offset_rows(rows: Rows, pb: Problem) -> np.ndarray:
    """The window means of theta1 and psi1 as running sums over the samples, S_(c+1) = S_c +
    (the mean's terms of the run steps in interval c), S_0 = 0, in deg: a chain of short
    rows (one row holding the whole mean is a dense row, which broke HiGHS's interior point,
    measured). Returns each mean's part with the commands at u0 (deg)."""
    lay, hz = pb.lay, pb.hz
    unit = math.radians(1.0)
    k = np.arange(hz.k_window, hz.k_end + 1)
    c, j = hz.split(k)
    last = c == lay.n_s - 1
    n = lay.n_s
    free = np.zeros(len(OFFSET_ANGLES))
    for m, a in enumerate(OFFSET_ANGLES):
        o = ANGLE_INDEX[a]
        W = [np.zeros((n, lay.nx)), np.zeros((n, 4)), np.zeros((n, 4))]
        for w_all, w in zip(W, output_weights(pb.maps, pb.md.C[o], j, last), strict=True):
            np.add.at(w_all, c, w / (len(k) * unit))
        cols, vals = _sample_terms(lay, np.arange(n), tuple(W))
        chain = np.column_stack([lay.mean(m, np.arange(1, n + 1)), lay.mean(m, np.arange(n))])
        ones = np.ones((n, 1))
        rows.add(np.hstack([chain, cols]), np.hstack([ones, -ones, -vals]), np.zeros(n))
        free[m] = float(np.mean(pb.y_free[k, o])) / unit
    return free


def _bounds(
    lay: Layout,
    plant: HorizonPlant,
    start: str,
    offset: tuple[float, np.ndarray] | None = None,
) -> np.ndarray:
    """(n_var, 2): commands inside their bands; the first state fixed (its deviation is in
    the free response) unless the start is free; with `offset` (max_offset_deg X, each
    mean's free part m0, deg) each running mean starts at 0 and ends in [-X - m0, X - m0]."""
    lo, hi = plant.F_s - plant.delta, plant.F_s + plant.delta
    b = np.full((lay.n_var, 2), [-np.inf, np.inf])
    b[: 4 * lay.n_s, 0] = np.tile((lo - plant.u0) / lay.cap, lay.n_s)
    b[: 4 * lay.n_s, 1] = np.tile((hi - plant.u0) / lay.cap, lay.n_s)
    b[4 * lay.n_s : (4 + lay.nx) * lay.n_s] = [-STATE_BOX, STATE_BOX]
    if start != "free":
        b[lay.x(0, np.arange(lay.nx))] = 0.0
    if offset is not None:
        X, free = offset
        for m in range(lay.n_means):
            b[lay.mean(m, 0)] = 0.0
            b[lay.mean(m, lay.n_s)] = [-X - free[m], X - free[m]]
    return b


@dataclass
class Assembled:
    """The LP as HiGHS takes it: equality and inequality rows, cost, bounds."""

    eq: Rows
    ub: Rows
    cost: np.ndarray
    bounds: np.ndarray


def assemble(
    pb: Problem, plant: HorizonPlant, angles: Sequence[str], settings: HorizonSettings
) -> Assembled:
    """The rows (dynamics, angles, a free start's tensions, the offsets' running means), the
    objective (the average over the angles of (max - min) / 2 in reference units) and the
    bounds."""
    lay, hz = pb.lay, pb.hz
    eq, ub = Rows(), Rows()
    dt = hz.r_u * hz.h
    _dynamics(eq, lay, *foh_maps(pb.md.A, pb.md.B, dt, dt))
    _angle_rows(ub, pb, [ANGLE_INDEX[a] for a in angles])
    if settings.start == "free":
        _start_rows(ub, pb, plant)
    offset = None
    if settings.max_offset_deg is not None:
        offset = (float(settings.max_offset_deg), _offset_rows(eq, pb))
    cost = np.zeros(lay.n_var)
    for a in range(lay.na):
        cost[lay.top(a)], cost[lay.bottom(a)] = 0.5 / lay.na, -0.5 / lay.na
    return Assembled(eq, ub, cost, _bounds(lay, plant, settings.start, offset))
