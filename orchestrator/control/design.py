"""`mtaps design-controller`: MtapsPositioner parameters for a scenario.

The positioner is a strictly proper discrete LTI law (fmus/positioner):
    u_k = clamp(u0 + Cc xc_k),   xc_{k+1} = Ac xc_k + Bc [y_k - y0; u_k - u0]
at the scenario's step h, with u_k the (clamped) command applied during step k. In the Jacobi
master the command output after step k-1 acts on [t_k, t_{k+1}] while y_k is the crane's output
at t_k: a predictor form, u_k depends on y up to y_{k-1}. The design below models exactly that.

What it is made of, and why:
1. **Operating point (positioning).** The pretensions alone pull the hook off vertical (rig:
   ~6 deg toward F). The DC tensions u0 are chosen, jointly with the periodic feedforward of 3.,
   so that the linear model's static theta1 = psi1 = 0 (the target; a small slack with a heavy
   penalty if the bands cannot do it), and the plant is linearised again about that point
   (`exudyn_model.linear.linearize` with the tensions u0: a few fixed-point passes).
2. **Plant model.** The linear plant (exudyn_model/linear.py) discretised with a zero-order
   hold at h (tension commands are held over the step; the winch lag is a state).
3. **Feedforward from the measured ship motion.** For each of the scenario's roll and pitch
   frequencies the periodic steady state that a sinusoidal command can reach is optimal for
   the average reduction (half p-p of each angle against the uncontrolled forced amplitude)
   with every tension inside its band (minus `band_reserve`, 0 by default: on the linear
   closed loop with the clamp a reserve only took authority from the feedforward, e.g. 15 %
   cost the rig's hook theta1 25 points): a small linear programme (HiGHS) over the command
   phasors, |.| as a 48-sided polygon. The resulting command and plant state are linear in the
   measured ship signals (output regulation: x_ref = Pi s, u_ff = Gamma s), s = the previous
   step's roll, pitch and their rates plus a first-order low-pass of roll and of pitch (corner
   at the design frequency); Pi and Gamma are fitted by least squares to the optimum re-solved
   over seas with both periods scaled by 1 +- `robust_band` (10 %), so that the gain and phase
   follow a sea it was not designed at.
4. **Feedback.** An LQR (scipy DARE) on the deviation x - Pi s of the plant state from the
   feedforward's steady state, with integral action on theta1 and psi1 (the mean offset).
   Weights by rule: angles by 1 / (uncontrolled amplitude)^2, rates by 1 / (omega_n * that)^2
   at a tenth of that weight, integrals by `integral_weight`; commands by Bryson,
   rho / delta^2, rho the largest on a grid whose least-damped closed-loop mode (among the
   modes that show in the angles) reaches `target_damping` (0.3), or 90 % of the best any rho
   gives where the bands cannot damp a mode that much (the ASPD's beam at full scale: 0.015).
   The feedback's job is the transients and the mismatch off the design sea; the feedforward
   holds the steady state.
5. **Estimator.** A steady-state Kalman predictor (scipy DARE) from the measured angles,
   rates and tensions (the ASPD's yaw is not measured), with the measured ship motion as known
   input (its accelerations by the backward difference of the measured rates, one state each).
   Process noise: generalized accelerations `process_noise` times g / L1 (rad/s^2) and winch
   tensions 1 % of the band; measurement noise 0.05 deg, 0.2 deg/s, 0.1 % of F_s. The clamped
   command u_applied is what the estimator sees: anti-windup.

Controller state (nx): plant estimate (2 nq + 4), two integrators, the previous ship
measurement (4), two low-pass states: 22 with the ASPD, 16 with a regular payload on the
hook. The design is evaluated on the discrete linear model with the clamp (design.json
`predicted`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import expm, solve_discrete_are
from scipy.optimize import linprog

from exudyn_model.linear import (
    D_NAMES,
    Y_NAMES,
    LinearPlant,
    frequency_response,
    linearize,
    ship_phasor,
)
from exudyn_model.params import CraneParams
from fmus.spec import packaged_spec
from orchestrator.signals import ANGLES

_POSITIONER = packaged_spec("positioner")
#: the positioner's measurement y and commands u in the order its law indexes them (its
#: variables.toml [[vectors]]: the one source, which model.c compiles against too)
Y_FMU = _POSITIONER.vector("y")
U_FMU = _POSITIONER.vector("u")
F_S_FMU = _POSITIONER.vector("F_s")
DELTA_FMU = _POSITIONER.vector("delta")
NY, NU = len(Y_FMU), len(U_FMU)
NE = NY + NU  # columns of Bc: y, then u
#: the positioner's state slots (the length of its local array x)
NX_MAX = _POSITIONER.array("x").shape[0]
#: plant output rows (linear.Y_NAMES) -> positions in y, by name
PLANT_TO_FMU = tuple(Y_FMU.index(name) for name in Y_NAMES)
SHIP_FMU = tuple(Y_FMU.index(name) for name in D_NAMES[:4])  # roll, pitch, roll_dot, pitch_dot


#: the estimator's noise model, stated once (the Kalman gain and the design report both read it):
#: measurement noise (1 sigma) of the angles, deg, and of their rates, deg/s; of the tensions, a
#: fraction of max(F_s, 1 N); process noise of each winch tension, a fraction of its delta
ANGLE_NOISE_DEG = 0.05
RATE_NOISE_DEG_S = 0.2
TENSION_NOISE_OF_F_S = 1e-3
WINCH_NOISE_OF_DELTA = 0.01


class DesignError(ValueError):
    """A scenario the design cannot serve (calm sea, no taglines, too many states, ...)."""


@dataclass(frozen=True)
class DesignSettings:
    """The design's stated rules (see the module docstring)."""

    #: fraction of each band's half width kept free of the feedforward, for the feedback
    band_reserve: float = 0.0
    #: closed-loop damping ratio of the least-damped mode (sets the LQR command weight)
    target_damping: float = 0.3
    #: integral weight relative to the angle weight, per s^2
    integral_weight: float = 0.05
    #: process noise of the estimator, fraction of g / L1 as rad/s^2
    process_noise: float = 0.01
    #: static theta1/psi1 offset the operating point may keep, deg (the target is 0; the
    #: mean offsets must stay under 0.5 deg)
    offset_tolerance_deg: float = 0.25
    #: penalty on a static offset beyond the tolerance the bands cannot remove, per rad
    #: (objective units: 1 = 100 points of average reduction)
    offset_penalty: float = 1.0e4
    #: penalty on using the feedback's reserve, per delta: positioning may use the whole band
    reserve_penalty: float = 10.0
    #: the feedforward is fitted over ship periods scaled by 1 +- robust_band
    robust_band: float = 0.1
    robust_points: int = 5
    #: LQR command weight rho, if given (else by the damping rule)
    rho: float | None = None
    #: polygon sides approximating |phasor| in the LP
    polygon: int = 48
    #: fixed-point passes: linearise, optimise the operating point, repeat
    passes: int = 3


@dataclass
class Design:
    """A positioner design: the FMU parameters and what the design predicts."""

    params: dict[str, float]
    info: dict[str, Any] = field(default_factory=dict)


# ---- small linear-algebra helpers ---------------------------------------------------------


def zoh(plant: LinearPlant, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Phi, Gamma_u, Gamma_d of the plant under a zero-order hold at h."""
    n, m, q = plant.A.shape[0], plant.B.shape[1], plant.E.shape[1]
    big = np.zeros((n + m + q, n + m + q))
    big[:n, :n] = plant.A
    big[:n, n : n + m] = plant.B
    big[:n, n + m :] = plant.E
    e = expm(big * h)
    return e[:n, :n], e[:n, n : n + m], e[:n, n + m :]


def oscillator(omega: float, h: float) -> np.ndarray:
    """Transition of (r, r_dot) of a harmonic r = a sin(omega t + p) over h."""
    c, s = math.cos(omega * h), math.sin(omega * h)
    return np.array([[c, s / omega], [-omega * s, c]])


def _dc_gain(plant: LinearPlant) -> np.ndarray:
    """(12, 4) static output change per tension command change."""
    return -plant.C @ np.linalg.solve(plant.A, plant.B) + plant.D_u


def _angle_rows(params: CraneParams) -> list[int]:
    """Angles a design acts on: theta2/psi2 only with a slender beam."""
    return [0, 1, 2, 3] if params.payload.kind == "sbp" else [0, 1]


# ---- the ship and the uncontrolled reference ----------------------------------------------


def ship_components(ship: Mapping[str, float]) -> list[tuple[int, float, float, float]]:
    """(axis 0 roll / 1 pitch, amplitude, omega, phase) of every moving axis."""
    out = []
    for axis, name in enumerate(("roll", "pitch")):
        amp = float(ship.get(f"{name}_amplitude", 0.0))
        if amp > 0:
            out.append(
                (
                    axis,
                    amp,
                    2 * math.pi / float(ship[f"{name}_period"]),
                    ship.get(f"{name}_phase", 0.0),
                )
            )
    return out


def forced_amplitudes(plant: LinearPlant, ship: Mapping[str, float]) -> np.ndarray:
    """Per angle, the sum over roll and pitch of the forced harmonic amplitudes (rad)."""
    out = np.zeros(4)
    for axis, amp, w, _ in ship_components(ship):
        _, g_d = frequency_response(plant, w)
        out += np.abs(g_d[:4] @ ship_phasor(w)[axis]) * amp
    return out


# ---- 1 + 3: the operating point and the periodic feedforward -------------------------------


@dataclass(frozen=True)
class SampledPlant:
    """The linear plant under a zero-order hold at the step h: the model the design's phases
    work on (Phi, Gamma_u, Gamma_d as `zoh` gives them)."""

    plant: LinearPlant
    phi: np.ndarray
    gam_u: np.ndarray
    gam_d: np.ndarray
    h: float


def sample(plant: LinearPlant, h: float) -> SampledPlant:
    """The plant discretised with a zero-order hold at h."""
    phi, gam_u, gam_d = zoh(plant, h)
    return SampledPlant(plant, phi, gam_u, gam_d, h)


@dataclass(frozen=True)
class FeedforwardOptimum:
    """The optimum of the feedforward LP (optimise_periodic)."""

    #: (4,) DC change of the commands from the linearisation point, N
    dc: np.ndarray
    #: one (4,) complex command phasor per ship component (ship_components' order), N
    phasors: tuple[np.ndarray, ...]
    #: (4,) per angle the predicted sum of its harmonic amplitudes, rad (0 off the rows)
    amplitudes: np.ndarray
    #: (2,) the static theta1, psi1 offset beyond the tolerance, rad
    offset_slack: np.ndarray
    objective: float


def _sampled_response(
    plant: LinearPlant, phi: np.ndarray, gam_u: np.ndarray, w: float, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """State phasors at the sampling instants: per unit held command (n, 4) and per unit
    continuous ship input column (n, 6)."""
    n = phi.shape[0]
    z = np.exp(1j * w * h)
    xu = np.linalg.solve(z * np.eye(n) - phi, gam_u)
    xd = np.linalg.solve(1j * w * np.eye(n) - plant.A, plant.E)
    return xu, xd


@dataclass(frozen=True)
class _LPLayout:
    """Where the feedforward LP's unknowns sit: the DC change of the commands (4); per ship
    component its command phasor (4 real, then 4 imaginary parts); per component and angle
    the amplitude; per component and tagline the phasor's magnitude; the offset slacks
    (theta1, psi1: |offset| <= tol + s); the reserve excess per tagline."""

    nf: int  # ship components
    na: int  # angles in the objective
    i_dc: int = 0
    i_u: int = 4

    @property
    def i_a(self) -> int:
        return self.i_u + 8 * self.nf

    @property
    def i_b(self) -> int:
        return self.i_a + self.nf * self.na

    @property
    def i_s(self) -> int:
        return self.i_b + 4 * self.nf

    @property
    def i_e(self) -> int:
        return self.i_s + 2

    @property
    def nv(self) -> int:
        return self.i_e + 4


def _lp_objective(
    lay: _LPLayout, plant: LinearPlant, unc: np.ndarray, rows: Sequence[int], s: DesignSettings
) -> np.ndarray:
    """The mean over `rows` of the harmonic amplitudes / unc, plus the slacks' penalties."""
    c = np.zeros(lay.nv)
    for f in range(lay.nf):
        for k, r in enumerate(rows):
            c[lay.i_a + f * lay.na + k] = 1.0 / (unc[r] * lay.na)
    c[lay.i_s : lay.i_s + 2] = s.offset_penalty
    c[lay.i_e : lay.i_e + 4] = s.reserve_penalty / plant.delta
    return c


def _harmonic_rows(
    sp: SampledPlant,
    comps: Sequence[tuple[int, float, float, float]],
    rows: Sequence[int],
    lay: _LPLayout,
    rot: np.ndarray,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per component: every angle's phasor inside its amplitude, every command phasor inside
    its magnitude, |.| as the polygon of the rotations `rot`."""
    plant, K = sp.plant, rot.size
    a_ub, b_ub = [], []
    for f, (axis, amp, w, phase) in enumerate(comps):
        xu, xd = _sampled_response(plant, sp.phi, sp.gam_u, w, sp.h)
        d = ship_phasor(w)[axis] * amp * np.exp(1j * phase)
        g_u, y_d = plant.C @ xu, plant.C @ (xd @ d)
        for k, r in enumerate(rows):
            ge = np.outer(rot, g_u[r])  # (K, 4)
            blk = np.zeros((K, lay.nv))
            blk[:, lay.i_u + 8 * f : lay.i_u + 8 * f + 4] = ge.real
            blk[:, lay.i_u + 8 * f + 4 : lay.i_u + 8 * f + 8] = -ge.imag
            blk[:, lay.i_a + f * lay.na + k] = -1.0
            a_ub.append(blk)
            b_ub.append(-(y_d[r] * rot).real)
        for j in range(4):
            blk = np.zeros((K, lay.nv))
            blk[:, lay.i_u + 8 * f + j] = rot.real
            blk[:, lay.i_u + 8 * f + 4 + j] = -rot.imag
            blk[:, lay.i_b + 4 * f + j] = -1.0
            a_ub.append(blk)
            b_ub.append(np.zeros(K))
    return a_ub, b_ub


def _band_rows(
    plant: LinearPlant, lay: _LPLayout, s: DesignSettings
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per tagline and side: the DC plus the harmonics within F_s +- (1 - reserve) delta (soft,
    the excess penalised), the DC alone within the whole band (hard)."""
    cs = 1.0 / math.cos(math.pi / s.polygon)
    avail = (1.0 - s.band_reserve) * plant.delta
    off = plant.u0 - plant.F_s  # the linearisation point's offset from the band centre
    a_ub, b_ub = [], []
    for j in range(4):
        for sign in (1.0, -1.0):
            # soft: the DC + the harmonics within F_s +- (1 - reserve) delta, excess e_j
            row = np.zeros(lay.nv)
            row[lay.i_dc + j] = sign
            for f in range(lay.nf):
                row[lay.i_b + 4 * f + j] = cs
            row[lay.i_e + j] = -1.0
            a_ub.append(row[None, :])
            b_ub.append(np.array([avail[j] - sign * off[j]]))
            # hard: the DC alone within the whole band
            row = np.zeros(lay.nv)
            row[lay.i_dc + j] = sign
            a_ub.append(row[None, :])
            b_ub.append(np.array([plant.delta[j] - sign * off[j]]))
    return a_ub, b_ub


def _static_offset_rows(
    plant: LinearPlant, lay: _LPLayout, s: DesignSettings
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """|y0 + G0 dc| <= tol + slack for theta1 and psi1."""
    g0 = _dc_gain(plant)
    tol = math.radians(s.offset_tolerance_deg)
    a_ub, b_ub = [], []
    for k in range(2):  # |y0 + G0 dc| <= tol + s for theta1, psi1
        for sign in (1.0, -1.0):
            row = np.zeros(lay.nv)
            row[lay.i_dc : lay.i_dc + 4] = sign * g0[k]
            row[lay.i_s + k] = -1.0
            a_ub.append(row[None, :])
            b_ub.append(np.array([tol - sign * plant.y0[k]]))
    return a_ub, b_ub


def _read_optimum(
    x: np.ndarray, fun: float, lay: _LPLayout, rows: Sequence[int]
) -> FeedforwardOptimum:
    """The LP's solution x as a FeedforwardOptimum."""
    phasors = tuple(
        x[lay.i_u + 8 * f : lay.i_u + 8 * f + 4] + 1j * x[lay.i_u + 8 * f + 4 : lay.i_u + 8 * f + 8]
        for f in range(lay.nf)
    )
    amps = np.zeros(4)
    for f in range(lay.nf):
        for k, r in enumerate(rows):
            amps[r] += x[lay.i_a + f * lay.na + k]
    return FeedforwardOptimum(
        dc=x[:4].copy(),
        phasors=phasors,
        amplitudes=amps,
        offset_slack=x[lay.i_s : lay.i_s + 2].copy(),
        objective=float(fun),
    )


def optimise_periodic(
    sp: SampledPlant,
    ship: Mapping[str, float],
    unc: np.ndarray,
    rows: Sequence[int],
    settings: DesignSettings,
    fixed_dc: bool = False,
) -> FeedforwardOptimum:
    """The LP of step 3 (and 1): DC change of the commands dc (4) and one command phasor per
    ship frequency, minimising the mean over `rows` of (sum of harmonic amplitudes) / unc,
    every tension inside F_s +- (1 - band_reserve) delta, static theta1 = psi1 = 0 (slack
    penalised). Returns dc, phasors per component, predicted amplitudes; fixed_dc keeps the DC
    at the linearisation point."""
    comps = ship_components(ship)
    lay = _LPLayout(nf=len(comps), na=len(rows))
    rot = np.exp(-1j * np.linspace(0.0, 2 * math.pi, settings.polygon, endpoint=False))
    c = _lp_objective(lay, sp.plant, unc, rows, settings)
    a_ub, b_ub = _harmonic_rows(sp, comps, rows, lay, rot)
    for a_more, b_more in (
        _band_rows(sp.plant, lay, settings),
        _static_offset_rows(sp.plant, lay, settings),
    ):
        a_ub += a_more
        b_ub += b_more
    bounds = [(None, None)] * (lay.i_a) + [(0, None)] * (lay.nv - lay.i_a)
    if fixed_dc:
        bounds[:4] = [(0.0, 0.0)] * 4
    res = linprog(c, A_ub=np.vstack(a_ub), b_ub=np.concatenate(b_ub), bounds=bounds, method="highs")
    if res.status != 0:
        raise DesignError(f"feedforward LP failed: {res.message}")
    return _read_optimum(res.x, res.fun, lay, rows)


# ---- 4 + 5: regulator and estimator -------------------------------------------------------


def _dlqr(phi: np.ndarray, gam: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    p = solve_discrete_are(phi, gam, q, r)
    return np.linalg.solve(r + gam.T @ p @ gam, gam.T @ p @ phi)


def _min_damping(eig: np.ndarray, h: float) -> float:
    """Least damping ratio of the discrete eigenvalues' continuous equivalents (oscillatory
    modes only, |Im s| > 0.05 rad/s)."""
    s = np.log(eig.astype(complex)) / h
    osc = s[np.abs(s.imag) > 0.05]
    if osc.size == 0:
        return 1.0
    return float(np.min(-osc.real / np.abs(osc)))


def _visible_damping(phi_cl: np.ndarray, c_ang: np.ndarray, nq: int, h: float) -> float:
    """Least damping ratio over the oscillatory closed-loop modes that show in the angles
    (|angles| / |generalized coordinates| of the mode >= 0.1): a mode the taglines can
    neither move nor see (the ASPD's yaw, ~1e-3) must not drive the weights."""
    eig, vec = np.linalg.eig(phi_cl)
    part = np.linalg.norm(c_ang @ vec, axis=0) / np.maximum(
        np.linalg.norm(vec[:nq], axis=0), 1e-300
    )
    keep = part >= 0.1
    return _min_damping(eig[keep], h)


@dataclass
class _Loop:
    k_x: np.ndarray
    k_z: np.ndarray
    rho: float
    poles: np.ndarray
    least_damping: float = 0.0
    damping_goal: float = 0.0


def regulator(
    plant: LinearPlant,
    phi: np.ndarray,
    gam_u: np.ndarray,
    h: float,
    unc: np.ndarray,
    rows: Sequence[int],
    settings: DesignSettings,
) -> _Loop:
    """LQR on [x; z] (z: integrals of theta1, psi1), weights by the stated rule, rho by
    bisection on the least closed-loop damping ratio."""
    n = phi.shape[0]
    c_ang = plant.C[:4]
    c_rate = plant.C[4:8]
    omega_n = math.sqrt(plant.params.gravity / plant.params.hoist.length)
    q = np.zeros((n + 2, n + 2))
    for r in rows:
        wgt = 1.0 / unc[r] ** 2
        q[:n, :n] += wgt * np.outer(c_ang[r], c_ang[r])
        q[:n, :n] += 0.1 * wgt / omega_n**2 * np.outer(c_rate[r], c_rate[r])
    for k in range(2):
        q[n + k, n + k] = settings.integral_weight / unc[k] ** 2
    q += 1e-9 * np.eye(n + 2) * np.trace(q) / (n + 2)
    phi_a = np.zeros((n + 2, n + 2))
    phi_a[:n, :n] = phi
    phi_a[n:, :n] = h * c_ang[:2]
    phi_a[n:, n:] = np.eye(2)
    gam_a = np.vstack([gam_u, np.zeros((2, 4))])
    r0 = np.diag(1.0 / plant.delta**2)

    def solve(rho: float) -> tuple[np.ndarray, float, np.ndarray]:
        k = _dlqr(phi_a, gam_a, q, rho * r0)
        cl = phi_a - gam_a @ k
        c_ang_a = np.hstack([c_ang, np.zeros((4, 2))])
        return k, _visible_damping(cl, c_ang_a, (n - 4) // 2, h), np.linalg.eigvals(cl)

    # log10 rho on a grid (small rho: strong feedback): the largest rho whose least damping
    # reaches the target, or, where no rho does (a mode the bands cannot damp much), 90 % of
    # the best damping any rho on the grid gives; then bisection between grid points.
    if settings.rho is not None:
        k, zeta, eig = solve(settings.rho)
        return _Loop(k[:, :n], k[:, n:], settings.rho, eig, zeta, zeta)
    grid = np.arange(-6.0, 6.01, 0.5)
    zetas = np.array([solve(10**g)[1] for g in grid])
    goal = min(settings.target_damping, 0.9 * float(zetas.max()))
    ok = np.nonzero(zetas >= goal)[0]
    i = int(ok.max())
    lo = grid[i]
    if i + 1 < grid.size:
        hi = grid[i + 1]
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            if solve(10**mid)[1] >= goal:
                lo = mid
            else:
                hi = mid
    k, zeta, eig = solve(10**lo)
    return _Loop(k[:, :n], k[:, n:], 10**lo, eig, zeta, goal)


def estimator(
    plant: LinearPlant, phi: np.ndarray, h: float, settings: DesignSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman predictor gain L (n, 12) on the plant outputs; closed-loop poles."""
    n = phi.shape[0]
    nq = (n - 4) // 2
    p = plant.params
    acc = settings.process_noise * p.gravity / p.hoist.length
    w = np.zeros((n, n))
    for i in range(nq):
        w[nq + i, nq + i] = (acc * h) ** 2
    for j in range(4):
        w[2 * nq + j, 2 * nq + j] = (WINCH_NOISE_OF_DELTA * plant.delta[j]) ** 2
    w += 1e-12 * np.eye(n)
    sig = np.array(
        [math.radians(ANGLE_NOISE_DEG)] * 4
        + [math.radians(RATE_NOISE_DEG_S)] * 4
        + list(TENSION_NOISE_OF_F_S * np.maximum(plant.F_s, 1.0))
    )
    c = plant.C.copy()
    rows = [i for i in range(12) if np.any(c[i] != 0)]
    c = c[rows]
    v = np.diag(sig[rows] ** 2)
    s = solve_discrete_are(phi.T, c.T, w, v)
    l_sub = phi @ s @ c.T @ np.linalg.inv(c @ s @ c.T + v)
    gain = np.zeros((n, 12))
    gain[:, rows] = l_sub
    return gain, np.linalg.eigvals(phi - gain @ plant.C)


# ---- assembly --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShipMaps:
    """The feedforward as maps of the controller's stored ship signals s (see _ship_maps)."""

    pi: np.ndarray  # (n, 6): x_ref_k = Pi s
    gamma: np.ndarray  # (4, 6): u_ff_k = Gamma s
    poles: np.ndarray  # (2,): the low-pass poles of roll and pitch
    fit: dict[str, Any]  # per axis: the pole, the period scales, the command fit's error


def _robust_scales(settings: DesignSettings) -> tuple[Sequence[float], list[float]]:
    """The ship-period scales the feedforward is fitted over, and their weights (the design
    sea twice)."""
    band = settings.robust_band
    scales = np.linspace(1.0 - band, 1.0 + band, settings.robust_points) if band > 0 else [1.0]
    weights = [2.0 if abs(s - 1.0) < 1e-12 else 1.0 for s in scales]
    return scales, weights


def _periodic_states(
    sp: SampledPlant,
    ship: Mapping[str, float],
    periodic: Callable[[Mapping[str, float]], FeedforwardOptimum],
    scales: Sequence[float],
) -> dict[int, list]:
    """Per axis, at each sea with both periods scaled: (omega, the plant state's and the
    command's periodic phasors per unit angle phasor at step k)."""
    comps = ship_components(ship)
    fits: dict[int, list] = {axis: [] for axis, *_ in comps}
    for s in scales:
        sea = dict(ship)
        for axis, *_ in comps:
            key = ("roll", "pitch")[axis] + "_period"
            sea[key] = float(ship[key]) * s
        opt = periodic(sea)
        for f, (axis, amp, w, phase) in enumerate(ship_components(sea)):
            xu, xd = _sampled_response(sp.plant, sp.phi, sp.gam_u, w, sp.h)
            d = ship_phasor(w)[axis] * amp * np.exp(1j * phase)
            x_per = (xu @ opt.phasors[f] + xd @ d) / d[axis]  # per unit angle phasor at k
            u_per = opt.phasors[f] / d[axis]
            fits[axis].append((w, x_per, u_per))
    return fits


def _fit_axis(
    fits: list, a: float, h: float, weights: Sequence[float], n: int
) -> tuple[np.ndarray, float]:
    """Least squares of one axis's periodic states and commands on its three signals (the
    previous angle, its rate, the low-pass with pole a): coefficients (3, n + 4) and the
    command fit's relative error."""
    basis = []
    for w, _, _ in fits:
        lag = np.exp(-1j * w * h)
        basis.append([lag, 1j * w * lag, (1.0 - a) / (np.exp(1j * w * h) - a)])
    bm = np.array(basis)  # (S, 3)
    wt = np.sqrt(np.array(weights))[:, None]
    lhs = np.vstack([(wt * bm).real, (wt * bm).imag])  # (2S, 3)
    tx = np.array([x for _, x, _ in fits])  # (S, n)
    tu = np.array([u for _, _, u in fits])  # (S, 4)
    rhs = np.hstack([tx, tu]) * wt
    coef = np.linalg.lstsq(lhs, np.vstack([rhs.real, rhs.imag]), rcond=None)[0]  # (3, n+4)
    fitted = bm @ coef[:, n:]
    err = np.abs(fitted - tu).max() / max(np.abs(tu).max(), 1e-300)
    return coef, float(err)


def _ship_maps(
    sp: SampledPlant,
    ship: Mapping[str, float],
    periodic: Callable[[Mapping[str, float]], FeedforwardOptimum],
    settings: DesignSettings,
) -> ShipMaps:
    """The feedforward as maps of the controller's stored ship signals s = (roll, pitch,
    roll_dot, pitch_dot at step k-1; v_roll, v_pitch at k, v a first-order low-pass of the
    angle with its corner at the design frequency): x_ref_k = Pi s (n, 6), u_ff_k = Gamma s
    (4, 6), and the low-pass poles (2,). Fitted by least squares over the seas with both
    periods scaled by 1 +- robust_band (the periodic optimum re-solved at each, the operating
    point kept), so the feedforward follows a sea off the design; the three signals per axis
    give a gain and phase that vary with the frequency."""
    n = sp.phi.shape[0]
    pi = np.zeros((n, 6))
    gam = np.zeros((4, 6))
    poles = np.zeros(2)
    scales, weights = _robust_scales(settings)
    fits = _periodic_states(sp, ship, periodic, scales)
    info = {}
    for axis, _, w0, _ in ship_components(ship):
        a = math.exp(-w0 * sp.h)
        poles[axis] = a
        coef, err = _fit_axis(fits[axis], a, sp.h, weights, n)
        cols = [axis, 2 + axis, 4 + axis]
        pi[:, cols] = coef[:, :n].T
        gam[:, cols] = coef[:, n:].T
        info[("roll", "pitch")[axis]] = {
            "low_pass_pole": a,
            "scales": list(map(float, scales)),
            "command_fit_rel_error": err,
        }
    return ShipMaps(pi, gam, poles, info)


def _mid_step_ship(h: float) -> tuple[np.ndarray, np.ndarray]:
    """The ship input to the plant model over step k, d at mid-step from (w_k, w_prev):
    (6, 4) per w_k and per w_prev."""
    # roll_ddot ~ (roll_dot_k - roll_dot_prev) / h; mid-step: r + r_dot h/2, r_dot + r_ddot h/2
    m_cur = np.zeros((6, 4))  # d_mid per w_k
    m_prev = np.zeros((6, 4))  # d_mid per w_prev
    for a in range(2):
        m_cur[a, a] = 1.0
        m_cur[a, 2 + a] = 0.5 * h
        m_cur[2 + a, 2 + a] = 1.5
        m_prev[2 + a, 2 + a] = -0.5
        m_cur[4 + a, 2 + a] = 1.0 / h
        m_prev[4 + a, 2 + a] = -1.0 / h
    return m_cur, m_prev


def assemble(
    sp: SampledPlant, loop: _Loop, gain_l: np.ndarray, ff: ShipMaps
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ac, Bc (NE inputs: y, then u), Cc of xc = [x_hat (n); z (2); w_prev (4); v (2)]."""
    plant, phi, h = sp.plant, sp.phi, sp.h
    n = phi.shape[0]
    nx = n + 8
    iz, iw, iv = n, n + 2, n + 6
    ac = np.zeros((nx, nx))
    bc = np.zeros((nx, NE))
    cc = np.zeros((NU, nx))
    # output: u - u0 = Gamma s_k - Kx (x_hat - Pi s_k) - Kz z, s_k = (w_prev, v)
    cc[:, :n] = -loop.k_x
    cc[:, iz:iw] = -loop.k_z
    cc[:, iw:] = ff.gamma + loop.k_x @ ff.pi
    m_cur, m_prev = _mid_step_ship(h)
    # x_hat' = Phi x_hat + Gu (u - u0) + Gd d_mid + L (y - y0 - C x_hat)
    ac[:n, :n] = phi - gain_l @ plant.C
    ac[:n, iw:iv] = sp.gam_d @ m_prev
    for i, col in enumerate(PLANT_TO_FMU):
        bc[:n, col] = gain_l[:, i]
    for a, col in enumerate(SHIP_FMU):
        bc[:n, col] += (sp.gam_d @ m_cur)[:, a]
    bc[:n, NY:NE] = sp.gam_u  # the plant's tagline order is u's (a test ties them)
    # integrators: z' = z + h (theta1 - y0), psi1 likewise
    ac[iz:iw, iz:iw] = np.eye(2)
    bc[iz, Y_FMU.index("theta1")] = h
    bc[iz + 1, Y_FMU.index("psi1")] = h
    # previous ship measurement
    for a, col in enumerate(SHIP_FMU):
        bc[iw + a, col] = 1.0
    # low-pass of roll and pitch: v' = a v + (1 - a) angle
    for a in range(2):
        ac[iv + a, iv + a] = ff.poles[a]
        bc[iv + a, SHIP_FMU[a]] = 1.0 - ff.poles[a]
    return ac, bc, cc


@dataclass(frozen=True)
class _Problem:
    """A design's inputs as its phases read them: the plant, the sea, the step, the bands, the
    rules, the angles it acts on and their uncontrolled forced amplitudes (rad)."""

    params: CraneParams
    ship: Mapping[str, float]
    h: float
    F_s: np.ndarray
    delta: np.ndarray
    settings: DesignSettings
    rows: Sequence[int]
    unc: np.ndarray


@dataclass(frozen=True)
class _Parts:
    """What the design's phases made of a _Problem, for the parameters and the report."""

    u_op: np.ndarray  # the operating point's tensions u0
    sp: SampledPlant  # the plant linearised there
    opt: FeedforwardOptimum  # the periodic feedforward at the design sea
    loop: _Loop
    est_poles: np.ndarray
    ff: ShipMaps
    law: tuple[np.ndarray, np.ndarray, np.ndarray]  # Ac, Bc, Cc


def _check_inputs(ship: Mapping[str, float], F_s: np.ndarray, delta: np.ndarray) -> None:
    """DesignError for a calm sea or a band that reaches a slack line."""
    if not ship_components(ship):
        raise DesignError("calm sea: the feedforward needs a roll or a pitch amplitude > 0")
    if np.any(F_s - delta <= 0):
        raise DesignError(f"bands F_s - delta must stay > 0 (no slack line): {F_s - delta}")


def _sampled_at(pb: _Problem, u_op: np.ndarray) -> SampledPlant:
    """The plant linearised at the tensions u_op, the scenario's bands kept, sampled at h."""
    return sample(_bands(linearize(pb.params, u_op, pb.delta), pb.F_s, pb.delta), pb.h)


def _operating_point(pb: _Problem) -> np.ndarray:
    """Step 1: the DC tensions u0, by fixed-point passes from F_s (linearise, optimise the DC
    change jointly with the feedforward, repeat)."""
    u_op = pb.F_s.copy()
    for _ in range(pb.settings.passes):
        opt = optimise_periodic(_sampled_at(pb, u_op), pb.ship, pb.unc, pb.rows, pb.settings)
        u_op = u_op + opt.dc
    return u_op


def _parts(pb: _Problem, u_op: np.ndarray) -> _Parts:
    """Steps 2 to 5 about the operating point u_op, and the law's matrices."""
    sp = _sampled_at(pb, u_op)
    h, unc, rows, settings = pb.h, pb.unc, pb.rows, pb.settings
    opt = optimise_periodic(sp, pb.ship, unc, rows, settings, fixed_dc=True)
    loop = regulator(sp.plant, sp.phi, sp.gam_u, h, unc, rows, settings)
    gain_l, est_poles = estimator(sp.plant, sp.phi, h, settings)
    ff = _ship_maps(
        sp,
        pb.ship,
        lambda sea: optimise_periodic(sp, sea, unc, rows, settings, fixed_dc=True),
        settings,
    )
    mats = assemble(sp, loop, gain_l, ff)
    return _Parts(u_op, sp, opt, loop, est_poles, ff, mats)


def _flat_params(pb: _Problem, parts: _Parts) -> dict[str, float]:
    """The positioner's parameters: step, nx, bands, operating point and the nonzero entries
    of Ac, Bc, Cc, flat and 1-based."""
    ac, bc, cc = parts.law
    nx = ac.shape[0]
    y0 = np.zeros(NY)
    for i, col in enumerate(PLANT_TO_FMU):
        y0[col] = parts.sp.plant.y0[i]
    out: dict[str, float] = {"sample_time": float(pb.h), "nx": float(nx)}
    for j in range(NU):
        out[F_S_FMU[j]] = float(pb.F_s[j])
        out[DELTA_FMU[j]] = float(pb.delta[j])
        out[f"u0[{j + 1}]"] = float(parts.u_op[j])
    for i in range(NY):
        out[f"y0[{i + 1}]"] = float(y0[i])
    for i in range(nx):
        for k in range(nx):
            if ac[i, k] != 0.0:
                out[f"Ac[{i + 1},{k + 1}]"] = float(ac[i, k])
        for k in range(NE):
            if bc[i, k] != 0.0:
                out[f"Bc[{i + 1},{k + 1}]"] = float(bc[i, k])
    for j in range(NU):
        for k in range(nx):
            if cc[j, k] != 0.0:
                out[f"Cc[{j + 1},{k + 1}]"] = float(cc[j, k])
    return out


def _feedforward_info(pb: _Problem, parts: _Parts) -> dict[str, Any]:
    """design.json `feedforward`: the fit, the command phasors, the predicted reductions."""
    opt, unc, rows = parts.opt, pb.unc, pb.rows
    return {
        "fit": parts.ff.fit,
        "phasors_N": [
            {
                "axis": ("roll", "pitch")[a],
                "omega_rad_s": w,
                "abs": np.abs(u).tolist(),
                "arg_rad": np.angle(u).tolist(),
            }
            for (a, _, w, _), u in zip(ship_components(pb.ship), opt.phasors, strict=True)
        ],
        "predicted_amplitude_deg": np.degrees(opt.amplitudes).tolist(),
        "predicted_reduction": [float(1 - opt.amplitudes[r] / unc[r]) for r in rows],
        "predicted_average_reduction": float(
            np.mean([1 - opt.amplitudes[r] / unc[r] for r in rows])
        ),
        "band_used_N": (np.abs(parts.u_op - pb.F_s) + sum(np.abs(u) for u in opt.phasors)).tolist(),
    }


def _lqr_info(pb: _Problem, parts: _Parts) -> dict[str, Any]:
    """design.json `lqr`: rho, the weights by the rule, the closed loop's poles."""
    sp, loop, unc, params = parts.sp, parts.loop, pb.unc, pb.params
    phi, h = sp.phi, sp.h
    closed = np.linalg.eigvals(
        np.block([[phi, np.zeros((phi.shape[0], 2))], [h * sp.plant.C[:2], np.eye(2)]])
        - np.vstack([sp.gam_u, np.zeros((2, 4))]) @ np.hstack([loop.k_x, loop.k_z])
    )
    return {
        "rho": loop.rho,
        "weights": {
            "angle_per_rad2": {ANGLES[r]: float(1.0 / unc[r] ** 2) for r in pb.rows},
            "rate_factor": "0.1 / omega_n^2 of the angle weight",
            "omega_n_rad_s": math.sqrt(params.gravity / params.hoist.length),
            "integral_per_rad2_s2": {
                ANGLES[k]: float(pb.settings.integral_weight / unc[k] ** 2) for k in range(2)
            },
            "command_per_N2": (loop.rho / pb.delta**2).tolist(),
        },
        "closed_loop_poles": _poles(closed, h),
        "least_damping_visible": loop.least_damping,
        "damping_goal": loop.damping_goal,
    }


def _kalman_info(pb: _Problem, parts: _Parts) -> dict[str, Any]:
    """design.json `kalman`: the noise model and the estimator's poles."""
    params, h = pb.params, pb.h
    return {
        "process_noise": {
            "generalized_acceleration_rad_s2": pb.settings.process_noise
            * params.gravity
            / params.hoist.length,
            "winch_tension_N": (WINCH_NOISE_OF_DELTA * pb.delta).tolist(),
        },
        "measurement_noise": {
            "angle_deg": ANGLE_NOISE_DEG,
            "rate_deg_s": RATE_NOISE_DEG_S,
            "tension_N": (TENSION_NOISE_OF_F_S * np.maximum(pb.F_s, 1.0)).tolist(),
        },
        "poles": _poles(parts.est_poles, h),
        "least_damping": _min_damping(parts.est_poles, h),
    }


def _design_info(pb: _Problem, parts: _Parts) -> dict[str, Any]:
    """design.json: the rules, the states, the operating point and each step's report."""
    plant, nx = parts.sp.plant, parts.law[0].shape[0]
    return {
        "settings": asdict(pb.settings),
        "step_s": pb.h,
        "nx": nx,
        "states": list(plant.x_names)
        + ["int_theta1", "int_psi1"]
        + [f"prev_{Y_FMU[c]}" for c in SHIP_FMU]
        + ["lowpass_roll", "lowpass_pitch"],
        "angles": [ANGLES[r] for r in pb.rows],
        "F_s": pb.F_s.tolist(),
        "delta": pb.delta.tolist(),
        "u0": parts.u_op.tolist(),
        "y0_deg": np.degrees(plant.y0[:4]).tolist(),
        "pretension_offset_deg": np.degrees(linearize(pb.params, pb.F_s, pb.delta).y0[:4]).tolist(),
        "uncontrolled_forced_amplitude_deg": np.degrees(pb.unc).tolist(),
        "feedforward": _feedforward_info(pb, parts),
        "lqr": _lqr_info(pb, parts),
        "kalman": _kalman_info(pb, parts),
        "open_loop_poles": _poles(np.linalg.eigvals(parts.sp.phi), pb.h),
    }


def design(
    params: CraneParams,
    ship: Mapping[str, float],
    h: float,
    F_s: Sequence[float],
    delta: Sequence[float],
    settings: DesignSettings | None = None,
) -> Design:
    """The positioner for `params` under the regular sea `ship` at step h, bands F_s +- delta.

    Phases: the inputs checked; the uncontrolled forced amplitudes; the operating point (step
    1); the plant, feedforward, regulator and estimator about it (steps 2 to 5) and the law's
    matrices; the flat parameters and the report."""
    settings = settings or DesignSettings()
    F_s = np.asarray(F_s, dtype=float)
    delta = np.asarray(delta, dtype=float)
    _check_inputs(ship, F_s, delta)
    rows = _angle_rows(params)
    unc = forced_amplitudes(linearize(params, np.zeros(4), delta), ship)
    pb = _Problem(params, ship, h, F_s, delta, settings, rows, unc)
    parts = _parts(pb, _operating_point(pb))
    nx = parts.law[0].shape[0]
    if nx > NX_MAX:
        raise DesignError(f"{nx} controller states, the positioner holds {NX_MAX}")
    return Design(params=_flat_params(pb, parts), info=_design_info(pb, parts))


@dataclass(frozen=True)
class OperatingPoint:
    """What the MPC design (mpc_design.py) shares with this one: step 1's operating point, the
    plant sampled there, the angles acted on, their uncontrolled forced amplitudes (rad) and
    the periodic optimum's amplitudes there (rad, design.py step 3)."""

    u_op: np.ndarray
    sp: SampledPlant
    rows: Sequence[int]
    unc: np.ndarray
    amplitudes: np.ndarray


def operating_point(
    params: CraneParams,
    ship: Mapping[str, float],
    h: float,
    F_s: Sequence[float],
    delta: Sequence[float],
    settings: DesignSettings | None = None,
) -> OperatingPoint:
    """Step 1 (and step 3's optimum) of the positioner's design for another design to build
    on; DesignError for a calm sea or a band reaching a slack line."""
    settings = settings or DesignSettings()
    F_s = np.asarray(F_s, dtype=float)
    delta = np.asarray(delta, dtype=float)
    _check_inputs(ship, F_s, delta)
    rows = _angle_rows(params)
    unc = forced_amplitudes(linearize(params, np.zeros(4), delta), ship)
    pb = _Problem(params, ship, h, F_s, delta, settings, rows, unc)
    u_op = _operating_point(pb)
    sp = _sampled_at(pb, u_op)
    opt = optimise_periodic(sp, ship, unc, rows, settings, fixed_dc=True)
    return OperatingPoint(u_op, sp, rows, unc, opt.amplitudes)


def ship_signal(ship: Mapping[str, float]) -> Callable[[float], np.ndarray]:
    """d(t) of the regular sea `ship` (see _ship_signal), for other closed-loop checks."""
    return _ship_signal(ship)


def _bands(plant: LinearPlant, F_s: np.ndarray, delta: np.ndarray) -> LinearPlant:
    """The plant linearised at other tensions than F_s, with the scenario's bands restored."""
    import dataclasses

    return dataclasses.replace(plant, F_s=F_s.copy(), delta=delta.copy())


def _poles(eig: np.ndarray, h: float) -> list[dict[str, float]]:
    """Discrete poles as continuous frequency (Hz) and damping ratio, sorted by frequency."""
    s = np.log(eig.astype(complex)) / h
    out = []
    for z in sorted(s, key=lambda v: (abs(v), v.imag)):
        if z.imag < -1e-9:
            continue
        mag = abs(z)
        out.append(
            {
                "freq_hz": float(mag / (2 * math.pi)),
                "damping": float(-z.real / mag) if mag > 0 else 1.0,
            }
        )
    return out


# ---- the design's own evaluation on the discrete linear model ------------------------------


def _ship_signal(ship: Mapping[str, float]) -> Callable[[float], np.ndarray]:
    """d(t): roll, pitch, their rates and their accelerations of the regular sea `ship`."""
    comps = ship_components(ship)

    def ship_at(tt: float) -> np.ndarray:
        d = np.zeros(6)
        for axis, amp, w, ph in comps:
            d[axis] = amp * math.sin(w * tt + ph)
            d[2 + axis] = amp * w * math.cos(w * tt + ph)
            d[4 + axis] = -amp * w * w * math.sin(w * tt + ph)
        return d

    return ship_at


def _closed_loop(
    sp: SampledPlant,
    law: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    bands: tuple[np.ndarray, np.ndarray, np.ndarray],
    ship: Mapping[str, float],
    t: np.ndarray,
    taglines: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The plant sp and the law (Ac, Bc, Cc, y0) stepped over the instants t from the vertical
    start, bands = (F_s, delta, u0): the angles (rad) and the clamped commands at each t."""
    ac, bc, cc, y0 = law
    F_s, delta, u0 = bands
    plant, phi, gam_u, gam_d, h = sp.plant, sp.phi, sp.gam_u, sp.gam_d, sp.h
    n = phi.shape[0]
    nq = (n - 4) // 2
    steps = t.size - 1
    # start: vertical, at rest in the crane frame, winches at F_s (0 detached)
    x = np.zeros(n)
    x[:nq] = -plant.q0
    x[2 * nq :] = (F_s if taglines else np.zeros(4)) - u0
    xc = np.zeros(ac.shape[0])
    ship_at = _ship_signal(ship)
    ys = np.zeros((steps + 1, 4))
    us = np.zeros((steps + 1, 4))
    lo, hi = F_s - delta, F_s + delta
    for k in range(steps + 1):
        d = ship_at(t[k])
        y = plant.C @ x + plant.y0
        ys[k] = y[:4]
        if taglines:
            u = np.clip(u0 + cc @ xc, lo, hi)
        else:
            u = np.zeros(4)
        us[k] = u
        if k == steps:
            break
        meas = np.zeros(NY)
        meas[list(PLANT_TO_FMU)] = y
        meas[list(SHIP_FMU)] = d[:4]
        xc = ac @ xc + bc @ np.concatenate([meas - y0, u - u0])
        x = phi @ x + gam_u @ (u - u0) + gam_d @ ship_at(t[k] + 0.5 * h)
    return ys, us


def simulate(
    design_: Design,
    params: CraneParams,
    ship: Mapping[str, float],
    h: float,
    stop: float = 120.0,
    window: float = 60.0,
    taglines: bool = True,
) -> dict[str, Any]:
    """The discrete linear plant (linearised at the design's u0) in closed loop with the
    positioner law, clamp included, from the vertical start at tensions F_s that `mtaps run`
    uses; per angle half p-p, mean, peak (deg) over the last `window` s and band-edge
    fractions. taglines=False: the uncontrolled run (taglines detached)."""
    p = design_.params
    F_s = np.array([p[name] for name in F_S_FMU])
    delta = np.array([p[name] for name in DELTA_FMU])
    u0 = np.array([p[f"u0[{j}]"] for j in range(1, NU + 1)]) if taglines else np.zeros(NU)
    sp = sample(linearize(params, u0, delta), h)
    t = np.arange(round(stop / h) + 1) * h
    ys, us = _closed_loop(sp, matrices(p), (F_s, delta, u0), ship, t, taglines)
    lo, hi = F_s - delta, F_s + delta
    w = t >= t[-1] - window - 1e-9
    yw = np.degrees(ys[w])
    edge = np.mean((us[w] <= lo + 1e-9) | (us[w] >= hi - 1e-9), axis=0) if taglines else np.zeros(4)
    return {
        "amplitude_deg": (0.5 * (yw.max(0) - yw.min(0))).tolist(),
        "mean_deg": yw.mean(0).tolist(),
        "max_abs_deg": np.abs(yw).max(0).tolist(),
        "band_edge_fraction": edge.tolist(),
    }


def matrices(p: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ac, Bc, Cc (nx used) and y0 (NY) from flat positioner parameters."""
    nx = int(p["nx"])
    ac, bc, cc = np.zeros((nx, nx)), np.zeros((nx, NE)), np.zeros((NU, nx))
    for key, value in p.items():
        if "[" not in key:
            continue
        name, idx = key[:-1].split("[")
        ij = [int(v) - 1 for v in idx.split(",")]
        if name == "Ac":
            ac[ij[0], ij[1]] = value
        elif name == "Bc":
            bc[ij[0], ij[1]] = value
        elif name == "Cc":
            cc[ij[0], ij[1]] = value
    y0 = np.array([p.get(f"y0[{i}]", 0.0) for i in range(1, NY + 1)])
    return ac, bc, cc, y0


# ---- files ----------------------------------------------------------------------------------


def params_toml(params: Mapping[str, float], header: str) -> str:
    """Flat "name" = value TOML (repr floats: reading it back gives the same numbers)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for key, value in params.items():
        if key == "nx":
            lines.append(f'"{key}" = {int(value)}')
        else:
            lines.append(f'"{key}" = {float(value)!r}')
    return "\n".join(lines) + "\n"


def write_design(d: Design, out: Path, header: str) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    toml = out / "controller_params.toml"
    toml.write_text(params_toml(d.params, header))
    js = out / "design.json"
    js.write_text(json.dumps(d.info, indent=2))
    return toml, js
