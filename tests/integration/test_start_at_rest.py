"""A run starts where it should: every state rate at t0.

The plant is built at rest in the crane frame in the ship's pose at t0, the hoist rope at its
static stretch. Its rate of length is then zero, so at t0 the rope's damper carries no force,
whatever the ship's roll, pitch and heave rates. The solver computes the initial accelerations
when it is initialised: the damper must already see the jib head's velocity then (before the
fix it saw none from roll and pitch: a false damper force of d v_D . e, 12 N on the rig's
160 N weight at 0.1 rad/s roll, on the first step of every rolling run).

Judged on the solver's own state at t0 (Exudyn's ODE2 coordinates, their rates and the initial
accelerations), against values built here from the geometry and Newton's law.
"""

from __future__ import annotations

import math

import exudyn as exu
import numpy as np
import pytest

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale, rig
from exudyn_model.crane import initial_state
from exudyn_model.params import CraneParams, override

OV = exu.OutputVariableType

#: a rolling, pitching ship at t0 (rad, rad/s, rad/s2): rates of a paper sea's size
ROLLING = {"roll": 0.03, "roll_dot": 0.04, "roll_ddot": -0.01}
PITCHING = {"pitch": -0.01, "pitch_dot": 0.02, "pitch_ddot": 0.005}
HEAVING = {"heave": 0.2, "heave_dot": 0.3, "heave_ddot": -0.1}
MOTIONS = {
    "roll_pitch": ROLLING | PITCHING,
    "heave": HEAVING,
    "roll_pitch_heave": ROLLING | PITCHING | HEAVING,
}

CONFIGS = {
    "rig_aspd_sbp": lambda: rig("aspd", "sbp"),  # Table 5 MTAPS
    "rig_aspd_regular": lambda: rig("aspd", "regular"),  # Table 4 with
    "rig_hook_regular": lambda: rig("hook", "regular"),
    "full_scale_aspd_sbp": lambda: full_scale("aspd", "sbp"),  # Tables 2, 3 MTAPS
    "full_scale_hook_sbp": lambda: full_scale("hook", "sbp"),  # Tables 2, 3 MTAS
}


def _started(p: CraneParams, ship: dict[str, float], setup: dict[str, float]) -> ExudynCrane:
    crane = ExudynCrane(p)
    crane.set_inputs(ship)
    crane.setup(0.0, setup)
    return crane


def _state(crane: ExudynCrane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The solver's ODE2 coordinates, velocities and (initial) accelerations."""
    sd = crane.mbs.systemData
    return (
        np.array(sd.GetODE2Coordinates()),
        np.array(sd.GetODE2Coordinates_t()),
        np.array(sd.GetODE2Coordinates_tt()),
    )


def _initial_accelerations(p: CraneParams, ship: dict[str, float], setup: dict) -> np.ndarray:
    crane = _started(p, ship, setup)
    acc = _state(crane)[2]
    crane.terminate()
    return acc


@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("motion", sorted(MOTIONS))
def test_rope_damper_carries_no_force_at_t0_of_a_moving_ship(config, motion):
    """The rope's length does not change at t0 (everything at rest in the crane frame), so the
    rope's damping cannot change the initial accelerations: the same plant without rope
    damping starts with the same ones, every coordinate (taglines at pretension)."""
    p = CONFIGS[config]()
    ship = MOTIONS[motion]
    setup = {"taglines": 1, "tension_0": 0.1 * p.hanging_mass * p.gravity, "theta1_0": 0.01}
    damped = _initial_accelerations(p, ship, setup)
    undamped = _initial_accelerations(override(p, {"damping_ratio": 0.0}), ship, setup)
    assert np.max(np.abs(damped)) > 1e-3  # a moving ship: the plant does accelerate
    # A false damper force F shows as F / m on the suspended body (rig 0.8 m/s2 at 0.1 rad/s).
    np.testing.assert_allclose(damped, undamped, rtol=0.0, atol=1e-8)


def _jib_head_velocity(st: dict) -> np.ndarray:
    """World velocity of the jib head D at t0: the crane frame turns about O1 = [0, 0, heave]
    at omega and heaves with it."""
    o1 = np.array([0.0, 0.0, st["heave"]])
    return np.cross(st["omega"], st["D"] - o1) + np.array([0.0, 0.0, st["heave_dot"]])


@pytest.mark.parametrize("motion", sorted(MOTIONS))
def test_hook_starts_with_newtons_law_at_t0(motion):
    """Rig hook with a regular payload (a point mass) on a rolling, pitching (heaving) ship,
    taglines at pretension: its velocity at t0 is D's carried velocity plus rest in the crane
    frame (the rope's rate of length zero), and its initial acceleration is (rope at static
    stretch, no damper force + taglines' pull + weight) / m, built here from the geometry."""
    p = rig("hook", "regular")
    ship = {"roll": 0.0, "roll_dot": 0.0, "roll_ddot": 0.0} | MOTIONS[motion]
    ship = {"pitch": 0.0, "pitch_dot": 0.0, "pitch_ddot": 0.0} | ship
    tension = 20.0
    crane = _started(p, ship, {"taglines": 1, "tension_0": tension})
    hd = crane.handles
    st = initial_state(
        p,
        0.0,
        0.0,
        0.0,
        0.0,
        (ship["roll"], ship["roll_dot"], ship["roll_ddot"]),
        (ship["pitch"], ship["pitch_dot"], ship["pitch_ddot"]),
        (ship.get("heave", 0.0), ship.get("heave_dot", 0.0), ship.get("heave_ddot", 0.0)),
    )
    i = crane.mbs.GetNodeODE2Index(hd.hook_node)
    x = np.array(crane.mbs.GetNodeOutput(hd.hook_node, OV.Position))
    v = np.array(crane.mbs.GetNodeOutput(hd.hook_node, OV.Velocity))
    a = _state(crane)[2][i : i + 3]
    rope = st["D"] - x
    length = float(np.linalg.norm(rope))
    e = rope / length  # hook -> D
    np.testing.assert_allclose(x, st["hoist_end"], rtol=0.0, atol=1e-12)
    v_d = _jib_head_velocity(st)
    assert abs(float((v - v_d) @ e)) < 1e-12  # the rope's rate of length at t0
    np.testing.assert_allclose(v, v_d + np.cross(st["omega"], x - st["D"]), atol=1e-12)
    mass = p.hook.mass + p.payload.mass
    stretch = p.hanging_mass * p.gravity / p.hoist.stiffness
    rope_force = p.hoist.stiffness * (length - (p.hoist.length - stretch)) * e
    anchors = [st["O2"] + st["attitude"] @ np.asarray(a_) for a_ in p.geometry.anchors()]
    pulls = sum(tension * (q - x) / np.linalg.norm(q - x) for q in anchors)
    expected = (rope_force + pulls) / mass + np.array([0.0, 0.0, -p.gravity])
    crane.terminate()
    np.testing.assert_allclose(a, expected, rtol=0.0, atol=1e-7)


@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_still_ship_starts_at_rest(config):
    """Calm water, hanging straight, taglines detached: every velocity at t0 is exactly zero
    and every initial acceleration is round-off (the rope at its static stretch carries the
    weight), and the swing rates stay round-off over the first step."""
    p = CONFIGS[config]()
    crane = _started(p, {}, {"taglines": 0})
    _, qt, qtt = _state(crane)
    assert np.all(qt == 0.0)
    assert np.max(np.abs(qtt)) < 1e-9 * p.gravity, np.max(np.abs(qtt))
    out0 = crane.get_outputs()
    crane.do_step(0.0, 0.01)
    out1 = crane.get_outputs()
    crane.terminate()
    for rate in ("theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot"):
        assert out0[rate] == 0.0, rate
        assert abs(out1[rate]) < 1e-9, (rate, out1[rate])
    assert math.isclose(out1["hoist_length"], p.hoist.length, rel_tol=1e-9)
