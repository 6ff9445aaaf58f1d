"""Exact discretisation for the clairvoyant LP: the first-order-hold maps of an interpolated
command, the ship record's drive integrated exactly, the plant in real modal coordinates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from orchestrator.control.horizon import Horizon, HorizonPlant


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


@dataclass(frozen=True)
class Modal:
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


def modal_form(plant: HorizonPlant) -> Modal:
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
    return Modal(A_m, T_inv @ plant.B, T_inv @ plant.E, plant.C @ T, T_inv, pairs)


@dataclass(frozen=True)
class Maps:
    """The maps to every run step j = 0..r_u - 1 into a command interval."""

    phi: np.ndarray  # (r_u, nx, nx)
    g0: np.ndarray  # (r_u, nx, 4)
    g1: np.ndarray  # (r_u, nx, 4)


def step_maps(A: np.ndarray, B: np.ndarray, hz: Horizon) -> Maps:
    dt = hz.r_u * hz.h
    parts = [foh_maps(A, B, dt, j * hz.h) for j in range(hz.r_u)]
    return Maps(*(np.stack([p[q] for p in parts]) for q in range(3)))


def output_weights(
    maps: Maps, c_row: np.ndarray, j: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row weights of one output (c_row: its row of C) at steps j into their intervals;
    `last` marks the run's last step (the last sample itself: x_N only)."""
    w_x = np.einsum("o,jol->jl", c_row, maps.phi[j])
    w_0 = np.einsum("o,joq->jq", c_row, maps.g0[j])
    w_1 = np.einsum("o,joq->jq", c_row, maps.g1[j])
    w_1[last] = 0.0
    return w_x, w_0, w_1
