"""Build Crane.fmu: the Exudyn crane as an FMI 2.0 co-simulation FMU on pythonfmu 0.7.0.

The FMU holds
- resources/: the crane code (exudyn_model's component, crane, configs, kinematics, params,
  ports; orchestrator's component and signals; fmus/crane's variables and slave) and
  pythonfmu's Python runtime, all copied under one private package `mtaps_crane_<sha>` (sha: of
  the bundled sources) with their imports rewritten, so an FMU never runs another copy of
  exudyn_model or a different pythonfmu the host has on sys.path; plus pythonfmu's loader files
  (slavemodule.txt and the entry module);
- binaries/linux64/: pythonfmu's unchanged libpythonfmu-export.so and, as Crane.so, a small C
  layer (status_shim.c, compiled here) that turns errors the slave logs into fmi2Error;
- modelDescription.xml: pythonfmu's own (from the slave, in a subprocess) completed with
  units, UnitDefinitions, descriptions, the parameters' ranges (min/max: what the slave
  refuses outside), InitialUnknowns, a default experiment and a GUID
  derived from the content.
Reproducible: sorted entries, fixed time stamps, no build date: the same sources give the
same bytes.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from importlib import metadata, util
from pathlib import Path
from xml.etree import ElementTree as ET

from fmus.build import BuildError, BuiltFmu
from fmus.crane.variables import EXUDYN_SPEC, MODEL_IDENTIFIER, UNIT_DEFINITIONS, VARIABLES

HERE = Path(__file__).resolve().parent
FMI2_HEADERS = HERE.parent / "common" / "fmi2"
PYTHONFMU_VERSION = "0.7.0"
PACKAGE_PREFIX = "mtaps_crane_"
#: bump when the layout written here changes (it is part of the bundle's hash)
LAYOUT = "crane-fmu-1"
#: the project modules the crane needs, by package
PROJECT_MODULES = {
    "exudyn_model": ("component", "configs", "crane", "kinematics", "params", "ports"),
    "orchestrator": ("component", "signals"),
}
#: pythonfmu's runtime (what Fmi2Slave needs; not its builder)
PYTHONFMU_MODULES = ("_version", "default_experiment", "enums", "fmi2slave", "logmsg", "variables")
SHIM_FLAGS = [
    "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wshadow", "-Wconversion", "-Wno-sign-conversion",
    "-Werror", "-fvisibility=hidden", "-fPIC", "-shared",
]  # fmt: skip
#: documentation/index.html inside the FMU: what a host needs to run it
DOCUMENTATION = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>Crane.fmu</title></head><body>
<h1>Crane.fmu</h1>
<p>The MTAPS Exudyn crane (rig or full scale, hook or ASPD suspension) as an FMI 2.0
co-simulation FMU built with pythonfmu {pythonfmu}. Bundled code: {package}.</p>
<h2>Host requirements (needsExecutionTool="true")</h2>
<ul>
<li>Linux x86-64 (binaries/linux64 only).</li>
<li>A CPython 3.11 interpreter in the host process with exudyn{exudyn} and numpy importable.
The FMU checks this when it is instantiated and reports a missing or wrong exudyn or numpy
as an fmi2Error log line (the first call after fmi2Instantiate fails).</li>
<li>Python hosts (FMPy, libcosimpy) need nothing else. A native host must load libpython
before the FMU (LD_PRELOAD=/path/to/libpython3.11.so) and point PYTHONPATH at the
site-packages holding exudyn and numpy; the binary is not linked against libpython.</li>
<li>The resource location must be a file: URI (any percent escapes) or an absolute path of
the unpacked resources folder; the folder's path may hold any character.</li>
</ul>
<h2>Parameters</h2>
<p>config 0 = rig, 1 = full_scale; suspension 0 = hook, 1 = aspd; payload 0 = none,
1 = regular, 2 = sbp; plant_overrides "path=value;path=value" with the dotted plant parameter
paths of a scenario's [plant.params], checked as a scenario's are (at most 16384
characters); theta1_0, psi1_0, theta2_0, psi2_0 (within +-pi/2 rad), tension_0_1..4 (0 to
1e8 N), taglines and sea_fastened (0 or 1) as ExudynCrane.setup takes them. The Exudyn model
is built during initialisation from the values set then.</p>
<h2>Errors</h2>
<p>A bad parameter, a non-finite input or a failed solver step returns fmi2Error with one log
line naming the variable or the time; every later call fails the same way. Under libcosim,
which ends the process on an error status during initialisation, initialisation errors are
logged at once and returned by the first fmi2DoStep.</p>
</body></html>
"""
#: pythonfmu's loader imports this module, then runs its text again in the module's namespace on
#: every fmi2Instantiate and releases a reference to that namespace it never took
#: (PySlaveInstance.cpp findClass: Py_DECREF of PyModule_GetDict's borrowed dict). A module
#: with few functions loses its namespace after an instantiation or two ("module has no
#: attribute 'Crane'", then a crash). Each run of this text takes one reference back.
ENTRY_MODULE = '''"""Crane.fmu's entry module (pythonfmu loads it by name: slavemodule.txt)."""

# One reference to this namespace per run: pythonfmu 0.7.0 drops one per instantiation.
globals().setdefault("_pythonfmu_refs", []).append(globals())
from {package}.slave import Crane  # noqa: E402

__all__ = ["Crane"]
'''
_IMPORT = re.compile(r"^(\s*)(from|import) (exudyn_model|orchestrator|pythonfmu)\b", re.M)
_OWN = re.compile(r"^(\s*)from fmus\.crane\.(variables|slave) import", re.M)
_LEFT = re.compile(r"^\s*(from|import) (exudyn_model|orchestrator|pythonfmu|fmus)\b", re.M)


def _package_dir(name: str) -> Path:
    spec = util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(f"Crane.fmu: the {name} package is not importable")
    return Path(next(iter(spec.submodule_search_locations)))


def check_requirements() -> Path:
    """pythonfmu's directory, or BuildError naming what is missing (pythonfmu 0.7.0, exudyn,
    numpy, a C compiler)."""
    missing = []
    try:
        found = metadata.version("pythonfmu")
        if found != PYTHONFMU_VERSION:
            missing.append(f"pythonfmu=={PYTHONFMU_VERSION} (found {found})")
    except metadata.PackageNotFoundError:
        missing.append(f"pythonfmu=={PYTHONFMU_VERSION}")
    for name in ("exudyn", "numpy"):
        if util.find_spec(name) is None:
            missing.append(name)
    if missing:
        raise BuildError(
            "Crane.fmu needs " + ", ".join(missing) + " in this Python "
            "(pip install 'mtaps[sim]' installs them)"
        )
    pythonfmu = _package_dir("pythonfmu")
    if not (pythonfmu / "resources/binaries/linux64/libpythonfmu-export.so").is_file():
        raise BuildError("Crane.fmu: pythonfmu has no linux64 binary (a Linux x86-64 build only)")
    return pythonfmu


def _compiler() -> str:
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cc in candidates:
        found = shutil.which(cc)
        if found:
            return found
    raise BuildError(
        f"Crane.fmu: no C compiler found (tried {', '.join(candidates)}) for its status layer: "
        "install one (Debian: apt-get install gcc) or point CC at it"
    )


def bundle_sources(pythonfmu: Path) -> dict[str, bytes]:
    """The files bundled under the private package, by path inside it (before the rewrite)."""
    out: dict[str, bytes] = {}
    for package, modules in PROJECT_MODULES.items():
        root = _package_dir(package)
        for module in modules:
            out[f"{package}/{module}.py"] = (root / f"{module}.py").read_bytes()
    for module in PYTHONFMU_MODULES:
        out[f"pythonfmu/{module}.py"] = (pythonfmu / f"{module}.py").read_bytes()
    out["variables.py"] = (HERE / "variables.py").read_bytes()
    out["slave.py"] = (HERE / "slave.py").read_bytes()
    return out


def _digest(parts: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(parts):
        h.update(name.encode() + b"\0" + hashlib.sha256(parts[name]).digest())
    return h.hexdigest()


def rewrite_imports(text: str, package: str) -> str:
    """Point the bundled modules' imports at the private package."""
    text = _IMPORT.sub(lambda m: f"{m[1]}{m[2]} {package}.{m[3]}", text)
    return _OWN.sub(lambda m: f"{m[1]}from {package}.{m[2]} import", text)


def _stage_resources(res: Path, package: str, sources: dict[str, bytes]) -> None:
    pkg = res / package
    for name, data in sources.items():
        text = rewrite_imports(data.decode("utf-8"), package)
        if _LEFT.search(text):
            raise BuildError(f"Crane.fmu: {name} still imports {_LEFT.search(text)[0].strip()!r}")
        target = pkg / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    inits = {
        "": "Crane.fmu's private copy of the crane code (its own name: it never meets another).",
        "exudyn_model": "exudyn_model, as bundled into Crane.fmu.",
        "orchestrator": "The orchestrator modules ExudynCrane needs, as bundled into Crane.fmu.",
        "pythonfmu": f"pythonfmu {PYTHONFMU_VERSION}'s slave runtime, as bundled into Crane.fmu.",
    }
    for sub, doc in inits.items():
        (pkg / sub / "__init__.py").write_text(f'"""{doc}"""\n', encoding="utf-8")
    main = f"{package}_main"
    (res / f"{main}.py").write_text(ENTRY_MODULE.format(package=package), encoding="utf-8")
    (res / "slavemodule.txt").write_text(main, encoding="utf-8")


def _pythonfmu_description(res: Path, package: str) -> ET.Element:
    """pythonfmu's model description of the staged slave (in a fresh interpreter, so nothing of
    the bundle stays imported here)."""
    code = (
        "import sys\n"
        "from xml.etree.ElementTree import tostring\n"
        f"sys.path.insert(0, {str(res)!r})\n"
        f"from {package}.slave import Crane\n"
        f"slave = Crane(instance_name='build', resources={str(res)!r})\n"
        "sys.stdout.write(tostring(slave.to_xml(), encoding='unicode'))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run(
        [sys.executable, "-I", "-c", code], capture_output=True, text=True, env=env, cwd=res
    )
    if proc.returncode != 0:
        raise BuildError(f"Crane.fmu: pythonfmu's model description failed:\n{proc.stderr}")
    return ET.fromstring(proc.stdout)


def complete_description(root: ET.Element, version: str) -> ET.Element:
    """pythonfmu's model description completed: units and UnitDefinitions, descriptions,
    the parameters' min/max, InitialUnknowns, a default experiment; no build date
    (reproducible); the GUID is set later from the content."""
    root.attrib.pop("generationDateAndTime", None)
    root.set("generationTool", f"PythonFMU {PYTHONFMU_VERSION} (mtaps fmus/crane/build.py)")
    root.set("version", version)
    root.set("guid", "{00000000-0000-0000-0000-000000000000}")
    children = list(root)
    cosim = root.find("CoSimulation")
    units = ET.Element("UnitDefinitions")
    for name, exponents in UNIT_DEFINITIONS.items():
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in exponents.items()})
    root.insert(children.index(cosim) + 1, units)
    if root.find("DefaultExperiment") is None:
        at = list(root).index(root.find("ModelVariables"))
        root.insert(at, ET.Element("DefaultExperiment", startTime="0", stepSize="0.01"))
    scalars = root.find("ModelVariables").findall("ScalarVariable")
    if [s.get("name") for s in scalars] != [v.name for v in VARIABLES]:
        raise BuildError("Crane.fmu: pythonfmu's variables are not fmus/crane/variables.py's")
    for index, (sv, var) in enumerate(zip(scalars, VARIABLES, strict=True)):
        if sv.get("valueReference") != str(index):
            raise BuildError(
                f"Crane.fmu: {var.name} got value reference {sv.get('valueReference')}"
            )
        sv.set("description", var.description)
        typed = sv.find(var.kind)
        if var.unit:
            typed.set("unit", var.unit)
        for attribute, bound in (("min", var.low), ("max", var.high)):
            if bound is not None:
                typed.set(attribute, str(int(bound)) if var.kind == "Integer" else repr(bound))
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.Element("InitialUnknowns")
    for index, var in enumerate(VARIABLES, start=1):
        if var.causality == "output":
            ET.SubElement(outputs, "Unknown", index=str(index))
            ET.SubElement(initial, "Unknown", index=str(index))
    structure.append(initial)
    return root


def _xml_bytes(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _zip(src_dir: Path, target: Path) -> None:
    tmp = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src_dir.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(
                path.relative_to(src_dir).as_posix(), date_time=(1980, 1, 1, 0, 0, 0)
            )
            info.external_attr = (0o755 if path.suffix == ".so" else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, path.read_bytes())
    tmp.replace(target)


def build_crane_fmu(out_dir: Path) -> BuiltFmu:
    """Build `out_dir/Crane.fmu`; raises BuildError saying what is missing or what failed."""
    if not sys.platform.startswith("linux"):
        raise BuildError("Crane.fmu is built for Linux x86-64 only (pythonfmu's linux64 binary)")
    pythonfmu = check_requirements()
    cc = _compiler()
    sources = bundle_sources(pythonfmu)
    inner = pythonfmu / "resources/binaries/linux64/libpythonfmu-export.so"
    shim = HERE / "status_shim.c"
    digest = _digest(
        sources
        | {
            "layout": LAYOUT.encode(),
            "status_shim.c": shim.read_bytes(),
            "inner": inner.read_bytes(),
        }
    )
    package = PACKAGE_PREFIX + digest[:10]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{MODEL_IDENTIFIER}.fmu"
    with tempfile.TemporaryDirectory(prefix="mtaps-Crane-") as tmp:
        unzip = Path(tmp) / "fmu"
        res = unzip / "resources"
        res.mkdir(parents=True)
        _stage_resources(res, package, sources)
        docs = unzip / "documentation"
        docs.mkdir()
        (docs / "index.html").write_text(
            DOCUMENTATION.format(pythonfmu=PYTHONFMU_VERSION, package=package, exudyn=EXUDYN_SPEC),
            encoding="utf-8",
        )
        root = complete_description(_pythonfmu_description(res, package), digest[:10])
        for cache in res.rglob("__pycache__"):
            shutil.rmtree(cache)
        binaries = unzip / "binaries" / "linux64"
        binaries.mkdir(parents=True)
        shutil.copyfile(inner, binaries / inner.name)
        cmd = [cc, *SHIM_FLAGS, f"-I{FMI2_HEADERS}", "-o", str(binaries / "Crane.so"), str(shim)]
        proc = subprocess.run([*cmd, "-ldl", "-lpthread"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"Crane.fmu: compiling status_shim.c failed:\n{proc.stderr}")
        content = hashlib.sha256(_xml_bytes(root))
        for path in sorted(p for p in unzip.rglob("*") if p.is_file()):
            content.update(path.relative_to(unzip).as_posix().encode() + path.read_bytes())
        guid = "{" + str(uuid.UUID(hex=content.hexdigest()[:32])) + "}"
        root.set("guid", guid)
        (unzip / "modelDescription.xml").write_bytes(_xml_bytes(root))
        _zip(unzip, target)
    sha = hashlib.sha256(target.read_bytes()).hexdigest()
    return BuiltFmu(name=MODEL_IDENTIFIER, path=target.resolve(), sha256=sha, guid=guid)
