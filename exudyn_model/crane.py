"""Build the ship-mounted crane with its MTAPS as an Exudyn multibody system.

Bodies (inertial frame x0y0z0, z up):
- ship + crane structure: rigid (the jibs are rigid and rigidly joined), kinematically driven:
  one moving ground object carrying the jib points, with attitude Rx(roll) Ry(pitch) Rz(slew)
  and the jib foot at O2 = O1 + Rx(roll) Ry(pitch) [Lx, Ly, Lz] (the ship rotates about O1,
  its origin, which heaves along the inertial vertical: O1 = [0, 0, heave]; design.md
  section 4). Before each solver step the component moves it to its pose at the step's end,
  from the ship's roll, pitch, heave, their rates and accelerations (a second-order Taylor
  step, so position, velocity and acceleration agree), and gives the hoist rope the jib head's
  velocity. With one inner step per solver call this is the same as prescribing the structure
  through index-3 constraints, which only act at the step's end, but the system loses six
  coordinates and six constraints (1.5x faster; measured in bench/plant_step.py).
- hook (MTAS, or a regular payload lumped with it): a point mass at P1;
  ASPD (MTAPS): a rigid body, hoist at its top, taglines at its platform's edge midpoints;
- slender beam: a uniform rigid rod of length 2 L2 hanging from its top end, on a spherical
  joint below the hook (MTAS) or in the ASPD gripper (a stiff rotational spring whose torque
  the component caps at the slip torque between steps, see component.py).
- hoist rope D-P1: tension-only axial spring-damper (max(0, k dL + d dL')), symbolic force law;
  its damper's velocityOffset (D's velocity along the rope) is the component's to set.
- taglines F, S, N, K -> P1: force elements whose tension the winch model sets each step;
  a winch tension is never negative, so a tagline never pushes.

Nothing here writes files, and Exudyn item indices stay inside this package (CraneHandles).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import exudyn as exu
import numpy as np
from exudyn.advancedUtilities import CreateSymbolicUserFunction
from exudyn.itemInterface import (
    Force,
    LoadMassProportional,
    MarkerBodyMass,
    MarkerBodyPosition,
    MarkerBodyRigid,
    MarkerNodePosition,
    MassPoint,
    NodePoint,
    NodePointSlope1,
    NodeRigidBodyRxyz,
    ObjectANCFCable,
    ObjectConnectorRigidBodySpringDamper,
    ObjectConnectorSpringDamper,
    ObjectGround,
    ObjectJointSpherical,
    ObjectRigidBody,
)

from exudyn_model.kinematics import (
    crane_attitude,
    lifted,
    rxyz_angles,
    rxyz_rates,
    ship_angular_velocity,
    ship_attitude,
    swing_vector,
)
from exudyn_model.params import CraneParams

__all__ = [
    "CraneHandles",
    "add_rope",
    "build_crane",
    "crane_attitude",  # re-exported from kinematics (tests/unit/test_metrics.py)
    "initial_state",
    "swing_vector",
]

esym = exu.symbolic


def _tension_only(mbs, t, itemNumber, deltaL, deltaL_t, stiffness, damping, force):  # noqa: ANN001
    return esym.max(stiffness * deltaL + damping * deltaL_t, 0.0)


def add_rope(
    mbs: exu.MainSystem,
    markers: tuple[int, int],
    length: float,
    stiffness: float,
    damping: float,
    keep: list,
) -> int:
    """A massless rope between two position markers: axial spring-damper that never pushes.

    The force law max(0, k (l - length) + d l') is a symbolic user function, evaluated in C++.
    """
    o = mbs.AddObject(
        ObjectConnectorSpringDamper(
            markerNumbers=list(markers),
            referenceLength=length,
            stiffness=stiffness,
            damping=damping,
        )
    )
    uf = CreateSymbolicUserFunction(mbs, _tension_only, "springForceUserFunction", o)
    mbs.SetObjectParameter(o, "springForceUserFunction", uf)
    keep.append(uf)
    return o


@dataclass
class CraneHandles:
    """Exudyn indices of the built crane (only exudyn_model uses them)."""

    params: CraneParams
    structure: int  # the moving ground object carrying the jib points
    hook_node: int  # point-mass node (hook) or rigid-body node (ASPD)
    hoist: int
    taglines: list[int]
    hoist_marker_local: np.ndarray  # where the hoist meets the hook body, body frame
    hoist_is_spring: bool = True  # False for the ANCF rope (pinned to D by a joint)
    beam_node: int | None = None
    gripper: int | None = None
    keep_alive: list = field(default_factory=list)  # symbolic user functions


def initial_state(
    params: CraneParams,
    theta1: float,
    psi1: float,
    theta2: float,
    psi2: float,
    roll: tuple[float, float, float],
    pitch: tuple[float, float, float],
    heave: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> dict:
    """World positions of the hook and beam for the given crane-frame angles at t0 (`roll`,
    `pitch`, `heave`: value, rate, acceleration)."""
    g = params.geometry
    att = crane_attitude(roll[0], pitch[0], g.slew)
    o2 = lifted(ship_attitude(roll[0], pitch[0]) @ np.array(g.base_offset), heave[0])
    d = o2 + att @ g.points()["D"]
    top = d + att @ (params.hoist.length * swing_vector(theta1, psi1))
    # Angular velocity of the crane frame at t0 (it rotates about O1, the origin).
    omega = ship_angular_velocity(roll[0], roll[1], pitch[1])
    return {
        "heave": heave[0],
        "heave_dot": heave[1],
        "attitude": att,
        "O2": o2,
        "D": d,
        "hoist_end": top,
        "omega": omega,
        "beam_dir": att @ swing_vector(theta2, psi2),
        "rope_dir": att @ swing_vector(theta1, psi1),
    }


def _carried_velocity(st: dict, x: np.ndarray) -> np.ndarray:
    """Velocity of the crane-fixed point at world position x at t0 (rest in the crane frame):
    the frame turns about O1 = [0, 0, heave] and heaves with it: omega x (x - O1) + heave_dot."""
    return lifted(np.cross(st["omega"], lifted(x, -st["heave"])), st["heave_dot"])


def _add_rigid_node(
    mbs: exu.MainSystem, st: dict, position: np.ndarray, attitude: np.ndarray
) -> int:
    """An Rxyz rigid-body node at rest in the crane frame at t0."""
    angles = rxyz_angles(attitude)
    return mbs.AddNode(
        NodeRigidBodyRxyz(
            referenceCoordinates=[0.0] * 6,
            initialCoordinates=[*position, *angles],
            initialVelocities=[*_carried_velocity(st, position), *rxyz_rates(angles, st["omega"])],
        )
    )


@dataclass(frozen=True)
class _Structure:
    """The moving ground object (ship + crane structure) and its markers at D and the anchors."""

    body: int
    d_marker: int
    anchor_markers: list[int]  # tagline anchors F, S, N, K


@dataclass(frozen=True)
class _Suspended:
    """What hangs from the hoist (hook or ASPD): its node and the markers the others join."""

    node: int  # point-mass node (hook) or rigid-body node (ASPD)
    hoist_end: int  # marker where the hoist rope ends
    tagline_ends: list[int]  # markers the taglines F, S, N, K pull on
    hoist_local: np.ndarray  # where the hoist meets the body, body frame
    beam_seat: int  # marker the beam's top end joins
    attitude: np.ndarray | None = None  # ASPD: its attitude at t0 (the hook has none)


def build_crane(
    mbs: exu.MainSystem,
    params: CraneParams,
    angles: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
    roll: tuple[float, float, float] = (0.0, 0.0, 0.0),
    pitch: tuple[float, float, float] = (0.0, 0.0, 0.0),
    sea_fastened: bool = False,
    heave: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> CraneHandles:
    """Add the crane to `mbs` (not yet assembled), swinging at `angles` (crane frame).

    `angles` = (theta1, psi1, theta2, psi2): the rope D-P1 starts at (theta1, psi1). The beam
    starts at (theta2, psi2): under a hook (MTAS) on its spherical joint; in the ASPD (MTAPS) the
    beam always starts straight in the clamp, so the whole ASPD + beam hangs from the hoist pin
    at (theta2, psi2) while the rope keeps (theta1, psi1) (giving only theta2 releases the rigid
    ASPD + beam at that angle under a rope still at theta1 = 0). The clamp's rest pose is that
    straight beam, whatever the initial angles. An ASPD without a beam hangs in line with the
    rope. `sea_fastened` holds the hook rigidly to the jib (a payload secured for transport).
    `roll`, `pitch`, `heave`: the ship's pose at t0 (value, rate, acceleration; heave in m up
    along the inertial vertical), in which everything starts at rest in the crane frame.

    The phases add their items in a fixed order (structure, hook or ASPD, hoist rope, sea
    fastening, taglines, beam): Exudyn numbers nodes and objects in that order, and the
    numbering is the state vector's order."""
    p = params
    keep: list = []
    st = initial_state(p, *angles, roll, pitch, heave)
    structure = _add_structure(mbs, p, st)
    hung = _add_hook(mbs, p, st) if p.suspension == "hook" else _add_aspd(mbs, p, st)
    o_hoist = _add_hoist(mbs, p, st, (structure.d_marker, hung.hoist_end), keep)
    if sea_fastened:  # hook held rigidly to the jib where it starts (transport state, tests)
        _fasten_to_jib(mbs, st, structure.body, hung.hoist_end)
    taglines = _add_taglines(mbs, structure.anchor_markers, hung.tagline_ends)
    n_beam = o_grip = None
    if p.payload.kind == "sbp":
        n_beam, o_grip = _add_beam(mbs, p, st, hung)

    return CraneHandles(
        params=p,
        structure=structure.body,
        hoist_is_spring=p.hoist.model == "spring",
        hook_node=hung.node,
        hoist=o_hoist,
        taglines=taglines,
        hoist_marker_local=hung.hoist_local,
        beam_node=n_beam,
        gripper=o_grip,
        keep_alive=keep,
    )


def _add_structure(mbs: exu.MainSystem, p: CraneParams, st: dict) -> _Structure:
    """Ship + crane structure: a ground object whose pose the component moves, with markers at
    the jib head D and at the four tagline anchors."""
    g = p.geometry
    o_struct = mbs.AddObject(
        ObjectGround(referencePosition=list(st["O2"]), referenceRotation=st["attitude"].tolist())
    )
    pts = g.points()
    m_d = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_struct, localPosition=list(pts["D"])))
    m_anchor = [
        mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_struct, localPosition=list(a)))
        for a in g.anchors()
    ]
    return _Structure(o_struct, m_d, m_anchor)


def _lumped_mass(p: CraneParams) -> float:
    """A regular payload's mass, lumped with the hook or ASPD (0 for a beam)."""
    return p.payload.mass if p.payload.kind == "regular" else 0.0


def _add_hook(mbs: exu.MainSystem, p: CraneParams, st: dict) -> _Suspended:
    """The hook (MTAS): a point mass at the hoist end, rope, taglines and beam all on it."""
    lumped = _lumped_mass(p)
    n_hook = mbs.AddNode(
        NodePoint(
            referenceCoordinates=list(st["hoist_end"]),
            initialVelocities=list(_carried_velocity(st, st["hoist_end"])),
        )
    )
    o_hook = mbs.AddObject(MassPoint(nodeNumber=n_hook, mass=p.hook.mass + lumped))
    m_hook = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_hook, localPosition=[0.0, 0.0, 0.0]))
    mbs.AddLoad(
        Force(markerNumber=m_hook, loadVector=[0.0, 0.0, -(p.hook.mass + lumped) * p.gravity])
    )
    return _Suspended(
        node=n_hook,
        hoist_end=m_hook,
        tagline_ends=[m_hook] * 4,
        hoist_local=np.zeros(3),
        beam_seat=m_hook,
    )


def _add_aspd(mbs: exu.MainSystem, p: CraneParams, st: dict) -> _Suspended:
    """The ASPD (MTAPS): a rigid body, hoist at its top, taglines at its platform's edge
    midpoints, the beam's clamp at its bottom."""
    lumped = _lumped_mass(p)
    w = p.hook.platform_half_width
    hoist_local = np.array([0.0, 0.0, w])  # hoist at the top of the ASPD
    # ASPD body hanging from the hoist pin; its CoM P1 sits w below the hoist end. With a
    # beam, the ASPD + beam start as one straight rigid body at the beam's initial angle
    # (the clamp holds the beam straight); without one, in line with the rope.
    body_dir = st["beam_dir"] if p.payload.kind == "sbp" else st["rope_dir"]
    body_att = _beam_attitude(body_dir, st["attitude"])
    centre = st["hoist_end"] - body_att @ hoist_local
    n_hook = _add_rigid_node(mbs, st, centre, body_att)
    mass = p.hook.mass + lumped
    i0 = mass * p.hook.radius_of_gyration**2
    o_hook = mbs.AddObject(
        ObjectRigidBody(nodeNumber=n_hook, mass=mass, inertia=[i0, i0, i0, 0, 0, 0])
    )
    m_com = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_hook, localPosition=[0.0, 0.0, 0.0]))
    mbs.AddLoad(Force(markerNumber=m_com, loadVector=[0.0, 0.0, -mass * p.gravity]))
    m_hoist_end = mbs.AddMarker(
        MarkerBodyPosition(bodyNumber=o_hook, localPosition=list(hoist_local))
    )
    corners = [(w, 0.0), (0.0, w), (0.0, -w), (-w, 0.0)]  # toward F, S, N, K
    z_att = w - p.hook.tagline_drop  # tagline_drop below the hoist pin's height
    m_tagline_ends = [
        mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_hook, localPosition=[cx, cy, z_att]))
        for cx, cy in corners
    ]
    m_beam_seat = mbs.AddMarker(MarkerBodyRigid(bodyNumber=o_hook, localPosition=[0.0, 0.0, -w]))
    return _Suspended(
        node=n_hook,
        hoist_end=m_hoist_end,
        tagline_ends=m_tagline_ends,
        hoist_local=hoist_local,
        beam_seat=m_beam_seat,
        attitude=body_att,
    )


def _add_hoist(
    mbs: exu.MainSystem, p: CraneParams, st: dict, markers: tuple[int, int], keep: list
) -> int:
    """The hoist rope between D and the hoist end (`markers`): a tension-only spring-damper
    built at its static stretch, or the ANCF cable. Returns its object (for outputs)."""
    m_d, m_hoist_end = markers
    k_rope = p.hoist.stiffness
    static_stretch = p.hanging_mass * p.gravity / k_rope
    if p.hoist.model != "spring":
        return _add_ancf_rope(mbs, p, st, m_d, m_hoist_end, static_stretch)
    o_hoist = add_rope(
        mbs, (m_d, m_hoist_end), p.hoist.length - static_stretch, k_rope, p.rope_damping, keep
    )
    # The ground marker at D carries no velocity: the damper needs D's along the rope as its
    # velocityOffset. The component sets it (ExudynCrane._place_structure) before every
    # solver step and before the solver is initialised, which computes the initial
    # accelerations: the one place it is computed.
    return o_hoist


def _fasten_to_jib(mbs: exu.MainSystem, st: dict, o_struct: int, m_hoist_end: int) -> None:
    """Sea fastening: a spherical joint holding the hoist end to the jib where it starts."""
    local = st["attitude"].T @ (st["hoist_end"] - st["O2"])
    m_fix = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_struct, localPosition=list(local)))
    mbs.AddObject(ObjectJointSpherical(markerNumbers=[m_fix, m_hoist_end]))


def _add_taglines(mbs: exu.MainSystem, anchors: list[int], ends: list[int]) -> list[int]:
    """Taglines F, S, N, K from their anchors to their ends: force elements whose tension the
    winch model sets each step (built with none)."""
    return [
        mbs.AddObject(
            ObjectConnectorSpringDamper(
                markerNumbers=[anchors[j], ends[j]],
                stiffness=0.0,
                damping=0.0,
                force=0.0,
                referenceLength=0.0,
            )
        )
        for j in range(4)
    ]


def _add_beam(
    mbs: exu.MainSystem, p: CraneParams, st: dict, hung: _Suspended
) -> tuple[int, int | None]:
    """The slender beam: a uniform rigid rod of length 2 L2 hanging from its top end, on a
    spherical joint below the hook or in the ASPD's clamp. Returns (its node, the clamp's
    spring-damper or None under a hook)."""
    L2, m2, r = p.payload.half_length, p.payload.mass, p.payload.radius
    seat = (
        st["hoist_end"]
        if p.suspension == "hook"
        else st["hoist_end"]
        - hung.attitude @ (hung.hoist_local + np.array([0.0, 0.0, p.hook.platform_half_width]))
    )
    com = seat + L2 * st["beam_dir"]
    beam_att = _beam_attitude(st["beam_dir"], st["attitude"])
    n_beam = _add_rigid_node(mbs, st, com, beam_att)
    i_t = m2 * (2 * L2) ** 2 / 12.0 + m2 * r * r / 4.0
    i_a = m2 * r * r / 2.0
    o_beam = mbs.AddObject(
        ObjectRigidBody(nodeNumber=n_beam, mass=m2, inertia=[i_t, i_t, i_a, 0, 0, 0])
    )
    m_bcom = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_beam, localPosition=[0.0, 0.0, 0.0]))
    mbs.AddLoad(Force(markerNumber=m_bcom, loadVector=[0.0, 0.0, -m2 * p.gravity]))
    if p.suspension == "hook":
        m_top = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_beam, localPosition=[0.0, 0.0, L2]))
        mbs.AddObject(ObjectJointSpherical(markerNumbers=[hung.beam_seat, m_top]))
        return n_beam, None
    return n_beam, _clamp_beam(mbs, p, hung.beam_seat, o_beam)


def _clamp_beam(mbs: exu.MainSystem, p: CraneParams, m_seat: int, o_beam: int) -> int:
    """The ASPD's gripper: the beam's top on a spherical joint in the clamp and a stiff
    rotational spring-damper (the component caps its torque at the slip torque). Returns the
    spring-damper."""
    # The clamp's rest pose is the straight beam: beam axis along the ASPD's -z axis
    # (both marker frames coincide when the beam is straight in the clamp, as at t0).
    L2 = p.payload.half_length
    m_top = mbs.AddMarker(MarkerBodyRigid(bodyNumber=o_beam, localPosition=[0.0, 0.0, L2]))
    mbs.AddObject(ObjectJointSpherical(markerNumbers=[m_seat, m_top]))
    kg, dg = p.gripper.stiffness, p.gripper.damping
    stiff = np.zeros((6, 6))
    damp = np.zeros((6, 6))
    stiff[3, 3] = stiff[4, 4] = stiff[5, 5] = kg
    damp[3, 3] = damp[4, 4] = damp[5, 5] = dg
    return mbs.AddObject(
        ObjectConnectorRigidBodySpringDamper(
            markerNumbers=[m_seat, m_top],
            stiffness=stiff.tolist(),
            damping=damp.tolist(),
        )
    )


def _add_ancf_rope(
    mbs: exu.MainSystem, p: CraneParams, st: dict, m_d: int, m_end: int, stretch: float
) -> int:
    """Hoist rope of ObjectANCFCable elements with mass, pinned to D and to the hook.

    Built in its statically loaded state: nodes span the loaded length L while each element's
    reference length is (L - stretch) / n, so the cable starts with its static strain.
    Returns the first element (for outputs)."""
    n = p.hoist.ancf_elements
    start, end = st["D"], st["hoist_end"]
    length = float(np.linalg.norm(end - start))
    unstretched = p.hoist.length - stretch
    slope = (end - start) / length * (length / unstretched)
    nodes = []
    for i in range(n + 1):
        x = start + (end - start) * i / n
        v = _carried_velocity(st, x)
        nodes.append(
            mbs.AddNode(
                NodePointSlope1(
                    referenceCoordinates=[*x, *slope], initialVelocities=[*v, 0.0, 0.0, 0.0]
                )
            )
        )
    ea = p.hoist.EA
    # Same damping as the spring rope (CraneParams.rope_damping), per strain rate: c L
    axial_damping = p.rope_damping * p.hoist.length
    elements = []
    for i in range(n):
        o = mbs.AddObject(
            ObjectANCFCable(
                nodeNumbers=[nodes[i], nodes[i + 1]],
                length=unstretched / n,
                massPerLength=p.hoist.mass_per_length,
                axialStiffness=ea,
                bendingStiffness=p.hoist.bending_stiffness,
                axialDamping=axial_damping,
                bendingDamping=0.0,
            )
        )
        m_mass = mbs.AddMarker(MarkerBodyMass(bodyNumber=o))
        mbs.AddLoad(LoadMassProportional(markerNumber=m_mass, loadVector=[0.0, 0.0, -p.gravity]))
        elements.append(o)
    m_first = mbs.AddMarker(MarkerNodePosition(nodeNumber=nodes[0]))
    m_last = mbs.AddMarker(MarkerNodePosition(nodeNumber=nodes[-1]))
    mbs.AddObject(ObjectJointSpherical(markerNumbers=[m_d, m_first]))
    mbs.AddObject(ObjectJointSpherical(markerNumbers=[m_last, m_end]))
    return elements[0]


def _beam_attitude(direction: np.ndarray, crane_att: np.ndarray) -> np.ndarray:
    """Rotation whose local -z axis points along `direction` (top -> CoM), x near crane x."""
    z = -direction / np.linalg.norm(direction)
    x = crane_att[:, 0] - (crane_att[:, 0] @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])
