"""MtapsMpc's design (`mtaps design-controller SCENARIO --mpc`): the FMU's matrices for a scenario.

1. **Operating point**: the positioner's (orchestrator/control/design.py step 1): DC tensions u0
   that put theta1, psi1 within `offset_tolerance_deg` of 0 with the least band spent, found
   jointly with the periodic optimum; the plant is linearised there.
2. **Prediction model** (mpc_model.py): that plant with the ship as two harmonic oscillators
   at the design sea's roll and pitch frequencies and an output disturbance on theta1, psi1,
   zero-order hold at the scenario's step h.
3. **Estimator**: a steady-state Kalman predictor (scipy DARE) on the whole measurement, the
   IMU included (so the oscillators lock onto the measured ship motion: the ship is predicted
   from the IMU alone); the same noise model as the positioner's, plus the oscillators' and
   the offsets' random walks (MpcSettings).
4. **QP** (mpc_qp.py): horizon `horizon_periods` periods of the plant's slowest swing mode
   (the rig's beam-and-hook mode: 2.6 s; the full-scale crane's: 4.4 s), `blocks` blocks (a
   first block of one step, the rest even); cost per step on the angles by 1 / (uncontrolled
   forced amplitude)^2 (moved toward 1 / (unc x the periodic optimum's amplitude) by
   `amplitude_weighting`) and their rates by `rate_factor` / omega_n^2 of that, commands by
   `rho` / delta^2, moves by `move_weight` / delta^2, terminal cost the plant's LQR cost-to-go
   for those weights (DARE); the bands as hard bounds and the winch's
   rate limit times its time constant as the largest move (du_max).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.linalg import solve_discrete_are

from exudyn_model.params import CraneParams
from fmus.spec import packaged_spec
from orchestrator.control import design as pos
from orchestrator.control.mpc_model import (
    IMU_Y,
    NU,
    NY,
    OFFSET_Y,
    PLANT_TO_Y,
    PredictionModel,
    prediction_model,
)
from orchestrator.control.mpc_qp import CondensedQP, Weights, block_lengths, condense

_MPC = packaged_spec("mpc")
NX_MAX = _MPC.array("x").shape[0]
NB_MAX = _MPC.array("block_len").shape[0]
F_S_MPC = _MPC.vector("F_s")
DELTA_MPC = _MPC.vector("delta")


@dataclass(frozen=True)
class MpcSettings:
    """The MPC design's stated rules (see the module docstring)."""

    #: the horizon in periods of the plant's slowest oscillatory mode (open loop, at the
    #: operating point); not the hoist pendulum's 2 pi sqrt(L1 / g), which is the faster one at
    #: full scale (2.0 s against 4.4 s)
    horizon_periods: float = 1.5
    #: decision blocks (4 commands each)
    blocks: int = 16
    #: rate weight: this times the angle's weight / omega_n^2
    rate_factor: float = 3.0
    #: command weight rho: per step rho / delta_j^2 on (u_j - u0_j)^2. 0.1: on the rig's linear
    #: model 1e-3 / 0.01 / 0.1 / 1 gave 58.2 / 58.3 / 58.0 / 55.1 %, but on the Exudyn crane
    #: at full scale (sea state 4) 1e-3 made the out-of-plane swing worse than uncontrolled
    #: (-2 % average) where 0.1 gave 53.6 %: dynamics the linear model lacks punish a hard law
    rho: float = 0.1
    #: move weight per block switch: move_weight / delta_j^2
    move_weight: float = 1.0e-3
    #: weight of the integrals of theta1, psi1 relative to the angle weight, per s^2 (the
    #: positioner's integral_weight)
    integral_weight: float = 0.05
    #: oscillator process noise: per step, this times the axis amplitude omega^2 h on the rate;
    #: large enough that the oscillators follow a sea +-10 % off the design periods (to them a
    #: frequency error is a phase drift): on the linear model 0.02 lost 8 points there, 0.2 to
    #: 1.0 lose 0-4 and nothing at the design sea
    ship_noise: float = 0.5
    #: random walk of the theta1/psi1 output disturbance per step, rad
    offset_noise: float = 1.0e-5
    #: the angle weights 1 / (unc * (unc^(1-a) A^a)) with A the periodic LP optimum's amplitude
    #: (design.py step 3): a = 0 weighs by 1 / unc^2; a = 1 is one reweighting step from the
    #: quadratic cost toward the metric's sum of amplitudes / unc (an angle the bands can nearly
    #: cancel gets the weight to finish it). On the rig's linear model 0 / 0.5 / 1 gave 56.9 /
    #: 58.5 / 58.3 % at the design sea and 53.2 / 55.1 / 54.8 % at periods x 1.1
    amplitude_weighting: float = 0.5
    #: DAQP's iteration cap per step
    iter_limit: int = 200
    #: static theta1/psi1 offset the operating point may keep, deg (as the positioner's)
    offset_tolerance_deg: float = 0.25


@dataclass
class MpcDesign:
    """An MPC design: the FMU parameters and what it was made of."""

    params: dict[str, float]
    info: dict[str, Any]
    model: PredictionModel
    qp: CondensedQP


def kalman(
    model: PredictionModel, plant: Any, ship: Mapping[str, float], settings: MpcSettings
) -> np.ndarray:
    """Steady-state Kalman predictor gain L (nx, NY): x+ = A x + B u + L (y - C x) on the
    estimated states (the integrals' rows are 0: they are accumulated, not estimated)."""
    n, nx, h = model.n_plant, model.n_est, model.h
    nq = (n - 4) // 2
    p = plant.params
    acc = pos.DesignSettings().process_noise * p.gravity / p.hoist.length
    w = np.zeros((nx, nx))
    for i in range(nq):
        w[nq + i, nq + i] = (acc * h) ** 2
    for j in range(4):
        w[2 * nq + j, 2 * nq + j] = (pos.WINCH_NOISE_OF_DELTA * plant.delta[j]) ** 2
    for axis, name in enumerate(("roll", "pitch")):
        om = model.omegas[axis]
        amp = max(float(ship.get(f"{name}_amplitude", 0.0)), math.radians(1.0))
        i = model.i_ship + 2 * axis
        w[i + 1, i + 1] = (settings.ship_noise * amp * om * om * h) ** 2
    for k in range(2):
        w[model.i_offset + k, model.i_offset + k] = settings.offset_noise**2
    w += 1e-14 * np.eye(nx)
    ang, rate = math.radians(pos.ANGLE_NOISE_DEG), math.radians(pos.RATE_NOISE_DEG_S)
    sig = np.zeros(NY)
    for i, row in enumerate(PLANT_TO_Y):
        sig[row] = ang if i < 4 else (rate if i < 8 else 0.0)
    for i, row in enumerate(PLANT_TO_Y[8:]):
        sig[row] = pos.TENSION_NOISE_OF_F_S * max(float(plant.F_s[i]), 1.0)
    for k, row in enumerate(IMU_Y):
        sig[row] = ang if k < 2 else rate
    rows = [i for i in range(NY) if np.any(model.C[i] != 0)]
    c = model.C[rows, :nx]
    a = model.A[:nx, :nx]
    v = np.diag(sig[rows] ** 2)
    s = solve_discrete_are(a.T, c.T, w, v)
    gain = np.zeros((model.nx, NY))
    gain[:nx, rows] = a @ s @ c.T @ np.linalg.inv(c @ s @ c.T + v)
    return gain


def weights(
    model: PredictionModel,
    plant: Any,
    unc: np.ndarray,
    rows: Sequence[int],
    settings: MpcSettings,
    amp: np.ndarray | None = None,
) -> Weights:
    """The cost's weights by the rules of the module docstring (amp: the periodic optimum's
    amplitudes per angle, for amplitude_weighting)."""
    p = plant.params
    omega_n = math.sqrt(p.gravity / p.hoist.length)
    angle_rows = [PLANT_TO_Y[r] for r in rows]
    rate_rows = [PLANT_TO_Y[4 + r] for r in rows]
    cz = np.vstack([model.C[angle_rows + rate_rows], np.eye(model.nx)[model.i_int :]])
    a = settings.amplitude_weighting
    ref = unc if amp is None else np.maximum(amp, 0.02 * unc)
    qd = [1.0 / (unc[r] * unc[r] ** (1 - a) * ref[r] ** a) for r in rows]
    qi = [settings.integral_weight / unc[k] ** 2 for k in range(2)]
    q = np.diag(qd + [settings.rate_factor * v / omega_n**2 for v in qd] + qi)
    r = settings.rho * np.diag(1.0 / plant.delta**2)
    s = settings.move_weight * np.diag(1.0 / plant.delta**2)
    # terminal: the LQR cost-to-go of the plant with the integrals (not the ship or offsets)
    keep = [*range(model.n_plant), model.i_int, model.i_int + 1]
    qx = cz[:, keep].T @ q @ cz[:, keep]
    qx += 1e-9 * np.trace(qx) / len(keep) * np.eye(len(keep))
    p_sub = solve_discrete_are(model.A[np.ix_(keep, keep)], model.B[keep], qx, r)
    p_term = np.zeros((model.nx, model.nx))
    p_term[np.ix_(keep, keep)] = p_sub
    return Weights(cz, q, r, s, p_term)


def slowest_period(plant: Any) -> float:
    """The longest period of the plant's oscillatory modes (|Im s| > 0.05 rad/s), s."""
    eig = np.linalg.eigvals(plant.A)
    osc = np.abs(eig.imag[np.abs(eig.imag) > 0.05])
    if osc.size == 0:
        raise pos.DesignError("the plant has no oscillatory mode to set the horizon by")
    return float(2 * math.pi / osc.min())


def horizon_steps(plant: Any, h: float, settings: MpcSettings) -> int:
    """The horizon in steps: horizon_periods periods of the slowest swing mode."""
    return max(settings.blocks, math.ceil(settings.horizon_periods * slowest_period(plant) / h))


def _check(settings: MpcSettings, nx: int) -> None:
    """DesignError for settings MtapsMpc cannot hold or that make no design."""
    positive = (
        "horizon_periods",
        "rate_factor",
        "rho",
        "move_weight",
        "ship_noise",
        "offset_noise",
        "integral_weight",
        "offset_tolerance_deg",
    )
    for name in positive:
        value = getattr(settings, name)
        if not (math.isfinite(value) and value >= 0):
            raise pos.DesignError(f"{name} = {value}: must be a finite number >= 0")
    if not settings.rho > 0 or not settings.horizon_periods > 0:
        raise pos.DesignError("rho and horizon_periods must be > 0")
    if not 2 <= settings.blocks <= NB_MAX:
        raise pos.DesignError(f"blocks = {settings.blocks}: MtapsMpc holds 2..{NB_MAX}")
    if nx > NX_MAX:
        raise pos.DesignError(f"{nx} estimator states, MtapsMpc holds {NX_MAX}")
    if not 1 <= settings.iter_limit <= 10000:
        raise pos.DesignError(f"iter_limit = {settings.iter_limit}: must be in 1..10000")


def mpc_design(
    params: CraneParams,
    ship: Mapping[str, float],
    h: float,
    F_s: Sequence[float],
    delta: Sequence[float],
    settings: MpcSettings | None = None,
) -> MpcDesign:
    """MtapsMpc for `params` under the regular sea `ship` at step h, bands F_s +- delta."""
    settings = settings or MpcSettings()
    F_s = np.asarray(F_s, dtype=float)
    delta = np.asarray(delta, dtype=float)
    ds = pos.DesignSettings(offset_tolerance_deg=settings.offset_tolerance_deg)
    op = pos.operating_point(params, ship, h, F_s, delta, ds)
    u_op, rows, unc, plant = op.u_op, op.rows, op.unc, op.sp.plant
    amp = op.amplitudes if settings.amplitude_weighting > 0 else None
    omegas = tuple(2 * math.pi / float(ship[f"{a}_period"]) for a in ("roll", "pitch"))
    model = prediction_model(plant, omegas, h)
    _check(settings, model.nx)
    try:
        gain = kalman(model, plant, ship, settings)
        w = weights(model, plant, unc, rows, settings, amp)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise pos.DesignError(f"the Riccati equations have no solution here ({exc})") from exc
    lengths = block_lengths(horizon_steps(plant, h, settings), settings.blocks)
    qp = condense(model.A, model.B, w, lengths)
    y0 = np.zeros(NY)
    for i, row in enumerate(PLANT_TO_Y):
        y0[row] = plant.y0[i]
    flat = flat_params(model, gain, qp, (F_s, delta, u_op, y0), params, settings)
    info = {
        "settings": asdict(settings),
        "step_s": h,
        "nx": model.nx,
        "states": list(model.x_names),
        "angles": [pos.ANGLES[r] for r in rows],
        "block_lengths": list(lengths),
        "horizon_s": sum(lengths) * h,
        "u0": u_op.tolist(),
        "y0_deg": np.degrees(plant.y0[:4]).tolist(),
        "uncontrolled_forced_amplitude_deg": np.degrees(unc).tolist(),
        "du_max_N": flat["du_max"],
        "estimator_spectral_radius": float(
            max(abs(np.linalg.eigvals((model.A - gain @ model.C)[: model.n_est, : model.n_est])))
        ),
        "offset_rows": [list(OFFSET_Y)],
    }
    return MpcDesign(flat, info, model, qp)


def flat_params(
    model: PredictionModel,
    gain: np.ndarray,
    qp: CondensedQP,
    point: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    params: CraneParams,
    settings: MpcSettings,
) -> dict[str, float]:
    """MtapsMpc's parameters: step, sizes, bands, operating point, du_max, and the entries of
    Ae, Be, H, F, G within the sizes in use, flat and 1-based."""
    F_s, delta, u_op, y0 = point
    nx, nb = model.nx, len(qp.lengths)
    out: dict[str, float] = {
        "sample_time": float(model.h),
        "nx": float(nx),
        "nb": float(nb),
        "iter_limit": float(settings.iter_limit),
        "du_max": float(params.winch.rate_limit * params.winch.time_constant),
    }
    for b, n_steps in enumerate(qp.lengths):
        out[f"block_len[{b + 1}]"] = float(n_steps)
    for j in range(NU):
        out[F_S_MPC[j]] = float(F_s[j])
        out[DELTA_MPC[j]] = float(delta[j])
        out[f"u0[{j + 1}]"] = float(u_op[j])
    for i in range(NY):
        out[f"y0[{i + 1}]"] = float(y0[i])
    ae = model.A - gain @ model.C  # the integrals' rows: z + h (y - y0) through Be
    be = np.hstack([gain, model.B])
    for k, row in enumerate(OFFSET_Y):
        i = model.i_int + k
        ae[i] = 0.0
        ae[i, i] = 1.0
        be[i, row] = model.h
    # every entry within the sizes in use, zeros too: a design file is then whole on its own
    # (the scenario reader fills the positioner's left-out matrix entries with 0, not these)
    for name, mat in (("Ae", ae), ("Be", be), ("H", qp.H), ("F", qp.F), ("G", qp.G)):
        for (i, k), v in np.ndenumerate(mat):
            out[f"{name}[{i + 1},{k + 1}]"] = float(v)
    return out


def matrices(p: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Ae, Be, H, F, G (the sizes in use), y0, u0, block lengths from flat MPC parameters."""
    nx, nb = int(p["nx"]), int(p["nb"])
    nd = NU * nb
    out = {
        "Ae": np.zeros((nx, nx)),
        "Be": np.zeros((nx, NY + NU)),
        "H": np.zeros((nd, nd)),
        "F": np.zeros((nd, nx)),
        "G": np.zeros((nd, NU)),
    }
    for key, value in p.items():
        name, _, idx = key.partition("[")
        if name in out and idx:
            i, k = (int(v) - 1 for v in idx[:-1].split(","))
            out[name][i, k] = value
    out["y0"] = np.array([p.get(f"y0[{i}]", 0.0) for i in range(1, NY + 1)])
    out["u0"] = np.array([p.get(f"u0[{j}]", 0.0) for j in range(1, NU + 1)])
    out["block_len"] = np.array([int(p[f"block_len[{b}]"]) for b in range(1, nb + 1)])
    return out
