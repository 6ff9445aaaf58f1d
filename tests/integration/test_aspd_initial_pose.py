"""The ASPD's initial pose and its tagline attachment height.

With the ASPD the beam starts straight in the clamp and the whole ASPD + beam hangs from the
hoist pin at theta2_0/psi2_0 while the rope keeps theta1_0/psi1_0; the clamp's rest pose is the
straight beam. `hook.tagline_drop` moves the tagline attachments below the pin's height, which
gives the taglines' horizontal components a torque arm on the ASPD + beam.
"""

from __future__ import annotations

import math

import exudyn as exu
import numpy as np
import pytest
from scipy.optimize import fsolve

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale, rig
from exudyn_model.params import CraneParams, override
from tests.integration.test_crane_physics import (
    assert_mode_frequency,
    double_pendulum_modes,
    run,
)

OV = exu.OutputVariableType


def _axis(crane: ExudynCrane, node: int) -> np.ndarray:
    """A body's local -z axis in the world (ASPD: pin -> clamp; beam: top -> CoM)."""
    rot = crane.mbs.GetNodeOutput(node, OV.RotationMatrix).reshape(3, 3)
    return -rot[:, 2]


def bend_deg(crane: ExudynCrane) -> float:
    """Angle between the ASPD's axis and the beam's axis: 0 with the beam straight in the clamp."""
    hd = crane._handles
    a, b = _axis(crane, hd.hook_node), _axis(crane, hd.beam_node)
    return math.degrees(math.acos(min(1.0, float(a @ b))))


@pytest.mark.parametrize(
    "config,angles",
    [
        ("full_scale", {"theta2_0": math.radians(15.0)}),
        ("rig", {"theta2_0": math.radians(15.0)}),
        ("rig", {"theta1_0": math.radians(3.0), "psi2_0": math.radians(-8.0)}),
    ],
)
def test_beam_starts_straight_in_the_clamp_and_stays_straight(config, angles):
    """Released in calm water at 15 deg (the Fig. 11/12 sweeps' start), taglines detached: the
    beam starts straight in the clamp with ASPD + beam at the beam's angle and the rope at its
    own, and swings 20 s without bending in the clamp (before the fix: a +4.65 deg bend at full
    scale stayed for good) or slipping."""
    p = {"full_scale": full_scale, "rig": rig}[config]("aspd", "sbp")
    crane = ExudynCrane(p)
    crane.setup(0.0, {**angles, "taglines": 0})
    out0 = crane.get_outputs()
    for name in ("theta1", "psi1", "theta2", "psi2"):
        assert out0[name] == pytest.approx(angles.get(f"{name}_0", 0.0), abs=1e-12), name
    assert bend_deg(crane) < 1e-6
    bends, swing = [], 0.0
    for k in range(2000):
        crane.do_step(k * 0.01, 0.01)
        if k % 10 == 9:
            bends.append(bend_deg(crane))
        out = crane.get_outputs()
        swing = max(swing, abs(out["theta2"]), abs(out["psi2"]))
    # It really swings (about its 15 or 8 deg), and the clamp only flexes: the swing's bending
    # moment over the gripper stiffness is well under 0.1 deg. Released at 15 deg the rig's
    # beam loads its 3.45 N m clamp past slip for instants (measured 1.1e-4 rad of slip summed
    # over 20 s); full scale does not slip at all.
    assert swing > math.radians(5.0)
    assert max(bends) < 0.1, max(bends)
    assert out["gripper_slip"] < 1e-3
    if config == "full_scale":
        assert out["gripper_slip"] == 0.0


def _swing_energy_aspd(crane: ExudynCrane) -> float:
    """Kinetic + gravity energy of ASPD and beam, plus the rope's and the clamp's strain."""
    mbs, hd, p = crane.mbs, crane._handles, crane.params
    e = 0.0
    m1, r1 = p.hook.mass, p.hook.radius_of_gyration
    m2, L2, r = p.payload.mass, p.payload.half_length, p.payload.radius
    i_beam = np.diag([m2 * (2 * L2) ** 2 / 12 + m2 * r * r / 4] * 2 + [m2 * r * r / 2])
    for node, m, inertia in (
        (hd.hook_node, m1, np.eye(3) * m1 * r1 * r1),
        (hd.beam_node, m2, i_beam),
    ):
        v = mbs.GetNodeOutput(node, OV.Velocity)
        x = mbs.GetNodeOutput(node, OV.Position)
        om = mbs.GetNodeOutput(node, OV.AngularVelocityLocal)
        e += 0.5 * m * float(v @ v) + 0.5 * float(om @ inertia @ om) + m * p.gravity * float(x[2])
    stretch = mbs.GetObjectOutput(hd.hoist, OV.Distance) - mbs.GetObjectParameter(
        hd.hoist, "referenceLength"
    )
    e += 0.5 * mbs.GetObjectParameter(hd.hoist, "stiffness") * max(stretch, 0.0) ** 2
    rot = mbs.GetObjectOutput(hd.gripper, OV.Rotation)
    e += 0.5 * p.gripper.stiffness * float(rot @ rot)
    return e


def test_released_aspd_and_beam_start_with_the_rigid_body_energy_and_keep_it():
    """Rope vertical, ASPD + beam released at 15 deg about the pin, no damping: the swing energy
    at t0 is the rigid body's (m1 w + m2 (2 w + L2)) g (1 - cos 15 deg) (the old bent start had
    the ASPD in line with the rope), and it is kept within 2e-3 over 30 s.

    A clamp that cannot slip here (slip dissipates: 0.6 % with the rig's 115 N). What is lost
    (measured 6.8e-4 in 30 s, 8.2e-4 in 100 s) is the clamp's elastic mode (~8 Hz, omega h 0.5)
    that the solver's spectral radius 0.95 damps."""
    p = override(
        rig("aspd", "sbp"),
        {"hoist.damping_ratio": 0.0, "gripper.damping": 0.0, "gripper.clamping_force": 1e4},
    )
    rest = ExudynCrane(p)
    rest.setup(0.0, {"taglines": 0})
    e_rest = _swing_energy_aspd(rest)
    crane = ExudynCrane(p)
    crane.setup(0.0, {"theta2_0": math.radians(15.0), "taglines": 0})
    e0 = _swing_energy_aspd(crane)
    w, m1, m2, L2 = p.hook.platform_half_width, p.hook.mass, p.payload.mass, p.payload.half_length
    expected = (m1 * w + m2 * (2 * w + L2)) * p.gravity * (1 - math.cos(math.radians(15.0)))
    assert e0 - e_rest == pytest.approx(expected, rel=1e-3)
    energies = []
    for k in range(3000):
        crane.do_step(k * 0.01, 0.01)
        if k % 50 == 49:
            energies.append(_swing_energy_aspd(crane))
    drift = np.max(np.abs(np.array(energies) - e0)) / (e0 - e_rest)
    assert drift < 2e-3, drift


@pytest.mark.parametrize("mode", [0, 1])
def test_aspd_and_beam_swing_as_one_rigid_body_on_the_rope(mode):
    """Started in a mode shape of the rope + rigid ASPD-and-beam double pendulum (a start the
    bent clamp could not give), theta1 swings at that mode's frequency within 1 %."""
    p = override(rig("aspd", "sbp"), {"hoist.damping_ratio": 0.0})
    w, m1, r1 = p.hook.platform_half_width, p.hook.mass, p.hook.radius_of_gyration
    m2, L2, r = p.payload.mass, p.payload.half_length, p.payload.radius
    m = m1 + m2
    l_c = (m1 * w + m2 * (2 * w + L2)) / m  # pin -> combined CoM
    i_pin = m1 * (r1 * r1 + w * w) + m2 * ((2 * L2) ** 2 / 12 + r * r / 4 + (2 * w + L2) ** 2)
    # A massless rope link and one rigid body: the hook + beam model with m1 = 0.
    omegas, vecs = double_pendulum_modes(0.0, m, p.hoist.length, l_c, i_pin - m * l_c**2, p.gravity)
    assert_mode_frequency(p, omegas, vecs, mode)


# ---- tagline_drop: the torque arm of the taglines' horizontal components -------------------


def equilibrium(p: CraneParams, tensions: tuple[float, ...]) -> tuple[float, float]:
    """Static (theta1, theta2) of the rig's rope + rigid ASPD-and-beam in the jib plane under
    constant tagline tensions, ship at rest: force balance and moment about the hoist pin, with
    the attachments at (+-w, 0, -drop), (0, +-w, -drop) from the pin in the ASPD frame (S and N
    are symmetric about the jib plane, so the problem is planar)."""
    g = p.geometry
    base = np.array(g.base_offset)
    d = base + g.points()["D"]
    anchors = [base + a for a in g.anchors()]
    w, drop, L = p.hook.platform_half_width, p.hook.tagline_drop, p.hoist.length
    corners = [(w, 0.0), (0.0, w), (0.0, -w), (-w, 0.0)]

    def residual(z: np.ndarray) -> list[float]:
        a, b, rope = z
        pin = d + L * np.array([math.sin(a), 0.0, -math.cos(a)])
        axis = np.array([math.sin(b), 0.0, -math.cos(b)])  # ASPD and beam: pin -> clamp
        x_l, y_l = np.array([math.cos(b), 0.0, math.sin(b)]), np.array([0.0, 1.0, 0.0])
        force, moment = rope * (d - pin) / L, np.zeros(3)
        for (cx, cy), anchor, t in zip(corners, anchors, tensions, strict=True):
            arm = cx * x_l + cy * y_l + drop * axis
            f = t * (anchor - pin - arm) / np.linalg.norm(anchor - pin - arm)
            force, moment = force + f, moment + np.cross(arm, f)
        for mass, dist in ((p.hook.mass, w), (p.payload.mass, 2 * w + p.payload.half_length)):
            weight = np.array([0.0, 0.0, -mass * p.gravity])
            force, moment = force + weight, moment + np.cross(dist * axis, weight)
        return [force[0], force[2], moment[1]]

    a, b, _ = fsolve(residual, [0.0, 0.0, 160.0], xtol=1e-13)
    return float(a), float(b)


def _largest_departure(p: CraneParams, start: tuple[float, float], tensions) -> float:
    """Largest |theta1|, |theta2| departure (rad) from `start` in 3 s under constant tensions."""
    crane = ExudynCrane(p)
    t0 = {f"tension_0_{j + 1}": t for j, t in enumerate(tensions)}
    crane.setup(0.0, {"theta1_0": start[0], "theta2_0": start[1], **t0})
    crane.set_inputs({f"tension_cmd_{j + 1}": t for j, t in enumerate(tensions)})
    out = run(crane, 3.0)
    return max(np.max(np.abs(out["theta1"] - start[0])), np.max(np.abs(out["theta2"] - start[1])))


def test_tagline_drop_gives_the_horizontal_pull_a_torque_arm():
    """The rig pulled toward F (F 40 N, S and N 30 N, K 20 N). At drop 0 the taglines meet the
    ASPD at the pin's height, so only their vertical components times w tilt ASPD + beam (under
    a rope at 10.1 deg it hangs at +0.27 deg); 0.12 m below the pin the net ~20 N
    horizontal pull adds its arm and the body tilts to +1.93 deg. Exudyn started at each static
    equilibrium stays there (to 0.05 deg), and the model with the drop started at the no-drop
    equilibrium swings away by more than 1 deg: the model has the drop's torque arm."""
    tensions = (40.0, 30.0, 30.0, 20.0)
    p0 = rig("aspd", "sbp")
    p12 = override(p0, {"hook.tagline_drop": 0.12})
    eq0, eq12 = equilibrium(p0, tensions), equilibrium(p12, tensions)
    assert math.degrees(eq0[1]) == pytest.approx(0.27, abs=0.02)
    assert math.degrees(eq12[1] - eq0[1]) > 1.5  # the drop tilts the body toward F
    assert math.degrees(_largest_departure(p0, eq0, tensions)) < 0.05
    assert math.degrees(_largest_departure(p12, eq12, tensions)) < 0.05
    assert math.degrees(_largest_departure(p12, eq0, tensions)) > 1.0


def test_tagline_drop_default_is_zero_and_validated():
    assert rig().hook.tagline_drop == 0.0 and full_scale().hook.tagline_drop == 0.0
    assert override(rig(), {"tagline_drop": 0.12}).hook.tagline_drop == 0.12  # = 2 w: allowed
    for bad in (-0.01, 0.121, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"hook\.tagline_drop"):
            override(rig(), {"hook.tagline_drop": bad})
    with pytest.raises(ValueError, match="applies to the ASPD only"):
        override(rig("hook", "regular"), {"hook.tagline_drop": 0.05})
