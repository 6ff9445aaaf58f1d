"""Property tests of MtapsController that do not restate its code.

Physical and safety properties of the design (docs/design.md section 5), each checked with
hypothesis over the inputs and gains:
- the band: for any input, finite or not, every command stays in [F_s - delta, F_s + delta],
  and fault says exactly whether the inputs are credible;
- at rest (zero swing, zero rate) the tension law commands the pretensions, for any gains;
- dissipation: with the hook plumb, the power the taglines' extra tension puts into the swing,
  sum_j (T_j - F_s_j) u_j . v, is never positive (v the hook velocity);
- mirror symmetry: on a geometry symmetric about the jib plane and about the vertical plane
  through the jib head, mirroring the swing mirrors the commands (tagline 1 <-> 4, 2 <-> 3);
- a NaN or infinite input raises fault and commands the pretensions.
Only the last test compares with tests/fmus/controller_reference.py, which restates the C
code's decisions (branch rule included): it is labelled a transcription check.
Each property names the C mutant (tests/fmus/c_mutants.py) it was shown to kill.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import Fmu
from tests.fmus import controller_reference as ref

P = ref.RIG_DEFAULTS
BAND = [(f - d, f + d) for f, d in zip(P["F_s"], P["delta"], strict=True)]
ANGLE_MAX, RATE_MAX = math.radians(60), 10.0
HOIST_MIN, HOIST_MAX = 0.05, 500.0
MEAS_MIN, MEAS_MAX = -10.0, 1.0e6
ANGLES = ["theta1", "psi1", "theta2", "psi2"]
RATES = ["theta1_dot", "psi1_dot", "theta2_dot", "psi2_dot"]
MEAS = [f"tension_meas_{j}" for j in range(1, 5)]
CMD = [f"tension_cmd_{j}" for j in range(1, 5)]
INPUT_NAMES = [*ANGLES, *RATES, *MEAS, "hoist_length"]
SETTINGS = settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

EXTREMES = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, 5e-324])
GARBAGE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), EXTREMES)
# finite, mostly credible: up to 10 % beyond each credibility limit, so the limits are crossed
FINITE = st.fixed_dictionaries(
    {
        **{a: st.floats(-1.1 * ANGLE_MAX, 1.1 * ANGLE_MAX) for a in ANGLES},
        **{r: st.floats(-1.1 * RATE_MAX, 1.1 * RATE_MAX) for r in RATES},
        **{m: st.floats(-20.0, 200.0) for m in MEAS},
        "hoist_length": st.floats(0.01, 3.0),
    }
)
# any input: a finite state with up to three of its values replaced by garbage (none in many
# examples, so the law runs as often as the safe state)
INPUTS = st.builds(
    lambda base, bad: {**base, **bad},
    FINITE,
    st.dictionaries(st.sampled_from(INPUT_NAMES), GARBAGE, max_size=3),
)
GAINS = st.fixed_dictionaries(
    {"K": st.floats(0.0, 1e6), "B": st.floats(0.0, 1e6), "mode": st.sampled_from([0, 1, 2])}
)
CREDIBLE = st.fixed_dictionaries(
    {
        **{a: st.floats(-0.9 * ANGLE_MAX, 0.9 * ANGLE_MAX) for a in ANGLES},
        **{r: st.floats(-RATE_MAX, RATE_MAX) for r in RATES},
        **{m: st.floats(0.0, 100.0) for m in MEAS},
        "hoist_length": st.floats(0.3, 3.0),
    }
)
# a rate that is not zero: at exactly 0 Eq. 51 assigns the pair to one side (theta1_dot <= 0
# makes tagline 1 active), which no mirror can preserve
RATE = st.one_of(st.floats(1e-6, RATE_MAX), st.floats(-RATE_MAX, -1e-6))


@pytest.fixture(scope="module")
def controller(fmu_dir):
    fmu = Fmu(fmu_dir / "MtapsController.fmu", "property").initialize()
    yield fmu
    fmu.close()


@pytest.fixture(scope="module")
def symmetric(fmu_dir):
    """The 3-4-5 geometry: D = (3, 0, 0), F = (6, 0, 0), K = (0, 0, 0), S, N = (3, +-3, 0),
    mirror-symmetric about x = 3 and about y = 0; pairwise equal pretensions and bands."""
    fmu = Fmu(fmu_dir / "MtapsController.fmu", "mirror").initialize(
        {**ref.EASY_GEOMETRY, "transfer_s": 0.0}
    )
    yield fmu
    fmu.close()


# Four different pretensions and bands (the rig's are pairwise equal, which hides a swap).
FS4, DELTA4 = (32.0, 24.0, 26.0, 28.0), (10.0, 9.0, 11.0, 12.0)


@pytest.fixture(scope="module")
def distinct(fmu_dir):
    params = {f"F_s_{j + 1}": FS4[j] for j in range(4)}
    params |= {f"delta_{j + 1}": DELTA4[j] for j in range(4)}
    fmu = Fmu(fmu_dir / "MtapsController.fmu", "distinct").initialize({**params, "transfer_s": 0.0})
    yield fmu
    fmu.close()


def expected_fault(x: dict[str, float]) -> bool:
    """The documented credibility limits, and the hook sitting on an anchor."""
    ok = all(abs(x[a]) <= ANGLE_MAX for a in ANGLES)
    ok &= all(abs(x[r]) <= RATE_MAX for r in RATES)
    ok &= HOIST_MIN <= x["hoist_length"] <= HOIST_MAX
    ok &= all(MEAS_MIN <= x[m] <= MEAS_MAX for m in MEAS)
    if ok:
        d, a = ref.anchors(P)
        th, ps, L1 = x["theta1"], x["psi1"], x["hoist_length"]
        p1 = d + L1 * np.array(
            [math.cos(ps) * math.sin(th), -math.sin(ps), -math.cos(ps) * math.cos(th)]
        )
        ok &= bool(np.all(np.linalg.norm(a - p1, axis=1) > 1e-9))
    return not ok


@settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(x=INPUTS, gains=GAINS)
def test_band_always_holds_and_fault_is_exact(controller, x, gains):
    """Bites: ctrl_clamp_removed, ctrl_nan_angle_not_flagged.

    Runs with the bumpless transfer on (transfer_s at its default, stepped between
    examples, so ramps into and out of the safe state start and overlap at random)."""
    controller.set(**gains)
    controller.set(**x)
    t = controller.get(*CMD)
    fault = controller.get("fault")[0]
    for value, (lo, hi) in zip(t, BAND, strict=True):
        assert lo <= value <= hi
    assert fault == int(expected_fault(x))
    # the ramp into the safe state (transfer_s, 2 s by default) ends at F_s exactly
    left, last_fault = controller.get("transfer_left", "last_fault")
    if fault and last_fault == 1 and left == 0.0:
        assert t == list(P["F_s"])
    controller.slave.doStep(0.0, 0.01)  # only the ramp advances; the band holds after it
    for value, (lo, hi) in zip(controller.get(*CMD), BAND, strict=True):
        assert lo <= value <= hi


@SETTINGS
@given(x=FINITE, K=st.floats(0.0, 1e9), B=st.floats(0.0, 1e9), mode=st.sampled_from([1, 2]))
def test_band_holds_for_any_finite_input(controller, x, K, B, mode):
    """Eq. 52 for the law itself: finite inputs (mostly credible, so the law runs rather than
    the safe state), any gains, no transfer ramp: every command in its band.
    Bites: ctrl_clamp_removed, ctrl_band_off_by_one."""
    controller.set(K=K, B=B, mode=mode, transfer_s=0.0)
    controller.set(**x)
    for value, (lo, hi) in zip(controller.get(*CMD), BAND, strict=True):
        assert lo <= value <= hi


@SETTINGS
@given(x=CREDIBLE, K=st.floats(0.0, 1e9), B=st.floats(0.0, 1e9), mode=st.sampled_from([0, 1]))
def test_at_rest_the_command_is_each_taglines_pretension(distinct, x, K, B, mode):
    """Zero swing angle and rate: dF = -(K 0 + B 0) = 0, so every tagline holds its own F_s,
    whatever the gains, the beam and the measured tensions. Bites: ctrl_clamp_swapped,
    ctrl_vr_swap_fs, ctrl_vr_swap_cmd."""
    distinct.set(K=K, B=B, mode=mode)
    distinct.set(**{**x, "theta1": 0.0, "psi1": 0.0, "theta1_dot": 0.0, "psi1_dot": 0.0})
    assert distinct.get("fault") == [0]
    assert distinct.get(*CMD) == list(FS4)


@SETTINGS
@given(
    thd=RATE,
    psd=RATE,
    B=st.floats(0.0, 1e4),
    K=st.floats(0.0, 1e4),
    hoist=st.floats(0.3, 3.0),
    beam=st.fixed_dictionaries({"theta2": st.floats(-0.5, 0.5), "psi2_dot": st.floats(-1, 1)}),
)
def test_the_law_never_feeds_the_swing(controller, thd, psd, B, K, hoist, beam):
    """Dissipation on the rig's (asymmetric) geometry: with the hook plumb below D the hook
    velocity is v = L1 (theta1_dot, -psi1_dot, 0) (Eq. 10 differentiated at 0), and the
    power of the tension beyond the pretensions, sum_j (T_j - F_s_j) u_j . v, must be <= 0
    wherever the band leaves the law room (a clamped demand only scales a tagline's part
    down). The directions u_j come from the jib geometry alone (Eqs. 12-17).
    Bites: ctrl_dfx_sign, ctrl_dfy_sign, ctrl_alloc_neg_sign."""
    controller.set(mode=1, K=K, B=B, transfer_s=0.0)
    controller.set(theta1=0.0, psi1=0.0, theta1_dot=thd, psi1_dot=psd)
    controller.set(hoist_length=hoist, **beam)
    controller.set(**{m: 28.0 for m in MEAS}, theta2_dot=0.0, psi2=0.0)
    t = np.array(controller.get(*CMD))
    assert controller.get("fault") == [0]
    u = ref.directions(P, 0.0, 0.0, hoist)
    v = hoist * np.array([thd, -psd, 0.0])
    extra = t - np.array(P["F_s"])
    power = float(extra @ (u @ v))
    assert power <= 1e-12 * (1.0 + float(np.abs(extra).sum()) * float(np.abs(v).sum()))


def _mirrored(x: dict[str, float], axis: str) -> dict[str, float]:
    """The swing mirrored through the plane x = 3 ("x": theta's negate, taglines 1 <-> 4)
    or y = 0 ("y": psi's negate, taglines 2 <-> 3), measured tensions with it."""
    names = (
        ("theta1", "theta1_dot", "theta2", "theta2_dot")
        if axis == "x"
        else ("psi1", "psi1_dot", "psi2", "psi2_dot")
    )
    out = {**x, **{n: -x[n] for n in names}}
    a, b = (
        ("tension_meas_1", "tension_meas_4")
        if axis == "x"
        else ("tension_meas_2", "tension_meas_3")
    )
    out[a], out[b] = x[b], x[a]
    return out


@SETTINGS
@given(
    x=CREDIBLE,
    thd=RATE,
    psd=RATE,
    K=st.floats(0.0, 500.0),
    B=st.floats(0.0, 500.0),
    mode=st.sampled_from([1, 2]),
    axis=st.sampled_from(["x", "y"]),
)
def test_mirroring_the_swing_mirrors_the_commands(symmetric, x, thd, psd, K, B, mode, axis):
    """On the symmetric geometry (D midway between F and K, S and N mirror images) a
    mirrored swing is answered by the mirrored taglines: theta1 -> -theta1 swaps the roles
    of taglines 1 and 4, psi1 -> -psi1 those of 2 and 3, in the tension law and in NFTSMC.
    Bites: ctrl_alloc_wrong_cosine, ctrl_band_off_by_one."""
    x = {**x, "theta1_dot": thd, "psi1_dot": psd, "hoist_length": 4.0}
    symmetric.set(K=K, B=B, mode=mode)
    symmetric.set(**x)
    t = symmetric.get(*CMD)
    assert symmetric.get("fault") == [0]
    symmetric.set(**_mirrored(x, axis))
    m = symmetric.get(*CMD)
    want = [t[3], t[1], t[2], t[0]] if axis == "x" else [t[0], t[2], t[1], t[3]]
    assert m == pytest.approx(want, rel=1e-9, abs=1e-9)


@SETTINGS
@given(
    x=CREDIBLE,
    bad=st.sampled_from(INPUT_NAMES),
    value=st.sampled_from([math.nan, math.inf, -math.inf]),
    mode=st.sampled_from([0, 1, 2]),
    B=st.floats(0.0, 1e4),
)
def test_a_non_finite_input_faults_to_the_pretensions(distinct, x, bad, value, mode, B):
    """Any one input NaN or infinite: fault = 1 and every tagline at its F_s (transfer_s = 0:
    at once). Bites: ctrl_nan_angle_not_flagged, ctrl_psi2_dot_unchecked."""
    distinct.set(mode=mode, B=B)
    distinct.set(**{**x, bad: value})
    assert distinct.get("fault") == [1]
    assert distinct.get(*CMD) == list(FS4)
    distinct.set(**x)
    assert distinct.get("fault") == [0]  # and it clears with the inputs


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(x=CREDIBLE, K=st.floats(0.0, 500.0), B=st.floats(0.0, 500.0), mode=st.sampled_from([1, 2]))
def test_transcription_only_fmu_equals_the_python_restatement(controller, x, K, B, mode):
    """TRANSCRIPTION CHECK, not a design check: controller_reference.py restates the C code's
    decisions (the Eq. 51 branch rule, the allocation, NFTSMC's model) in Python, so this only
    shows the C does what that restatement says. The properties above check the design."""
    controller.set(K=K, B=B, mode=mode, transfer_s=0.0)  # the law itself, no transfer ramp
    controller.set(**x)
    state = {**x, "tension_meas": [x[m] for m in MEAS]}
    p = {**P, "K": K, "B": B}
    want = ref.tension_law(p, state) if mode == 1 else ref.nftsmc(p, state)
    assert controller.get("fault") == [0]
    assert controller.get(*CMD) == pytest.approx(want, rel=1e-9, abs=1e-9)
