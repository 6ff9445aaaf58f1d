"""The MPC's prediction model: the linear plant with the ship as a harmonic exosystem.

The state x = [plant (n); roll oscillator (r, r_dot); pitch oscillator (p, p_dot); output
disturbance of theta1, psi1 (2); integrals of the measured theta1, psi1 (2)]. The ship's drive d
= (roll, pitch, roll_dot, pitch_dot, roll_ddot, pitch_ddot) is linear in the oscillators (r_ddot
= -omega^2 r), so the zero-order hold of the augmented continuous system (command held over a
step) predicts a regular sea exactly from the IMU alone: the oscillators are estimated from the
measured roll, pitch and their rates, nothing from the future. The output disturbance (a random
walk added to the measured theta1, psi1) absorbs the static mismatch between the Exudyn plant
and this model, so the offsets the MPC regulates are the measured ones. The integrals (of the
measured angle minus y0, z+ = z + h (theta1 - y0)) are not estimated but accumulated from the
measurement; weighted in the cost they hold the mean offset at the operating point's where the
bands allow (the quadratic cost alone trades a mean offset for swing: 1.1 deg of theta1 on the
rig).

The measurement y is the MPC FMU's (fmus/mpc/variables.toml [[vectors]] y, the positioner's
order): the plant's outputs by name, then the IMU rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from exudyn_model.linear import Y_NAMES, LinearPlant
from fmus.spec import packaged_spec

_MPC = packaged_spec("mpc")
#: the MPC's measurement y and commands u, in the order its C code indexes them
Y_MPC = _MPC.vector("y")
U_MPC = _MPC.vector("u")
NY, NU = len(Y_MPC), len(U_MPC)
#: plant output rows (linear.Y_NAMES) -> positions in y
PLANT_TO_Y = tuple(Y_MPC.index(name) for name in Y_NAMES)
#: the IMU rows of y: roll, pitch, roll_dot, pitch_dot
IMU_Y = tuple(Y_MPC.index(name) for name in ("roll", "pitch", "roll_dot", "pitch_dot"))
#: the angles the output disturbance acts on (theta1, psi1: the positioning target)
OFFSET_Y = tuple(Y_MPC.index(name) for name in ("theta1", "psi1"))


@dataclass(frozen=True)
class PredictionModel:
    """x+ = A x + B (u - u0), y - y0 = C x, sampled at h (discrete, the augmented state)."""

    A: np.ndarray  # (nx, nx)
    B: np.ndarray  # (nx, 4)
    C: np.ndarray  # (NY, nx)
    h: float
    n_plant: int
    omegas: tuple[float, float]  # roll and pitch oscillator frequencies, rad/s
    x_names: tuple[str, ...]

    @property
    def nx(self) -> int:
        return self.A.shape[0]

    @property
    def i_ship(self) -> int:
        """Index of the first oscillator state (roll r, r_dot, pitch p, p_dot follow)."""
        return self.n_plant

    @property
    def i_offset(self) -> int:
        """Index of the theta1 output disturbance (psi1's follows)."""
        return self.n_plant + 4

    @property
    def i_int(self) -> int:
        """Index of the integral of theta1 (psi1's follows): the last two states."""
        return self.n_plant + 6

    @property
    def n_est(self) -> int:
        """The states the Kalman predictor estimates (all but the integrals)."""
        return self.n_plant + 6


def ship_drive_map(omegas: tuple[float, float]) -> np.ndarray:
    """(6, 4): the linear model's ship input d from the oscillator states (r, r_dot, p, p_dot)."""
    md = np.zeros((6, 4))
    for axis, w in enumerate(omegas):
        md[axis, 2 * axis] = 1.0  # angle
        md[2 + axis, 2 * axis + 1] = 1.0  # rate
        md[4 + axis, 2 * axis] = -w * w  # acceleration of a harmonic
    return md


def _oscillators(omegas: tuple[float, float]) -> np.ndarray:
    """(4, 4) continuous dynamics of the two harmonic oscillators."""
    a = np.zeros((4, 4))
    for axis, w in enumerate(omegas):
        a[2 * axis, 2 * axis + 1] = 1.0
        a[2 * axis + 1, 2 * axis] = -w * w
    return a


def prediction_model(plant: LinearPlant, omegas: tuple[float, float], h: float) -> PredictionModel:
    """The augmented model of the module docstring, zero-order hold at h."""
    if not all(w > 0 and math.isfinite(w) for w in omegas):
        raise ValueError(f"oscillator frequencies must be > 0 rad/s, got {omegas}")
    if np.any(plant.D_u != 0):
        raise ValueError("the plant has a direct feedthrough of the command: not modelled")
    n = plant.A.shape[0]
    nx = n + 6  # before the integrals
    md = ship_drive_map(omegas)
    ac = np.zeros((nx, nx))
    ac[:n, :n] = plant.A
    ac[:n, n : n + 4] = plant.E @ md
    ac[n : n + 4, n : n + 4] = _oscillators(omegas)
    bc = np.zeros((nx, NU))
    bc[:n] = plant.B
    big = np.zeros((nx + NU, nx + NU))
    big[:nx, :nx] = ac
    big[:nx, nx:] = bc
    e = expm(big * h)
    c = np.zeros((NY, nx))
    for i, row in enumerate(PLANT_TO_Y):
        c[row, :n] = plant.C[i]
        c[row, n : n + 4] = plant.D_d[i] @ md
    for k, row in enumerate(IMU_Y):  # roll, pitch, roll_dot, pitch_dot
        c[row, n + (2 * k if k < 2 else 2 * (k - 2) + 1)] = 1.0
    for k, row in enumerate(OFFSET_Y):
        c[row, n + 4 + k] = 1.0
    a = np.zeros((nx + 2, nx + 2))
    a[:nx, :nx] = e[:nx, :nx]
    for k, row in enumerate(OFFSET_Y):  # z+ = z + h (measured angle - y0)
        a[nx + k, :nx] = h * c[row]
        a[nx + k, nx + k] = 1.0
    b = np.vstack([e[:nx, nx:], np.zeros((2, NU))])
    c = np.hstack([c, np.zeros((NY, 2))])
    names = (
        *plant.x_names,
        "ship_roll",
        "ship_roll_dot",
        "ship_pitch",
        "ship_pitch_dot",
        "offset_theta1",
        "offset_psi1",
        "int_theta1",
        "int_psi1",
    )
    return PredictionModel(a, b, c, h, n, tuple(omegas), names)
