"""A linear model of the ship-driven crane for control design and bounds.

A reduced rigid model of the plant of crane.py + component.py, same geometry, masses, inertias
and gravity, linearised about its static equilibrium with the ship at rest and every tagline at
its pretension F_s:
- the hoist rope D -> hoist point is rigid (length hoist.length), angles theta1, psi1 (Eq. 10);
- hook (MTAS): a point mass at the hoist point (a regular payload is lumped with it); a slender
  beam hangs from it on a spherical joint (theta2, psi2; its spin about its own axis is left
  out: nothing excites it to first order); the taglines pull on the hook point;
- ASPD (MTAPS): the ASPD and the clamped beam are ONE rigid body (the gripper's stiff spring is
  taken as rigid; slip is not modelled) hanging from the hoist pin; three rotations (a rotation
  vector phi in the crane frame: tilt and yaw); the taglines pull on the ASPD's attachment points
  (+-w, 0, w - drop), (0, +-w, w - drop) in its body frame, pin at (0, 0, w);
- each winch: first-order lag tension' = (command - tension) / winch.time_constant (the rate
  limit is left out: linear);
- the ship enters as the crane frame's prescribed motion Rx(roll) Ry(pitch) Rz(slew) about O1:
  to first order, gravity tilts in the crane frame and the frame's angular acceleration alpha
  acts on every point mass as -m alpha x p (p from O1) and on every rigid body as -I alpha; the
  Coriolis and centrifugal terms are second order. So roll_dot and pitch_dot have zero columns.
- heave (the crane base's vertical translation, a plant input of the Exudyn crane) is left out:
  this model has no heave input. It is zero in every paper scenario, which is what the bound
  and the controller design use. To first order it adds a uniform vertical pseudo-force
  -m heave_ddot to every body (a change of gravity), felt by the angles only through the
  equilibrium's tilt and the taglines' geometry; a heave input column is future work.

Numerically: the mass matrix from the Jacobians of the body points and rotations, the stiffness
from finite differences of the generalized forces of gravity and the pretensions (a constant
tension toward a crane-fixed anchor is conservative: potential F |anchor - attachment|), input
matrices from the taglines' unit vectors and the pseudo-forces. States: q, q_dot (crane frame)
and the four winch tensions. Outputs are what ExudynCrane outputs: crane-frame theta1, psi1 of
the hoist point seen from D, theta2, psi2 of the beam axis (ASPD: of the ASPD body's -z axis,
the beam's axis when it is straight in the clamp; without a beam, e.g. a regular payload,
ExudynCrane outputs theta2 = psi2 = 0 and so do these rows), their rates, and the winch
tensions (tension_meas).

Checked against the Exudyn plant in tests/integration/test_linear_model.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial.transform import Rotation

from exudyn_model.kinematics import swing_angles, swing_vector
from exudyn_model.params import CraneParams
from orchestrator.signals import ANGLES, RATES, TENSION_CMDS, TENSIONS

#: the outputs y, in C's row order: the swing angles, their rates, the measured tensions
Y_NAMES = (*ANGLES, *RATES, *TENSIONS)
#: the inputs u, in B's column order: the winch commands of taglines 1..4
U_NAMES = TENSION_CMDS
D_NAMES = ("roll", "pitch", "roll_dot", "pitch_dot", "roll_ddot", "pitch_ddot")


@dataclass(frozen=True)
class LinearPlant:
    """x' = A x + B u + E d,  y = C x + D_u u + D_d d  (continuous time, SI, deviations)."""

    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 4) u = tagline tension COMMANDS minus u0, N (winch lag in the states)
    E: np.ndarray  # (n, 6) d = [roll, pitch, roll_dot, pitch_dot, roll_ddot, pitch_ddot]
    C: np.ndarray  # (12, n) y = Y_NAMES minus y0 (crane-frame angles, as ExudynCrane outputs)
    D_u: np.ndarray  # (12, 4)
    D_d: np.ndarray  # (12, 6)
    u0: np.ndarray  # (4,) tensions at the operating point, N
    y0: np.ndarray  # (12,) outputs at the operating point (rad, rad/s, N)
    F_s: np.ndarray  # (4,) pretensions
    delta: np.ndarray  # (4,) band half-widths: every tension in [F_s - delta, F_s + delta]
    x_names: tuple[str, ...]
    y_names: tuple[str, ...]
    params: CraneParams
    #: generalized coordinates at the operating point (crane frame, rad)
    q0: np.ndarray | None = None


# ---- kinematics of the reduced model ---------------------------------------------------------


@dataclass(frozen=True)
class _Config:
    """One pose of the reduced model: every mass point, rigid rotation and attachment."""

    points: list[tuple[float, np.ndarray]]  # (mass, crane-frame position from O2)
    rotations: list[tuple[np.ndarray, np.ndarray]]  # (body inertia about its CoM, R body->crane)
    attach: list[np.ndarray]  # tagline attachment points 1..4
    angles: np.ndarray  # theta1, psi1, theta2, psi2


class _Model:
    """Generalized coordinates and pose function of one suspension/payload combination."""

    def __init__(self, p: CraneParams) -> None:
        self.p = p
        g = p.geometry
        self.D = g.points()["D"]
        self.anchors = [np.asarray(a, dtype=float) for a in g.anchors()]
        self.L1 = p.hoist.length
        lumped = p.payload.mass if p.payload.kind == "regular" else 0.0
        self.m1 = p.hook.mass + lumped
        self.beam = p.payload.kind == "sbp"
        if self.beam:
            m2, L2, r = p.payload.mass, p.payload.half_length, p.payload.radius
            i_t = m2 * (2 * L2) ** 2 / 12.0 + m2 * r * r / 4.0
            i_a = m2 * r * r / 2.0
            self.m2, self.L2 = m2, L2
            self.I_beam = np.diag([i_t, i_t, i_a])
        if p.suspension == "aspd":
            self.names = ("theta1", "psi1", "phi_x", "phi_y", "phi_z")
            w = p.hook.platform_half_width
            drop = float(getattr(p.hook, "tagline_drop", 0.0))
            self.w = w
            self.pin = np.array([0.0, 0.0, w])
            z = w - drop
            self.corners = [np.array(c) for c in ((w, 0, z), (0, w, z), (0, -w, z), (-w, 0, z))]
            i0 = self.m1 * p.hook.radius_of_gyration**2
            self.I_aspd = np.diag([i0, i0, i0])
            self.pose: Callable[[np.ndarray], _Config] = self._pose_aspd
        else:
            self.names = ("theta1", "psi1") + (("theta2", "psi2") if self.beam else ())
            self.pose = self._pose_hook
        self.n = len(self.names)

    def _pose_hook(self, q: np.ndarray) -> _Config:
        p1 = self.D + self.L1 * swing_vector(q[0], q[1])
        points = [(self.m1, p1)]
        rotations = []
        angles = np.array([q[0], q[1], 0.0, 0.0])
        if self.beam:
            a = swing_vector(q[2], q[3])
            points.append((self.m2, p1 + self.L2 * a))
            rotations.append((self.I_beam, _axis_rotation(a)))
            angles[2:] = q[2], q[3]
        return _Config(points, rotations, [p1] * 4, angles)

    def _pose_aspd(self, q: np.ndarray) -> _Config:
        pin = self.D + self.L1 * swing_vector(q[0], q[1])
        rot = _rotvec(q[2:5])
        com = pin - rot @ self.pin
        points = [(self.m1, com)]
        rotations = [(self.I_aspd, rot)]
        if self.beam:
            points.append((self.m2, com + rot @ np.array([0.0, 0.0, -self.w - self.L2])))
            rotations.append((self.I_beam, rot))
        attach = [com + rot @ c for c in self.corners]
        th2, ps2 = swing_angles(-rot[:, 2])
        return _Config(points, rotations, attach, np.array([q[0], q[1], th2, ps2]))


def _axis_rotation(a: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the body's -z axis to the unit vector a."""
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(down, a)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(down @ a))
    if s < 1e-15:
        return np.eye(3)
    return _rotvec(axis / s * angle)


def _rotvec(v: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    a = math.sqrt(float(v @ v))
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    if a < 1e-8:  # series: I + K + K^2 / 2
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + math.sin(a) / a * k + (1.0 - math.cos(a)) / (a * a) * (k @ k)


def _jac(f: Callable[[np.ndarray], np.ndarray], q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of a vector function."""
    cols = []
    for k in range(q.size):
        dq = np.zeros_like(q)
        dq[k] = eps
        cols.append((np.asarray(f(q + dq)) - np.asarray(f(q - dq))) / (2 * eps))
    return np.stack(cols, axis=-1)


def _vee(s: np.ndarray) -> np.ndarray:
    return np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]]) * 0.5


def _rotation_jacobian(model: _Model, q: np.ndarray, i: int, eps: float = 1e-6) -> np.ndarray:
    """(3, n): crane-frame angular velocity of rotation i per q_dot (vee(dR/dq R^T))."""
    rot = model.pose(q).rotations[i][1]
    cols = []
    for k in range(q.size):
        dq = np.zeros_like(q)
        dq[k] = eps
        d_rot = (model.pose(q + dq).rotations[i][1] - model.pose(q - dq).rotations[i][1]) / (
            2 * eps
        )
        cols.append(_vee(d_rot @ rot.T))
    return np.stack(cols, axis=-1)


def _gravity_crane(g: float, slew: float, roll: float, pitch: float) -> np.ndarray:
    """Gravity in crane-frame coordinates: (Rx(roll) Ry(pitch) Rz(slew))^T (0, 0, -g)."""
    att = Rotation.from_euler("XYZ", [roll, pitch, slew]).as_matrix()
    return att.T @ np.array([0.0, 0.0, -g])


def _potential(model: _Model, q: np.ndarray, F_s: np.ndarray) -> float:
    """Gravity (ship at rest) plus the pretensions' potential sum F_j |anchor_j - attach_j|."""
    cfg = model.pose(q)
    gvec = _gravity_crane(model.p.gravity, model.p.geometry.slew, 0.0, 0.0)
    v = -sum(m * float(gvec @ x) for m, x in cfg.points)
    v += sum(
        f * float(np.linalg.norm(a - x))
        for f, a, x in zip(F_s, model.anchors, cfg.attach, strict=True)
    )
    return v


def _generalized_force(model: _Model, q: np.ndarray, F_s: np.ndarray) -> np.ndarray:
    """-dV/dq from the point Jacobians (gravity and pretensions), ship at rest."""
    gvec = _gravity_crane(model.p.gravity, model.p.geometry.slew, 0.0, 0.0)
    jp, ja = _pose_jacobians(model, q)
    cfg = model.pose(q)
    out = sum(m * J.T @ gvec for (m, _), J in zip(cfg.points, jp, strict=True))
    for f, a, x, J in zip(F_s, model.anchors, cfg.attach, ja, strict=True):
        e = (a - x) / np.linalg.norm(a - x)
        out = out + f * (J.T @ e)
    return np.asarray(out, dtype=float)


def _pose_jacobians(model: _Model, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Jacobians (3, n) of every mass point and every tagline attachment, one pass."""
    cfg = model.pose(q)
    n_pts = len(cfg.points)

    def flat(z: np.ndarray) -> np.ndarray:
        c = model.pose(z)
        return np.concatenate([x for _, x in c.points] + list(c.attach))

    j = _jac(flat, q)
    blocks = [j[3 * i : 3 * i + 3] for i in range(n_pts + 4)]
    return blocks[:n_pts], blocks[n_pts:]


def equilibrium(params: CraneParams, F_s: Sequence[float]) -> np.ndarray:
    """Generalized coordinates of the static equilibrium, ship at rest, taglines at F_s."""
    model = _Model(params)
    return _equilibrium(model, np.asarray(F_s, dtype=float))


def _equilibrium(model: _Model, F_s: np.ndarray) -> np.ndarray:
    q = np.zeros(model.n)
    res = minimize(
        lambda z: _potential(model, z, F_s),
        q,
        jac=lambda z: -_generalized_force(model, z, F_s),
        method="BFGS",
        options={"gtol": 1e-10, "maxiter": 500},
    )
    q = res.x
    for _ in range(20):  # Newton polish on the gradient
        f = _generalized_force(model, q, F_s)
        k = -_jac(lambda z: _generalized_force(model, z, F_s), q, 1e-5)
        k_sym = 0.5 * (k + k.T)
        try:
            dq = np.linalg.lstsq(k_sym, f, rcond=1e-12)[0]
        except np.linalg.LinAlgError:
            break
        q = q + dq
        if np.max(np.abs(dq)) < 1e-11:
            break
    return q


@dataclass(frozen=True)
class _OperatingPoint:
    """The reduced model at its static equilibrium: the pose and the Jacobians every matrix
    of the linear plant is built from."""

    q0: np.ndarray  # generalized coordinates (crane frame, rad)
    cfg: _Config
    jp: list[np.ndarray]  # (3, n) per mass point
    ja: list[np.ndarray]  # (3, n) per tagline attachment
    jw: list[np.ndarray]  # (3, n) crane-frame angular velocity per rotation
    inertia_w: list[np.ndarray]  # each rotation's inertia in crane coordinates


def linearize(params: CraneParams, F_s: Sequence[float], delta: Sequence[float]) -> LinearPlant:
    """The linear plant about the static equilibrium with the ship at rest and every tagline at
    F_s (u0 = F_s). Taglines detached: F_s = 0 (a zero command then keeps them slack)."""
    F_s = np.asarray(F_s, dtype=float)
    delta = np.asarray(delta, dtype=float)
    model = _Model(params)
    op = _operating_point(model, F_s)
    mass = _mass_matrix(op)
    stiff = _stiffness_matrix(model, op.q0, F_s)
    b_t = _tagline_forces(model, op)
    q_d = _ship_forces(params, op)
    A, B, E = _state_matrices(mass, stiff, b_t, q_d, params.winch.time_constant)
    y0 = np.concatenate([op.cfg.angles, np.zeros(4), F_s])
    return LinearPlant(
        A=A,
        B=B,
        E=E,
        C=_output_matrix(model, op.q0),
        D_u=np.zeros((12, 4)),
        D_d=np.zeros((12, 6)),
        u0=F_s.copy(),
        y0=y0,
        F_s=F_s.copy(),
        delta=delta.copy(),
        x_names=_state_names(model),
        y_names=Y_NAMES,
        params=params,
        q0=op.q0,
    )


def _operating_point(model: _Model, F_s: np.ndarray) -> _OperatingPoint:
    """The static equilibrium at the pretensions F_s and the Jacobians there."""
    q0 = _equilibrium(model, F_s)
    cfg = model.pose(q0)
    jp, ja = _pose_jacobians(model, q0)
    jw = [_rotation_jacobian(model, q0, i) for i in range(len(cfg.rotations))]
    inertia_w = [rot @ ib @ rot.T for ib, rot in cfg.rotations]
    return _OperatingPoint(q0, cfg, jp, ja, jw, inertia_w)


def _mass_matrix(op: _OperatingPoint) -> np.ndarray:
    """(n, n): the point masses' J^T m J plus the rigid rotations' J^T I J, symmetrised."""
    mass = sum(m * J.T @ J for (m, _), J in zip(op.cfg.points, op.jp, strict=True))
    mass = mass + sum(J.T @ iw @ J for J, iw in zip(op.jw, op.inertia_w, strict=True))
    return 0.5 * (mass + mass.T)


def _stiffness_matrix(model: _Model, q0: np.ndarray, F_s: np.ndarray) -> np.ndarray:
    """(n, n): -d(generalized force)/dq of gravity and the pretensions at q0, symmetrised."""
    stiff = -_jac(lambda z: _generalized_force(model, z, F_s), q0, 1e-5)
    return 0.5 * (stiff + stiff.T)  # conservative forces: symmetric up to round-off


def _tagline_forces(model: _Model, op: _OperatingPoint) -> np.ndarray:
    """(n, 4): generalized forces per newton of tagline tension deviation (along each tagline,
    attachment -> anchor)."""
    return np.column_stack(
        [
            J.T @ ((a - x) / np.linalg.norm(a - x))
            for J, a, x in zip(op.ja, model.anchors, op.cfg.attach, strict=True)
        ]
    )


def _ship_forces(p: CraneParams, op: _OperatingPoint) -> np.ndarray:
    """(n, 6): generalized forces per unit d. Roll and pitch tilt gravity in the crane frame,
    roll_ddot and pitch_ddot accelerate the frame; the rates' columns are zero (second order)."""
    g, slew = p.gravity, p.geometry.slew
    eps = 1e-6
    q_d = np.zeros((op.q0.size, 6))
    for col, (dr, dp) in ((0, (eps, 0.0)), (1, (0.0, eps))):
        dg = (_gravity_crane(g, slew, dr, dp) - _gravity_crane(g, slew, -dr, -dp)) / (2 * eps)
        q_d[:, col] = sum(m * J.T @ dg for (m, _), J in zip(op.cfg.points, op.jp, strict=True))
    rz = Rotation.from_euler("z", slew).as_matrix()
    o1 = -rz.T @ np.asarray(p.geometry.base_offset, dtype=float)  # O1 in crane coordinates
    for col, axis in ((4, np.array([1.0, 0.0, 0.0])), (5, np.array([0.0, 1.0, 0.0]))):
        alpha = rz.T @ axis  # unit angular acceleration of the frame, crane coordinates
        f = sum(
            -m * J.T @ np.cross(alpha, x - o1)
            for (m, x), J in zip(op.cfg.points, op.jp, strict=True)
        )
        f = f + sum(-J.T @ iw @ alpha for J, iw in zip(op.jw, op.inertia_w, strict=True))
        q_d[:, col] = f
    return q_d


def _state_matrices(
    mass: np.ndarray, stiff: np.ndarray, b_t: np.ndarray, q_d: np.ndarray, tau: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, E) of x = [q, q_dot, tensions]: M q'' + K q = b_t tensions + q_d d, each winch's
    tension a first-order lag (time constant tau) behind its command."""
    n = mass.shape[0]
    m_inv = np.linalg.inv(mass)
    nx = 2 * n + 4
    A = np.zeros((nx, nx))
    A[:n, n : 2 * n] = np.eye(n)
    A[n : 2 * n, :n] = -m_inv @ stiff
    A[n : 2 * n, 2 * n :] = m_inv @ b_t
    A[2 * n :, 2 * n :] = -np.eye(4) / tau
    B = np.zeros((nx, 4))
    B[2 * n :, :] = np.eye(4) / tau
    E = np.zeros((nx, 6))
    E[n : 2 * n, :] = m_inv @ q_d
    return A, B, E


def _output_matrix(model: _Model, q0: np.ndarray) -> np.ndarray:
    """(12, nx): the swing angles and their rates through the pose's angle Jacobian at q0, and
    the tensions, which are states."""
    n = model.n
    j_ang = _jac(lambda z: model.pose(z).angles, q0)  # (4, n)
    C = np.zeros((12, 2 * n + 4))
    C[0:4, :n] = j_ang
    C[4:8, n : 2 * n] = j_ang
    C[8:12, 2 * n :] = np.eye(4)
    return C


def _state_names(model: _Model) -> tuple[str, ...]:
    """The states' names: the coordinates, their rates, the four tensions."""
    return (
        tuple(model.names)
        + tuple(f"{s}_dot" for s in model.names)
        + tuple(f"tension_{j}" for j in range(1, 5))
    )


def frequency_response(plant: LinearPlant, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """(G_u (12, 4), G_d (12, 6)) complex: the steady-state y for u = Re(U e^{j omega t}), d
    likewise (each column of d on its own; a regular roll R sin(w t) is d = R [1, 0, j w, 0,
    -w^2, 0] in phasor form)."""
    n = plant.A.shape[0]
    inv = np.linalg.solve(1j * omega * np.eye(n) - plant.A, np.column_stack([plant.B, plant.E]))
    g = plant.C @ inv
    return g[:, :4] + plant.D_u, g[:, 4:] + plant.D_d


def ship_phasor(omega: float) -> tuple[np.ndarray, np.ndarray]:
    """d phasors (6,) of a unit roll sin(omega t) and of a unit pitch sin(omega t)
    (phasor convention Re(X e^{j w t}); sin(w t) = Re(-j e^{j w t}))."""
    base = -1j * np.array([1.0, 1j * omega, -(omega**2)])
    roll = np.zeros(6, dtype=complex)
    pitch = np.zeros(6, dtype=complex)
    roll[[0, 2, 4]] = base
    pitch[[1, 3, 5]] = base
    return roll, pitch


def ship_inputs(t: np.ndarray, ship: dict[str, float]) -> np.ndarray:
    """d(t) (len(t), 6) of the ShipMotion FMU's regular motion with its parameters `ship`
    (roll_amplitude, roll_period, roll_phase, pitch_*; SI)."""
    t = np.asarray(t, dtype=float)
    out = np.zeros((t.size, 6))
    for i, axis in enumerate(("roll", "pitch")):
        a = ship.get(f"{axis}_amplitude", 0.0)
        w = 2 * math.pi / ship.get(f"{axis}_period", 1.0)
        ph = ship.get(f"{axis}_phase", 0.0)
        arg = w * t + ph
        out[:, i] = a * np.sin(arg)
        out[:, 2 + i] = a * w * np.cos(arg)
        out[:, 4 + i] = -a * w * w * np.sin(arg)
    return out
