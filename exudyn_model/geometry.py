"""Where the crane's parts are, in the inertial frame, read from a built crane's Exudyn state:
what a 3D view draws (orchestrator.views.geometry records it, orchestrator.views.animate draws it).

Read-only: it reads the structure's pose and the bodies' nodes (GetObjectParameter,
GetNodeOutput) and sets nothing, so a run that records it gives the same results to the last
bit as one that does not. Not bundled into Crane.fmu (fmus/crane/build.py PROJECT_MODULES).

Points (each three columns `<name>_x`, `_y`, `_z`, m, inertial frame x0y0z0, z up):
- O1: the ship's origin, the point it rotates about ([0, 0, heave]);
- O2, D, E, F, H, M_S, S, M_N, N, K: the jib (foot O2, head D, the hoist's sheave; the F arm
  from E, the lateral arms H -> M_S -> S and H -> M_N -> N; K on the main jib), moving with
  the ship (the pose the solver used at the sample's time);
- hoist_end: where the hoist rope meets the hook or the ASPD's pin (rope: D -> hoist_end,
  drawn straight: the spring rope is straight, the ANCF option's sag is not recorded);
- aspd: the hook (a point mass) or the ASPD's centre P1;
- attach_1..4: where tagline j (to F, S, N, K) meets the hook or the ASPD (taglines:
  anchor -> attach_j);
- beam_top, beam_bottom: the slender beam's end points (NaN without a beam).
Axes (unit vectors, three columns each): ship_e1, ship_e2 (the ship's x and y: the deck plane
through O1), aspd_e1..e3 (the ASPD's body axes; the identity for a hook).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from exudyn_model.kinematics import add, mat_vec, rxyz, sub

if TYPE_CHECKING:
    from exudyn_model.component import ExudynCrane

JIB_POINTS = ("O2", "D", "E", "F", "H", "M_S", "S", "M_N", "N", "K")
POINTS = (
    "O1",
    *JIB_POINTS,
    "hoist_end",
    "aspd",
    "attach_1",
    "attach_2",
    "attach_3",
    "attach_4",
    "beam_top",
    "beam_bottom",
)
AXES = ("ship_e1", "ship_e2", "aspd_e1", "aspd_e2", "aspd_e3")
#: the columns `world_geometry` returns, in order
COLUMNS: tuple[str, ...] = tuple(f"{n}_{c}" for n in (*POINTS, *AXES) for c in "xyz")

_NAN3 = [math.nan] * 3
_ZERO3 = [0.0, 0.0, 0.0]
_IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]


def jib_local(crane: ExudynCrane) -> dict[str, list[float]]:
    """The jib points in the crane frame (origin O2): CraneGeometry.points() and the lateral
    arms' knees M_S, M_N (L_HM from H across the jib)."""
    g = crane.params.geometry
    pts = {k: [float(x) for x in v] for k, v in g.points().items()}
    cl, sl = math.cos(g.luff), math.sin(g.luff)
    pts["O2"] = [0.0, 0.0, 0.0]
    pts["M_S"] = [g.L_O2H * cl, g.L_HM, g.L_O2H * sl]
    pts["M_N"] = [g.L_O2H * cl, -g.L_HM, g.L_O2H * sl]
    return pts


class GeometryReader:
    """`read()`: the values of COLUMNS for the crane's current state (after setup or a step).

    One Exudyn call per read (the ODE2 coordinates; the bodies' poses follow from them as in
    ExudynCrane's outputs: a point-mass hook at reference + q, Rxyz nodes at q with zero
    reference) and the structure's pose as the component placed it: ~10 us, against ~80 us
    for the six GetNodeOutput/GetObjectParameter calls it replaces."""

    def __init__(self, crane: ExudynCrane) -> None:
        hd = crane.handles
        if hd is None:
            raise ValueError(f"{crane.name}: geometry before setup")
        self.crane = crane
        mbs = crane.mbs
        p = crane.params
        local = jib_local(crane)
        self._jib = [local[n] for n in JIB_POINTS]
        self._aspd = p.suspension == "aspd"
        self._i_hook = mbs.GetNodeODE2Index(hd.hook_node)
        self._i_beam = None if hd.beam_node is None else mbs.GetNodeODE2Index(hd.beam_node)
        ref = mbs.GetNodeParameter(hd.hook_node, "referenceCoordinates")
        self._hook_ref = [0.0, 0.0, 0.0] if self._aspd else [float(x) for x in ref[:3]]
        w = p.hook.platform_half_width
        z_att = w - p.hook.tagline_drop
        # body frame, as built in exudyn_model.crane: pin on top, attachments toward F, S, N, K
        self._pin = [0.0, 0.0, w]
        self._attach = [[w, 0.0, z_att], [0.0, w, z_att], [0.0, -w, z_att], [-w, 0.0, z_att]]
        self._half = p.payload.half_length
        self._slew = (math.cos(p.geometry.slew), math.sin(p.geometry.slew))
        self._base = [float(x) for x in p.geometry.base_offset]

    def read(self) -> list[float]:
        o2, att = self.crane.structure_pose
        q = self.crane.mbs.systemData.GetODE2Coordinates().tolist()
        # ship axes: the crane attitude times Rz(-slew); O1 = O2 - ship @ base_offset
        cz, sz = self._slew
        e1 = [row[0] * cz - row[1] * sz for row in att]
        e2 = [row[0] * sz + row[1] * cz for row in att]
        ship = [[e1[i], e2[i], att[i][2]] for i in range(3)]
        off = mat_vec(ship, self._base)
        out = [o2[0] - off[0], o2[1] - off[1], o2[2] - off[2]]
        for local in self._jib:
            out += add(o2, mat_vec(att, local))
        i = self._i_hook
        centre = add(self._hook_ref, q[i : i + 3])
        if self._aspd:
            rot, _ = rxyz(q[i + 3 : i + 6], _ZERO3)
            pin = add(centre, mat_vec(rot, self._pin))
            attach = [add(centre, mat_vec(rot, a)) for a in self._attach]
            axes = [[rot[0][j], rot[1][j], rot[2][j]] for j in range(3)]
        else:
            pin = centre
            attach = [centre] * 4
            axes = _IDENTITY
        out += pin + centre
        for a in attach:
            out += a
        if self._i_beam is not None:
            i = self._i_beam
            com = q[i : i + 3]
            b, _ = rxyz(q[i + 3 : i + 6], _ZERO3)
            h = self._half
            ez = [b[0][2] * h, b[1][2] * h, b[2][2] * h]  # local z: CoM -> top (hangs on -z)
            out += add(com, ez) + sub(com, ez)
        else:
            out += _NAN3 + _NAN3
        out += e1 + e2
        for ax in axes:
            out += ax
        return out
