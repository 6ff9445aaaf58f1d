"""MtapsController: each branch of the tension law and of the clamp, NFTSMC, faults.

The "easy" geometry makes every tagline a 3-4-5 triangle with the hook at theta = psi = 0:
u1 = (0.6, 0, 0.8) to F, u2 = (0, 0.6, 0.8) to S, u3 = (0, -0.6, 0.8) to N,
u4 = (-0.6, 0, 0.8) to K. Pretensions 30/25/25/30 N, thresholds 15/12/12/15 N (the rig's),
so the bands are [15, 45], [13, 37], [13, 37], [15, 45] N.
"""

from __future__ import annotations

import math

import pytest
from fmpy.fmi1 import FMICallException

from tests.fmus import controller_reference as ref

CMD = [f"tension_cmd_{j}" for j in range(1, 5)]
STATE0 = {
    "theta1": 0.0,
    "psi1": 0.0,
    "theta1_dot": 0.0,
    "psi1_dot": 0.0,
    "theta2": 0.0,
    "psi2": 0.0,
    "theta2_dot": 0.0,
    "psi2_dot": 0.0,
    "hoist_length": 4.0,
}


@pytest.fixture
def ctrl(controller_fmu, open_fmu):
    """Controller in the easy geometry; tests pass the gains they need."""

    def make(**params: float):
        fmu = open_fmu(controller_fmu)
        fmu.initialize({**ref.EASY_GEOMETRY, **params})
        return fmu

    return make


def command(fmu, **inputs: float) -> list[float]:
    fmu.set(**{**STATE0, **inputs})
    return fmu.get(*CMD)


# ---- tension law (mode 1), hand-computed --------------------------------------------


def test_moving_toward_F_tagline_4_pulls_back(ctrl):
    # theta1_dot > 0: tagline 1 holds 30 N; dFx = -(K*0 + 50*0.1) = -5 N, so tagline 4 adds
    # 5 / 0.6 N: 30 + 8.333 = 38.333 N. Psi branch (psi1_dot = 0 <= 0): tagline 3 active, dFy 0.
    fmu = ctrl(K=100.0, B=50.0)
    t = command(fmu, theta1_dot=0.1)
    assert t == pytest.approx([30.0, 25.0, 25.0, 30.0 + 5.0 / 0.6], abs=1e-12)
    fx, fy = fmu.get("fx", "fy")
    assert fx == pytest.approx(30 * 0.6 - t[3] * 0.6, abs=1e-12)  # = -5 N: opposes the motion
    assert fx == pytest.approx(-5.0, abs=1e-12)
    assert fy == pytest.approx(0.0, abs=1e-12)


def test_moving_toward_K_tagline_1_pulls_back(ctrl):
    # theta1_dot <= 0: tagline 4 holds; dFx = +5 N, tagline 1 = 30 + 5/0.6.
    fmu = ctrl(K=100.0, B=50.0)
    assert command(fmu, theta1_dot=-0.1) == pytest.approx([30.0 + 5.0 / 0.6, 25, 25, 30], abs=1e-12)
    assert fmu.get("fx")[0] == pytest.approx(5.0, abs=1e-12)


def test_moving_toward_N_tagline_2_pulls_back(ctrl):
    # psi1_dot > 0 (toward N, -y): tagline 3 holds; dFy = +50*0.1 = 5 N, tagline 2 = 25 + 5/0.6.
    fmu = ctrl(K=100.0, B=50.0)
    assert command(fmu, psi1_dot=0.1) == pytest.approx([30, 25.0 + 5.0 / 0.6, 25, 30], abs=1e-12)
    assert fmu.get("fy")[0] == pytest.approx(5.0, abs=1e-12)


def test_moving_toward_S_tagline_3_pulls_back(ctrl):
    fmu = ctrl(K=100.0, B=50.0)
    assert command(fmu, psi1_dot=-0.1) == pytest.approx([30, 25, 25.0 + 5.0 / 0.6, 30], abs=1e-12)
    assert fmu.get("fy")[0] == pytest.approx(-5.0, abs=1e-12)


def test_upper_clamp(ctrl):
    # dFx = -50*0.5 = -25 N -> tagline 4 would need 30 + 41.7 N; the band stops it at 45 N.
    fmu = ctrl(K=0.0, B=50.0)
    assert command(fmu, theta1_dot=0.5, psi1_dot=-0.5) == pytest.approx([30, 25, 37, 45], abs=1e-12)


def test_lower_clamp_when_stiffness_outweighs_damping(ctrl):
    # Eq. 51 picks the active tagline by the sign of the rate. theta1 = -0.3, theta1_dot = +0.01:
    # tagline 4 is active but dFx = -(200*(-0.3) + 50*0.01) = +59.5 N, so it must slacken:
    # 30 - 59.5 / c4 with c4 = (3 - 4 sin 0.3) / |K - P1| -> far below 15 N, clamped to 15.
    fmu = ctrl(K=200.0, B=50.0)
    t = command(fmu, theta1=-0.3, theta1_dot=0.01)
    rx, rz = -3.0 + 4.0 * math.sin(0.3), 4.0 * math.cos(0.3)  # K - P1
    c4 = -rx / math.hypot(rx, rz)
    assert 30.0 - 59.5 / c4 < 15.0
    assert t == pytest.approx([30.0, 25.0, 25.0, 15.0], abs=1e-12)


def test_active_tagline_inside_band_with_angle(ctrl):
    # psi1 = 0.1, psi1_dot = 0 (<= 0): tagline 3 active; dFy = 30*0.1 = 3 N, so tagline 3
    # goes below its pretension: 25 - 3 / c3, c3 = -u3y = (3 - 4 sin 0.1) / |N - P1|.
    fmu = ctrl(K=30.0, B=50.0)
    t = command(fmu, psi1=0.1)
    ry = -3.0 + 4.0 * math.sin(0.1)  # N.y - P1.y
    rz = 4.0 * math.cos(0.1)
    rx = 3.0 - (3.0 + 0.0)  # the hook stays at x = 3
    c3 = -ry / math.sqrt(rx * rx + ry * ry + rz * rz)
    assert t == pytest.approx([30.0, 25.0, 25.0 - 3.0 / c3, 30.0], abs=1e-12)
    assert 13.0 < t[2] < 25.0


def test_general_state_matches_reference(ctrl):
    fmu = ctrl(K=40.0, B=30.0)
    state = {
        **STATE0,
        "theta1": 0.12,
        "theta1_dot": -0.07,
        "psi1": -0.05,
        "psi1_dot": 0.04,
        "hoist_length": 3.7,
    }
    p = {**ref.RIG_DEFAULTS, **ref.EASY_GEOMETRY, "K": 40.0, "B": 30.0}
    assert command(fmu, **state) == pytest.approx(ref.tension_law(p, state), abs=1e-11)


def test_rig_defaults_match_reference(controller_fmu, open_fmu):
    fmu = open_fmu(controller_fmu).initialize()
    for state in (
        {"theta1": 0.05, "theta1_dot": 0.2, "psi1": 0.03, "psi1_dot": -0.1},
        {"theta1": -0.2, "theta1_dot": -0.3, "psi1": -0.1, "psi1_dot": 0.25},
    ):
        s = {**STATE0, "hoist_length": 1.2, **state}
        assert command(fmu, **s) == pytest.approx(ref.tension_law(ref.RIG_DEFAULTS, s), abs=1e-11)


def test_mode_0_commands_pretensions(ctrl):
    fmu = ctrl(K=100.0, B=50.0, mode=0)
    assert command(fmu, theta1=0.2, theta1_dot=0.5, psi1_dot=-0.3) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [0]


def test_gains_are_tunable_while_stepping(ctrl):
    fmu = ctrl(K=0.0, B=50.0)
    assert command(fmu, theta1_dot=0.1)[3] == pytest.approx(30 + 5 / 0.6)
    fmu.slave.doStep(0.0, 0.01)
    fmu.set(B=20.0)
    assert fmu.get("tension_cmd_4")[0] == pytest.approx(30 + 2 / 0.6)


# ---- NFTSMC (mode 2) ------------------------------------------------------------------


def test_nftsmc_hand_computed(ctrl):
    # theta1 = psi1 = 0, theta1_dot = 0.3, no beam (m2 = 0), m1 = 0.1 kg, L1 = 4 m:
    # drift b = 0; s = k2 0.3^(5/3); eq = 0.3^(1/3) / (beta k2);
    # fx = (-eq - 20 s - 4 sgn s) * m1 L1 = about -2.46 N; all-at-pretension resultant is 0,
    # so tagline 4 (the one pulling toward -x) adds |fx| / 0.6.
    fmu = ctrl(mode=2, m1=0.1, m2=0.0)
    s = 0.5 * 0.3 ** (5 / 3)
    eq = 0.3 ** (1 / 3) / ((5 / 3) * 0.5)
    fx = (-eq - 20 * s - 4) * 0.1 * 4.0
    assert fx == pytest.approx(-2.459, abs=1e-3)
    t = command(fmu, theta1_dot=0.3)
    assert t == pytest.approx([30.0, 25.0, 25.0, 30.0 - fx / 0.6], abs=1e-12)
    assert fmu.get("fx")[0] == pytest.approx(fx, abs=1e-12)


@pytest.mark.parametrize(
    "state",
    [
        {
            "theta1": 0.1,
            "theta1_dot": 0.2,
            "psi1": -0.05,
            "psi1_dot": 0.1,
            "theta2": 0.15,
            "psi2": -0.02,
            "theta2_dot": 0.1,
            "psi2_dot": -0.05,
        },
        {
            "theta1": -0.02,
            "theta1_dot": -0.01,
            "psi1": 0.03,
            "psi1_dot": -0.02,
            "theta2": 0.0,
            "psi2": 0.05,
            "theta2_dot": 0.0,
            "psi2_dot": 0.3,
        },
        {
            "theta1": 0.0,
            "theta1_dot": 0.0,
            "psi1": 0.0,
            "psi1_dot": 0.0,
            "theta2": 0.0,
            "psi2": 0.0,
            "theta2_dot": 0.0,
            "psi2_dot": 0.0,
        },
    ],
)
@pytest.mark.parametrize("m1", [0.02, 6.0])
def test_nftsmc_matches_reference(controller_fmu, open_fmu, state, m1):
    p = {**ref.RIG_DEFAULTS, "m1": m1}
    fmu = open_fmu(controller_fmu).initialize({"mode": 2, "m1": m1})
    meas = (31.0, 24.0, 26.5, 29.0)
    s = {**STATE0, "hoist_length": 1.2, **state}
    fmu.set(**{f"tension_meas_{j + 1}": meas[j] for j in range(4)})
    got = command(fmu, **s)
    want = ref.nftsmc(p, {**s, "tension_meas": meas})
    assert got == pytest.approx(want, abs=1e-10)
    assert fmu.get("fault") == [0]


def test_nftsmc_opposes_the_swing(ctrl):
    """Moving toward F the resultant x force points toward K, and vice versa (easy geometry:
    the all-at-pretension resultant is zero at theta = 0)."""
    fmu = ctrl(mode=2, m1=0.05, m2=0.0)
    command(fmu, theta1_dot=0.2)
    toward_f = fmu.get("fx")[0]
    command(fmu, theta1_dot=-0.2)
    toward_k = fmu.get("fx")[0]
    command(fmu, psi1_dot=0.2)
    toward_n = fmu.get("fy")[0]
    assert toward_f < 0.0 < toward_k
    assert toward_n > 0.0  # psi1 > 0 is toward N (-y): the force points to +y


# ---- faults ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        {"theta1": math.nan},
        {"psi1": math.inf},
        {"theta1_dot": -math.inf},
        {"psi2_dot": math.nan},
        {"theta2": 1.2},  # beyond angle_max (60 deg)
        {"psi1_dot": 11.0},  # beyond rate_max
        {"hoist_length": 0.01},
        {"hoist_length": 1e300},
        {"hoist_length": math.nan},
        {"tension_meas_3": -50.0},
        {"tension_meas_1": 2e6},
        {"tension_meas_4": math.nan},
    ],
)
@pytest.mark.parametrize("mode", [0, 1, 2])
def test_bad_input_sets_fault_and_commands_pretension_then_clears(
    controller_fmu, open_fmu, bad, mode
):
    # transfer_s = 0: the safe state at once (the ramps are tested below)
    fmu = open_fmu(controller_fmu).initialize({"mode": mode, "transfer_s": 0.0})
    good = {
        **STATE0,
        "hoist_length": 1.2,
        "theta1_dot": 0.3,
        **{f"tension_meas_{j}": 28.0 for j in range(1, 5)},
    }
    command(fmu, **good)
    assert fmu.get("fault") == [0]
    fmu.slave.doStep(0.0, 0.01)
    assert command(fmu, **{**good, **bad}) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [1]
    assert fmu.get("fx", "fy") == [0.0, 0.0]
    fmu.slave.doStep(0.01, 0.01)
    assert fmu.get("fault") == [1]  # still bad
    command(fmu, **good)
    assert fmu.get("fault") == [0]  # clears as soon as the inputs are valid again


@pytest.mark.parametrize("mode", [1, 2])
def test_transfer_ramps_into_the_safe_state_and_back_to_the_law(controller_fmu, open_fmu, mode):
    """Bumpless transfer: a fault starts a linear ramp from the last command to F_s over
    transfer_s, and its end a ramp from there to the live law (binary-exact times: 8 steps
    of 1/64 s, so the ramp's ends are exact)."""
    h, n = 1.0 / 64.0, 8
    fmu = open_fmu(controller_fmu).initialize({"mode": mode, "transfer_s": n * h})
    good = {
        **STATE0,
        "hoist_length": 1.2,
        "theta1": 0.02,
        "theta1_dot": -0.3,
        "psi1_dot": 0.2,
        **{f"tension_meas_{j}": 28.0 for j in range(1, 5)},
    }
    law = command(fmu, **good)  # no step yet: nothing to ramp from, the law at once
    f_s = [30.0, 25.0, 25.0, 30.0]
    assert law != f_s and fmu.get("fault") == [0]
    fmu.slave.doStep(0.0, h)
    assert fmu.get(*CMD) == law
    # the fault: the command starts where it was and reaches F_s after n steps
    assert command(fmu, **{**good, "theta1": math.nan}) == law
    assert fmu.get("fault") == [1]
    for k in range(1, n + 1):
        fmu.slave.doStep(k * h, h)
        w = (n - k) / n
        want = [f + w * (c - f) for f, c in zip(f_s, law, strict=True)]
        assert fmu.get(*CMD) == pytest.approx(want, abs=1e-12)
        assert fmu.get("fault") == [1]
    assert fmu.get(*CMD) == f_s
    # valid again: fault 0 at once, the command ramps from F_s to the law
    assert command(fmu, **good) == f_s and fmu.get("fault") == [0]
    for k in range(n + 1, 2 * n + 1):
        fmu.slave.doStep(k * h, h)
        w = (2 * n - k) / n
        want = [c + w * (f - c) for f, c in zip(f_s, law, strict=True)]
        assert fmu.get(*CMD) == pytest.approx(want, abs=1e-12)
    assert fmu.get(*CMD) == law


def test_a_fault_during_a_ramp_starts_a_new_one_from_where_the_command_is(ctrl):
    h = 1.0 / 64.0
    fmu = ctrl(K=0.0, B=100.0, transfer_s=4 * h)
    law = command(fmu, theta1_dot=0.5)
    fmu.slave.doStep(0.0, h)
    command(fmu, theta1_dot=math.inf)
    fmu.slave.doStep(h, h)  # a quarter of the way to F_s
    mid = fmu.get(*CMD)
    assert mid != law and fmu.get("fault") == [1]
    assert command(fmu, theta1_dot=0.5) == mid  # back to valid: the ramp starts at mid
    fmu.slave.doStep(2 * h, h)
    want = [c + 0.75 * (m - c) for m, c in zip(mid, law, strict=True)]
    assert fmu.get(*CMD) == pytest.approx(want, abs=1e-12)


def test_hook_on_an_anchor_is_a_fault(ctrl):
    # beta1 = 90 deg hangs F 3 m straight below E = D; a 3 m hoist puts the hook on F, where
    # tagline 1 has no direction: fault, pretensions. A 3.5 m hoist is fine again.
    fmu = ctrl(beta1=math.pi / 2)
    assert command(fmu, hoist_length=3.0, theta1_dot=0.2) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [1]
    command(fmu, hoist_length=3.5)
    assert fmu.get("fault") == [0]


# ---- parameters ---------------------------------------------------------------------------


@pytest.mark.parametrize("j", [1, 2, 3, 4])
@pytest.mark.parametrize("above_fs", [15.0, 0.0], ids=["below-zero", "zero"])
def test_band_reaching_zero_or_below_is_refused_at_initialization(
    controller_fmu, open_fmu, j, above_fs
):
    """delta_j >= F_s_j puts the band's lower edge at or below 0 N: a tagline commanded slack
    (rig F_s = 30/25/25/30 N; delta_j = F_s_j exactly is the band reaching 0 N, refused too).
    Kills ctrl_band_to_zero_accepted."""
    fs = (30.0, 25.0, 25.0, 30.0)[j - 1]
    fmu = open_fmu(controller_fmu).instantiate()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.set(**{f"delta_{j}": fs + above_fs})
    fmu.slave.enterInitializationMode()
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        fmu.slave.exitInitializationMode()
    want = f"delta_{j} >= F_s_{j}: the band of tagline {j} would reach 0 N (slack)"
    assert want in fmu.messages()


@pytest.mark.parametrize("name,value", [("K", -1.0), ("B", math.nan), ("mode", 3)])
def test_out_of_range_parameter_is_refused_and_named(controller_fmu, open_fmu, name, value):
    fmu = open_fmu(controller_fmu).initialize()
    with pytest.raises(FMICallException):
        fmu.set(**{name: value})
    assert f"'{name}'" in fmu.messages()
    assert fmu.get("fault") == [0]  # the old, valid value stays in force
