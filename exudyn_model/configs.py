"""The two configurations: the paper's full-scale crane (Table 1) and its rig (section 5).

Values the paper gives are marked "paper"; every other value is a default chosen here, with
its reason, and can be overridden by name (`params.override`). Scenario files settle
the full-scale unknowns against the paper's uncontrolled rows; these defaults only have to be
physically sensible.
"""

from __future__ import annotations

import math

from exudyn_model.params import (
    CraneGeometry,
    CraneParams,
    Gripper,
    HookBody,
    Payload,
    Rope,
    Winch,
)

DEG = math.pi / 180.0

#: The full-scale calibration result (scenarios/calibrate.py writes it; rerun that to refit).
#: Copied here rather than read from the repository so the installed package is complete;
#: tests/unit/test_calibration.py keeps the two equal.
CALIBRATED = {
    "slew_deg": 90.0,
    "foot_height_m": -24.251,
    "hoist_length_m": 1.0,
    "beam_length_m": 5.938,
}


def full_scale(suspension: str = "aspd", payload: str = "sbp") -> CraneParams:
    """The COSCO marine crane of Table 1 (geometry from the paper, the rest defaults)."""
    geometry = CraneGeometry(
        L_O2D=29.0,
        L_O2E=30.0,
        L_EF=6.4,
        beta1=0.0,  # paper, Table 1
        L_O2H=18.0,
        L_HM=2.5,
        L_MN=2.5,
        beta2=30.0 * DEG,  # paper, Table 1
        L_O2K=15.0,
        luff=60.0 * DEG,  # paper, Table 1
        # Calibrated (scenarios/calibrate.py -> scenarios/calibration.json, against Table 2's
        # uncontrolled column only): the slew, the jib foot's height above the point the ship
        # rotates about (O1), the hoist length and the beam length. The jib over the side
        # (slew 90 deg) puts the sea states' roll in the jib plane; a rotation centre 24 m
        # above the jib foot, about level with the jib head D, means D hardly translates.
        slew=CALIBRATED["slew_deg"] * DEG,
        base_offset=(0.0, 0.0, CALIBRATED["foot_height_m"]),
    )
    # Masses: not in the paper and not calibrated (the fit keeps to 4 geometric unknowns for its
    # 8 cells): the rig's ratio R = m1/m2 = 0.6 at offshore size, a 5 t beam under a 3 t ASPD.
    m2, L2 = 5000.0, 0.5 * CALIBRATED["beam_length_m"]
    m_payload = m2 if payload == "sbp" else (m2 if payload == "regular" else 0.0)
    return CraneParams(
        name="full_scale",
        geometry=geometry,
        suspension=suspension,
        hook=HookBody(mass=3000.0, platform_half_width=0.5, radius_of_gyration=0.6),
        payload=Payload(
            kind=payload, mass=m_payload, length=2 * L2 if payload == "sbp" else 0.0, radius=0.3
        ),
        # 40 mm wire rope: EA ~ 1e8 N (metallic area ~ 1e-3 m2, E ~ 1e11 Pa).
        hoist=Rope(
            length=CALIBRATED["hoist_length_m"],
            EA=1.0e8,
            damping_ratio=0.05,
            mass_per_length=6.0,
            bending_stiffness=1.0e3,
        ),  # ~10 % of a solid 40 mm bar (strands slip)
        # Offshore tagline winch: tension loop ~0.2 s, 50 kN/s slew (default).
        winch=Winch(time_constant=0.2, rate_limit=5.0e4),
        # Clamp scaled from the rig's 115 N by the payload mass ratio (500x), 1 m jaw lever.
        gripper=Gripper(
            clamping_force=115.0 * 500.0,
            friction_coefficient=0.3,
            lever_arm=1.0,
            stiffness=5.0e7,
            damping=5.0e5,
        ),
        gravity=9.8,  # paper, Table 1
    )


def rig(suspension: str = "aspd", payload: str = "sbp") -> CraneParams:
    """The paper's laboratory prototype (section 5)."""
    geometry = CraneGeometry(
        L_O2D=1.9,
        L_O2E=2.1,
        L_EF=2.1,
        beta1=0.0,  # paper: L_OD, L_OE, L_EF; beta1 default 0
        # paper: L_HN = 1.0 m only; default split: lateral jib straight out of H (L_HM 0,
        # beta2 0) so that |HN| = |HS| = 1.0 m exactly.
        L_O2H=1.8,
        L_HM=0.0,
        L_MN=1.0,
        beta2=0.0,
        L_O2K=1.4,
        luff=60.0 * DEG,  # paper
        slew=0.0,  # default
        base_offset=(0.0, 0.0, 0.7),  # L_OA = 0.7 m (paper) read as the jib foot's height
    )
    payload_mass = 10.0 if payload == "sbp" else (15.0 if payload == "regular" else 0.0)
    return CraneParams(
        name="rig",
        geometry=geometry,
        suspension=suspension,
        # paper: ASPD 6 kg. A plain hook (MTAS on the rig) defaults to 1 kg.
        hook=HookBody(
            mass=6.0 if suspension == "aspd" else 1.0,
            platform_half_width=0.06,
            radius_of_gyration=0.06,
        ),
        # paper: SBP 1 m, 10 kg. Regular payload: 15 kg default (the paper gives no mass): with
        # the 1 kg hook the rig then carries the 16 kg its tension bands were calibrated for.
        payload=Payload(
            kind=payload, mass=payload_mass, length=1.0 if payload == "sbp" else 0.0, radius=0.02
        ),
        # paper: hoist 1.2 m. 3 mm steel wire: EA ~ 5e5 N (default).
        hoist=Rope(
            length=1.2, EA=5.0e5, damping_ratio=0.05, mass_per_length=0.04, bending_stiffness=0.05
        ),  # ~10 % of a solid 3 mm bar
        # Small servo winches: 50 ms tension loop, 500 N/s (default).
        winch=Winch(time_constant=0.05, rate_limit=500.0),
        # paper: clamping force about 115 N (Eq. 9); friction 0.3 and 0.1 m jaw lever (default).
        gripper=Gripper(
            clamping_force=115.0,
            friction_coefficient=0.3,
            lever_arm=0.1,
            stiffness=2.0e3,
            damping=5.0,
        ),
        gravity=9.81,
    )


CONFIGS = {"full_scale": full_scale, "rig": rig}
