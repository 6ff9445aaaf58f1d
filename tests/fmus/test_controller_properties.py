"""Property tests: for any inputs the band holds and the fault flag means what it says.

The band test runs with the bumpless transfer on (transfer_s at its default, stepped between
examples, so ramps into and out of the safe state start and overlap at random)."""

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

EXTREMES = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, 5e-324])


def wide(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Mostly credible values, often extreme or garbage ones."""
    return st.one_of(st.floats(lo, hi), st.floats(allow_nan=True, allow_infinity=True), EXTREMES)


INPUTS = st.fixed_dictionaries(
    {
        **{a: wide(-1.2 * ANGLE_MAX, 1.2 * ANGLE_MAX) for a in ANGLES},
        **{r: wide(-1.2 * RATE_MAX, 1.2 * RATE_MAX) for r in RATES},
        **{m: wide(-20.0, 200.0) for m in MEAS},
        "hoist_length": wide(0.0, 3.0),
    }
)
GAINS = st.fixed_dictionaries(
    {"K": st.floats(0.0, 1e6), "B": st.floats(0.0, 1e6), "mode": st.sampled_from([0, 1, 2])}
)


@pytest.fixture(scope="module")
def controller(fmu_dir):
    fmu = Fmu(fmu_dir / "MtapsController.fmu", "property").initialize()
    yield fmu
    fmu.close()


def expected_fault(x: dict[str, float]) -> bool:
    ok = all(abs(x[a]) <= ANGLE_MAX for a in ANGLES)
    ok &= all(abs(x[r]) <= RATE_MAX for r in RATES)
    ok &= HOIST_MIN <= x["hoist_length"] <= HOIST_MAX
    ok &= all(MEAS_MIN <= x[m] <= MEAS_MAX for m in MEAS)
    if ok:  # the hook sitting on an anchor is the only other fault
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
    controller.set(**gains)
    controller.set(**x)
    t = controller.get(*CMD)
    fault = controller.get("fault")[0]
    for value, (lo, hi) in zip(t, BAND, strict=True):
        assert lo <= value <= hi
    assert fault == int(expected_fault(x))
    # the bumpless transfer (transfer_s, 2 s by default) ramps into the safe state: F_s
    # exactly once a fault has lasted through its ramp
    left, last_fault = controller.get("transfer_left", "last_fault")
    if fault and last_fault == 1 and left == 0.0:
        assert t == list(P["F_s"])
    # stepping advances only the transfer ramp; the band holds after it as well
    controller.slave.doStep(0.0, 0.01)
    for value, (lo, hi) in zip(controller.get(*CMD), BAND, strict=True):
        assert lo <= value <= hi


CREDIBLE = st.fixed_dictionaries(
    {
        **{a: st.floats(-0.9 * ANGLE_MAX, 0.9 * ANGLE_MAX) for a in ANGLES},
        **{r: st.floats(-RATE_MAX, RATE_MAX) for r in RATES},
        **{m: st.floats(0.0, 100.0) for m in MEAS},
        "hoist_length": st.floats(0.3, 3.0),
    }
)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(x=CREDIBLE, K=st.floats(0.0, 500.0), B=st.floats(0.0, 500.0), mode=st.sampled_from([1, 2]))
def test_credible_inputs_follow_the_reference(controller, x, K, B, mode):
    controller.set(K=K, B=B, mode=mode, transfer_s=0.0)  # the law itself, no transfer ramp
    controller.set(**x)
    state = {**x, "tension_meas": [x[m] for m in MEAS]}
    p = {**P, "K": K, "B": B}
    want = ref.tension_law(p, state) if mode == 1 else ref.nftsmc(p, state)
    assert controller.get("fault") == [0]
    assert controller.get(*CMD) == pytest.approx(want, rel=1e-9, abs=1e-9)
