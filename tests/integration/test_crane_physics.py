"""Physics checks of the Exudyn crane model against closed-form results."""

from __future__ import annotations

import math

import exudyn as exu
import numpy as np
import pytest
from exudyn.itemInterface import (
    MarkerBodyPosition,
    MassPoint,
    NodePoint,
    ObjectGround,
)

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import rig
from exudyn_model.crane import add_rope
from exudyn_model.params import CraneParams, override
from orchestrator.component import StepError

G = 9.81


def run(crane: ExudynCrane, seconds: float, h: float = 0.01, inputs=None) -> dict[str, np.ndarray]:
    rows = []
    for k in range(round(seconds / h)):
        t = k * h
        if inputs:
            crane.set_inputs(inputs(t))
        crane.do_step(t, h)
        rows.append(crane.get_outputs())
    return {key: np.array([r[key] for r in rows]) for key in rows[0]}


def period(x: np.ndarray, h: float) -> float:
    """Mean period from upward zero crossings (linear interpolation) about the mean."""
    y = x - x.mean()
    idx = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    times = (idx + (-y[idx]) / (y[idx + 1] - y[idx])) * h
    return float(np.diff(times).mean())


def test_single_pendulum_period():
    """Rig hoist 1.2 m, 2 deg: period within 0.1 % of 2 pi sqrt(L/g) corrected for amplitude."""
    p = override(rig("hook", "regular"), {"damping_ratio": 0.0})
    crane = ExudynCrane(p)
    amp = math.radians(2.0)
    crane.setup(0.0, {"theta1_0": amp, "taglines": 0})
    out = run(crane, 22.0)
    L = p.hoist.length
    expected = 2 * math.pi * math.sqrt(L / p.gravity) * (1 + amp**2 / 16 + 11 * amp**4 / 3072)
    measured = period(out["theta1"], 0.01)
    assert abs(measured / expected - 1) < 1e-3, (measured, expected)
    assert np.max(np.abs(out["psi1"])) < 1e-9  # planar stays planar


def double_pendulum_modes(m1: float, m2: float, L1: float, L2: float, I_cm: float, g: float):
    """Linearised planar hook + beam: M q'' + K q = 0 with q = (theta1, theta2)."""
    M = np.array([[(m1 + m2) * L1**2, m2 * L1 * L2], [m2 * L1 * L2, m2 * L2**2 + I_cm]])
    K = np.diag([(m1 + m2) * g * L1, m2 * g * L2])
    w2, vecs = np.linalg.eig(np.linalg.solve(M, K))
    order = np.argsort(w2)
    return np.sqrt(w2[order]), vecs[:, order]


def assert_mode_frequency(p: CraneParams, omegas: np.ndarray, vecs: np.ndarray, mode: int) -> None:
    """Start the plant in a mode shape (1 deg) and check its period against the mode's."""
    shape = vecs[:, mode] / np.max(np.abs(vecs[:, mode])) * math.radians(1.0)
    crane = ExudynCrane(p)
    crane.setup(0.0, {"theta1_0": shape[0], "theta2_0": shape[1], "taglines": 0})
    h = 0.005 if mode == 1 else 0.01
    out = run(crane, 6 * 2 * math.pi / omegas[mode], h=h)
    measured = 2 * math.pi / period(out["theta1"], h)
    assert abs(measured / omegas[mode] - 1) < 0.01, (measured, omegas)


@pytest.mark.parametrize("mode", [0, 1])
def test_double_pendulum_frequencies(mode):
    p = override(rig("hook", "sbp"), {"damping_ratio": 0.0})
    m1, m2, L1, L2, r = (
        p.hook.mass,
        p.payload.mass,
        p.hoist.length,
        p.payload.half_length,
        p.payload.radius,
    )
    I_cm = m2 * (2 * L2) ** 2 / 12 + m2 * r * r / 4
    omegas, vecs = double_pendulum_modes(m1, m2, L1, L2, I_cm, p.gravity)
    assert_mode_frequency(p, omegas, vecs, mode)


def _energy(crane: ExudynCrane) -> float:
    """Kinetic + gravity + rope strain energy of hook and beam (structure at rest)."""
    mbs, hd, p = crane.mbs, crane._handles, crane.params
    ov = exu.OutputVariableType
    e = 0.0
    v = mbs.GetNodeOutput(hd.hook_node, ov.Velocity)
    x = mbs.GetNodeOutput(hd.hook_node, ov.Position)
    e += 0.5 * p.hook.mass * float(v @ v) + p.hook.mass * p.gravity * float(x[2])
    if hd.beam_node is not None:
        m2, L2, r = p.payload.mass, p.payload.half_length, p.payload.radius
        inertia = np.diag([m2 * (2 * L2) ** 2 / 12 + m2 * r * r / 4] * 2 + [m2 * r * r / 2])
        vb = mbs.GetNodeOutput(hd.beam_node, ov.Velocity)
        xb = mbs.GetNodeOutput(hd.beam_node, ov.Position)
        w = mbs.GetNodeOutput(hd.beam_node, ov.AngularVelocityLocal)
        e += (
            0.5 * m2 * float(vb @ vb) + 0.5 * float(w @ inertia @ w) + m2 * p.gravity * float(xb[2])
        )
    stretch = mbs.GetObjectOutput(hd.hoist, ov.Distance) - mbs.GetObjectParameter(
        hd.hoist, "referenceLength"
    )
    k = mbs.GetObjectParameter(hd.hoist, "stiffness")
    e += 0.5 * k * max(stretch, 0.0) ** 2
    return e


def test_energy_is_conserved_without_damping():
    """No damping, no ship motion, no taglines, 3D swing of both bodies: drift < 1e-4 in 100 s."""
    p = override(rig("hook", "sbp"), {"damping_ratio": 0.0})
    crane = ExudynCrane(p)
    crane.setup(
        0.0,
        {
            "theta1_0": math.radians(3),
            "psi1_0": math.radians(2),
            "theta2_0": math.radians(-2),
            "psi2_0": math.radians(4),
            "taglines": 0,
        },
    )
    e0 = _energy(crane)
    energies = []
    for k in range(10000):
        crane.do_step(k * 0.01, 0.01)
        if k % 100 == 99:
            energies.append(_energy(crane))
    # Relative to the swing energy: the total includes an arbitrary potential datum, and
    # dividing by it would hide any drift.
    swing = e0 - _rest_energy(p)
    drift = np.max(np.abs(np.array(energies) - e0)) / swing
    assert swing > 0.1  # about 0.4 J of swing
    assert drift < 1e-4, drift


def _rest_energy(p) -> float:
    """Energy of the same crane hanging at rest (the reference for the swing energy)."""
    crane = ExudynCrane(p)
    crane.setup(0.0, {"taglines": 0})
    return _energy(crane)


def test_frames_payload_held_to_the_jib_reads_zero_angles():
    """Ship rolling and pitching, hook sea-fastened to the jib: crane-frame angles stay 0."""
    p = rig("hook", "regular")
    crane = ExudynCrane(p)
    amp_r, w_r, amp_p, w_p = math.radians(6), 2 * math.pi / 6, math.radians(4), 2 * math.pi / 8

    def ship(t: float) -> dict[str, float]:
        return {
            "roll": amp_r * math.sin(w_r * t),
            "roll_dot": amp_r * w_r * math.cos(w_r * t),
            "roll_ddot": -amp_r * w_r**2 * math.sin(w_r * t),
            "pitch": amp_p * math.sin(w_p * t),
            "pitch_dot": amp_p * w_p * math.cos(w_p * t),
            "pitch_ddot": -amp_p * w_p**2 * math.sin(w_p * t),
        }

    crane.set_inputs(ship(0.0))
    crane.setup(0.0, {"taglines": 0, "sea_fastened": 1})
    out = run(crane, 10.0, inputs=ship)
    for a in ("theta1", "psi1"):
        assert np.max(np.abs(out[a])) < 1e-6, a
        assert np.max(np.abs(out[f"{a}_dot"])) < 1e-5, a
    # ... and the structure really moved: the ship + crane structure is tilted now.
    att = crane.mbs.GetObjectParameter(crane._handles.structure, "referenceRotation")
    assert abs(float(np.asarray(att)[2][1])) > 0.01


def test_free_hook_swings_when_the_ship_rolls():
    p = rig("hook", "regular")
    crane = ExudynCrane(p)
    amp, w = math.radians(4), math.pi / 3  # rig condition 1 roll

    def ship(t: float) -> dict[str, float]:
        return {
            "roll": amp * math.sin(w * t),
            "roll_dot": amp * w * math.cos(w * t),
            "roll_ddot": -amp * w * w * math.sin(w * t),
        }

    crane.set_inputs(ship(0.0))
    crane.setup(0.0, {"taglines": 0})
    out = run(crane, 12.0, inputs=ship)
    # roll about x swings the hook out of the jib plane (psi), not in it
    assert np.max(np.abs(out["psi1"])) > math.radians(1.0)
    assert np.max(np.abs(out["theta1"])) < 0.2 * np.max(np.abs(out["psi1"]))


def test_rope_never_pushes():
    """A mass moving toward the rope's anchor: zero force while slack, tension when taut."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(ObjectGround())
    m0 = mbs.AddMarker(MarkerBodyPosition(bodyNumber=ground, localPosition=[0, 0, 0]))
    node = mbs.AddNode(NodePoint(referenceCoordinates=[1.0, 0, 0], initialVelocities=[-1.0, 0, 0]))
    body = mbs.AddObject(MassPoint(nodeNumber=node, mass=1.0))
    m1 = mbs.AddMarker(MarkerBodyPosition(bodyNumber=body, localPosition=[0, 0, 0]))
    keep: list = []
    rope = add_rope(mbs, (m0, m1), length=1.0, stiffness=1e4, damping=10.0, keep=keep)
    mbs.Assemble()
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.numberOfSteps = 1
    ss.timeIntegration.endTime = 1e-3
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, ss)
    forces, distances = [], []
    for k in range(600):  # 0.6 s: moves 0.6 m toward the anchor, never comes back
        solver.it.startTime, solver.it.endTime = k * 1e-3, (k + 1) * 1e-3
        assert solver.SolveSteps(mbs, ss)
        force = mbs.GetObjectOutput(rope, exu.OutputVariableType.Force)
        forces.append(float(np.linalg.norm(force)))
        distances.append(mbs.GetObjectOutput(rope, exu.OutputVariableType.Distance))
    # The rope shortened to 0.4 m of its 1 m length and never pushed back.
    assert min(distances) < 0.45
    assert max(forces) == 0.0
    v = mbs.GetNodeOutput(node, exu.OutputVariableType.Velocity)
    assert v[0] == pytest.approx(-1.0, abs=1e-9)  # no force ever acted on the mass


def test_taglines_pull_toward_their_anchors():
    p = rig("hook", "regular")
    crane = ExudynCrane(p)
    crane.setup(0.0, {"taglines": 1})
    crane.set_inputs({"tension_cmd_1": 40.0, "tension_cmd_4": 0.0})
    out = run(crane, 1.0)
    assert out["theta1"][-1] > math.radians(1.0)  # pulled toward F (+x)
    assert out["tension_meas_1"][-1] == pytest.approx(40.0, rel=1e-3)  # the winch got there
    assert 0 < out["tension_meas_1"][2] < 40.0  # through its lag and rate limit


def test_nan_input_raises_step_error_naming_it():
    crane = ExudynCrane(rig("hook", "regular"))
    crane.setup(0.0, {})
    crane.set_inputs({"roll_dot": float("nan")})
    with pytest.raises(StepError, match="input 'roll_dot' is nan") as err:
        crane.do_step(0.0, 0.01)
    assert err.value.component == "crane" and err.value.t == 0.0


@pytest.mark.parametrize("clamping_force,slips", [(115.0, False), (0.05, True)])
def test_gripper_holds_below_slip_torque_and_slips_above(clamping_force, slips):
    """ASPD and beam start in line with the rope at 10 deg. Swinging, the double pendulum
    loads the clamp with about 0.7 N m: the rig's 115 N clamp (slip torque 3.45 N m from
    the Eq. 9 force) holds it with a clamp rotation of ~0.35 mrad; a 0.05 N clamp
    (1.5 mN m) lets the beam slip, and the torque it carries stays near its slip torque."""
    p = override(rig("aspd", "sbp"), {"clamping_force": clamping_force})
    crane = ExudynCrane(p)
    crane.setup(0.0, {"theta1_0": math.radians(10), "theta2_0": math.radians(10), "taglines": 0})
    rotation = torque = 0.0
    for k in range(500):
        crane.do_step(k * 0.01, 0.01)
        grip = crane._handles.gripper
        rot = crane.mbs.GetObjectOutput(grip, exu.OutputVariableType.Rotation)
        tq = crane.mbs.GetObjectOutput(grip, exu.OutputVariableType.TorqueLocal)
        rotation = max(rotation, float(np.linalg.norm(rot)))
        torque = max(torque, float(np.linalg.norm(tq)))
    slip = crane.get_outputs()["gripper_slip"]
    if slips:
        assert slip > 0.03 and rotation > 0.005
        assert torque < 5 * p.gripper.slip_torque  # capped (explicitly, once per step)
    else:
        assert slip == 0.0 and rotation < 0.002
        assert torque < p.gripper.slip_torque


def test_model_writes_no_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    crane = ExudynCrane(rig("aspd", "sbp"))
    crane.setup(0.0, {"theta1_0": 0.05})
    for k in range(50):
        crane.do_step(k * 0.01, 0.01)
    crane.terminate()
    assert list(tmp_path.iterdir()) == []


def test_ancf_rope_and_spring_rope_agree_on_the_period():
    periods = {}
    for model in ("spring", "ancf"):
        p = override(rig("hook", "regular"), {"hoist.model": model})
        crane = ExudynCrane(p)
        crane.setup(0.0, {"theta1_0": math.radians(2.0), "taglines": 0})
        out = run(crane, 12.0)
        periods[model] = period(out["theta1"], 0.01)
    assert abs(periods["ancf"] / periods["spring"] - 1) < 0.02, periods
