"""One variable spec per FMU -> modelDescription.xml and the C value-reference header.

Each FMU folder holds a ``variables.toml``. Both the XML an importer reads and the
``model_vars.h`` the C code compiles against are generated here from that one file, so
value references, start values and ranges cannot drift apart (the Reference-FMUs idea).
Value references are the 0-based positions of the variables in the spec.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

# Unit name -> (SI base-unit exponents, [(display unit, factor)]). Degrees appear only
# as display units of radian quantities: the FMUs compute in SI throughout.
_DEG = 180.0 / math.pi
UNITS: dict[str, tuple[dict[str, int], list[tuple[str, float]]]] = {
    "rad": ({"rad": 1}, [("deg", _DEG)]),
    "rad/s": ({"rad": 1, "s": -1}, [("deg/s", _DEG)]),
    "rad/s2": ({"rad": 1, "s": -2}, [("deg/s2", _DEG)]),
    "s": ({"s": 1}, []),
    "m": ({"m": 1}, []),
    "kg": ({"kg": 1}, []),
    "m/s2": ({"m": 1, "s": -2}, []),
    "N": ({"kg": 1, "m": 1, "s": -2}, []),
    "N/rad": ({"kg": 1, "m": 1, "s": -2, "rad": -1}, [("N/deg", 1.0 / _DEG)]),
    "N.s/rad": ({"kg": 1, "m": 1, "s": -1, "rad": -1}, [("N.s/deg", 1.0 / _DEG)]),
}

_TYPES = ("Real", "Integer")
_CAUSALITIES = ("parameter", "input", "output", "local")
_VARIABILITIES = {
    "parameter": ("fixed", "tunable"),
    "input": ("continuous", "discrete"),
    "output": ("continuous", "discrete"),
    "local": ("continuous", "discrete"),
}
_KEYS = {"name", "type", "causality", "variability", "unit", "start", "min", "max", "description"}


class SpecError(ValueError):
    """A variables.toml that cannot describe a valid FMI 2.0 FMU."""


@dataclass(frozen=True)
class Variable:
    name: str
    type: str
    causality: str
    variability: str
    description: str = ""
    unit: str | None = None
    start: float | None = None
    min: float | None = None
    max: float | None = None

    @property
    def display_unit(self) -> str | None:
        if self.unit is None:
            return None
        shown = UNITS[self.unit][1]
        return shown[0][0] if shown else None


@dataclass(frozen=True)
class FmuSpec:
    name: str
    description: str
    version: str
    sources: tuple[str, ...]
    variables: tuple[Variable, ...]
    outputs_depend_on_inputs: bool
    default_experiment: dict[str, float] = field(default_factory=dict)

    def vr(self, name: str) -> int:
        """Value reference of a variable (its position in the spec)."""
        for k, var in enumerate(self.variables):
            if var.name == name:
                return k
        raise KeyError(f"{self.name} has no variable '{name}'")

    def by_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables if v.causality == causality]


def load_spec(path: Path) -> FmuSpec:
    """Read and check a variables.toml; every problem is reported with the file name."""
    path = Path(path)
    raw = tomllib.loads(path.read_text())
    problems: list[str] = []
    model = raw.get("model", {})
    for key in ("name", "description", "sources"):
        if key not in model:
            problems.append(f"[model] lacks '{key}'")
    variables: list[Variable] = []
    seen: set[str] = set()
    for k, entry in enumerate(raw.get("variables", [])):
        where = f"variables[{k}] ({entry.get('name', '?')})"
        unknown = set(entry) - _KEYS
        if unknown:
            problems.append(f"{where}: unknown keys {sorted(unknown)}")
        name = entry.get("name")
        if not name or not name.isidentifier():
            problems.append(f"{where}: name must be a C identifier")
            continue
        if name in seen:
            problems.append(f"{where}: duplicate name")
        seen.add(name)
        vtype = entry.get("type", "Real")
        causality = entry.get("causality")
        variability = entry.get("variability")
        if vtype not in _TYPES:
            problems.append(f"{where}: type must be one of {_TYPES}")
        if causality not in _CAUSALITIES:
            problems.append(f"{where}: causality must be one of {_CAUSALITIES}")
            continue
        if variability not in _VARIABILITIES[causality]:
            problems.append(
                f"{where}: variability of a {causality} must be one of {_VARIABILITIES[causality]}"
            )
        if vtype == "Integer" and variability == "continuous":
            problems.append(f"{where}: an Integer cannot be continuous")
        unit = entry.get("unit")
        if unit is not None and (unit not in UNITS or vtype != "Real"):
            problems.append(f"{where}: unit '{unit}' unknown (known: {sorted(UNITS)}) or not Real")
        start = entry.get("start")
        if causality in ("parameter", "input") and start is None:
            problems.append(f"{where}: a {causality} needs a start value")
        if causality == "output" and start is not None:
            problems.append(f"{where}: outputs are calculated and take no start value")
        for bound in ("min", "max", "start"):
            value = entry.get(bound)
            if value is not None and not (isinstance(value, int | float) and math.isfinite(value)):
                problems.append(f"{where}: {bound} must be a finite number")
        lo, hi = entry.get("min"), entry.get("max")
        if start is not None and lo is not None and start < lo:
            problems.append(f"{where}: start {start} below min {lo}")
        if start is not None and hi is not None and start > hi:
            problems.append(f"{where}: start {start} above max {hi}")
        variables.append(
            Variable(
                name=name,
                type=vtype,
                causality=causality,
                variability=variability,
                description=entry.get("description", ""),
                unit=unit,
                start=None if start is None else float(start),
                min=None if lo is None else float(lo),
                max=None if hi is None else float(hi),
            )
        )
    if problems:
        raise SpecError(f"{path}: " + "; ".join(problems))
    return FmuSpec(
        name=model["name"],
        description=model["description"],
        version=str(model.get("version", "0.1.0")),
        sources=tuple(model["sources"]),
        variables=tuple(variables),
        outputs_depend_on_inputs=bool(model.get("outputs_depend_on_inputs", True)),
        default_experiment={k: float(v) for k, v in model.get("default_experiment", {}).items()},
    )


def compute_guid(spec_path: Path, source_paths: list[Path]) -> str:
    """A GUID that changes whenever the interface or any compiled source changes."""
    digest = hashlib.sha256(Path(spec_path).read_bytes())
    for src in sorted(source_paths, key=lambda p: p.name):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "mtaps:" + digest.hexdigest())) + "}"


def _num(value: float) -> str:
    """Shortest text that reads back as the same double (XML and C alike)."""
    text = repr(float(value))
    return text


def model_description_xml(spec: FmuSpec, guid: str) -> str:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": spec.name,
            "guid": guid,
            "description": spec.description,
            "version": spec.version,
            "generationTool": "mtaps fmus/spec.py",
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    cs = ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.name,
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "false",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    files = ET.SubElement(cs, "SourceFiles")
    for src in ("fmi2_core.c", *spec.sources):
        ET.SubElement(files, "File", {"name": src})

    used_units = sorted({v.unit for v in spec.variables if v.unit})
    if used_units:
        defs = ET.SubElement(root, "UnitDefinitions")
        for unit in used_units:
            base, shown = UNITS[unit]
            u = ET.SubElement(defs, "Unit", {"name": unit})
            ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in base.items()})
            for display, factor in shown:
                ET.SubElement(u, "DisplayUnit", {"name": display, "factor": _num(factor)})

    cats = ET.SubElement(root, "LogCategories")
    for name, text in (
        ("logStatusError", "errors (always passed to the logger)"),
        ("logStatusWarning", "warnings (always passed to the logger)"),
        ("logAll", "informational messages, only while debug logging is on"),
    ):
        ET.SubElement(cats, "Category", {"name": name, "description": text})

    if spec.default_experiment:
        ET.SubElement(
            root,
            "DefaultExperiment",
            {
                key: _num(spec.default_experiment[src])
                for key, src in (("startTime", "start"), ("stopTime", "stop"), ("stepSize", "step"))
                if src in spec.default_experiment
            },
        )

    mvars = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(spec.variables):
        attrs = {
            "name": var.name,
            "valueReference": str(vr),
            "causality": var.causality,
            "variability": var.variability,
        }
        if var.description:
            attrs["description"] = var.description
        if var.causality == "output":
            attrs["initial"] = "calculated"
        sv = ET.SubElement(mvars, "ScalarVariable", attrs)
        tattrs: dict[str, str] = {}
        if var.unit:
            tattrs["unit"] = var.unit
            if var.display_unit:
                tattrs["displayUnit"] = var.display_unit
        if var.min is not None:
            tattrs["min"] = _num(var.min) if var.type == "Real" else str(int(var.min))
        if var.max is not None:
            tattrs["max"] = _num(var.max) if var.type == "Real" else str(int(var.max))
        if var.start is not None:
            tattrs["start"] = _num(var.start) if var.type == "Real" else str(int(var.start))
        ET.SubElement(sv, var.type, tattrs)

    structure = ET.SubElement(root, "ModelStructure")
    index = {v.name: k + 1 for k, v in enumerate(spec.variables)}  # 1-based positions
    inputs = " ".join(str(index[v.name]) for v in spec.by_causality("input"))
    deps = inputs if spec.outputs_depend_on_inputs else ""
    outputs = ET.SubElement(structure, "Outputs")
    for var in spec.by_causality("output"):
        ET.SubElement(outputs, "Unknown", {"index": str(index[var.name]), "dependencies": deps})
    initial = ET.SubElement(structure, "InitialUnknowns")
    for var in spec.by_causality("output"):
        ET.SubElement(initial, "Unknown", {"index": str(index[var.name])})

    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


_C_CAUSALITY = {
    "parameter": "CORE_PARAMETER",
    "input": "CORE_INPUT",
    "output": "CORE_OUTPUT",
    "local": "CORE_LOCAL",
}


def vr_header(spec: FmuSpec, guid: str) -> str:
    """The C side of the same spec: value-reference macros and the core's variable table."""
    lines = [
        f"/* Generated by fmus/spec.py from {spec.name}'s variables.toml: do not edit. */",
        "#ifndef MTAPS_MODEL_VARS_H",
        "#define MTAPS_MODEL_VARS_H",
        "",
        f'#define MODEL_NAME "{spec.name}"',
        f'#define MODEL_GUID "{guid}"',
        f"#define N_VARIABLES {len(spec.variables)}",
        "",
    ]
    for vr, var in enumerate(spec.variables):
        unit = f" [{var.unit}]" if var.unit else ""
        lines.append(f"#define VR_{var.name} {vr} /* {var.type} {var.causality}{unit} */")
    lines += [
        "",
        "#ifdef CORE_VARIABLE_TABLE",
        "static const CoreVariable core_variables[N_VARIABLES] = {",
    ]
    for var in spec.variables:
        ctype = "CORE_REAL" if var.type == "Real" else "CORE_INTEGER"
        cvar = f"CORE_{var.variability.upper()}"
        start = _num(var.start) if var.start is not None else "0.0"
        lo = _num(var.min) if var.min is not None else "0.0"
        hi = _num(var.max) if var.max is not None else "0.0"
        lines.append(
            f'    {{"{var.name}", {ctype}, {_C_CAUSALITY[var.causality]}, {cvar}, {start}, '
            f"{int(var.min is not None)}, {lo}, {int(var.max is not None)}, {hi}}},"
        )
    lines += ["};", "#endif", "", "#endif", ""]
    return "\n".join(lines)
