"""MtapsController: hand-computed cases the 3-4-5 geometry of test_controller.py cannot tell
apart, and the exact edges of the fault thresholds.

Literals come from the law as docs/design.md section 5 states it (Eq. 51 with the
swing-opposing sign, dFx = -(K theta1 + B theta1_dot), dFy = +(K psi1 + B psi1_dot); the
active tagline of a pair gets F_s + dF / c on the + side, F_s - dF / c on the - side, the
holding one F_s; then the Eq. 52 clamp to [F_s - delta, F_s + delta]), with the arithmetic in
the comments. Each test names the C mutant of tests/fmus/c_mutants.py it kills.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.fmus import controller_reference as ref

# the commands and the rest state of the hand-computed cases in test_controller.py
from tests.fmus.test_controller import CMD
from tests.fmus.test_controller import STATE0 as REST

# The 3-4-5 geometry with the longitudinal jib lengthened to L_EF = 16/3 m: F = (25/3, 0, 0),
# the hook 4 m below D = (3, 0, 0) at theta = psi = 0, so F - P1 = (16/3, 0, 4), |.| = 20/3:
# u1 = (0.8, 0, 0.6); K - P1 = (-3, 0, 4): u4 = (-0.6, 0, 0.8); u2, u3 = (0, +-0.6, 0.8).
ASYM = {**ref.EASY_GEOMETRY, "L_EF": 16.0 / 3.0}


def command(fmu, **inputs: float) -> list[float]:
    fmu.set(**{**REST, **inputs})
    return fmu.get(*CMD)


@pytest.fixture
def ctrl(controller_fmu, open_fmu):
    def make(geometry=ASYM, **params: float):
        return open_fmu(controller_fmu).initialize({**geometry, **params})

    return make


def test_each_tagline_divides_by_its_own_cosine(ctrl):
    """Kills ctrl_alloc_wrong_cosine (c1 = 0.8 != c4 = 0.6 here)."""
    fmu = ctrl(K=0.0, B=50.0)
    # theta1_dot = -0.1 (toward K): dFx = -(0 + 50 (-0.1)) = +5 N; tagline 4 holds 30 N,
    # tagline 1 (+ side) is active: 30 + 5 / 0.8 = 36.25 N.
    assert command(fmu, theta1_dot=-0.1) == pytest.approx([36.25, 25.0, 25.0, 30.0], abs=1e-12)
    # resultant: 36.25 * 0.8 - 30 * 0.6 = 29 - 18 = 11 N = pretensions' 6 N + dFx 5 N
    assert fmu.get("fx", "fy") == pytest.approx([11.0, 0.0], abs=1e-12)
    # theta1_dot = +0.1: dFx = -5 N; tagline 1 holds, tagline 4 (- side): 30 - (-5) / 0.6
    # = 38.333... N; fx = 30 * 0.8 - 38.333 * 0.6 = 24 - 23 = 1 N = 6 - 5.
    assert command(fmu, theta1_dot=0.1) == pytest.approx([30, 25, 25, 30 + 5 / 0.6], abs=1e-12)
    assert fmu.get("fx")[0] == pytest.approx(1.0, abs=1e-12)


def test_each_tagline_has_its_own_pretension_and_band(ctrl):
    """Kills ctrl_vr_swap_fs, ctrl_vr_swap_cmd, ctrl_band_off_by_one: four different
    pretensions and thresholds (the rig's are pairwise equal)."""
    fs, delta = (32.0, 24.0, 26.0, 28.0), (10.0, 9.0, 11.0, 12.0)
    params = {f"F_s_{j + 1}": fs[j] for j in range(4)} | {
        f"delta_{j + 1}": delta[j] for j in range(4)
    }
    fmu = ctrl(ref.EASY_GEOMETRY, K=0.0, B=50.0, **params)
    assert command(fmu) == list(fs)  # at rest: dF = 0, every tagline at its F_s
    # theta1_dot = 0.1: dFx = -5 N, tagline 4 active: 28 + 5 / 0.6 = 36.333 N (band 16..40);
    # psi1_dot = -0.1: dFy = 50 (-0.1) = -5 N, tagline 3 active: 26 - (-5) / 0.6 = 34.333 N
    # (band 15..37); 1 and 2 hold 32 and 24 N.
    want = [32.0, 24.0, 26.0 + 5 / 0.6, 28.0 + 5 / 0.6]
    assert command(fmu, theta1_dot=0.1, psi1_dot=-0.1) == pytest.approx(want, abs=1e-12)
    # B = 500: demands of 50 N; the bands stop them at F_s + delta: 28 + 12 = 40, 26 + 11 = 37
    fmu.set(B=500.0)
    assert command(fmu, theta1_dot=0.1, psi1_dot=-0.1) == [32.0, 24.0, 37.0, 40.0]
    # and the other side of each pair: tagline 1 to 32 + 10 = 42, tagline 2 to 24 + 9 = 33
    assert command(fmu, theta1_dot=-0.1, psi1_dot=0.1) == [42.0, 33.0, 26.0, 28.0]


def test_a_tagline_that_cannot_act_along_its_axis_holds_its_pretension(ctrl):
    """Kills ctrl_cmin_guard_removed. beta1 = pi/2 - 1e-4 hangs F 3 m below E = D, 3e-4 m
    toward +x: F - P1 = (3 cos beta1, 0, 4 - 3 sin beta1) = (3.0e-4, 0, 1.0), so
    c1 = 3e-4 < C_MIN = 1e-3: tagline 1 is active (theta1_dot < 0) but holds 30 N; without the
    guard it would get 30 + 5 / 3e-4 N, clamped to 45 N."""
    fmu = ctrl(ref.EASY_GEOMETRY, beta1=math.pi / 2 - 1e-4, K=0.0, B=50.0)
    assert command(fmu, theta1_dot=-0.1) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [0]


def test_the_pretension_at_rest_for_any_gain(ctrl):
    """Zero swing and zero rate: dF = -(K 0 + B 0) = 0, every tagline at F_s (modes 0-2 of
    the law; NFTSMC is not at rest there). Kills ctrl_clamp_swapped (everything at F_s + delta)."""
    fmu = ctrl(K=1e6, B=1e6)
    assert command(fmu, theta2=0.3, psi2=-0.2, theta2_dot=1.0) == [30.0, 25.0, 25.0, 30.0]


AMAX, RMAX = math.pi / 3, 10.0  # angle_max, rate_max defaults
EDGES = [
    *[(name, sign * AMAX) for name in ("theta1", "psi1", "theta2", "psi2") for sign in (1, -1)],
    *[
        (name, sign * RMAX)
        for name in ("theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot")
        for sign in (1, -1)
    ],
    ("hoist_length", 0.05),
    ("hoist_length", 500.0),
    *[(f"tension_meas_{j}", v) for j in (1, 4) for v in (-10.0, 1e6)],
]


@pytest.mark.parametrize("name,edge", EDGES)
def test_fault_thresholds_are_inclusive_and_exact(ctrl, name, edge):
    """Kills ctrl_angle_threshold_strict, ctrl_tension_max_threshold: a value exactly at a
    credibility limit is valid, the next double beyond it is a fault (docs: beyond it
    fault = 1)."""
    fmu = ctrl(ref.EASY_GEOMETRY, transfer_s=0.0)
    meas = {f"tension_meas_{j}": 28.0 for j in range(1, 5)}
    command(fmu, **{**meas, name: edge})
    assert fmu.get("fault") == [0], (name, edge)
    outside = float(np.nextafter(edge, math.copysign(math.inf, edge)))
    if name == "hoist_length" and edge == 0.05:
        outside = float(np.nextafter(edge, 0.0))
    assert command(fmu, **{**meas, name: outside}) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [1], (name, outside)


INPUTS = [*REST, *(f"tension_meas_{j}" for j in range(1, 5))]


@pytest.mark.parametrize("name", INPUTS)
def test_a_nan_in_any_input_is_a_fault(ctrl, name):
    """Kills ctrl_nan_angle_not_flagged, ctrl_psi2_dot_unchecked: NaN compares false with
    everything, so a check written as "beyond the limit" lets it through; the beam angles
    theta2, psi2 and the rates other than theta1_dot, psi1_dot are not used by the law of
    mode 1, so nothing downstream would notice either. Each of the 13 inputs NaN in turn,
    the others credible and a swing under way (theta1_dot = -0.1, tagline 1 active at
    30 + 5 / 0.8 = 36.25 N): fault = 1 and every tagline at its pretension at once
    (transfer_s = 0), and it clears with the input."""
    fmu = ctrl(K=0.0, B=50.0, transfer_s=0.0)
    good = {**{f"tension_meas_{j}": 28.0 for j in range(1, 5)}, "theta1_dot": -0.1}
    assert command(fmu, **good) == pytest.approx([36.25, 25.0, 25.0, 30.0], abs=1e-12)
    assert fmu.get("fault") == [0]
    assert command(fmu, **{**good, name: math.nan}) == [30.0, 25.0, 25.0, 30.0]
    assert fmu.get("fault") == [1]
    assert command(fmu, **good) == pytest.approx([36.25, 25.0, 25.0, 30.0], abs=1e-12)
    assert fmu.get("fault") == [0]


# ---- NFTSMC (mode 2), hand-computed from Eqs. 55/59 on the point-mass pendulum ----------
# No beam (m2 = 0), no measured tension: the drift is gravity's alone, b_th = -g sin th / L1
# (the pendulum), b_ps = -g sin ps cos th / L1; input gains g_th = cos th / (m1 L1 cos ps),
# g_ps = -cos ps / (m1 L1) (psi1 > 0 is toward -y2). m1 = 0.1 kg, L1 = 4 m, the rig's
# constants alpha = 2, beta = 5/3, k1 = 0.2, k2 = 0.5, k = 20, eta = 4.
NF = {"mode": 2, "m1": 0.1, "m2": 0.0}
BETA, K2 = 5.0 / 3.0, 0.5


def test_nftsmc_psi_axis_hand_computed(ctrl):
    """Kills nftsmc_g_ps_sign. psi1_dot = 0.3 at psi1 = 0 (moving toward N): b_ps = 0,
    s = k2 0.3^(5/3), eq = 0.3^(1/3) / (beta k2), fy = (-eq - 20 s - 4) / g_ps
    = (eq + 20 s + 4) m1 L1 = +2.459 N (toward +y2, against the motion); the pretensions'
    resultant is 0 in the 3-4-5 geometry, so tagline 2 (to S, +y2) adds fy / 0.6."""
    fmu = ctrl(ref.EASY_GEOMETRY, **NF)
    s = K2 * 0.3**BETA
    eq = 0.3 ** (2 - BETA) / (BETA * K2)
    fy = (eq + 20 * s + 4) * 0.1 * 4.0
    assert fy == pytest.approx(2.459, abs=1e-3)
    assert command(fmu, psi1_dot=0.3) == pytest.approx([30, 25 + fy / 0.6, 25, 30], abs=1e-12)
    assert fmu.get("fy")[0] == pytest.approx(fy, abs=1e-12)


def test_nftsmc_compensates_gravity_on_a_displaced_hook(ctrl):
    """Kills nftsmc_gravity_sign. theta1 = 0.1 rad at rest: e = 0.1, e_d = 0,
    s = 0.1 + 0.2 * 0.1^2 = 0.102, eq = 0; b_th = -9.81 sin(0.1) / 4;
    fx = (-b_th - 20 s - 4 sgn s) / g_th = (m1 L1 / cos 0.1) (9.81 sin 0.1 / 4 - 2.04 - 4)
    = 0.40201 * (0.24484 - 6.04) = -2.330 N: the resultant asked for (4.7 N above the pretensions'
    -7.07 N here, so unclamped: tagline 1 adds it)."""
    fmu = ctrl(ref.EASY_GEOMETRY, **NF)
    fx = (0.1 * 4.0 / math.cos(0.1)) * (9.81 * math.sin(0.1) / 4.0 - 20 * 0.102 - 4)
    assert fx == pytest.approx(-2.330, abs=1e-3)
    t = command(fmu, theta1=0.1)
    assert fmu.get("fault") == [0] and 30.0 < t[0] < 45.0 and t[1:] == [25.0, 25.0, 30.0]
    assert fmu.get("fx")[0] == pytest.approx(fx, abs=1e-12)
