"""The FMI 3.0 builds: the same model.c and variables.toml as the FMI 2.0 builds,
compiled with the neutral model core and the FMI 3.0 layer instead of the FMI 2.0 one.

They must be valid (FMPy's validation, fmutool -check), export every fmi3* function of the
standard, and behave exactly like the FMI 2.0 builds: the same outputs bit for bit on fixed
input sequences (every controller mode, a NaN burst, out-of-range inputs; ship motion and the
positioner over a few hundred steps), the same refusals with the same log lines (the FMI 2.0
function name replaced by the FMI 3.0 one), and reproducible bytes.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import struct
import subprocess
import zipfile
from collections.abc import Callable, Mapping, Sequence
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)
from fmpy.fmi3 import FMU3Slave, fmi3Error
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

from fmus.build import COMMON_DIR, FMI3_SUBDIR, FMUS_DIR, build_fmu, expected_guid

REPO = Path(__file__).resolve().parents[2]
MODELS = {
    "ShipMotion": "ship_motion",
    "MtapsController": "controller",
    "MtapsPositioner": "positioner",
}
H = 0.01  # the positioner's sample time, used for every FMU


class Slave:
    """One FMU instance, FMI 2.0 or 3.0 alike, addressed by variable name, log captured."""

    def __init__(self, path: Path, token: str | None = None) -> None:
        self.md = read_model_description(str(path))
        self.v3 = self.md.fmiVersion == "3.0"
        self.unzip = Path(extract(str(path)))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.slave = cls(
            guid=token or self.md.guid,
            unzipDirectory=str(self.unzip),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="fmi3test",
        )
        if not self.v3:
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(self._log2)
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(byref(cb))
            self._callbacks = cb

    def _log2(self, env, name, status, category, message) -> None:
        self.log.append((status, message.decode()))

    def _log3(self, env, status, category, message) -> None:
        self.log.append((status, message.decode()))

    def instantiate(self, **kwargs: object) -> Slave:
        if self.v3:
            self.slave.instantiate(logMessage=self._log3, **kwargs)  # fmpy keeps the callback
        else:
            self.slave.instantiate(callbacks=self._callbacks)
        return self

    def enter_initialization(self) -> None:
        if self.v3:
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()

    def initialize(self, params: Mapping[str, float]) -> Slave:
        self.instantiate()
        self.enter_initialization()
        self.set(params)
        self.slave.exitInitializationMode()
        return self

    def set(self, values: Mapping[str, float]) -> None:
        reals = [
            (self.vars[k].valueReference, float(v)) for k, v in values.items() if self._real(k)
        ]
        ints = [
            (self.vars[k].valueReference, int(v)) for k, v in values.items() if not self._real(k)
        ]
        s = self.slave
        if reals:
            (s.setFloat64 if self.v3 else s.setReal)([r for r, _ in reals], [v for _, v in reals])
        if ints:
            (s.setInt32 if self.v3 else s.setInteger)([r for r, _ in ints], [v for _, v in ints])

    def _real(self, name: str) -> bool:
        return self.vars[name].type in ("Real", "Float64")

    def snapshot(self, names: Sequence[str]) -> bytes:
        """The values of ``names`` as raw bytes (NaN payloads and signed zeros included)."""
        reals = [self.vars[n].valueReference for n in names if self._real(n)]
        ints = [self.vars[n].valueReference for n in names if not self._real(n)]
        s = self.slave
        r = (s.getFloat64 if self.v3 else s.getReal)(reals) if reals else []
        i = (s.getInt32 if self.v3 else s.getInteger)(ints) if ints else []
        return struct.pack(f"<{len(r)}d{len(i)}i", *r, *i)

    def step(self, t: float, h: float) -> None:
        self.slave.doStep(t, h)

    def messages(self) -> str:
        return "\n".join(m for _, m in self.log)

    def close(self) -> None:
        self.slave.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def observed(path: Path) -> list[str]:
    """Every output and local of the FMU (the locals hold the state: ramps, x)."""
    md = read_model_description(str(path))
    return [v.name for v in md.modelVariables if v.causality in ("output", "local")]


def trajectory(
    path: Path, params: Mapping[str, float], inputs: Sequence[Mapping[str, float]]
) -> list[bytes]:
    """Outputs and locals after initialization, after each step's inputs are set (direct
    feedthrough), and after each step, as bytes."""
    names = observed(path)
    fmu = Slave(path).initialize(params)
    try:
        rows = [fmu.snapshot(names)]
        for k, values in enumerate(inputs):
            fmu.set(values)
            rows.append(fmu.snapshot(names))
            fmu.step(k * H, H)
            rows.append(fmu.snapshot(names))
        return rows
    finally:
        fmu.close()


def max_difference(a: Sequence[bytes], b: Sequence[bytes], n_real: int) -> float:
    """Largest |a - b| over the doubles of two trajectories (inf where the integers differ
    or only one value is NaN; two NaNs count as equal here, the byte comparison sees them)."""
    worst = 0.0
    for ra, rb in zip(a, b, strict=True):
        if ra[8 * n_real :] != rb[8 * n_real :]:
            return math.inf
        for x, y in zip(
            struct.unpack_from(f"<{n_real}d", ra),
            struct.unpack_from(f"<{n_real}d", rb),
            strict=True,
        ):
            if math.isnan(x) != math.isnan(y):
                return math.inf
            if not math.isnan(x):
                worst = max(worst, abs(x - y))
    return worst


def real_count(path: Path) -> int:
    md = read_model_description(str(path))
    return sum(
        v.type in ("Real", "Float64") for v in md.modelVariables if v.name in set(observed(path))
    )


# ---- fixed input sequences ------------------------------------------------------------------

SWING = {  # amplitude [rad or rad/s], angular frequency [rad/s], phase [rad]
    "theta1": (0.08, 1.9, 0.0),
    "psi1": (0.05, 2.3, 0.7),
    "theta1_dot": (0.15, 1.9, 1.57),
    "psi1_dot": (0.11, 2.3, 2.27),
    "theta2": (0.04, 1.1, 0.3),
    "psi2": (0.03, 1.3, 1.1),
    "theta2_dot": (0.04, 1.1, 1.87),
    "psi2_dot": (0.04, 1.3, 2.67),
    "roll": (0.1, 0.48, 0.0),
    "pitch": (0.03, 1.05, 0.5),
    "roll_dot": (0.05, 0.48, 1.57),
    "pitch_dot": (0.03, 1.05, 2.07),
}
TENSIONS = (30.0, 25.0, 25.0, 30.0)


def measurements(k: int, names: set[str]) -> dict[str, float]:
    """Step k of a smooth swing with tensions near pretension (only the FMU's inputs)."""
    t = k * H
    values = {n: a * math.sin(w * t + p) for n, (a, w, p) in SWING.items()}
    for j, f in enumerate(TENSIONS, 1):
        values[f"tension_meas_{j}"] = f + 3.0 * math.sin(0.9 * t + j)
    values["hoist_length"] = 1.2
    return {n: v for n, v in values.items() if n in names}


def controller_inputs(n: int, names: set[str]) -> list[dict[str, float]]:
    """A swing with a NaN burst (steps 60-69) and implausible inputs (a hoist length below its
    minimum at 130-134, an angle beyond angle_max at 150): fault, safe state, ramps back."""
    steps = [measurements(k, names) for k in range(n)]
    for k in range(60, 70):
        steps[k]["theta1"] = math.nan
        steps[k]["tension_meas_2"] = math.nan
    for k in range(130, 135):
        if "hoist_length" in names:
            steps[k]["hoist_length"] = 0.0
        steps[k]["tension_meas_1"] = -1e3
    steps[150]["psi1"] = 2.0
    return steps


def input_names(path: Path) -> set[str]:
    return {
        v.name for v in read_model_description(str(path)).modelVariables if v.causality == "input"
    }


# ---- the FMUs under test -------------------------------------------------------------------


def _up_to_date(folder: Path, version: str) -> bool:
    """Every FMU there, built from the current sources (or, with MTAPS_FMU_DIR_UNCHECKED=1,
    taken as it is: the C mutation runner's deliberately altered builds)."""
    unchecked = os.environ.get("MTAPS_FMU_DIR_UNCHECKED") == "1"
    for name, sub in MODELS.items():
        path = folder / f"{name}.fmu"
        if not path.is_file():
            return False
        if not unchecked and read_model_description(str(path)).guid != expected_guid(
            FMUS_DIR / sub, version
        ):
            return False
    return True


@pytest.fixture(scope="module")
def builds(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """{"2.0": folder, "3.0": folder} with the three FMUs each, built from the current sources
    (MTAPS_FMU_DIR and its fmi3/ subfolder are used when their GUIDs say they are current)."""
    prebuilt = os.environ.get("MTAPS_FMU_DIR")
    if prebuilt:
        root = Path(prebuilt) if Path(prebuilt).is_absolute() else REPO / prebuilt
        if _up_to_date(root, "2.0") and _up_to_date(root / FMI3_SUBDIR, "3.0"):
            return {"2.0": root, "3.0": root / FMI3_SUBDIR}
    out = tmp_path_factory.mktemp("fmi3")
    folders = {"2.0": out, "3.0": out / FMI3_SUBDIR}
    for sub in MODELS.values():
        for version, folder in folders.items():
            build_fmu(FMUS_DIR / sub, folder, version)
    return folders


def fmu(builds: Mapping[str, Path], version: str, name: str) -> Path:
    return builds[version] / f"{name}.fmu"


NAMES = list(MODELS)


# ---- validity --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_build_passes_fmpy_validation(builds, name):
    path = fmu(builds, "3.0", name)
    md = read_model_description(str(path), validate=False)
    assert md.fmiVersion == "3.0"
    assert md.coSimulation is not None and md.modelExchange is None
    assert validate_fmu(str(path)) == []


def fmutool_check(path: Path) -> str:
    proc = subprocess.run(
        [
            str(Path(shutil.which("fmutool") or REPO / ".venv/bin/fmutool")),
            "-input",
            str(path),
            "-check",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    return proc.stdout + proc.stderr


@pytest.mark.skipif(
    not (shutil.which("fmutool") or (REPO / ".venv/bin/fmutool").exists()),
    reason="fmu-manipulation-toolbox (fmutool) not installed",
)
@pytest.mark.parametrize("name", NAMES)
def test_fmi3_build_passes_fmutool_check(builds, name, tmp_path):
    out = fmutool_check(fmu(builds, "3.0", name))
    assert "compliant with FMI-3.0" in out, out
    assert "No semantic error against the FMI-3 standard" in out, out
    # the check can fail: an FMI 3.0 description with an output missing from ModelStructure
    broken = tmp_path / f"{name}.fmu"
    with zipfile.ZipFile(fmu(builds, "3.0", name)) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"\s*<Output [^>]*/>", b"", data, count=1)
            dst.writestr(item, data)
    assert "No semantic error against the FMI-3 standard" not in fmutool_check(broken)


def fmi3_functions() -> list[str]:
    header = (COMMON_DIR / "fmi3" / "fmi3Functions.h").read_text()
    return re.findall(r"FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+)\s*;", header)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_binary_exports_every_fmi3_function(builds, name, tmp_path):
    wanted = fmi3_functions()
    assert len(wanted) > 70  # the header's whole API (75 functions in FMI 3.0)
    with zipfile.ZipFile(fmu(builds, "3.0", name)) as zf:
        member = f"binaries/x86_64-linux/{name}.so"
        zf.extract(member, tmp_path)
    dyn = subprocess.run(
        ["nm", "-D", "--defined-only", str(tmp_path / member)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    exported = set(re.findall(r" T (fmi\w+)", dyn))
    assert set(wanted) == exported  # every one, and nothing else (no fmi2* in a 3.0 build)


@pytest.mark.parametrize("name", NAMES)
def test_both_builds_come_from_one_spec(builds, name):
    """Same names, value references, causalities, variabilities, units and starts."""
    md2 = read_model_description(str(fmu(builds, "2.0", name)))
    md3 = read_model_description(str(fmu(builds, "3.0", name)))
    types = {"Real": "Float64", "Integer": "Int32"}

    def row(v, t):
        return (
            v.name,
            v.valueReference,
            t,
            v.causality,
            v.variability,
            v.unit,
            v.start,
            v.min,
            v.max,
        )

    one = [row(v, types[v.type]) for v in md2.modelVariables]
    three = [row(v, v.type) for v in md3.modelVariables if v.causality != "independent"]
    assert one == three
    assert md2.guid != md3.guid  # each build's own GUID / instantiation token
    [time] = [v for v in md3.modelVariables if v.causality == "independent"]
    assert time.name == "time" and time.valueReference == len(one)


# ---- the same behaviour as FMI 2.0 -----------------------------------------------------------


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_controller_fmi3_outputs_equal_fmi2_bit_for_bit(builds, mode):
    paths = {v: fmu(builds, v, "MtapsController") for v in builds}
    steps = controller_inputs(200, input_names(paths["2.0"]))
    params = {"mode": mode}
    two, three = (trajectory(paths[v], params, steps) for v in ("2.0", "3.0"))
    n_real = real_count(paths["2.0"])
    assert max_difference(two, three, n_real) == 0.0
    assert two == three
    # the sequence reaches the fault and the ramps back: the comparison covers them
    md = read_model_description(str(paths["2.0"]))
    ints = [
        v.name
        for v in md.modelVariables
        if v.name in observed(paths["2.0"]) and v.type == "Integer"
    ]
    fault_at = 8 * n_real + 4 * ints.index("fault")
    faults = [struct.unpack_from("<i", row, fault_at)[0] for row in two]
    assert 1 in faults and faults[-1] == 0


def test_ship_motion_fmi3_outputs_equal_fmi2_bit_for_bit(builds):
    paths = {v: fmu(builds, v, "ShipMotion") for v in builds}
    params = {"roll_amplitude": 0.12, "pitch_period": 5.5}
    two, three = (trajectory(paths[v], params, [{}] * 400) for v in ("2.0", "3.0"))
    assert two == three and len(set(two)) > 300  # it moves


def test_positioner_fmi3_outputs_equal_fmi2_bit_for_bit(builds):
    paths = {v: fmu(builds, v, "MtapsPositioner") for v in builds}
    steps = controller_inputs(250, input_names(paths["2.0"]))
    two, three = (trajectory(paths[v], {}, steps) for v in ("2.0", "3.0"))
    assert two == three and len(set(two)) > 200


def _refusals(path: Path) -> list[tuple[str, int | None, str]]:
    """(call, status raised, log) for calls the FMU must refuse, each on a fresh instance."""
    results = []

    def attempt(what: str, action: Callable[[Slave], None], initialize: bool = True) -> None:
        s = Slave(path)
        if initialize:
            s.instantiate()
            s.enter_initialization()
        try:
            action(s)
            status = None
        except FMICallException as exc:
            status = exc.status
        results.append((what, status, s.messages()))
        s.close()

    def exit_with(params: Mapping[str, float]) -> Callable[[Slave], None]:
        def run(s: Slave) -> None:
            s.set(params)
            s.slave.exitInitializationMode()

        return run

    attempt("band reaches 0 N", exit_with({"delta_1": 40.0, "F_s_1": 30.0}))
    attempt("mode out of range", lambda s: s.set({"mode": 5}))
    attempt("NaN parameter", lambda s: s.set({"K": math.nan}))
    attempt("output set", lambda s: s.set({"tension_cmd_1": 1.0}))

    def fixed_after_init(s: Slave) -> None:
        s.slave.exitInitializationMode()
        s.set({"m1": 2.0})

    attempt("fixed after init", fixed_after_init)

    def bad_step(s: Slave) -> None:
        s.slave.exitInitializationMode()
        s.step(0.0, -H)

    attempt("negative step", bad_step)
    attempt("step before init ends", lambda s: s.step(0.0, H))
    return results


#: FMI 2.0 function names in log lines -> their FMI 3.0 counterparts.
FMI3_NAMES = {
    "fmi2GetReal": "fmi3GetFloat64",
    "fmi2SetReal": "fmi3SetFloat64",
    "fmi2GetInteger": "fmi3GetInt32",
    "fmi2SetInteger": "fmi3SetInt32",
    "fmi2SetupExperiment": "fmi3EnterInitializationMode",
}


def as_fmi3(log: str) -> str:
    log = re.sub(r"fmi2\w+", lambda m: FMI3_NAMES.get(m.group(0), m.group(0)), log)
    return log.replace("fmi2", "fmi3")


def test_controller_fmi3_refuses_what_fmi2_refuses_with_the_same_log(builds):
    two = _refusals(fmu(builds, "2.0", "MtapsController"))
    three = _refusals(fmu(builds, "3.0", "MtapsController"))
    for (what, status2, log2), (_, status3, log3) in zip(two, three, strict=True):
        assert status2 == fmi2Error and status3 == fmi3Error, what
        assert log2 and "fmi3" not in log2, what
        assert log3 == as_fmi3(log2), what
    band = three[0][2]
    assert "fmi3ExitInitializationMode: delta_1 >= F_s_1" in band
    assert "parameter 'mode' = 5 is outside [0, 2]" in three[1][2]


def test_fmi3_instantiation_checks_token_and_event_mode(builds):
    path = fmu(builds, "3.0", "MtapsController")
    wrong = Slave(path, token="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate()
    assert "does not match" in wrong.messages()
    shutil.rmtree(wrong.unzip, ignore_errors=True)
    events = Slave(path)
    with pytest.raises(Exception, match="Failed to instantiate"):
        events.instantiate(eventModeUsed=True)
    assert "no event mode" in events.messages()
    shutil.rmtree(events.unzip, ignore_errors=True)


def test_fmi3_do_step_flags_time_and_state_round_trip(builds):
    path = fmu(builds, "3.0", "MtapsController")
    names = observed(path)
    s = Slave(path).initialize({"mode": 1})
    try:
        steps = controller_inputs(200, input_names(path))
        time_vr = s.vars["time"].valueReference
        for k in range(40):
            s.set(steps[k])
            flags = s.slave.doStep(k * H, H)
            assert flags == (False, False, False, k * H + H)
            assert s.slave.getFloat64([time_vr]) == [k * H + H]
        state = s.slave.getFMUState()
        blob = s.slave.serializeFMUState(state)
        s.slave.freeFMUState(state)
        first = []
        for k in range(40, 80):
            s.set(steps[k])
            s.step(k * H, H)
            first.append(s.snapshot(names))
        restored = s.slave.deserializeFMUState(blob)
        s.slave.setFMUState(restored)
        s.slave.freeFMUState(restored)
        again = []
        for k in range(40, 80):
            s.set(steps[k])
            s.step(k * H, H)
            again.append(s.snapshot(names))
        assert first == again and len(set(first)) > 1
        bad = bytearray(blob)
        bad[0] ^= 0xFF
        with pytest.raises(FMICallException):
            s.slave.deserializeFMUState(bytes(bad))
        assert "fmi3DeserializeFMUState: not a state of MtapsController" in s.messages()
    finally:
        s.close()


def test_fmi3_unsupported_functions_return_error_with_a_log_line(builds):
    s = Slave(fmu(builds, "3.0", "MtapsController")).initialize({})
    try:
        with pytest.raises(FMICallException):
            s.slave.enterStepMode()
        with pytest.raises(FMICallException):
            s.slave.getOutputDerivatives([s.vars["fx"].valueReference], [1])
        assert "fmi3EnterStepMode is not supported by MtapsController" in s.messages()
        assert s.slave.getBoolean([]) == []  # no Boolean variables: empty requests only
        with pytest.raises(FMICallException):
            s.slave.getBoolean([0])
    finally:
        s.close()


# ---- reproducible bytes ----------------------------------------------------------------------


def test_fmi3_builds_are_deterministic(builds, tmp_path):
    for name, sub in MODELS.items():
        again = build_fmu(FMUS_DIR / sub, tmp_path / name, "3.0")
        assert again.fmi_version == "3.0"
        assert again.path.read_bytes() == fmu(builds, "3.0", name).read_bytes(), name


def test_fmi3_sources_travel_inside_the_fmu(builds):
    path = fmu(builds, "3.0", "MtapsController")
    with zipfile.ZipFile(path) as zf:
        files = set(zf.namelist())
    md = read_model_description(str(path))
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert listed == ["model_core.c", "fmi3_layer.c", "model.c"]
    for src in [*listed, "buildDescription.xml", "model_core.h", "model_vars.h", "variables.toml"]:
        assert f"sources/{src}" in files
    for header in ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"):
        assert f"sources/{header}" in files
    assert not any("fmi2" in f for f in files)


def test_fmi3_rebuilds_from_its_own_sources_with_fmpy(builds, tmp_path):
    """An importer compiling sources/buildDescription.xml gets an FMU that runs the same."""
    from fmpy.build import build_platform_binary

    path = fmu(builds, "3.0", "MtapsController")
    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(unzip)
    shutil.rmtree(unzip / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(
        unzip, tmp_path / "cmake", cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}
    )
    rebuilt = tmp_path / "MtapsController.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzip)
    shutil.move(str(rebuilt.with_suffix(".zip")), rebuilt)
    steps = controller_inputs(200, input_names(path))
    assert trajectory(rebuilt, {"mode": 1}, steps) == trajectory(path, {"mode": 1}, steps)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_model_structure_by_value_reference(builds, name):
    md = read_model_description(str(fmu(builds, "3.0", name)))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert [u.variable for u in md.outputs] == outputs
    assert [u.variable for u in md.initialUnknowns] == outputs
    feedthrough = name == "MtapsController"  # the others are strictly proper / closed form
    for unknown in md.outputs:
        assert {d.name for d in unknown.dependencies} == (inputs if feedthrough else set())


def test_fmi3_terminate_reset_and_run_again_gives_the_same_outputs(builds):
    path = fmu(builds, "3.0", "MtapsController")
    names = observed(path)
    steps = controller_inputs(200, input_names(path))
    s = Slave(path).initialize({"mode": 2})
    try:
        runs = []
        for _ in range(2):
            rows = []
            for k in range(100):
                s.set(steps[k])
                s.step(k * H, H)
                rows.append(s.snapshot(names))
            runs.append(rows)
            s.slave.terminate()
            with pytest.raises(FMICallException):
                s.step(100 * H, H)  # terminated: no more steps
            s.slave.reset()
            s.enter_initialization()
            s.set({"mode": 2})
            s.slave.exitInitializationMode()
        assert runs[0] == runs[1]
        assert runs[0] == trajectory(path, {"mode": 2}, steps[:100])[2::2]
    finally:
        s.close()
