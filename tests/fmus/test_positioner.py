"""MtapsPositioner.fmu: the linear law, its one-step structure, the band clamp with anti-windup,
faults, the sample-time check, FMU state, the nx limits, and bands that hold for any input.

The expected values are worked out by hand below (every number a short binary fraction, so
the comparisons are exact): nothing here reuses the FMU's own arithmetic.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.build import FMUS_DIR, build_fmu
from fmus.spec import packaged_spec

TS = 0.01
F_S = [30.0, 25.0, 25.0, 30.0]
DELTA = [15.0, 12.0, 12.0, 15.0]
# the layout from its one source (variables.toml [[vectors]]; tests/fmus/test_controller_layout.py
# ties the built FMU to it): measurement y, commands u, the state slots
SPEC = packaged_spec("positioner")
INPUTS = list(SPEC.vector("y"))
CMD = list(SPEC.vector("u"))
NON_TENSIONS = [n for n in INPUTS if n not in SPEC.vector("y_tensions")]
NY, NU, NX = len(INPUTS), len(CMD), SPEC.array("x").shape[0]
NE = NY + NU  # Bc's columns: y, then u


def col(name: str) -> int:
    """The 1-based position of a measurement in y (its column of Bc, its entry of y0)."""
    return INPUTS.index(name) + 1


def _zeros(name: str, rows: int, cols: int | None = None) -> dict[str, float]:
    if cols is None:
        return {f"{name}[{i}]": 0.0 for i in range(1, rows + 1)}
    return {f"{name}[{i},{j}]": 0.0 for i in range(1, rows + 1) for j in range(1, cols + 1)}


# Every test starts from this, not from the deployed design in defaults.toml (which changes
# whenever the rig is redesigned): no state in use, zero matrices, u0 = F_s, the rig's bands.
BASE = {
    **_zeros("y0", NY), **_zeros("Ac", NX, NX), **_zeros("Bc", NX, NE), **_zeros("Cc", NU, NX),
    **{f"u0[{j}]": F_S[j - 1] for j in range(1, 5)},
    **{f"F_s_{j}": F_S[j - 1] for j in range(1, 5)},
    **{f"delta_{j}": DELTA[j - 1] for j in range(1, 5)},
    "nx": 0, "sample_time": TS,
    "transfer_s": 0.0,  # the safe command at once (the transfer ramp has its own test)
    # the fault thresholds the BAD cases below cross (MtapsController's defaults)
    "angle_max": math.pi / 3, "rate_max": 10.0,
    "tension_meas_min": -10.0, "tension_meas_max": 1.0e6,
}  # fmt: skip

# The hand-computed case: two states, a few non-zero entries, each column kind used once.
HAND = {
    "nx": 2,
    "sample_time": TS,
    f"y0[{col('theta1')}]": 0.01,  # theta1 at the operating point
    f"y0[{col('tension_meas_1')}]": 30.0,  # tension_meas_1 at the operating point
    **{f"u0[{j}]": F_S[j - 1] for j in range(1, 5)},
    "Ac[1,1]": 0.5, "Ac[1,2]": 0.25, "Ac[2,2]": 0.5,
    f"Bc[1,{col('theta1')}]": 10.0,  # theta1 - y0_1
    f"Bc[2,{col('roll')}]": 4.0,  # roll
    f"Bc[1,{col('tension_meas_1')}]": 0.5,  # tension_meas_1 - its y0
    f"Bc[2,{NY + 1}]": 0.5,  # u_1 - u0_1, the command actually output (after the clamp)
    "Cc[1,1]": 2.0, "Cc[1,2]": 1.0, "Cc[2,2]": -1.0, "Cc[4,1]": 100.0,
    # beyond nx = 2: must be ignored
    "Ac[3,3]": 7.0, "Ac[1,3]": 9.0, f"Bc[3,{col('theta1')}]": 1000.0, "Cc[1,3]": 1000.0,
    "Cc[3,3]": 5.0,
}  # fmt: skip
HAND_INPUTS = {"theta1": 0.11, "roll": 0.25, "tension_meas_1": 32.0}
# x_{k+1} = Ac x_k + Bc [y - y0; u_k - u0], u_k = clamp(u0 + Cc x_k), bands 15..45, 13..37:
#   e_y = (theta1 0.1, roll 0.25, tm1 2.0) every step -> Bc e_y = (10*0.1 + 0.5*2, 4*0.25) = (2, 1)
#   k=0: x=(0, 0)          u=(30, 25, 25, 30)
#   k=1: x=(2, 1)          u=(30+4+1=35, 25-1=24, 25, 30+200 -> 45)
#   k=2: x=(0.5*2+0.25*1+2, 0.5*1+1+0.5*5) = (3.25, 4)      u=(40.5, 21, 25, 45)
#   k=3: x=(1.625+1+2, 2+1+0.5*10.5) = (4.625, 8.25)         u=(47.5 -> 45, 16.75, 25, 45)
#   k=4: x=(2.3125+2.0625+2, 4.125+1+0.5*15) = (6.375, 12.625)  [0.5*17.5 without anti-windup]
#        u=(45, 25-12.625=12.375 -> 13, 25, 45)
HAND_X = [(0.0, 0.0), (2.0, 1.0), (3.25, 4.0), (4.625, 8.25), (6.375, 12.625)]
HAND_U = [
    (30.0, 25.0, 25.0, 30.0),
    (35.0, 24.0, 25.0, 45.0),
    (40.5, 21.0, 25.0, 45.0),
    (45.0, 16.75, 25.0, 45.0),
    (45.0, 13.0, 25.0, 45.0),
]


@pytest.fixture(scope="session")
def positioner_fmu(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = fmu_dir / "MtapsPositioner.fmu"
    if path.is_file():
        return path
    return build_fmu(FMUS_DIR / "positioner", tmp_path_factory.mktemp("positioner")).path


@pytest.fixture
def pos(positioner_fmu, open_fmu):
    """An initialised positioner: BASE, then the test's parameters."""

    def make(params: dict | None = None):
        return open_fmu(positioner_fmu).initialize({**BASE, **(params or {})})

    return make


def outputs(fmu) -> tuple[float, ...]:
    return tuple(fmu.get(*CMD))


def states(fmu, n: int = 2) -> tuple[float, ...]:
    return tuple(fmu.get(*[f"x[{i}]" for i in range(1, n + 1)]))


def test_deployed_start_values_are_defaults_toml(positioner_fmu):
    """The FMU's start values are the ones in fmus/positioner/defaults.toml."""
    defaults = tomllib.loads((FMUS_DIR / "positioner" / "defaults.toml").read_text())
    md = read_model_description(str(positioner_fmu))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert defaults and all(start[k] == float(v) for k, v in defaults.items())
    assert {v.name for v in md.modelVariables if v.causality == "input"} == set(INPUTS)
    assert md.variableNamingConvention == "structured"


def test_deployed_defaults_run_inside_the_bands_without_fault(positioner_fmu, open_fmu):
    fmu = open_fmu(positioner_fmu).initialize()
    for k in range(20):
        fmu.set(theta1=0.01 * math.sin(k), roll=0.05, tension_meas_1=30.0, tension_meas_4=30.0)
        fmu.slave.doStep(k * TS, TS)
        u = outputs(fmu)
        assert fmu.get("fault") == [0]
        assert all(f - d <= c <= f + d for c, f, d in zip(u, F_S, DELTA, strict=True))


def test_hand_computed_two_state_law_with_clamp_and_anti_windup(pos):
    fmu = pos(HAND)
    assert outputs(fmu) == HAND_U[0] and states(fmu) == HAND_X[0]
    fmu.set(**HAND_INPUTS)
    # strictly proper: the new inputs do not reach the outputs before a step
    assert outputs(fmu) == HAND_U[0]
    for k in range(1, 5):
        fmu.slave.doStep((k - 1) * TS, TS)
        assert states(fmu) == HAND_X[k], k
        assert outputs(fmu) == HAND_U[k], k
        assert fmu.get("fault") == [0]
        assert states(fmu, 3)[2] == 0.0  # the third slot stays unused


def test_output_depends_on_the_state_only(pos):
    """Changing every input between steps leaves the outputs alone until the next step."""
    fmu = pos(HAND)
    fmu.set(**HAND_INPUTS)
    fmu.slave.doStep(0.0, TS)
    before = outputs(fmu)
    fmu.set(**{n: 0.3 for n in NON_TENSIONS}, tension_meas_1=99.0)
    assert outputs(fmu) == before == HAND_U[1]


def test_nx_zero_commands_u0_clamped(pos):
    fmu = pos({"nx": 0, "u0[1]": 100.0, "u0[2]": 20.0, "u0[3]": 0.0, "u0[4]": 31.5, "Cc[1,1]": 1.0})
    fmu.set(theta1=0.2)
    fmu.slave.doStep(0.0, TS)
    assert outputs(fmu) == (45.0, 20.0, 13.0, 31.5)


BAD = [
    ("theta1", math.nan), ("psi2", math.inf), ("roll", -math.inf), ("pitch_dot", math.nan),
    ("theta2", 2.0),  # beyond angle_max = 60 deg
    ("pitch", -1.1),
    ("psi1_dot", 11.0),  # beyond rate_max = 10 rad/s
    ("roll_dot", -10.5),
    ("tension_meas_3", 2.0e6),  # beyond tension_meas_max
    ("tension_meas_2", -11.0),  # below tension_meas_min
    ("tension_meas_4", 1.5e6),  # the last input checked too (finite: no overflow catches it)
    ("tension_meas_1", -10.5),
]  # fmt: skip


@pytest.mark.parametrize("name,value", BAD)
def test_fault_commands_pretension_and_resets_the_state(pos, name, value):
    fmu = pos(HAND)
    fmu.set(**HAND_INPUTS)
    for k in range(2):
        fmu.slave.doStep(k * TS, TS)
    assert states(fmu) == HAND_X[2]
    fmu.set(**{name: value})
    assert outputs(fmu) == HAND_U[2]  # decided at the step, not before
    fmu.slave.doStep(2 * TS, TS)
    assert fmu.get("fault") == [1]
    assert outputs(fmu) == tuple(F_S)
    assert states(fmu) == (0.0, 0.0)
    fmu.slave.doStep(3 * TS, TS)  # still bad: stays safe
    assert fmu.get("fault") == [1] and outputs(fmu) == tuple(F_S)
    fmu.set(**{name: HAND_INPUTS.get(name, 30.0 if name.startswith("tension") else 0.0)})
    fmu.slave.doStep(4 * TS, TS)
    # recovers from x = 0 with the command it output (F_s = u0): x = Bc e_y = (2, 1)
    assert fmu.get("fault") == [0] and states(fmu) == HAND_X[1] and outputs(fmu) == HAND_U[1]
    assert any("fault" in m for m in fmu.messages().splitlines())


def test_fault_ramps_to_u0_and_back_to_the_law(pos):
    """Bumpless transfer: the safe command is the operating point clamp(u0) (20 N on tagline
    1 here, not F_s = 30 N), reached transfer_s after the fault; the hand-back ramps from it
    to the law. One state: x+ = 64 (theta1 - y0_1), u_1 = u0_1 + x, so theta1 = 0.125 commands
    28 N. Binary-exact times (4 steps of 1/64 s)."""
    h = 1.0 / 64.0
    fmu = pos({
        "nx": 1, "sample_time": h, "transfer_s": 4 * h, "u0[1]": 20.0,
        "Bc[1,1]": 64.0, "Cc[1,1]": 1.0,
    })  # fmt: skip
    fmu.set(theta1=0.125)
    fmu.slave.doStep(0.0, h)
    assert outputs(fmu) == (28.0, 25.0, 25.0, 30.0) and fmu.get("fault") == [0]
    fmu.set(theta1=math.nan)
    seen = []
    for k in range(1, 5):
        fmu.slave.doStep(k * h, h)
        seen.append(outputs(fmu)[0])
        assert fmu.get("fault") == [1] and outputs(fmu)[1:] == (25.0, 25.0, 30.0)
    assert seen == [26.0, 24.0, 22.0, 20.0]  # to u0, not to F_s
    fmu.set(theta1=0.125)
    seen = []
    for k in range(5, 9):
        fmu.slave.doStep(k * h, h)
        seen.append(outputs(fmu)[0])
        assert fmu.get("fault") == [0]
    assert seen == [22.0, 24.0, 26.0, 28.0]


def test_a_state_that_overflows_is_a_fault(pos):
    fmu = pos({"nx": 1, "Ac[1,1]": 1e300, "Bc[1,1]": 1.0, "Cc[1,1]": 1e-300})
    fmu.set(theta1=0.5)
    fmu.slave.doStep(0.0, TS)  # x = 0.5
    fmu.slave.doStep(TS, TS)  # x = 5e299 + 0.5
    assert fmu.get("fault") == [0] and states(fmu, 1)[0] > 1e299
    fmu.slave.doStep(2 * TS, TS)  # x = inf
    assert fmu.get("fault") == [1] and states(fmu, 1) == (0.0,) and outputs(fmu) == tuple(F_S)


def test_step_size_other_than_sample_time_is_an_error_with_a_log_line(pos):
    fmu = pos({**HAND, "sample_time": 0.02})
    fmu.slave.doStep(0.0, 0.02)
    with pytest.raises(FMICallException):
        fmu.slave.doStep(0.02, 0.01)
    assert "differs from sample_time = 0.02" in fmu.messages()
    assert "h = 0.01" in fmu.messages()


def test_fmu_state_round_trip_mid_run(pos, positioner_fmu, open_fmu):
    fmu = pos(HAND)
    fmu.set(**HAND_INPUTS)
    for k in range(2):
        fmu.slave.doStep(k * TS, TS)
    saved = fmu.slave.getFMUstate()
    blob = fmu.slave.serializeFMUstate(saved)

    def run_on(f, k0: int) -> list:
        rows = []
        for k in range(k0, k0 + 3):
            f.set(roll=0.25 - 0.125 * (k - k0), tension_meas_1=32.0, theta1=0.11)
            f.slave.doStep(k * TS, TS)
            rows.append((outputs(f), states(f), f.get("fault")[0]))
        return rows

    first = run_on(fmu, 2)
    assert first[0][1] == HAND_X[3]
    fmu.slave.setFMUstate(saved)
    assert states(fmu) == HAND_X[2] and outputs(fmu) == HAND_U[2]
    assert run_on(fmu, 2) == first
    fmu.slave.freeFMUstate(saved)
    # a fresh instance continues from the serialized state identically
    other = open_fmu(positioner_fmu, "other").initialize({**BASE, **HAND})
    state = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(state)
    other.slave.freeFMUstate(state)
    assert states(other) == HAND_X[2]
    assert run_on(other, 2) == first


@pytest.mark.parametrize(
    "nx,ok", [(-1, False), (0, True), (NX, True), (NX + 1, False), (1000, False)]
)
def test_nx_limits_checked_when_initialization_ends(positioner_fmu, open_fmu, nx, ok):
    fmu = open_fmu(positioner_fmu).instantiate()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.set(**{**BASE, "nx": nx})  # accepted here: the model checks it when init ends
    fmu.slave.enterInitializationMode()
    if ok:
        fmu.slave.exitInitializationMode()
        fmu.slave.doStep(0.0, TS)
        assert fmu.get("fault") == [0]
    else:
        with pytest.raises(FMICallException):
            fmu.slave.exitInitializationMode()
        assert f"nx must be in 0..{NX}" in fmu.messages()


@pytest.mark.parametrize("j", [1, 2, 3, 4])
def test_a_band_reaching_zero_is_refused_when_initialization_ends(positioner_fmu, open_fmu, j):
    """delta_j = F_s_j puts tagline j's lower band edge at exactly 0 N: the safe command and
    every clamp could then ask for a slack tagline, so it is refused like delta_j > F_s_j
    (kills pos_band_to_zero_accepted); delta_j just under F_s_j is a valid band."""
    fs = F_S[j - 1]
    for delta, ok in ((fs, False), (math.nextafter(fs, 0.0), True)):
        fmu = open_fmu(positioner_fmu).instantiate()
        fmu.slave.setupExperiment(startTime=0.0)
        fmu.set(**{**BASE, f"delta_{j}": delta})
        fmu.slave.enterInitializationMode()
        if ok:
            fmu.slave.exitInitializationMode()
        else:
            with pytest.raises(FMICallException):
                fmu.slave.exitInitializationMode()
            assert "delta_j >= F_s_j: a band would reach 0 N (slack)" in fmu.messages()


def test_full_size_controller_steps(pos):
    """nx = NX (all state slots) with every matrix entry in use: still in band, state finite,
    no fault."""
    params = {"nx": NX}
    for i in range(1, NX + 1):
        params[f"Ac[{i},{i}]"] = 0.5
        params[f"Ac[{i},{(i % NX) + 1}]"] = 0.25
        for j in range(1, NE + 1):
            params[f"Bc[{i},{j}]"] = 0.01 * ((i * j) % 7 - 3)
        for j in range(1, NU + 1):
            params[f"Cc[{j},{i}]"] = 0.5 * ((i + j) % 5 - 2)
    fmu = pos(params)
    for k in range(50):
        fmu.set(**{n: 0.01 * ((k + m) % 9 - 4) for m, n in enumerate(NON_TENSIONS)})
        fmu.slave.doStep(k * TS, TS)
        u = outputs(fmu)
        assert fmu.get("fault") == [0]
        assert all(f - d <= c <= f + d for c, f, d in zip(u, F_S, DELTA, strict=True))
    x = states(fmu, NX)
    assert all(math.isfinite(v) for v in x) and len({round(v, 12) for v in x}) > 4


def reference_law(params: dict, inputs: list[dict], n: int) -> list[tuple]:
    """The law written out plainly in Python (row by row, terms in column order)."""
    P = {k: float(v) for k, v in params.items()}

    def g(name: str) -> float:
        return P.get(name, 0.0)

    x = [0.0] * n
    rows = []
    for y_in in inputs:
        u = []
        for j in range(1, NU + 1):
            v = g(f"u0[{j}]") + sum(g(f"Cc[{j},{i}]") * x[i - 1] for i in range(1, n + 1))
            u.append(min(max(v, F_S[j - 1] - DELTA[j - 1]), F_S[j - 1] + DELTA[j - 1]))
        y = [y_in.get(name, 0.0) for name in INPUTS]
        e = [y[k] - g(f"y0[{k + 1}]") for k in range(NY)] + [
            u[j] - g(f"u0[{j + 1}]") for j in range(NU)
        ]
        x = [
            sum(g(f"Ac[{i},{k}]") * x[k - 1] for k in range(1, n + 1))
            + sum(g(f"Bc[{i},{k}]") * e[k - 1] for k in range(1, NE + 1))
            for i in range(1, n + 1)
        ]
        rows.append(tuple(x))
    return rows


@pytest.mark.parametrize("n", [4, 7, NX])
def test_blocked_rows_match_the_plain_law(pos, n):
    """model.c sums four rows side by side; any nx (a block and a remainder) gives the plain
    law's states."""
    params = {"nx": n, **{f"u0[{j}]": F_S[j - 1] for j in range(1, 5)}}
    for i in range(1, n + 1):
        for k in range(1, n + 1):
            params[f"Ac[{i},{k}]"] = ((3 * i + 5 * k) % 13 - 6) / (8.0 * n)
        for k in range(1, NE + 1):
            params[f"Bc[{i},{k}]"] = ((i * k) % 9 - 4) / 16.0
        for j in range(1, NU + 1):
            params[f"Cc[{j},{i}]"] = ((i + 2 * j) % 7 - 3) / 2.0
    params[f"y0[{col('tension_meas_1')}]"] = 30.0
    inputs = [
        {name: 0.01 * (((k + 3) * (m + 1)) % 11 - 5) for m, name in enumerate(NON_TENSIONS)}
        | {"tension_meas_1": 30.0 + k}
        for k in range(8)
    ]
    fmu = pos(params)
    got = []
    for k, y in enumerate(inputs):
        fmu.set(**y)
        fmu.slave.doStep(k * TS, TS)
        assert fmu.get("fault") == [0]
        got.append(states(fmu, n))
    for a, b in zip(got, reference_law(params, inputs, n), strict=True):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12)
    assert max(abs(v) for v in got[-1]) > 0.1


# ---- property: the bands hold for any inputs and any matrices ------------------------------

REALS = st.floats(allow_nan=True, allow_infinity=True)
PARAMS = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@pytest.fixture(scope="module")
def shared(positioner_fmu):
    from tests.conftest import Fmu

    fmu = Fmu(positioner_fmu, "property")
    fmu.instantiate()
    yield fmu
    fmu.close()


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    nx=st.integers(0, 3),
    a=st.lists(PARAMS, min_size=9, max_size=9),
    b=st.lists(PARAMS, min_size=3 * NE, max_size=3 * NE),
    c=st.lists(PARAMS, min_size=3 * NU, max_size=3 * NU),
    u0=st.lists(PARAMS, min_size=NU, max_size=NU),
    ys=st.lists(st.lists(REALS, min_size=NY, max_size=NY), min_size=1, max_size=6),
    transfer=st.sampled_from([0.0, 0.02, 2.0]),
)
def test_every_command_stays_in_its_band(shared, nx, a, b, c, u0, ys, transfer):
    fmu = shared
    fmu.slave.reset()
    fmu.slave.setupExperiment(startTime=0.0)
    params = {**BASE, "nx": nx, "transfer_s": transfer}
    for i in range(3):
        for j in range(3):
            params[f"Ac[{i + 1},{j + 1}]"] = a[3 * i + j]
        for j in range(NE):
            params[f"Bc[{i + 1},{j + 1}]"] = b[NE * i + j]
    for i in range(NU):
        params[f"u0[{i + 1}]"] = u0[i]
        for j in range(3):
            params[f"Cc[{i + 1},{j + 1}]"] = c[3 * i + j]
    fmu.set(**params)
    fmu.slave.enterInitializationMode()
    fmu.slave.exitInitializationMode()
    for k, y in enumerate(ys):
        fmu.set(**dict(zip(INPUTS, y, strict=True)))
        fmu.slave.doStep(k * TS, TS)
        u = outputs(fmu)
        assert all(f - d <= v <= f + d for v, f, d in zip(u, F_S, DELTA, strict=True)), u
        if fmu.get("fault") == [1]:
            assert states(fmu, 3) == (0.0, 0.0, 0.0)
            if transfer == 0.0:  # the safe command at once: u0 clamped into the band
                safe = [min(max(v, f - d), f + d) for v, f, d in zip(u0, F_S, DELTA, strict=True)]
                assert u == tuple(safe)
        else:
            assert all(math.isfinite(v) for v in states(fmu, 3))


# ---- a third-party importer -----------------------------------------------------------------

SHIP = {"roll_amplitude": 0.07, "roll_period": 6.0, "pitch_amplitude": 0.05, "pitch_period": 10.0}
IMU = ["roll", "pitch", "roll_dot", "pitch_dot"]
# a 2-state law on the ship attitude: x1 follows roll, x2 integrates pitch_dot; u1, u2 from x
IMU_LAW = {
    "nx": 2,
    "Ac[1,1]": 0.9, "Ac[2,2]": 0.95, "Ac[2,1]": 0.05,
    f"Bc[1,{col('roll')}]": 2.0, f"Bc[2,{col('pitch_dot')}]": 0.5, f"Bc[1,{NY + 1}]": -0.001,
    "Cc[1,1]": 200.0, "Cc[2,2]": -60.0, "Cc[4,1]": -30.0, "Cc[4,2]": 20.0,
}  # fmt: skip


def test_libcosim_runs_the_positioner_like_fmpy(ship_fmu, positioner_fmu, open_fmu):
    """libcosim (Jacobi: the positioner sees the ship one step late) and FMPy with that lag
    agree to round-off over 300 steps, and the commands move and clamp."""
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    vr_ship, vr_pos = open_fmu(ship_fmu).vr, open_fmu(positioner_fmu).vr
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(TS * 1e9))
    ship = execution.add_local_slave(CosimLocalSlave(fmu_path=str(ship_fmu), instance_name="s"))
    ctrl = execution.add_local_slave(
        CosimLocalSlave(fmu_path=str(positioner_fmu), instance_name="p")
    )
    for name, value in SHIP.items():
        assert execution.real_initial_value(ship, vr_ship[name], value)
    for name, value in {**BASE, **IMU_LAW}.items():
        if name == "nx":
            assert execution.integer_initial_value(ctrl, vr_pos[name], value)
        else:
            assert execution.real_initial_value(ctrl, vr_pos[name], value)
    for s in IMU:
        assert execution.connect_real_variables(ship, vr_ship[s], ctrl, vr_pos[s]) == 0
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    cs = []
    for _ in range(300):
        assert execution.step()
        cs.append(observer.last_real_values(ctrl, [vr_pos[n] for n in CMD]))

    s = open_fmu(ship_fmu, "ship").initialize(SHIP)
    p = open_fmu(positioner_fmu, "pos").initialize({**BASE, **IMU_LAW})
    history = [s.get(*IMU)]
    fm = []
    for k in range(300):
        s.slave.doStep(k * TS, TS)
        history.append(s.get(*IMU))
        p.set(**dict(zip(IMU, history[-2], strict=True)))  # one step late, as libcosim
        p.slave.doStep(k * TS, TS)
        fm.append(outputs(p))
    worst = max(
        abs(a - b) for ra, rb in zip(cs, fm, strict=True) for a, b in zip(ra, rb, strict=True)
    )
    assert worst <= 1e-9  # libcosim keeps time in integer ns: round-off only
    assert len({tuple(round(v, 6) for v in r) for r in cs}) > 100  # the law acts
    assert any(r[0] in (15.0, 45.0) for r in cs)  # and the clamp too


def test_mtaps_controller_ignores_its_imu_inputs(controller_fmu, open_fmu):
    """MtapsController has the same IMU inputs (one register map for both FMUs); modes 0-2
    neither use them nor fault on them, so every earlier result is unchanged."""
    rows = []
    imus = [
        {},
        {"roll": 0.3, "pitch": -0.2, "roll_dot": 1.0, "pitch_dot": -2.0},
        {"roll": math.nan, "pitch": math.inf, "roll_dot": 1e9, "pitch_dot": -math.nan},
    ]
    for imu in imus:
        for mode in (1, 2):
            fmu = open_fmu(controller_fmu).initialize({"mode": mode})
            fmu.set(theta1=0.05, theta1_dot=0.2, psi1_dot=-0.1, hoist_length=1.2, **imu)
            fmu.set(**{f"tension_meas_{j}": 28.0 for j in range(1, 5)})
            fmu.slave.doStep(0.0, TS)
            rows.append((mode, outputs(fmu), fmu.get("fault")[0]))
            fmu.close()
    assert rows[0:2] == rows[2:4] == rows[4:6]
    assert all(fault == 0 for _, _, fault in rows) and rows[0][1] != (30.0, 25.0, 25.0, 30.0)
