"""The MPC's condensed quadratic programme, built once at design time.

Decision U: per block b (0..nb-1) and tagline j the command deviation from the operating
point, U[4 b + j] (move blocking: block b holds its value for lengths[b] steps; the first
block is the command the FMU outputs next). From the predicted start state x0 (the Kalman
predictor's x_hat(k+1|k)) the model gives x_i = A^i x0 + Gamma_i U for i = 1..N. Per step the
cost is z_i' Q z_i (z = Cz x: the measured angles and rates, deviations from the operating
point) + u_i' R u_i, plus the moves (U_b - U_{b-1})' S (...) with U_{-1} the command output
now, plus the terminal x_N' P x_N. That is

    J = 1/2 U' H U + (F x0 + G p)' U + const,     p = u_now - u0,

which the FMU minimises each step subject to the bands (per block and tagline,
F_s - delta - u0 <= U <= F_s + delta - u0) and the winch's rate limit (|U_b - U_{b-1}| <=
du_max, the first block's against p as a bound).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

NU = 4


@dataclass(frozen=True)
class CondensedQP:
    """H (nd, nd), F (nd, nx), G (nd, 4) of the module docstring's J."""

    H: np.ndarray
    F: np.ndarray
    G: np.ndarray
    lengths: tuple[int, ...]


@dataclass(frozen=True)
class Weights:
    """The cost's weights: on z = Cz x per step, on u per step, on the moves, terminal."""

    Cz: np.ndarray  # (nz, nx)
    Q: np.ndarray  # (nz, nz)
    R: np.ndarray  # (4, 4)
    S: np.ndarray  # (4, 4)
    P: np.ndarray  # (nx, nx) terminal (zeros: none)


def block_lengths(steps: int, blocks: int) -> tuple[int, ...]:
    """Block lengths summing to `steps`: a first block of one step (the command re-planned
    every step), the rest as even as whole steps allow, the longer ones last."""
    if blocks < 2 or steps < blocks:
        raise ValueError(f"need 2 <= blocks <= steps, got blocks={blocks}, steps={steps}")
    rest, k = divmod(steps - 1, blocks - 1)
    return (1, *([rest] * (blocks - 1 - k)), *([rest + 1] * k))


def _block_of_step(lengths: Sequence[int]) -> np.ndarray:
    """The block each step of the horizon belongs to."""
    return np.repeat(np.arange(len(lengths)), lengths)


def condense(A: np.ndarray, B: np.ndarray, w: Weights, lengths: Sequence[int]) -> CondensedQP:
    """H, F, G of J for the blocking `lengths` (see the module docstring)."""
    nx, nb = A.shape[0], len(lengths)
    nd = NU * nb
    qz = w.Cz.T @ w.Q @ w.Cz  # (nx, nx) state weight per step
    hess = np.zeros((nd, nd))
    lin = np.zeros((nd, nx))
    phi = np.eye(nx)  # A^i
    gam = np.zeros((nx, nd))  # Gamma_i
    blocks = _block_of_step(lengths)
    for b in blocks:  # step i-1 -> i with the command of block b
        cols = slice(NU * b, NU * b + NU)
        hess[cols, cols] += w.R
        gam = A @ gam
        gam[:, cols] += B
        phi = A @ phi
        hess += gam.T @ qz @ gam
        lin += gam.T @ qz @ phi
    hess += gam.T @ w.P @ gam
    lin += gam.T @ w.P @ phi
    d = np.eye(nd) - np.eye(nd, k=-NU)  # moves: U_b - U_{b-1}, U_{-1} = p
    s_big = np.kron(np.eye(nb), w.S)
    hess += d.T @ s_big @ d
    g = np.zeros((nd, NU))
    g[:NU] = -w.S
    hess = 0.5 * (hess + hess.T)
    return CondensedQP(2.0 * hess, 2.0 * lin, 2.0 * g, tuple(int(v) for v in lengths))


def cost(
    A: np.ndarray,
    B: np.ndarray,
    w: Weights,
    lengths: Sequence[int],
    x0: np.ndarray,
    U: np.ndarray,
    p: np.ndarray,
) -> float:
    """J of the module docstring by rolling the model out step by step (no condensing): the
    reference the condensed matrices are checked against (J up to the constant terms that do
    not depend on U are the same)."""
    x = np.asarray(x0, dtype=float)
    total = 0.0
    prev = np.asarray(p, dtype=float)
    for b, n_steps in enumerate(lengths):
        u = U[NU * b : NU * b + NU]
        move = u - prev
        total += move @ w.S @ move
        prev = u
        for _ in range(n_steps):
            total += u @ w.R @ u
            x = A @ x + B @ u
            z = w.Cz @ x
            total += z @ w.Q @ z
    return float(total + x @ w.P @ x)
