"""Static checks of a controller FMU file, without simulating it: FMI validation (fmpy and
fmutool), the interface of the FMU's own spec (fmus/controller or fmus/positioner
variables.toml, picked by its model identifier), every fmi2* function exported, the C sources
inside the FMU, its deployed start values; and check_fmu_file, the precondition that it is an
FMU at all. `mtaps validate` runs them on the private copy of an opened FmuArchive (the bytes
it hashed), never on the path the user gave.

Kept apart because these read the file only: they decide whether the FMU can be driven at all
before any simulation is started.
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from gateway.record import CheckResult
from gateway.validation.results import check_result
from gateway.validation.rigfile import Case, Rig, ValidationInputError


def check_fmu_file(path: Path | str) -> Path:
    """The FMU file exists and is an FMU (a zip with a modelDescription.xml)."""
    path = Path(path)
    if not path.is_file():
        raise ValidationInputError(f"FMU file {path} not found")
    try:
        with zipfile.ZipFile(path) as zf:
            zf.getinfo("modelDescription.xml")
    except (zipfile.BadZipFile, OSError):
        raise ValidationInputError(f"{path} is not an FMU (not a zip archive)") from None
    except KeyError:
        raise ValidationInputError(f"{path} is not an FMU (no modelDescription.xml)") from None
    return path


def check_fmi_validation(fmu: Path) -> CheckResult:
    """fmpy's static validation of modelDescription.xml (schema, names, structure, units)."""
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    return check_result("fmi_validation", problems, "fmpy.validation: no problem")


def fmutool_path() -> Path | None:
    """fmutool (fmu-manipulation-toolbox) next to this Python, or on PATH."""
    local = Path(sys.executable).parent / "fmutool"
    if local.is_file():
        return local
    found = shutil.which("fmutool")
    return Path(found) if found else None


def check_fmutool(fmu: Path) -> CheckResult:
    """`fmutool -input FMU -check`: generic conformity and semantic checks against FMI 2.0."""
    tool = fmutool_path()
    if tool is None:
        return check_result(
            "fmutool_check", ["fmutool not found (pip install fmu-manipulation-toolbox)"], ""
        )
    proc = subprocess.run(
        [str(tool), "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=300
    )
    out = proc.stdout + proc.stderr
    problems = [
        line.split("|", 1)[-1].strip()
        for line in out.splitlines()
        if re.search(r"\b(ERROR|CRITICAL)\b", line)
    ]
    if proc.returncode != 0 and not problems:
        problems.append(f"fmutool exited with status {proc.returncode}")
    for needed in ("compliant with FMI-2.0", "No semantic error"):
        if needed not in out and not problems:
            problems.append(f"fmutool did not report '{needed}'")
    return check_result("fmutool_check", problems, "compliant with FMI-2.0, no semantic error")


#: controller FMU model identifier -> its source folder under fmus/ (its variables.toml)
SPEC_DIRS = {"MtapsController": "controller", "MtapsPositioner": "positioner"}


def model_of(md: object) -> str:
    """A parsed modelDescription's model identifier (Co-Simulation), or its modelName."""
    cs = getattr(md, "coSimulation", None)
    return cs.modelIdentifier if cs is not None else str(getattr(md, "modelName", "") or "")


def fmu_model(fmu: Path) -> str:
    """The FMU's model identifier (Co-Simulation), or its modelName; "" if unreadable."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception:  # the interface check reports an unreadable description
        return ""
    return model_of(md)


def required_variables(model: str = "MtapsController") -> list:
    """The interface of the FMU's own spec (fmus/<folder>/variables.toml), so it cannot drift.

    MtapsController: every input and output, and every parameter the orchestrator or the rig
    sets. MtapsPositioner: every input, output and parameter (its matrices included: the
    gateway deploys all of them as the FMU's start values)."""
    from exudyn_model.configs import CONFIGS
    from fmus.build import FMUS_DIR
    from fmus.spec import load_spec
    from orchestrator.system import default_controller_params

    spec = load_spec(FMUS_DIR / SPEC_DIRS[model] / "variables.toml")
    if model != "MtapsController":
        return [v for v in spec.variables if v.causality in ("input", "output", "parameter")]
    set_by_us = set(default_controller_params(CONFIGS["rig"]())) | {"mode"}
    return [
        v
        for v in spec.variables
        if v.causality in ("input", "output")
        or (v.causality == "parameter" and v.name in set_by_us)
    ]


def check_interface(fmu: Path) -> CheckResult:
    """FMI 2.0 Co-Simulation, a controller model mtaps knows (by its model identifier), and
    each variable its spec requires with its causality, type and unit."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # any unreadable description is the same finding
        return check_result("interface", [f"modelDescription.xml unreadable: {exc}"], "")
    problems = []
    if md.fmiVersion != "2.0":
        problems.append(f"fmiVersion is {md.fmiVersion!r}, not '2.0'")
    if md.coSimulation is None:
        problems.append("no Co-Simulation interface")
    model = md.coSimulation.modelIdentifier if md.coSimulation else md.modelName
    if model not in SPEC_DIRS:
        problems.append(
            f"model {model!r} is not a controller FMU of mtaps ({', '.join(SPEC_DIRS)}): "
            "no spec to judge its interface by"
        )
        return check_result("interface", problems, "")
    have = {v.name: v for v in md.modelVariables}
    required = required_variables(model)
    for var in required:
        got = have.get(var.name)
        if got is None:
            problems.append(f"{var.name}: missing ({var.causality} {var.type})")
            continue
        for what, want, found in (
            ("causality", var.causality, got.causality),
            ("type", var.type, got.type),
            ("unit", var.unit or "", got.unit or ""),
        ):
            if want != found:
                problems.append(f"{var.name}: {what} {found!r}, expected {want!r}")
    return check_result(
        "interface",
        problems,
        f"{model}: {len(required)} required variables of fmus/{SPEC_DIRS[model]}/variables.toml "
        "present",
        required=len(required),
        model=model,
    )


def fmi2_functions() -> list[str]:
    """Every function of the FMI 2.0 standard, read from the standard header we build with."""
    from fmus.build import COMMON_DIR

    header = (COMMON_DIR / "fmi2" / "fmi2Functions.h").read_text()
    return re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+)\s*;", header)


def _binary_name() -> str:
    return {"linux": "linux64", "darwin": "darwin64", "win32": "win64"}.get(sys.platform, "")


def check_exports(fmu: Path) -> CheckResult:
    """The platform binary loads with every symbol resolved (RTLD_NOW) and exports every
    fmi2* function of the standard (dlsym), and reports FMI version 2.0."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier if md.coSimulation else md.modelName
    ext = {"linux": ".so", "darwin": ".dylib", "win32": ".dll"}.get(sys.platform, ".so")
    member = f"binaries/{_binary_name()}/{ident}{ext}"
    wanted = fmi2_functions()
    with tempfile.TemporaryDirectory(prefix="mtaps-validate-") as tmp:
        try:
            with zipfile.ZipFile(fmu) as zf:
                zf.extract(member, tmp)
        except KeyError:
            return check_result("exports", [f"no binary {member} for this platform"], "")
        try:
            lib = ctypes.CDLL(str(Path(tmp) / member), mode=os.RTLD_NOW | os.RTLD_LOCAL)
        except OSError as exc:
            return check_result("exports", [f"{member} does not load: {exc}"], "")
        missing = [name for name in wanted if not hasattr(lib, name)]
        version = ""
        if not missing:
            lib.fmi2GetVersion.restype = ctypes.c_char_p
            version = (lib.fmi2GetVersion() or b"").decode()
    problems = [f"{name} not exported" for name in missing]
    if not missing and version != "2.0":
        problems.append(f"fmi2GetVersion() returns {version!r}, not '2.0'")
    return check_result(
        "exports", problems, f"all {len(wanted)} fmi2* functions exported", functions=len(wanted)
    )


def check_sources(fmu: Path) -> CheckResult:
    """The C sources listed in modelDescription.xml travel inside the FMU (sources/)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    listed = [
        src
        for config in md.buildConfigurations
        for file_set in config.sourceFileSets
        for src in file_set.sourceFiles
    ]
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    problems = [
        f"sources/{src} listed but not in the FMU"
        for src in listed
        if f"sources/{src}" not in names
    ]
    if not listed:
        problems.append("modelDescription.xml lists no source files")
    return check_result("sources", problems, f"{len(listed)} source files inside", files=listed)


#: parameters of the tension law the gateway deploys as the FMU's start values
DEPLOYED = (
    "mode", "K", "B",
    "L_O2D", "L_O2E", "L_EF", "beta1", "L_O2H", "L_HM", "L_MN", "beta2", "L_O2K", "luff",
    *(f"F_s_{j}" for j in range(1, 5)), *(f"delta_{j}" for j in range(1, 5)),
)  # fmt: skip


def start_values(fmu: Path) -> dict[str, float]:
    """Every parameter's start value in the FMU's modelDescription.xml (what the gateway,
    which sets no parameter, deploys)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {
        v.name: float(v.start)
        for v in md.modelVariables
        if v.causality == "parameter" and v.start is not None
    }


def sample_time_problem(fmu: Path, rig: Rig) -> str | None:
    """An FMU with a sample_time (MtapsPositioner) refuses any other step: it must be the
    rig's loop period, or every closed-loop step and the gateway's every cycle would fail."""
    ts = start_values(fmu).get("sample_time")
    if ts is None or abs(ts - rig.step_s) <= 1e-9 * rig.step_s:
        return None
    return (
        f"sample_time: the FMU steps only at {ts:g} s ({1 / ts:g} Hz), the rig's loop runs at "
        f"{rig.step_s:g} s ({1 / rig.step_s:g} Hz): rebuild it from a design for "
        f"{rig.step_s:g} s"
    )


def check_deployed_parameters(fmu: Path, rig: Rig) -> CheckResult:
    """The gateway runs the FMU with its own start values (it sets no parameter), so those
    must be the ones the closed-loop checks used. Otherwise the record would vouch for a
    configuration the rig never runs. Compared to 0.01 % (the spec rounds B to 480.94).

    MtapsController: the rig file's mode, bands and parameters over the rig plant's defaults
    and the gain rule. MtapsPositioner: its sample_time is the rig's loop period, and every
    parameter the closed-loop runs set (bands, fault thresholds, [positioner.params]) is its
    start value;
    everything else (nx, y0, u0, Ac, Bc, Cc) the runs take from the FMU's
    start values as the gateway does, so the design they judge is the deployed one."""
    if rig.mode == "positioning":
        return _deployed_positioner(fmu, rig)
    import math

    from exudyn_model.configs import rig as rig_config
    from orchestrator.system import CONTROLLER_MODES, controller_params

    start = start_values(fmu)
    problems: list[str] = []
    for case in rig.cases:
        used = controller_params(
            rig_config(case.suspension, case.payload),
            {**rig.band_params(), **rig.controller_params},
        )
        used["mode"] = float(CONTROLLER_MODES[rig.mode])
        for name in DEPLOYED:
            if name not in start:
                continue  # the interface check reports a missing variable
            if not math.isclose(start[name], used[name], rel_tol=1e-4, abs_tol=1e-9):
                text = (
                    f"{name}: the gateway deploys {start[name]:g} (the FMU's start value), "
                    f"the closed-loop checks used {used[name]:g}"
                )
                if text not in problems:
                    problems.append(text)
    return check_result(
        "deployed_parameters",
        problems,
        f"the FMU's start values are the validated {rig.mode} parameters "
        f"({len(DEPLOYED)} compared)",
        compared=list(DEPLOYED),
    )


def positioner_run_params(rig: Rig, case: Case, fmu: Path) -> dict[str, float]:
    """The parameters a closed-loop run sets into MtapsPositioner, as orchestrator.run's
    build_master does with closed_loop.run_params: the plant's defaults (bands, fault
    thresholds) with the run's parameters over them, those the FMU has."""
    from exudyn_model.configs import rig as rig_config
    from gateway.validation.closed_loop import run_params
    from orchestrator.system import controller_params

    used = controller_params(rig_config(case.suspension, case.payload), run_params(rig))
    fmu_parameters = set(start_values(fmu))
    return {k: v for k, v in used.items() if k in fmu_parameters}


def _deployed_positioner(fmu: Path, rig: Rig) -> CheckResult:
    import math

    start = start_values(fmu)
    problems: list[str] = []
    issue = sample_time_problem(fmu, rig)
    if issue:
        problems.append(issue)
    used: dict[str, float] = {}
    for case in rig.cases:
        for name, value in positioner_run_params(rig, case, fmu).items():
            used[name] = value
            if not math.isclose(start[name], value, rel_tol=1e-4, abs_tol=1e-9):
                text = (
                    f"{name}: the gateway deploys {start[name]:g} (the FMU's start value), "
                    f"the closed-loop checks used {value:g}"
                )
                if text not in problems:
                    problems.append(text)
    nx = int(start.get("nx", 0))
    design = [n for n in start if n.split("[")[0] in ("y0", "u0", "Ac", "Bc", "Cc")]
    nonzero = sum(1 for n in design if start[n] != 0.0)
    return check_result(
        "deployed_parameters",
        problems,
        f"sample_time {start.get('sample_time', math.nan):g} s = the rig's loop period; "
        f"{len(used)} parameters set by the runs are the FMU's start values; the design "
        f"(nx = {nx}, {nonzero} of {len(design)} y0/u0/Ac/Bc/Cc entries non-zero) is the "
        "FMU's own, as deployed",
        compared=sorted(used),
        nx=nx,
        design_entries=len(design),
        design_nonzero=nonzero,
        sample_time_s=start.get("sample_time"),
    )
