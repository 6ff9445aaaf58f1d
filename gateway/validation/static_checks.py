"""Static checks of a controller FMU file, without simulating it: FMI validation (fmpy and
fmutool), the interface of fmus/controller/variables.toml, every fmi2* function exported, and
the C sources inside the FMU; and check_fmu_file, the precondition that it is an FMU at all.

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
from gateway.validation.results import _result
from gateway.validation.rigfile import Rig, ValidationInputError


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
    return _result("fmi_validation", problems, "fmpy.validation: no problem")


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
        return _result(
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
    return _result("fmutool_check", problems, "compliant with FMI-2.0, no semantic error")


def required_variables() -> list:
    """The controller interface from fmus/controller/variables.toml: every input and output,
    and every parameter the orchestrator or the rig sets (so it cannot drift from the spec)."""
    from exudyn_model.configs import CONFIGS
    from fmus.build import FMUS_DIR
    from fmus.spec import load_spec
    from orchestrator.run import default_controller_params

    spec = load_spec(FMUS_DIR / "controller" / "variables.toml")
    set_by_us = set(default_controller_params(CONFIGS["rig"]())) | {"mode"}
    return [
        v
        for v in spec.variables
        if v.causality in ("input", "output")
        or (v.causality == "parameter" and v.name in set_by_us)
    ]


def check_interface(fmu: Path) -> CheckResult:
    """FMI 2.0 Co-Simulation, and each required variable with its causality, type and unit."""
    from fmpy import read_model_description

    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # any unreadable description is the same finding
        return _result("interface", [f"modelDescription.xml unreadable: {exc}"], "")
    problems = []
    if md.fmiVersion != "2.0":
        problems.append(f"fmiVersion is {md.fmiVersion!r}, not '2.0'")
    if md.coSimulation is None:
        problems.append("no Co-Simulation interface")
    have = {v.name: v for v in md.modelVariables}
    required = required_variables()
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
    return _result(
        "interface", problems, f"{len(required)} required variables present", required=len(required)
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
            return _result("exports", [f"no binary {member} for this platform"], "")
        try:
            lib = ctypes.CDLL(str(Path(tmp) / member), mode=os.RTLD_NOW | os.RTLD_LOCAL)
        except OSError as exc:
            return _result("exports", [f"{member} does not load: {exc}"], "")
        missing = [name for name in wanted if not hasattr(lib, name)]
        version = ""
        if not missing:
            lib.fmi2GetVersion.restype = ctypes.c_char_p
            version = (lib.fmi2GetVersion() or b"").decode()
    problems = [f"{name} not exported" for name in missing]
    if not missing and version != "2.0":
        problems.append(f"fmi2GetVersion() returns {version!r}, not '2.0'")
    return _result(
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
    return _result("sources", problems, f"{len(listed)} source files inside", files=listed)


#: parameters of the tension law the gateway deploys as the FMU's start values
DEPLOYED = (
    "mode", "K", "B",
    "L_O2D", "L_O2E", "L_EF", "beta1", "L_O2H", "L_HM", "L_MN", "beta2", "L_O2K", "luff",
    *(f"F_s_{j}" for j in range(1, 5)), *(f"delta_{j}" for j in range(1, 5)),
)  # fmt: skip


def check_deployed_parameters(fmu: Path, rig: Rig) -> CheckResult:
    """The gateway runs the FMU with its own start values (it sets no parameter), so those
    must be the ones the closed-loop checks used: the rig file's mode, bands and parameters
    over the rig plant's defaults and the gain rule. Otherwise the record would vouch for a
    configuration the rig never runs. Compared to 0.01 % (the spec rounds B to 480.94)."""
    import math

    from fmpy import read_model_description

    from exudyn_model.configs import rig as rig_config
    from orchestrator.run import controller_params
    from orchestrator.scenario import CONTROLLER_MODES

    md = read_model_description(str(fmu))
    start = {
        v.name: float(v.start)
        for v in md.modelVariables
        if v.causality == "parameter" and v.start is not None
    }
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
    return _result(
        "deployed_parameters",
        problems,
        f"the FMU's start values are the validated {rig.mode} parameters "
        f"({len(DEPLOYED)} compared)",
        compared=list(DEPLOYED),
    )
