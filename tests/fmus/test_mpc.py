"""MtapsMpc.fmu, the compiled C through FMPy: deployed design, bands under any input, the QP's
fallback, faults and the safe state, FMU state, and the closed loop on the linear model."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fmus.build import FMUS_DIR, build_fmu, expected_guid
from fmus.spec import packaged_spec

SPEC = packaged_spec("mpc")
INPUTS = list(SPEC.vector("y"))
CMD = list(SPEC.vector("u"))
DEFAULTS = tomllib.loads((FMUS_DIR / "mpc" / "defaults.toml").read_text())
TS = DEFAULTS["sample_time"]
LO = [DEFAULTS[f"F_s_{j}"] - DEFAULTS[f"delta_{j}"] for j in range(1, 5)]
HI = [DEFAULTS[f"F_s_{j}"] + DEFAULTS[f"delta_{j}"] for j in range(1, 5)]
U0 = [DEFAULTS[f"u0[{j}]"] for j in range(1, 5)]
#: the measurement at the design's operating point
AT_REST = {name: DEFAULTS.get(f"y0[{i + 1}]", 0.0) for i, name in enumerate(INPUTS)}


def _built(folder: Path, version: str) -> Path | None:
    path = folder / "MtapsMpc.fmu"
    if path.is_file() and read_model_description(str(path)).guid == expected_guid(
        FMUS_DIR / "mpc", version
    ):
        return path
    return None


@pytest.fixture(scope="session")
def mpc_fmu(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """MtapsMpc.fmu (FMI 2.0) from the current sources: fmu_dir's if current, else built."""
    found = _built(fmu_dir, "2.0")
    return found or build_fmu(FMUS_DIR / "mpc", tmp_path_factory.mktemp("mpc")).path


@pytest.fixture(scope="session")
def mpc_fmu3(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    found = _built(fmu_dir / "fmi3", "3.0")
    return found or build_fmu(FMUS_DIR / "mpc", tmp_path_factory.mktemp("mpc3"), "3.0").path


@pytest.fixture
def mpc(mpc_fmu, open_fmu):
    """An initialised MtapsMpc with the deployed design and the test's parameters."""

    def make(params: dict | None = None, name: str = "test"):
        return open_fmu(mpc_fmu, name).initialize({"transfer_s": 0.0, **(params or {})})

    return make


def commands(fmu) -> list[float]:
    return fmu.get(*CMD)


def step(fmu, k: int, **inputs: float) -> None:
    fmu.set(**{**AT_REST, **inputs})
    fmu.slave.doStep(k * TS, TS)


def in_bands(u: list[float]) -> bool:
    return all(lo <= v <= hi for v, lo, hi in zip(u, LO, HI, strict=True))


def test_validates_as_fmi2_and_fmi3(mpc_fmu, mpc_fmu3):
    assert validate_fmu(str(mpc_fmu)) == []
    assert validate_fmu(str(mpc_fmu3)) == []


def test_deployed_start_values_are_defaults_toml(mpc_fmu):
    md = read_model_description(str(mpc_fmu))
    starts = {v.name: v.start for v in md.modelVariables}
    for name, value in DEFAULTS.items():
        assert float(starts[name]) == pytest.approx(value, rel=0, abs=0), name


def test_at_rest_the_deployed_design_commands_its_operating_point(mpc):
    fmu = mpc()
    assert commands(fmu) == pytest.approx(U0)  # before any step: the safe command clamp(u0)
    for k in range(200):
        step(fmu, k)
        assert in_bands(commands(fmu))
    assert fmu.get("fault", "qp_status") == [0, 1]
    assert commands(fmu) == pytest.approx(U0, abs=1e-6)


def test_a_swing_makes_it_ride_the_bands_with_the_qp_solved(mpc):
    fmu = mpc()
    seen = np.zeros((300, 4))
    for k in range(300):
        t = k * TS
        step(fmu, k, theta1=AT_REST["theta1"] + 0.05 * math.sin(2.8 * t),
             theta1_dot=0.05 * 2.8 * math.cos(2.8 * t))  # fmt: skip
        seen[k] = commands(fmu)
        assert fmu.get("qp_status") == [1]
    assert np.all(seen >= np.array(LO) - 1e-9) and np.all(seen <= np.array(HI) + 1e-9)
    at_edge = (np.isclose(seen, LO) | np.isclose(seen, HI)).mean()
    assert at_edge > 0.2  # a 3 deg swing takes the whole band, held by the constraints


def test_no_allocation_after_initialization(mpc):
    fmu = mpc()
    before = fmu.allocations
    for k in range(50):
        step(fmu, k, theta1=0.05, psi1=-0.02)
    assert fmu.allocations == before


BAD = [("theta1", math.nan), ("psi2", math.inf), ("roll", 2.0), ("pitch_dot", 50.0),
       ("tension_meas_3", -100.0), ("tension_meas_1", 1e7)]  # fmt: skip


@pytest.mark.parametrize("name,value", BAD)
def test_fault_commands_u0_and_resets_the_state(mpc, name, value):
    fmu = mpc()
    for k in range(20):
        step(fmu, k, theta1=0.05)
    assert fmu.get("fault") == [0]
    step(fmu, 20, **{"theta1": 0.05, name: value})
    assert fmu.get("fault", "qp_status", "plan_age") == [1, -1, 0]
    assert commands(fmu) == pytest.approx(U0)
    assert fmu.get(*[f"x[{i}]" for i in range(1, 23)]) == [0.0] * 22
    assert "non-finite or implausible input" in fmu.messages()
    step(fmu, 21, theta1=0.05)  # valid again: the MPC plans again
    assert fmu.get("fault", "qp_status") == [0, 1]


def test_fault_ramps_to_u0_and_back(mpc):
    fmu = mpc({"transfer_s": 0.5})
    for k in range(30):
        step(fmu, k, theta1=0.05)
    before = commands(fmu)
    step(fmu, 30, theta1=math.nan)
    for k in range(31, 31 + 24):  # half of the 0.5 s ramp
        step(fmu, k, theta1=math.nan)
    mid = commands(fmu)
    for j in range(4):  # w = transfer_left / transfer_s after 25 steps of 50
        assert mid[j] == pytest.approx(U0[j] + 0.5 * (before[j] - U0[j]), abs=1e-9)
    for k in range(55, 110):
        step(fmu, k, theta1=math.nan)
    assert commands(fmu) == pytest.approx(U0)


def test_iteration_cap_falls_back_to_the_shifted_plan(mpc):
    # one DAQP iteration solves an unconstrained QP, not one with active bounds
    fmu = mpc({"iter_limit": 1})
    for k in range(5):
        step(fmu, k)
    assert fmu.get("qp_status", "plan_age") == [1, 0]
    plan = fmu.get(*[f"plan[{i}]" for i in range(1, 65)])
    for k in range(5, 12):
        step(fmu, k, theta1=0.2, theta1_dot=1.0)  # a kick: the bands bind
        assert fmu.get("qp_status", "plan_age") == [0, k - 4]
        assert fmu.get(*[f"plan[{i}]" for i in range(1, 65)]) == plan
        # block 0 holds 1 step, block 1 the next ones: the shifted plan's command
        expect = [U0[j] + plan[4 + j] for j in range(4)]
        assert commands(fmu) == pytest.approx([min(max(v, lo), hi) for v, lo, hi
                                               in zip(expect, LO, HI, strict=True)])  # fmt: skip


def test_step_size_other_than_sample_time_is_an_error(mpc):
    fmu = mpc()
    fmu.set(**AT_REST)
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        fmu.slave.doStep(0.0, 2 * TS)
    assert "differs from sample_time" in fmu.messages()


@pytest.mark.parametrize(
    "params,message",
    [
        ({"H[1,1]": -1.0}, "positive definite"),
        ({"H[1,2]": 5.0}, "positive definite"),  # not symmetric
        ({"nx": 0}, "nx must be in 1..32"),
        ({"nb": 17}, None),  # outside the variable's range: refused when set
        ({"u0[1]": 100.0}, "inside the band"),
        ({"block_len[2]": 0}, None),
    ],
)
def test_bad_designs_are_refused(mpc_fmu, open_fmu, params, message):
    from fmpy.fmi1 import FMICallException

    fmu = open_fmu(mpc_fmu)
    with pytest.raises(FMICallException):
        fmu.initialize(params)
    if message:
        assert message in fmu.messages()


def test_fmu_state_round_trip_mid_run(mpc, mpc_fmu, open_fmu):
    fmu = mpc()

    def run(f, k0: int) -> list:
        rows = []
        for k in range(k0, k0 + 40):
            step(f, k, theta1=AT_REST["theta1"] + 0.04 * math.cos(0.1 * k), roll=0.03)
            rows.append(commands(f) + f.get("qp_status"))
        return rows

    run(fmu, 0)
    blob = fmu.slave.serializeFMUstate(fmu.slave.getFMUstate())
    first = run(fmu, 40)
    other = open_fmu(mpc_fmu, "other").initialize({"transfer_s": 0.0})
    state = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(state)
    other.slave.freeFMUstate(state)
    again = run(other, 40)  # DAQP starts cold after a restore: the same optimum
    assert np.allclose(np.array(again), np.array(first), rtol=0, atol=1e-6)


@pytest.fixture(scope="module")
def shared(mpc_fmu):
    """One instance for the fuzz examples, its state after initialization restored each time."""
    from tests.conftest import Fmu

    fmu = Fmu(mpc_fmu, "fuzz").initialize({"transfer_s": 0.3})
    start = fmu.slave.getFMUstate()
    yield fmu, start
    fmu.slave.freeFMUstate(start)
    fmu.close()


_value = st.one_of(
    st.floats(-0.5, 0.5), st.floats(-5.0, 5.0), st.floats(-1e3, 1e3),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1.5]),
)  # fmt: skip


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(rows=st.lists(st.dictionaries(st.sampled_from(INPUTS), _value, max_size=6),
                     min_size=1, max_size=30))  # fmt: skip
def test_every_command_stays_in_its_band(shared, rows):
    fmu, start = shared
    fmu.slave.setFMUstate(start)
    for k, row in enumerate(rows):
        for _ in range(3):
            step(fmu, k, **row)
            u = commands(fmu)
            assert in_bands(u), (row, u)


def test_closed_loop_on_the_linear_model_beats_the_positioner(mpc_fmu):
    from exudyn_model.configs import CONFIGS
    from orchestrator.control.design import Design, simulate
    from orchestrator.control.mpc_sim import closed_loop, summary
    from orchestrator.system import SHIP_PRESETS

    params = CONFIGS["rig"]("aspd", "sbp")
    ship = SHIP_PRESETS["rig_condition_1"]
    positioner = Design(tomllib.loads((FMUS_DIR / "positioner" / "defaults.toml").read_text()))
    unc = simulate(positioner, params, ship, TS, 120.0, 60.0, taglines=False)["amplitude_deg"]
    pos = simulate(positioner, params, ship, TS, 120.0, 60.0)
    res = closed_loop(mpc_fmu, DEFAULTS, params, ship, 120.0)
    ours = summary(res, 60.0, (np.array(LO) / 2 + np.array(HI) / 2, (np.array(HI) - LO) / 2))
    red_pos = np.mean([1 - pos["amplitude_deg"][i] / unc[i] for i in range(4)])
    red_mpc = np.mean([1 - ours["amplitude_deg"][i] / unc[i] for i in range(4)])
    assert red_mpc > red_pos + 0.01, (red_mpc, red_pos)
    assert abs(ours["mean_deg"][0]) <= 0.5 and abs(ours["mean_deg"][1]) <= 0.5
    assert np.all(res.commands >= np.array(LO) - 1e-9)
    assert np.all(res.commands <= np.array(HI) + 1e-9)
    assert ours["fault_steps"] == 0 and ours["solved_fraction"] > 0.99


def test_the_fmu_carries_daqp_with_its_licence(mpc_fmu):
    import zipfile

    names = set(zipfile.ZipFile(mpc_fmu).namelist())
    for name in ("daqp.c", "auxiliary.c", "factorization.c", "daqp.h", "types.h", "LICENSE.daqp",
                 "daqp_unity.c", "model.c", "variables.toml", "defaults.toml"):  # fmt: skip
        assert f"sources/{name}" in names, name
    md = read_model_description(str(mpc_fmu))
    compiled = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert compiled == ["model_core.c", "fmi2_layer.c", "model.c", "daqp_unity.c"]
    assert "MIT License" in zipfile.ZipFile(mpc_fmu).read("sources/LICENSE.daqp").decode()


def test_a_vendor_folder_without_a_licence_is_refused(tmp_path):
    from fmus.spec import SpecError, load_spec

    spec = (FMUS_DIR / "mpc" / "variables.toml").read_text()
    bad = tmp_path / "variables.toml"
    bad.write_text(spec.replace('vendor = ["daqp"]', 'vendor = ["nowhere"]').replace(
        'defaults = "defaults.toml"\n', ""))  # fmt: skip
    with pytest.raises(SpecError, match="no folder fmus/vendor/nowhere with a LICENSE"):
        load_spec(bad)
    bad.write_text(spec.replace('vendor = ["daqp"]', 'vendor = "daqp"').replace(
        'defaults = "defaults.toml"\n', ""))  # fmt: skip
    with pytest.raises(SpecError, match="must be a list"):
        load_spec(bad)
