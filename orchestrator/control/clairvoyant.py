"""The clairvoyant bound: the best any controller could do knowing the whole future ship motion.

What is bounded. In an irregular sea the motion never repeats, so the periodic bound
(bound.py) has no period to work on. Over a finite horizon, though, every controller, causal or
not, produces some tagline commands u(t); on the linear plant (exudyn_model/linear.py, the
same linearisation the periodic bound uses: the static equilibrium under the pretensions F_s,
winch lag included) the swing it leaves in the evaluation window is the response to the ship
record plus u, from the state the run starts in. So the minimum of the run's statistic over
every command inside the bands, with the *realised* ship record known in advance, is a
ceiling for every causal controller: a causal controller's commands are one point of the
feasible set, seen from the same start. It is a linear programme:

- horizon: the evaluation window (the scenario's [evaluation] window_s, at the end of its
  [time] stop) and a warm-up before it (default: all of the run before the window, so the LP
  starts where and when the run starts);
- ship record: the scenario's ShipMotion FMU itself, stepped by the orchestrator's master at
  the run's step with the run's parameters (seed included) and events: the realisation `mtaps
  run` sees, sample for sample (tests/control/test_clairvoyant_cb.py compares it with a run's
  timeseries.csv). Between samples the crane extrapolates each step's roll and pitch to second
  order from their rates and accelerations; the ship's drive on the linear plant is integrated
  exactly over that polynomial, step by step;
- unknowns: the four commands as samples `control_dt` apart (default 0.2 s, as the periodic
  bound), linearly interpolated (so a sample inside the band keeps the whole command in it:
  plain bounds); the plant's state at every sample, in real modal coordinates, the dynamics as
  sparse equality rows exact for the interpolated command (matrix exponentials); per angle a
  max and a min;
- constraints: every angle between its min and max on a grid `grid_dt` apart inside the
  window (50 ms by default); the winch's rate limit as the Exudyn winch applies it per
  co-simulation step h, |command - tension| (1 - exp(-h / tau)) <= rate_limit h, at every
  sample (between samples command - tension is monotone for an interpolated command, so the
  samples bound it; the limit then never clips and the linear lag is exact), added only if
  the optimum without it breaks it; tensions stay in their band by themselves (a unit-gain lag
  of an in-band command from an in-band start);
- objective: the run's statistic, the average over the case's angles of half peak-to-peak
  over the window divided by the uncontrolled half peak-to-peak (its minimum is the largest
  average reduction). Solved by scipy.optimize.linprog (HiGHS's interior point, no presolve,
  no crossover: SOLVER_ATTEMPTS says why) on scipy.sparse rows.

The optimum's command is then simulated on the run's own grid (every step h of the window,
exactly the samples metrics.json uses) and the statistics there are reported beside the LP's:
half peak-to-peak, rms about 0, mean and peak per angle, through orchestrator.metrics. The LP
sees the angles only on its grid, so its value is a relaxation (a ceiling on the reduction for
commands interpolated at control_dt); the run-grid value is what that command achieves;
`reduction_error` is the difference. The rms of the optimum is reported, not bounded (an
rms-optimal command is a quadratic programme; this one minimises half peak-to-peak).

The start. `start = "run"` (default): the state the run starts in (the scenario's initial
angles, at rest in the crane frame, every tension at F_s; the pretension equilibrium is
elsewhere, so there is a start-up transient to remove in the warm-up); "rest": at rest at the
pretension equilibrium; "free": the LP chooses the state at the start of the warm-up (no
controller can do better over the window from any history: the loosest ceiling). A warm-up
shorter than the run's lead-in starts the LP later, at that state; its effect is measured in
docs/design.md ("The clairvoyant bound").

Positioning (max_offset_deg): the means of theta1 and psi1 over the window (absolute, crane
frame, on the run's grid) are held within +-max_offset_deg, as for the periodic bound (running
sums over the samples: one row holding a whole mean would be dense).

What it leaves out: the linear model's omissions (heave: exudyn_model/linear.py has no heave
input, so the record's heave is reported, not applied; gripper slip; roll x pitch
intermodulation), the co-simulation's one-step delay and zero-order hold of the commands
(a clairvoyant controller issues the command a step early, at no cost), and every limit a
real controller has besides the bands (measurement, prediction, computation).
"""

from __future__ import annotations

import math
import sys
import threading
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from orchestrator.control.bound import ANGLE_INDEX, BoundError

#: the crane inputs the linear model takes from the ship (exudyn_model.linear.D_NAMES' order)
SHIP_DRIVE = ("roll", "pitch", "roll_dot", "pitch_dot", "roll_ddot", "pitch_ddot")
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
#: coefficients below this (rows are scaled to O(1)) are dropped, as HiGHS would drop them
#: (its small_matrix_value)
TINY = 1e-9
#: every modal state is boxed to +-STATE_BOX of its unit (its free or static reach): free
#: variables made HiGHS's interior point 3x slower (measured); the optimum is checked to stay
#: well inside the box
STATE_BOX = 1e3
#: a solve taking longer than this prints a heartbeat on stderr, s
PROGRESS_AFTER_S = 5.0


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


# ---- the ship record ----------------------------------------------------------------------


@dataclass(frozen=True)
class ShipRecord:
    """What the crane's ship inputs get at every communication point of the run."""

    t: np.ndarray  # (K + 1,) s
    drive: np.ndarray  # (K + 1, 6) SHIP_DRIVE, SI
    heave: np.ndarray  # (K + 1,) m (the linear model has no heave input)


class _Columns:
    """Observer: the named signals at every communication point, preallocated."""

    def __init__(self, names: Sequence[str], n_rows: int) -> None:
        self.names = list(names)
        self.t = np.zeros(n_rows)
        self.data = np.zeros((n_rows, len(self.names)))
        self.rows = 0

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        self.t[self.rows] = t
        self.data[self.rows] = [signals[s] for s in self.names]
        self.rows += 1


def _ship_sources(sc: Any) -> dict[str, str | None]:
    """For each crane ship input (SHIP_DRIVE, heave): the ShipMotion output that feeds it in
    the scenario's wiring, or None (unconnected: the input stays 0)."""
    feeds = {c.target: c.source for c in sc.connections}
    out: dict[str, str | None] = {}
    for name in (*SHIP_DRIVE, "heave"):
        source = feeds.get(f"crane.{name}")
        if source is not None and not source.startswith("ship."):
            raise BoundError(
                f"{sc.path}: crane.{name} is fed from {source}: the clairvoyant bound takes the "
                "ship motion from the ship component only"
            )
        out[name] = source
    return out


def ship_record(sc: Any) -> ShipRecord:
    """The scenario's ShipMotion FMU stepped alone by the orchestrator's master at the run's
    step, with the run's parameters and the scenario's events on the ship: the record the
    crane gets in `mtaps run` (Jacobi: the values at each step's start; Gauss-Seidel, where
    the ship steps first: the values at its end)."""
    from orchestrator.fmu import FmuComponent
    from orchestrator.fmu_archive import FmuError
    from orchestrator.master import Master, SetupError

    sources = _ship_sources(sc)
    wanted = sorted({s for s in sources.values() if s is not None})
    shift = 1 if sc.algorithm == "gauss-seidel" else 0
    n = sc.n_steps + shift
    cols = _Columns(wanted, n + 1)
    events = [e for e in sc.events if e.target.startswith("ship.")]
    try:
        ship = FmuComponent(sc.ship_fmu, "ship")
        master = Master([ship], [], sc.step, events=events, observers=[cols])
        try:
            master.initialize({"ship": sc.ship})
            for _ in range(n):
                master.step()
        finally:
            master.terminate()
    except (FmuError, SetupError, RuntimeError) as exc:
        raise BoundError(f"{sc.path}: the ship record: {exc}") from None
    index = {s: i for i, s in enumerate(wanted)}

    def column(name: str) -> np.ndarray:
        """The record of one crane input: the crane's step from t_k sees the ship's values at
        t_k (Jacobi) or t_(k+1) (Gauss-Seidel); an unconnected input stays 0."""
        source = sources[name]
        if source is None:
            return np.zeros(sc.n_steps + 1)
        return cols.data[shift : shift + sc.n_steps + 1, index[source]].copy()

    drive = np.column_stack([column(name) for name in SHIP_DRIVE])
    if not np.all(np.isfinite(drive)):
        raise BoundError(f"{sc.path}: the ship record is not finite")
    return ShipRecord(cols.t[: sc.n_steps + 1].copy(), drive, column("heave"))


# ---- exact discretisation -------------------------------------------------------------------


def foh_maps(A: np.ndarray, B: np.ndarray, dt: float, s: float) -> tuple[np.ndarray, ...]:
    """(Phi, G0, G1) with x(t_c + s) = Phi x_c + G0 u_c + G1 u_(c+1) for x' = A x + B u and u
    linear from u_c at t_c to u_(c+1) at t_c + dt (0 <= s <= dt): one matrix exponential."""
    from scipy.linalg import expm

    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n : n + m] = A, B
    M[n : n + m, n + m :] = np.eye(m) / dt
    F = expm(M * s)
    P0, Q = F[:n, n : n + m], F[:n, n + m :]
    return F[:n, :n], P0 - Q, Q


def ship_response(
    A: np.ndarray, E: np.ndarray, drive: np.ndarray, h: float, x0: np.ndarray
) -> np.ndarray:
    """The states (K + 1, n) of x' = A x + E d from x0 under the ship record `drive` (K + 1,
    6), each step's d the crane's own second-order extrapolation of the step's start values
    (roll + roll_dot s + roll_ddot s^2 / 2, rates likewise, accelerations held), integrated
    exactly (one matrix exponential of the plant and the polynomial)."""
    from scipy.linalg import expm

    n = A.shape[0]
    M = np.zeros((4 * n, 4 * n))
    M[:n, :n] = A
    M[:n, n : 2 * n] = np.eye(n)  # x' = A x + w0
    M[n : 2 * n, 2 * n : 3 * n] = np.eye(n)  # w0' = w1
    M[2 * n : 3 * n, 3 * n :] = 2.0 * np.eye(n)  # w1' = 2 w2, w2 constant
    F = expm(M * h)
    phi, H = F[:n, :n], F[:n, n:]
    rd, pd, rdd, pdd = (drive[:-1, i] for i in range(2, 6))
    zero = np.zeros_like(rd)
    d0 = drive[:-1]
    d1 = np.column_stack([rd, pd, rdd, pdd, zero, zero])
    d2 = np.column_stack([0.5 * rdd, 0.5 * pdd, zero, zero, zero, zero])
    forcing = np.hstack([d0 @ E.T, d1 @ E.T, d2 @ E.T]) @ H.T  # (K, n)
    x = np.empty((drive.shape[0], n))
    x[0] = x0
    for k in range(forcing.shape[0]):
        x[k + 1] = phi @ x[k] + forcing[k]
    return x


# ---- the horizon ----------------------------------------------------------------------------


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


# ---- the LP ----------------------------------------------------------------------------------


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


# ---- modal coordinates -------------------------------------------------------------------


@dataclass(frozen=True)
class _Modal:
    """The plant in real modal coordinates x = T xi: A block diagonal (a 2 x 2 block per
    oscillating mode, 1 x 1 per real one), so each sample's dynamics rows hold a block, not
    a dense exponential. The undamped plant's chains over thousands of samples are then
    rotations: in the physical coordinates HiGHS's simplex lost the solution to round-off
    (measured)."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C: np.ndarray
    T_inv: np.ndarray
    pairs: np.ndarray  # (nx,) the index of each coordinate's partner (itself if real)


#: an eigenvector basis worse conditioned than this is not used (physical coordinates then)
MAX_MODAL_CONDITION = 1e8


def modal_form(plant: HorizonPlant) -> _Modal:
    """The plant in real modal coordinates (cdf2rdf), each mode's basis scaled to unit size;
    the physical coordinates if the eigenvectors are (nearly) dependent."""
    from scipy.linalg import cdf2rdf, eig

    A = np.asarray(plant.A, float)
    n = A.shape[0]
    pairs = np.arange(n)
    try:
        w, v = eig(A)
        _, T = cdf2rdf(w, v)
        T = np.real(T)
        i = 0
        while i < n:
            if abs(w[i].imag) > 0 and i + 1 < n:
                pairs[i], pairs[i + 1] = i + 1, i
                T[:, i : i + 2] /= np.sqrt(0.5 * np.sum(T[:, i : i + 2] ** 2))
                i += 2
            else:
                T[:, i] /= np.linalg.norm(T[:, i])
                i += 1
        ok = np.linalg.cond(T) < MAX_MODAL_CONDITION
    except (ValueError, np.linalg.LinAlgError):
        ok = False
    if not ok:
        T, pairs = np.eye(n), np.arange(n)
    T_inv = np.linalg.inv(T)
    A_m = T_inv @ A @ T
    if ok:  # exactly block diagonal: what round-off leaves outside the blocks would fill Phi
        A_m = np.where(
            (np.arange(n)[:, None] == np.arange(n)[None]) | (pairs[:, None] == np.arange(n)[None]),
            A_m,
            0.0,
        )
    return _Modal(A_m, T_inv @ plant.B, T_inv @ plant.E, plant.C @ T, T_inv, pairs)


# ---- the LP ----------------------------------------------------------------------------------


class _Rows:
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
class _Layout:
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
    lay: _Layout, c: np.ndarray, W: tuple[np.ndarray, np.ndarray, np.ndarray]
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


def _dynamics(rows: _Rows, lay: _Layout, phi: np.ndarray, g0: np.ndarray, g1: np.ndarray) -> None:
    """x_(c+1) - Phi x_c - G0 u_c - G1 u_(c+1) = 0, each state's row in its own scale."""
    n, nx = lay.n_s - 1, lay.nx
    c = np.repeat(np.arange(n), nx)
    i = np.tile(np.arange(nx), n)
    cols, vals = _sample_terms(lay, c, (-phi[i], -g0[i], -g1[i]))
    cols = np.hstack([lay.x(c + 1, i)[:, None], cols])
    vals = np.hstack([lay.x_scale[i][:, None], vals]) / lay.x_scale[i][:, None]
    rows.add(cols, vals, np.zeros(len(c)))


@dataclass(frozen=True)
class _Maps:
    """The maps to every run step j = 0..r_u - 1 into a command interval."""

    phi: np.ndarray  # (r_u, nx, nx)
    g0: np.ndarray  # (r_u, nx, 4)
    g1: np.ndarray  # (r_u, nx, 4)


def _maps(A: np.ndarray, B: np.ndarray, hz: Horizon) -> _Maps:
    dt = hz.r_u * hz.h
    parts = [foh_maps(A, B, dt, j * hz.h) for j in range(hz.r_u)]
    return _Maps(*(np.stack([p[q] for p in parts]) for q in range(3)))


def _output_weights(
    maps: _Maps, c_row: np.ndarray, j: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row weights of one output (c_row: its row of C) at steps j into their intervals;
    `last` marks the run's last step (the last sample itself: x_N only)."""
    w_x = np.einsum("o,jol->jl", c_row, maps.phi[j])
    w_0 = np.einsum("o,joq->jq", c_row, maps.g0[j])
    w_1 = np.einsum("o,joq->jq", c_row, maps.g1[j])
    w_1[last] = 0.0
    return w_x, w_0, w_1


@dataclass(frozen=True)
class _Problem:
    """What the rows are built from: the layout, the horizon, the maps, the plant in modal
    coordinates and the outputs with every command at u0 (K + 1, 12; NaN before the
    horizon)."""

    lay: _Layout
    hz: Horizon
    maps: _Maps
    md: _Modal
    y_free: np.ndarray


def _window_grid(hz: Horizon) -> np.ndarray:
    """The run steps of the angle grid in the window (k_end is a sample, so on the grid)."""
    return np.arange(hz.k_end, hz.k_window - 1, -hz.r_g)[::-1]


def _angle_rows(rows: _Rows, pb: _Problem, angle_idx: Sequence[int]) -> None:
    """Every angle below its max and above its min at every grid point of the window."""
    lay, hz = pb.lay, pb.hz
    k = _window_grid(hz)
    c, j = hz.split(k)
    last = c == lay.n_s - 1
    ones = np.ones((len(k), 1))
    for a, o in enumerate(angle_idx):
        cols, vals = _sample_terms(lay, c, _output_weights(pb.maps, pb.md.C[o], j, last))
        vals = vals / lay.ref[a]
        y = pb.y_free[k, o] / lay.ref[a]
        top, bottom = ones * lay.top(a), ones * lay.bottom(a)
        rows.add(np.hstack([cols, top]), np.hstack([vals, -ones]), -y)  # y <= max
        rows.add(np.hstack([cols, bottom]), np.hstack([-vals, ones]), y)  # y >= min


def _tension_terms(pb: _Problem, c: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
    """Columns and coefficients of tagline j's tension deviation at samples c."""
    lay = pb.lay
    w_x = np.repeat(pb.md.C[TENSION_ROWS[j]][None], len(c), axis=0)
    zero = np.zeros((len(c), 4))
    return _sample_terms(lay, c, (w_x, zero, zero))


def _rate_rows(rows: _Rows, pb: _Problem, plant: HorizonPlant) -> None:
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


def _start_rows(rows: _Rows, pb: _Problem, plant: HorizonPlant) -> None:
    """A free start: each tension inside its band at the first sample."""
    c = np.zeros(1, dtype=int)
    for j in range(4):
        cols, vals = _tension_terms(pb, c, j)
        rows.add(cols, vals, [plant.delta[j] + plant.F_s[j] - plant.u0[j]])
        rows.add(cols, -vals, [plant.delta[j] - plant.F_s[j] + plant.u0[j]])


#: the angles whose window mean max_offset_deg holds
OFFSET_ANGLES = ("theta1", "psi1")


def _offset_rows(rows: _Rows, pb: _Problem) -> np.ndarray:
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
        for w_all, w in zip(W, _output_weights(pb.maps, pb.md.C[o], j, last), strict=True):
            np.add.at(w_all, c, w / (len(k) * unit))
        cols, vals = _sample_terms(lay, np.arange(n), tuple(W))
        chain = np.column_stack([lay.mean(m, np.arange(1, n + 1)), lay.mean(m, np.arange(n))])
        ones = np.ones((n, 1))
        rows.add(np.hstack([chain, cols]), np.hstack([ones, -ones, -vals]), np.zeros(n))
        free[m] = float(np.mean(pb.y_free[k, o])) / unit
    return free


class _Heartbeat:
    """A line on stderr every PROGRESS_AFTER_S while HiGHS runs (it releases the GIL)."""

    def __init__(self, what: str) -> None:
        self.what, self.t0 = what, time.perf_counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(PROGRESS_AFTER_S):
            print(
                f"clairvoyant bound: {self.what} ({time.perf_counter() - self.t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )

    def __enter__(self) -> _Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def _bounds(
    lay: _Layout,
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
    cost: np.ndarray, ub: _Rows, eq: _Rows, bounds: np.ndarray, s: HorizonSettings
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
        with _Heartbeat(what), warnings.catch_warnings():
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


def _evaluate(pb: _Problem, samples: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, ...]:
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


def _scales(md: _Modal, cap: np.ndarray, x_free: np.ndarray) -> np.ndarray:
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
    X = settings.max_offset_deg
    if X is not None and not (math.isfinite(X) and X >= 0):
        raise BoundError(f"max_offset_deg must be finite and >= 0, got {X!r}")
    ref = np.array([float(reference[a]) for a in angles])
    if not np.all(ref > 0):
        raise BoundError(f"uncontrolled amplitudes must be > 0 for {list(angles)}, got {ref}")
    delta = np.asarray(plant.delta, float)
    if np.any(delta < 0) or not np.all(np.isfinite(delta)):
        raise BoundError(f"band half-widths must be finite and >= 0, got {delta.tolist()}")
    return ref


def _problem(
    plant: HorizonPlant,
    record: ShipRecord,
    hz: Horizon,
    ref: np.ndarray,
    x_start: np.ndarray,
    settings: HorizonSettings,
) -> tuple[_Problem, np.ndarray]:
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
    lay = _Layout(
        hz.n_intervals + 1, md.A.shape[0], len(ref), cap, _scales(md, cap, x_free), ref, n_means
    )
    return _Problem(lay, hz, _maps(md.A, md.B, hz), md, y_free), x_free


def _rate_exceeded(pb: _Problem, plant: HorizonPlant, x_free: np.ndarray, res: Any) -> bool:
    """Whether the LP's optimum without rate rows breaks the winch's per-step rule at some
    run step (then the rows go in and the LP is solved again)."""
    if plant.rate_limit is None:
        return False
    X, U = _evaluate(pb, _samples(pb.lay, res.x))
    tension = (X + x_free) @ pb.md.C[TENSION_ROWS].T + plant.y0[TENSION_ROWS]
    step = np.abs(U + plant.u0 - tension) * (1.0 - math.exp(-pb.hz.h / plant.tau))
    return bool(np.max(step) > plant.rate_limit * pb.hz.h * (1.0 + 1e-6))


@dataclass
class _Assembled:
    """The LP as HiGHS takes it: equality and inequality rows, cost, bounds."""

    eq: _Rows
    ub: _Rows
    cost: np.ndarray
    bounds: np.ndarray


def _assemble(
    pb: _Problem, plant: HorizonPlant, angles: Sequence[str], settings: HorizonSettings
) -> _Assembled:
    """The rows (dynamics, angles, a free start's tensions, the offsets' running means), the
    objective (the average over the angles of (max - min) / 2 in reference units) and the
    bounds."""
    lay, hz = pb.lay, pb.hz
    eq, ub = _Rows(), _Rows()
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
    return _Assembled(eq, ub, cost, _bounds(lay, plant, settings.start, offset))


def solve_horizon(
    plant: HorizonPlant,
    record: ShipRecord,
    hz: Horizon,
    angles: Sequence[str],
    reference: Mapping[str, float],
    x_start: np.ndarray,
    settings: HorizonSettings = HorizonSettings(),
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
    lp = _assemble(pb, plant, angles, settings)
    t_rows = time.perf_counter()
    res, solved = _solve_lp(lp.cost, lp.ub, lp.eq, lp.bounds, settings)
    solves = 1
    if res.status == 0 and res.x is not None and _rate_exceeded(pb, plant, x_free, res):
        _rate_rows(lp.ub, pb, plant)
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


def _samples(lay: _Layout, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The LP's unknowns as (modal states (N + 1, nx), commands (N + 1, 4)) in SI."""
    n_s = lay.n_s
    u = z[: 4 * n_s].reshape(n_s, 4) * lay.cap
    x = z[4 * n_s : (4 + lay.nx) * n_s].reshape(n_s, lay.nx) * lay.x_scale
    return x, u


def _optimum(
    pb: _Problem,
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


# ---- a scenario's clairvoyant bound ----------------------------------------------------------


def start_state(plant: Any, sc: Any) -> np.ndarray:
    """The state deviation (linear.py's x) the run starts in: the scenario's initial angles,
    at rest in the crane frame, every tension at the plant's u0. In the ASPD the body hangs
    along (theta2, psi2), the smallest rotation from its -z axis (exudyn_model/crane.py)."""
    from exudyn_model.kinematics import swing_vector

    init = {a: float(sc.initial.get(f"{a}_0", 0.0)) for a in ANGLE_INDEX}
    names = plant.x_names
    nq = (len(names) - 4) // 2
    q = np.zeros(nq)
    for i, name in enumerate(names[:nq]):
        if name in init:
            q[i] = init[name]
    if "phi_x" in names:
        a = swing_vector(init["theta2"], init["psi2"])
        down = np.array([0.0, 0.0, -1.0])
        axis = np.cross(down, a)
        s = float(np.linalg.norm(axis))
        if s > 1e-15:
            i = names.index("phi_x")
            q[i : i + 3] = axis / s * math.atan2(s, float(down @ a))
    x = np.zeros(len(names))
    x[:nq] = q - np.asarray(plant.q0, float)
    return x


def _window_stats(y: np.ndarray, k: slice) -> dict[str, dict[str, float]]:
    """The run's statistics (orchestrator.metrics: half p-p, mean, peak, rms; deg) of every
    angle (y's columns in Y_NAMES order) over the window k."""
    from orchestrator.metrics import angle_stats_deg

    return {a: angle_stats_deg(y[k, o]) for a, o in ANGLE_INDEX.items()}


def linear_uncontrolled_stats(p: Any, sc: Any, record: ShipRecord, hz: Horizon) -> dict:
    """The linear model's uncontrolled run (taglines slack: linearised at F_s = 0) from the
    run's start under the same record: the window's statistics per angle (deg)."""
    from exudyn_model.linear import linearize

    plant = linearize(p, np.zeros(4), np.zeros(4))
    x = ship_response(plant.A, plant.E, record.drive, hz.h, start_state(plant, sc))
    y = x @ plant.C.T + plant.y0
    return _window_stats(y, slice(hz.k_window, hz.k_end + 1))


@dataclass
class ClairvoyantResult:
    """The clairvoyant bound of one scenario; `summary` is what bound.json holds."""

    scenario: str
    overrides: dict[str, Any]
    reference: str
    summary: dict[str, Any]
    optimum: HorizonOptimum

    @property
    def average_reduction(self) -> float:
        """Average bound reduction over the case's angles, 0..1 (against `reference`)."""
        return self.summary["average"]["reduction"]

    def to_json(self) -> str:
        import json

        return json.dumps(self.summary, indent=2, allow_nan=True)


def _record_summary(record: ShipRecord, hz: Horizon) -> dict[str, float]:
    """The ship record over the window: rms and peak roll and pitch (deg), rms heave (m,
    reported: the linear model has no heave input)."""
    k = slice(hz.k_window, hz.k_end + 1)
    roll, pitch = np.degrees(record.drive[k, 0]), np.degrees(record.drive[k, 1])
    return {
        "roll_rms_deg": float(np.sqrt(np.mean(roll**2))),
        "roll_max_abs_deg": float(np.max(np.abs(roll))),
        "pitch_rms_deg": float(np.sqrt(np.mean(pitch**2))),
        "pitch_max_abs_deg": float(np.max(np.abs(pitch))),
        "heave_rms_m_left_out": float(np.sqrt(np.mean(record.heave[k] ** 2))),
    }


def _angle_entries(
    opt: HorizonOptimum,
    angles: Sequence[str],
    refs: Mapping[str, Mapping[str, dict[str, float]] | None],
    reference: str,
) -> dict[str, dict[str, float]]:
    """Per angle: the uncontrolled references (half p-p and rms, deg), the pretension-only
    and the bound amplitudes, the reductions, and the optimum's statistics on the run's grid."""
    from orchestrator.metrics import angle_stats_deg

    exu, lin = refs["exudyn"], refs["linear"]
    ref = exu if reference == "exudyn" else lin
    w = opt.window
    out = {}
    for a in angles:
        run = angle_stats_deg(opt.angles[a][w])
        pre = angle_stats_deg(opt.pretension_angles[a][w])
        bound = math.degrees(opt.grid_amplitude[a])
        amp, rms = ref[a]["amplitude"], ref[a]["rms"]
        out[a] = {
            "uncontrolled_exudyn_deg": exu[a]["amplitude"] if exu else math.nan,
            "uncontrolled_exudyn_rms_deg": exu[a]["rms"] if exu else math.nan,
            "uncontrolled_linear_deg": lin[a]["amplitude"],
            "uncontrolled_linear_rms_deg": lin[a]["rms"],
            "pretension_deg": pre["amplitude"],
            "pretension_rms_deg": pre["rms"],
            "pretension_reduction": 1.0 - pre["amplitude"] / amp,
            "bound_deg": bound,
            "reduction": 1.0 - bound / amp,
            "reduction_linear": 1.0 - bound / lin[a]["amplitude"],
            "run_grid_deg": run["amplitude"],
            "run_grid_reduction": 1.0 - run["amplitude"] / amp,
            "rms_deg": run["rms"],
            "rms_reduction": 1.0 - run["rms"] / rms,
            "mean_deg": run["mean"],
            "max_abs_deg": run["max_abs"],
        }
    return out


def _average(per_angle: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """The reductions averaged over the case's angles."""
    keys = (
        "reduction",
        "reduction_linear",
        "pretension_reduction",
        "run_grid_reduction",
        "rms_reduction",
    )
    return {k: float(np.mean([e[k] for e in per_angle.values()])) for k in keys}


def _check(opt: HorizonOptimum, plant: HorizonPlant, h: float) -> dict[str, float]:
    """The optimum on the run's grid against the LP: tensions against the bands (N), the
    largest tension change per run step against the winch's rate limit (N)."""
    lo = (plant.F_s - plant.delta)[:, None]
    hi = (plant.F_s + plant.delta)[:, None]
    ten = opt.tension
    return {
        "band_violation_N": max(0.0, float(np.max(np.maximum(ten - hi, lo - ten)))),
        "tension_step_max_N": float(np.max(np.abs(np.diff(ten, axis=1)))),
        "tension_step_limit_N": math.inf if plant.rate_limit is None else plant.rate_limit * h,
    }


@dataclass
class _Case:
    """A scenario made ready for the LP: its horizon, ship record, plant and references."""

    sc: Any
    hz: Horizon
    record: ShipRecord
    record_s: float
    plant: Any  # exudyn_model.linear.LinearPlant
    lp_plant: HorizonPlant
    angles: tuple[str, ...]
    refs: dict[str, Any]  # "exudyn" (None for the linear reference), "linear": window stats


def _case(
    scenario: Any,
    overrides: Mapping[str, Any],
    reference: str,
    settings: HorizonSettings,
    fmu_dir: Any,
) -> _Case:
    """The scenario with its what-ifs (bound.load_for_bound: either sea), its horizon, the
    ship record, the plant's bands and linearisation, the uncontrolled references."""
    from exudyn_model.linear import linearize
    from orchestrator.control.bound import (
        case_angles,
        exudyn_uncontrolled_stats,
        load_for_bound,
        scenario_bands,
    )
    from orchestrator.system import plant_params

    if reference not in ("exudyn", "linear"):
        raise BoundError(f"reference must be 'exudyn' or 'linear', got {reference!r}")
    sc, bands, band_scale = load_for_bound(scenario, overrides, fmu_dir)
    hz = make_horizon(sc, settings)
    t0 = time.perf_counter()
    record = ship_record(sc)
    record_s = time.perf_counter() - t0
    p = plant_params(sc)
    F_s, delta = scenario_bands(p, sc, bands, band_scale)
    plant = linearize(p, F_s, delta)
    lp_plant = HorizonPlant(
        plant.A, plant.B, plant.E, plant.C, plant.y0, plant.u0, F_s, delta,
        p.winch.time_constant, p.winch.rate_limit,
    )  # fmt: skip
    refs = {
        "linear": linear_uncontrolled_stats(p, sc, record, hz),
        "exudyn": exudyn_uncontrolled_stats(sc) if reference == "exudyn" else None,
    }
    return _Case(sc, hz, record, record_s, plant, lp_plant, case_angles(sc.payload), refs)


def _summary(
    case: _Case,
    opt: HorizonOptimum,
    overrides: Mapping[str, Any],
    reference: str,
    settings: HorizonSettings,
) -> dict[str, Any]:
    """What bound.json holds."""
    from orchestrator.control.bound import tagline_summary

    sc, hz, lp_plant = case.sc, case.hz, case.lp_plant
    per_angle = _angle_entries(opt, case.angles, case.refs, reference)
    average = _average(per_angle)
    return {
        "kind": "clairvoyant",
        "scenario": sc.name,
        "scenario_file": str(sc.path),
        "overrides": dict(overrides),
        "reference": reference,
        "ship": dict(sc.ship),
        "sea": sc.sea,
        "record": {**_record_summary(case.record, hz), "record_s": case.record_s},
        "horizon": {
            "start": settings.start,
            "t_start_s": hz.k_start * hz.h,
            "warmup_s": hz.warmup_s,
            "window_s": (hz.k_end - hz.k_window) * hz.h,
            "stop_s": hz.k_end * hz.h,
        },
        "angles": per_angle,
        "average": average,
        "taglines": tagline_summary(
            opt.command[:, opt.window], opt.tension[:, opt.window], lp_plant.F_s, lp_plant.delta
        ),
        "offset_constraint": {
            "applied": settings.max_offset_deg is not None,
            "max_offset_deg": settings.max_offset_deg,
            "theta1_mean_deg": per_angle["theta1"]["mean_deg"],
            "psi1_mean_deg": per_angle["psi1"]["mean_deg"],
        },
        "lp": {
            "status": opt.status,
            "objective": opt.objective,
            **opt.sizes,
            "reduction_error": average["reduction"] - average["run_grid_reduction"],
            **_check(opt, lp_plant, hz.h),
        },
    }


def compute_clairvoyant(
    scenario: Any,
    overrides: Mapping[str, Any] | None = None,
    *,
    reference: str = "exudyn",
    settings: HorizonSettings = HorizonSettings(),
    fmu_dir: Any = "build/fmus",
) -> ClairvoyantResult:
    """The clairvoyant bound for a Scenario (or a scenario file) with what-ifs `overrides`
    (bound.apply_overrides), an irregular or a regular sea. reference: "exudyn" (the
    tables' uncontrolled run: taglines detached, the same ship record, default) or "linear"
    (the linear model's, taglines slack): the denominator of the reductions; both are
    reported.

    Phases: the case (scenario, horizon, record, plant, references); the LP; the summary."""
    overrides = dict(overrides or {})
    case = _case(scenario, overrides, reference, settings, fmu_dir)
    ref_deg = case.refs[reference]
    opt = solve_horizon(
        case.lp_plant,
        case.record,
        case.hz,
        case.angles,
        {a: math.radians(ref_deg[a]["amplitude"]) for a in case.angles},
        start_state(case.plant, case.sc),
        settings,
    )
    summary = _summary(case, opt, overrides, reference, settings)
    return ClairvoyantResult(case.sc.name, overrides, reference, summary, opt)


def _md_number(x: Any, d: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def _md_header(s: Mapping[str, Any]) -> list[str]:
    """The title, the horizon and the ship record."""
    what = ", ".join(f"{k}={v}" for k, v in s["overrides"].items()) or "none"
    hz, rec, sea = s["horizon"], s["record"], s["sea"] or {}
    sea_text = (
        f"{sea.get('spectrum')} Hs {sea.get('hs_m'):g} m, Tp {sea.get('tp_s'):g} s, heading "
        f"{sea.get('heading_deg'):g} deg, seed {s['ship'].get('seed')}"
        if sea
        else "regular sea"
    )
    return [
        f"### Clairvoyant bound: {s['scenario']} ({sea_text}; what-ifs: {what})",
        "",
        f"The best any controller could do knowing the whole ship record: window "
        f"{hz['window_s']:g} s after a {hz['warmup_s']:g} s warm-up from the {hz['start']} "
        f"start. Ship over the window: roll {rec['roll_rms_deg']:.2f} deg rms "
        f"({rec['roll_max_abs_deg']:.2f} peak), pitch {rec['pitch_rms_deg']:.2f} deg rms "
        f"({rec['pitch_max_abs_deg']:.2f} peak); heave {rec['heave_rms_m_left_out']:.3g} m rms "
        "is left out (the linear model has no heave input).",
        "",
    ]


def _md_angles(s: Mapping[str, Any]) -> list[str]:
    """Per angle and on average."""
    f = _md_number
    lines = [
        f"Half peak-to-peak and rms / deg; reductions against the {s['reference']} "
        "uncontrolled run; the optimum's statistics on the run's grid.",
        "",
        "| angle | uncontrolled (Exudyn) p-p/2, rms | uncontrolled (linear) p-p/2, rms | "
        "pretension only | bound | reduction % | on the run's grid % | rms | rms reduction % "
        "| mean | peak abs |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for a, e in s["angles"].items():
        lines.append(
            f"| {a} | {f(e['uncontrolled_exudyn_deg'])}, {f(e['uncontrolled_exudyn_rms_deg'])} "
            f"| {f(e['uncontrolled_linear_deg'])}, {f(e['uncontrolled_linear_rms_deg'])} | "
            f"{f(e['pretension_deg'])} | {f(e['bound_deg'])} | {f(100 * e['reduction'], 1)} | "
            f"{f(100 * e['run_grid_reduction'], 1)} | {f(e['rms_deg'])} | "
            f"{f(100 * e['rms_reduction'], 1)} | {f(e['mean_deg'])} | {f(e['max_abs_deg'])} |"
        )
    av = s["average"]
    lines.append(
        f"| **average** | | | {f(100 * av['pretension_reduction'], 1)} % | | "
        f"**{f(100 * av['reduction'], 1)}** | {f(100 * av['run_grid_reduction'], 1)} | | "
        f"{f(100 * av['rms_reduction'], 1)} | | |"
    )
    return lines


def _md_tail(s: Mapping[str, Any]) -> list[str]:
    """Per tagline, the positioning requirement, the LP and its check."""
    f = _md_number
    lines = [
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
    oc, lp = s["offset_constraint"], s["lp"]
    if oc["applied"]:
        lines += [
            "",
            f"Positioning: the means of theta1 and psi1 over the window held within "
            f"+-{oc['max_offset_deg']:g} deg (optimum: theta1 {oc['theta1_mean_deg']:+.3f}, "
            f"psi1 {oc['psi1_mean_deg']:+.3f} deg).",
        ]
    lines += [
        "",
        f"LP ({lp['status']}): {lp['variables']} unknowns ({lp['command_samples_per_tagline']} "
        f"command samples per tagline, {lp['control_dt_s'] * 1000:.0f} ms apart, linearly "
        f"interpolated; angles on a {lp['grid_dt_s'] * 1000:.0f} ms grid), {lp['rows']} rows, "
        f"{lp['nonzeros']} nonzeros, HiGHS {lp['solve_s']:.1f} s ({lp['solves']} solve"
        f"{'s' if lp['solves'] > 1 else ''}). On the run's grid the optimum gives "
        f"{100 * lp['reduction_error']:.2f} points less, its tensions are within "
        f"{lp['band_violation_N']:.3g} N of the bands and change by at most "
        f"{lp['tension_step_max_N']:.3g} N per step (limit {lp['tension_step_limit_N']:.3g} N).",
    ]
    return lines


def format_md(result: ClairvoyantResult) -> str:
    """The clairvoyant bound as Markdown: per angle and on average, per tagline, the LP."""
    s = result.summary
    return "\n".join([*_md_header(s), *_md_angles(s), *_md_tail(s)])
