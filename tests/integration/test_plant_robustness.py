"""Constant in-band tagline tensions never make the Exudyn plant's solver fail.

Found while designing the positioning controller: the rig hook with a regular payload, calm sea,
constant tensions [18.01, 33.99, 33.99, 41.99] N failed at t = 16.24 s ("reduction of step size
reached minimum step size") while the hook hung still. A plant at rest is Newton's hardest case:
each step starts almost in equilibrium, so Exudyn's relative goal (1e-8 of the step's initial
residual) lies below the round-off of the stiff rope's force and only the absolute tolerance can
stop it; Exudyn's 1e-10 N sat at that round-off (ExudynCrane._newton_absolute_tolerance). Every
hook plant started at rest failed within 17 s before the fix.

Each case starts the plant at rest at its static equilibrium for the tensions (the linear
model's operating point), with the winches already at their commands, so nothing but the sea
moves it. Tensions: the pretensions F_s, the case above, and six corners of the band box
F_s +- delta (the bands `mtaps run` gives the controllers). Seas: calm and the configuration's
regular sea (rig condition 1, sea state 4). The singular tagline geometry (an attachment at its
anchor) is a genuine limit: its error must name it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import full_scale, rig
from exudyn_model.crane import initial_state
from exudyn_model.linear import D_NAMES, linearize, ship_inputs
from exudyn_model.params import CraneParams
from orchestrator.component import StepError
from orchestrator.system import SHIP_PRESETS, default_controller_params

H = 0.01
SECONDS = 45.0
CONFIGS = {"rig": rig, "full_scale": full_scale}
SEAS = {"rig": "rig_condition_1", "full_scale": "sea_state_4"}
PLANTS = [
    ("rig", "hook", "regular"),
    ("rig", "aspd", "sbp"),
    ("full_scale", "aspd", "sbp"),
    ("full_scale", "hook", "regular"),
]
#: Band positions z (tension = F_s + z delta): F_s, the issue's case, six band-box corners.
BAND_POINTS = [
    (0.0, 0.0, 0.0, 0.0),
    (-0.7993, 0.7492, 0.7492, 0.7993),  # rig: [18.01, 33.99, 33.99, 41.99] N
    (1.0, 1.0, 1.0, 1.0),
    (-1.0, -1.0, -1.0, -1.0),
    (1.0, -1.0, -1.0, 1.0),
    (-1.0, 1.0, 1.0, -1.0),
    (1.0, 1.0, -1.0, -1.0),
    (-1.0, -1.0, 1.0, 1.0),
]
ISSUE_TENSIONS = [18.01, 33.99, 33.99, 41.99]
#: Calm sea: largest swing-angle deviation from the start, deg. Hooks stay within 0.003 deg; an
#: ASPD starts at zero yaw (setup cannot set its equilibrium yaw) and at the asymmetric corners
#: swings up to 0.7 deg (full scale; rig 0.2 deg) about its equilibrium.
AT_REST_DEG = {"hook": 0.01, "aspd": 1.0}


def bands(p: CraneParams) -> tuple[np.ndarray, np.ndarray]:
    """F_s and delta the controllers get for this plant (as `mtaps run`)."""
    c = default_controller_params(p)
    return (
        np.array([c[f"F_s_{j}"] for j in range(1, 5)]),
        np.array([c[f"delta_{j}"] for j in range(1, 5)]),
    )


def run_at_rest(
    p: CraneParams, tensions: list[float], sea: str, seconds: float
) -> tuple[float, str | None]:
    """Start `p` at rest at its static equilibrium for constant `tensions` and run it.

    Returns (largest swing-angle deviation from the start, rad; the StepError or None)."""
    start = linearize(p, tensions, [0.0] * 4).y0[:4]
    t = np.arange(0.0, seconds + H / 2, H)
    d = ship_inputs(t, SHIP_PRESETS[sea])
    crane = ExudynCrane(p)
    crane.set_inputs({n: d[0, i] for i, n in enumerate(D_NAMES)})
    crane.set_inputs({f"tension_cmd_{j}": v for j, v in enumerate(tensions, 1)})
    angles = ("theta1", "psi1", "theta2", "psi2")
    crane.setup(
        0.0,
        {f"{a}_0": float(v) for a, v in zip(angles, start, strict=True)}
        | {f"tension_0_{j}": v for j, v in enumerate(tensions, 1)},
    )
    deviation = 0.0
    try:
        for k in range(t.size - 1):
            crane.set_inputs({n: d[k, i] for i, n in enumerate(D_NAMES)})
            crane.do_step(t[k], H)
            o = crane.get_outputs()
            deviation = max(deviation, *(abs(o[a] - v) for a, v in zip(angles, start, strict=True)))
    except StepError as e:
        return deviation, str(e)
    finally:
        crane.terminate()
    return deviation, None


def sweep(plant: tuple[str, str, str], sea: str, points, seconds: float) -> list[str]:
    """Run every band point; one line per failure."""
    config, suspension, payload = plant
    p = CONFIGS[config](suspension, payload)
    f_s, delta = bands(p)
    failures = []
    for z in points:
        tensions = [float(x) for x in f_s + np.asarray(z) * delta]
        deviation, error = run_at_rest(p, tensions, sea, seconds)
        if error is not None:
            failures.append(f"{'/'.join(plant)} {sea} tensions {np.round(tensions, 2)} N: {error}")
        elif sea == "calm":  # the premise: the plant (nearly) rests
            limit = AT_REST_DEG[suspension]
            assert deviation < math.radians(limit), (plant, tensions, math.degrees(deviation))
    return failures


def test_issue_case_rig_hook_regular_payload_calm() -> None:
    """The case as found: hook started vertical, 30 s (it failed at 16.24 s); the hook hangs
    still (theta1 -0.005 deg) and the solver takes every step."""
    crane = ExudynCrane(rig("hook", "regular"))
    cmd = {f"tension_cmd_{j}": v for j, v in enumerate(ISSUE_TENSIONS, 1)}
    crane.set_inputs(cmd)
    crane.setup(
        0.0, {"taglines": 1} | {f"tension_0_{j}": v for j, v in enumerate(ISSUE_TENSIONS, 1)}
    )
    theta1 = []
    for k in range(3000):
        crane.do_step(k * H, H)
        theta1.append(crane.get_outputs()["theta1"])
    crane.terminate()
    assert np.max(np.abs(theta1)) < math.radians(0.01)


@pytest.mark.parametrize("sea_kind", ["calm", "regular"])
@pytest.mark.parametrize("plant", PLANTS, ids=["/".join(p) for p in PLANTS])
def test_constant_in_band_tensions_never_fail(plant: tuple[str, str, str], sea_kind: str) -> None:
    sea = "calm" if sea_kind == "calm" else SEAS[plant[0]]
    failures = sweep(plant, sea, BAND_POINTS, SECONDS)
    assert not failures, "\n".join(failures)


def test_newton_goal_lies_above_the_rope_round_off() -> None:
    """The absolute tolerance exceeds the rope force's round-off step, EA/L x ulp(|position|),
    by far (rig and full scale; else a plant at rest stalls Newton as in the issue)."""
    for config in CONFIGS.values():
        p = config("aspd", "sbp")
        crane = ExudynCrane(p)
        crane.setup(0.0, {"tension_0": 0.0})
        goal = crane._ss.timeIntegration.newton.absoluteTolerance
        crane.terminate()
        start = initial_state(p, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        reach = 2.0 * float(np.max(np.abs(start["hoist_end"])))  # the hook swings, ship rolls
        round_off = p.hoist.EA / p.hoist.length * float(np.spacing(reach))
        assert goal > 1000.0 * round_off, (p.name, goal, round_off)


def test_singular_tagline_geometry_is_named() -> None:
    """Anchor F placed at the hook (F straight below the jib head by the hoist length): the
    step fails, and the error names the singular tagline instead of only Exudyn's words."""
    p = rig("hook", "regular")
    g = dataclasses.replace(
        p.geometry, L_O2E=p.geometry.L_O2D, beta1=math.pi / 2, L_EF=p.hoist.length
    )
    crane = ExudynCrane(dataclasses.replace(p, geometry=g))
    crane.set_inputs({"tension_cmd_1": 30.0})
    crane.setup(0.0, {"tension_0_1": 30.0})
    with pytest.raises(StepError, match=r"singular tagline geometry: tagline 1 \(to F\)"):
        for k in range(100):
            crane.do_step(k * H, H)
