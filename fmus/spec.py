"""One variable spec per FMU -> modelDescription.xml and the C value-reference header.

Each FMU folder holds a ``variables.toml``. Both the XML an importer reads and the
``model_vars.h`` the C code compiles against are generated here from that one file, so
value references, start values and ranges cannot drift apart (the Reference-FMUs idea).
Value references are the 0-based positions of the variables in the spec.

Vectors (``[[vectors]]``) name the ordered lists of variables a model's law indexes (the
positioner's measurement y, the four commands, bands, ...): the header gives C each list as an
initialiser of value references (``VRS_y``) or, for a sub-list ``within`` another, of positions
in it (``IN_y_angles``), and ``FmuSpec.vector`` / ``packaged_spec`` give Python the same lists,
so no consumer states an order or a size of its own. ``[model] c_limits`` names the variables
whose min/max the C code uses (``MIN_x`` / ``MAX_x``).

Arrays (``[[arrays]]``, after every scalar) expand to structured, 1-based scalar names
("Ac[3,5]") with contiguous, row-major value references; the header gives the C code each
array's base reference and dimensions so it loops instead of naming elements. A
``defaults = "defaults.toml"`` entry in ``[model]`` overrides start values from a flat
``"name" = value`` file (the format ``mtaps design-controller`` writes), so a design can be
deployed as the FMU's own start values without touching the spec.
"""

from __future__ import annotations

import functools
import hashlib
import math
import tomllib
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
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
    "m/s": ({"m": 1, "s": -1}, []),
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
_ARRAY_KEYS = _KEYS | {"shape"}
_VECTOR_KEYS = {"name", "variables", "within", "description"}
MAX_ARRAY_ELEMENTS = 65536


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
class ArraySpec:
    """An array variable: its elements are the scalars base_vr .. base_vr + size - 1."""

    name: str
    shape: tuple[int, ...]
    base_vr: int
    type: str
    causality: str

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def element_names(self) -> list[str]:
        """Structured 1-based names in row-major (value-reference) order."""
        return [f"{self.name}[{','.join(map(str, idx))}]" for idx in _indices(self.shape)]


@dataclass(frozen=True)
class VectorSpec:
    """An ordered list of scalar variables the law indexes; ``within`` names the vector this
    one is a sub-list of (its C table is then of positions in that vector)."""

    name: str
    variables: tuple[str, ...]
    within: str | None = None
    description: str = ""


def _indices(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    out: list[tuple[int, ...]] = [()]
    for n in shape:
        out = [(*idx, k) for idx in out for k in range(1, n + 1)]
    return out


@dataclass(frozen=True)
class FmuSpec:
    name: str
    description: str
    version: str
    sources: tuple[str, ...]
    variables: tuple[Variable, ...]
    outputs_depend_on_inputs: bool
    default_experiment: dict[str, float] = field(default_factory=dict)
    arrays: tuple[ArraySpec, ...] = ()
    defaults_path: Path | None = None
    private_reals: int = 0  # [model] private_reals: the model's derived, non-state memory
    vectors: tuple[VectorSpec, ...] = ()
    c_limits: tuple[str, ...] = ()  # [model] c_limits: variables whose min/max C uses
    #: [model] vendor: folders of fmus/vendor/ whose C files travel in the FMU's sources/
    vendor: tuple[str, ...] = ()

    @property
    def naming_convention(self) -> str:
        return "structured" if self.arrays else "flat"

    def vr(self, name: str) -> int:
        """Value reference of a variable (its position in the spec)."""
        for k, var in enumerate(self.variables):
            if var.name == name:
                return k
        raise KeyError(f"{self.name} has no variable '{name}'")

    def by_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables if v.causality == causality]

    def variable(self, name: str) -> Variable:
        """The variable of that name (KeyError naming the FMU if there is none)."""
        return self.variables[self.vr(name)]

    def vector(self, name: str) -> tuple[str, ...]:
        """The variable names of a [[vectors]] entry, in the law's order."""
        for vec in self.vectors:
            if vec.name == name:
                return vec.variables
        raise KeyError(f"{self.name} has no vector '{name}'")

    def positions(self, name: str) -> tuple[int, ...]:
        """A sub-vector's positions in the vector it lies ``within`` (0-based)."""
        vec = next((v for v in self.vectors if v.name == name), None)
        if vec is None or vec.within is None:
            raise KeyError(f"{self.name} has no vector '{name}' within another")
        parent = self.vector(vec.within)
        return tuple(parent.index(n) for n in vec.variables)

    def array(self, name: str) -> ArraySpec:
        """An [[arrays]] entry by name."""
        for a in self.arrays:
            if a.name == name:
                return a
        raise KeyError(f"{self.name} has no array '{name}'")


def _check_entry(entry: dict, where: str, problems: list[str], is_array: bool) -> Variable | None:
    """One [[variables]] or [[arrays]] entry -> a template Variable (None if unusable)."""
    unknown = set(entry) - (_ARRAY_KEYS if is_array else _KEYS)
    if unknown:
        problems.append(f"{where}: unknown keys {sorted(unknown)}")
    name = entry.get("name")
    if not isinstance(name, str) or not name.isidentifier():
        problems.append(f"{where}: name must be a C identifier")
        return None
    vtype = entry.get("type", "Real")
    causality = entry.get("causality")
    variability = entry.get("variability")
    if vtype not in _TYPES:
        problems.append(f"{where}: type must be one of {_TYPES}")
    if causality not in _CAUSALITIES:
        problems.append(f"{where}: causality must be one of {_CAUSALITIES}")
        return None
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
    if causality in ("output", "local") and start is not None:
        problems.append(f"{where}: {causality}s are calculated and take no start value")
    keys = ("min", "max") if is_array and isinstance(start, list) else ("min", "max", "start")
    for bound in keys:
        value = entry.get(bound)
        if value is not None and not _finite_number(value):
            problems.append(f"{where}: {bound} must be a finite number")
    lo, hi = entry.get("min"), entry.get("max")
    return Variable(
        name=name,
        type=vtype,
        causality=causality,
        variability=variability,
        description=entry.get("description", ""),
        unit=unit,
        start=float(start) if _finite_number(start) else None,
        min=None if lo is None else float(lo),
        max=None if hi is None else float(hi),
    )


def _finite_number(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)


def _range_problem(var: Variable, value: float) -> str | None:
    if var.min is not None and value < var.min:
        return f"start {value} below min {var.min}"
    if var.max is not None and value > var.max:
        return f"start {value} above max {var.max}"
    if var.type == "Integer" and value != int(value):
        return f"start {value} of an Integer is not a whole number"
    return None


def _array_starts(start: object, shape: tuple[int, ...], where: str, problems: list[str]):
    """A scalar start for every element, or a nested list of the array's shape (row-major)."""
    n = math.prod(shape)
    if not isinstance(start, list):
        return [start] * n
    flat: list[object] = []

    def walk(value: object, depth: int) -> bool:
        if depth == len(shape):
            flat.append(value)
            return not isinstance(value, list)
        return (
            isinstance(value, list)
            and len(value) == shape[depth]
            and all(walk(v, depth + 1) for v in value)
        )

    if not walk(start, 0) or not all(_finite_number(v) for v in flat):
        problems.append(f"{where}: start must be a finite number or a nested list of shape {shape}")
        return [None] * n
    return flat


def _expand_array(
    entry: dict, where: str, problems: list[str], base_vr: int
) -> tuple[ArraySpec | None, list[Variable]]:
    template = _check_entry(entry, where, problems, is_array=True)
    shape = entry.get("shape")
    if (
        not isinstance(shape, list)
        or not shape
        or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape)
    ):
        problems.append(f"{where}: shape must be a list of positive integers, e.g. [32, 20]")
        return None, []
    shape_t = tuple(shape)
    if math.prod(shape_t) > MAX_ARRAY_ELEMENTS:
        problems.append(f"{where}: {math.prod(shape_t)} elements, more than {MAX_ARRAY_ELEMENTS}")
        return None, []
    if template is None:
        return None, []
    array = ArraySpec(template.name, shape_t, base_vr, template.type, template.causality)
    starts = _array_starts(entry.get("start"), shape_t, where, problems)
    elements = []
    for elem_name, start in zip(array.element_names(), starts, strict=True):
        var = replace(template, name=elem_name, start=None if start is None else float(start))
        if var.start is not None:
            issue = _range_problem(var, var.start)
            if issue:
                problems.append(f"{where}: {elem_name}: {issue}")
        elements.append(var)
    return array, elements


def _apply_defaults(
    variables: list[Variable], defaults_path: Path, problems: list[str]
) -> list[Variable]:
    """Start values from a flat "name" = value file; every bad entry is a problem."""
    if not defaults_path.is_file():
        problems.append(f"[model].defaults: file {defaults_path} not found")
        return variables
    try:
        raw = tomllib.loads(defaults_path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        problems.append(f"{defaults_path}: not valid TOML: {exc}")
        return variables
    index = {v.name: k for k, v in enumerate(variables)}
    out = list(variables)
    for name, value in raw.items():
        where = f"{defaults_path}: {name!r}"
        if name not in index:
            problems.append(f"{where}: no such variable")
            continue
        var = out[index[name]]
        if var.causality not in ("parameter", "input"):
            problems.append(f"{where}: {var.causality}s take no start value")
            continue
        if not _finite_number(value):
            problems.append(f"{where}: must be a finite number, got {value!r}")
            continue
        issue = _range_problem(var, float(value))
        if issue:
            problems.append(f"{where}: {issue}")
            continue
        out[index[name]] = replace(var, start=float(value))
    return out


def _check_vectors(
    raw: list, scalars: dict[str, Variable], problems: list[str]
) -> tuple[VectorSpec, ...]:
    """[[vectors]] -> VectorSpecs; every bad entry is a problem naming it."""
    out: list[VectorSpec] = []
    if not isinstance(raw, list):
        problems.append("[[vectors]] must be an array of tables")
        return ()
    for k, entry in enumerate(raw):
        where = f"vectors[{k}] ({entry.get('name', '?') if isinstance(entry, dict) else '?'})"
        if not isinstance(entry, dict):
            problems.append(f"{where}: must be a table")
            continue
        unknown = set(entry) - _VECTOR_KEYS
        if unknown:
            problems.append(f"{where}: unknown keys {sorted(unknown)}")
        name, names, within = entry.get("name"), entry.get("variables"), entry.get("within")
        if not isinstance(name, str) or not name.isidentifier():
            problems.append(f"{where}: name must be a C identifier")
            continue
        if any(v.name == name for v in out):
            problems.append(f"{where}: duplicate vector name")
        if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
            problems.append(f"{where}: variables must be a non-empty list of names")
            continue
        if len(set(names)) != len(names):
            problems.append(f"{where}: a variable is listed twice")
        missing = [n for n in names if n not in scalars]
        if missing:
            problems.append(f"{where}: no scalar variable {missing}")
        if within is not None:
            parent = next((v for v in out if v.name == within), None)
            if parent is None or parent.within is not None:
                problems.append(
                    f"{where}: within must name an earlier vector that is not itself within one"
                )
                continue
            outside = [n for n in names if n not in parent.variables]
            if outside:
                problems.append(f"{where}: {outside} not in vector '{within}'")
        out.append(VectorSpec(name, tuple(names), within, str(entry.get("description", ""))))
    return tuple(out)


def _check_c_limits(
    raw: object, scalars: dict[str, Variable], problems: list[str]
) -> tuple[str, ...]:
    """[model] c_limits: scalar variables, each with a min or a max."""
    if raw is None:
        return ()
    if not (isinstance(raw, list) and all(isinstance(n, str) for n in raw)):
        problems.append("[model].c_limits: must be a list of variable names")
        return ()
    for n in raw:
        var = scalars.get(n)
        if var is None or (var.min is None and var.max is None):
            problems.append(f"[model].c_limits: '{n}' is no scalar variable with a min or max")
    return tuple(raw)


#: where vendored C libraries live (fmus/vendor/<name>/, each with its LICENSE)
VENDOR_DIR = Path(__file__).resolve().parent / "vendor"


def _check_vendor(raw: object, problems: list[str]) -> tuple[str, ...]:
    """[model] vendor: folders of fmus/vendor/ (each with a LICENSE) the FMU's C includes."""
    if raw is None:
        return ()
    if not (isinstance(raw, list) and all(isinstance(n, str) for n in raw)):
        problems.append("[model].vendor: must be a list of folder names under fmus/vendor/")
        return ()
    for n in raw:
        if not n.isidentifier() or not (VENDOR_DIR / n / "LICENSE").is_file():
            problems.append(f"[model].vendor: no folder fmus/vendor/{n} with a LICENSE")
    return tuple(raw)


def _read_scalars(raw: dict, problems: list[str]) -> list[Variable]:
    """The [[variables]] entries, each checked (names unique, starts in range)."""
    variables: list[Variable] = []
    seen: set[str] = set()
    for k, entry in enumerate(raw.get("variables", [])):
        where = f"variables[{k}] ({entry.get('name', '?')})"
        var = _check_entry(entry, where, problems, is_array=False)
        if var is None:
            continue
        if var.name in seen:
            problems.append(f"{where}: duplicate name")
        if var.name == "time":
            problems.append(f"{where}: the name 'time' is FMI 3.0's independent variable")
        seen.add(var.name)
        if var.start is not None and _finite_number(entry.get("start")):
            issue = _range_problem(var, var.start)
            if issue:
                problems.append(f"{where}: {issue}")
        variables.append(var)
    return variables


def _read_arrays(raw: dict, problems: list[str], variables: list[Variable]) -> list[ArraySpec]:
    """The [[arrays]] entries, expanded after the scalars (their elements appended to
    `variables`); an array's name must not repeat a scalar's or another array's."""
    seen = {v.name for v in variables}
    arrays: list[ArraySpec] = []
    for k, entry in enumerate(raw.get("arrays", [])):
        where = f"arrays[{k}] ({entry.get('name', '?')})"
        array, elements = _expand_array(entry, where, problems, len(variables))
        if array is None:
            continue
        if array.name in seen:
            problems.append(f"{where}: duplicate name")
        seen.add(array.name)
        arrays.append(array)
        variables.extend(elements)
    return arrays


def load_spec(path: Path) -> FmuSpec:
    """Read and check a variables.toml; every problem is reported with the file name."""
    path = Path(path)
    raw = tomllib.loads(path.read_text())
    problems: list[str] = []
    model = raw.get("model", {})
    for key in ("name", "description", "sources"):
        if key not in model:
            problems.append(f"[model] lacks '{key}'")
    variables = _read_scalars(raw, problems)
    arrays = _read_arrays(raw, problems, variables)
    scalars = {v.name: v for v in variables}
    vectors = _check_vectors(raw.get("vectors", []), scalars, problems)
    c_limits = _check_c_limits(model.get("c_limits"), scalars, problems)
    vendor = _check_vendor(model.get("vendor"), problems)
    defaults_path = None
    if "defaults" in model:
        if not isinstance(model["defaults"], str) or not model["defaults"]:
            problems.append("[model].defaults: must be a file name")
        else:
            defaults_path = path.parent / model["defaults"]
            variables = _apply_defaults(variables, defaults_path, problems)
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
        arrays=tuple(arrays),
        defaults_path=defaults_path,
        private_reals=int(model.get("private_reals", 0)),
        vectors=vectors,
        c_limits=c_limits,
        vendor=vendor,
    )


#: where the FMUs' own specs are (fmus/<folder>/variables.toml, package data)
SPEC_DIR = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=8)
def packaged_spec(folder: str) -> FmuSpec:
    """The spec of one of our FMUs (``"positioner"``, ``"controller"``, ...), read once: what
    the design, the bound, the validator and the tests take the controllers' vectors and sizes
    from. Callers must not change it (FmuSpec is frozen; its tuples are too)."""
    if not folder.isidentifier():
        raise SpecError(f"no FMU folder {folder!r}")
    return load_spec(SPEC_DIR / folder / "variables.toml")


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


#: The shared C sources compiled with each model.c: the neutral core and one FMI layer.
CORE_SOURCES = {
    "2.0": ("model_core.c", "fmi2_layer.c"),
    "3.0": ("model_core.c", "fmi3_layer.c"),
}
FMI_VERSIONS = tuple(CORE_SOURCES)

_LOG_CATEGORIES = (
    ("logStatusError", "errors (always passed to the logger)"),
    ("logStatusWarning", "warnings (always passed to the logger)"),
    ("logAll", "informational messages, only while debug logging is on"),
)


def compiled_sources(spec: FmuSpec, fmi_version: str = "2.0") -> tuple[str, ...]:
    """The C files an importer compiles for this FMU (core, layer, the model's own)."""
    if fmi_version not in CORE_SOURCES:
        raise SpecError(f"FMI version {fmi_version!r} not supported (one of {FMI_VERSIONS})")
    return (*CORE_SOURCES[fmi_version], *spec.sources)


def _variable_attrs(vr: int, var: Variable) -> dict[str, str]:
    """A variable's attributes both FMI versions write the same way."""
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
    return attrs


def _type_attrs(var: Variable) -> dict[str, str]:
    """Unit, display unit, min, max and start (FMI 2: the type element's; FMI 3: the
    variable's own)."""
    attrs: dict[str, str] = {}
    if var.unit:
        attrs["unit"] = var.unit
        if var.display_unit:
            attrs["displayUnit"] = var.display_unit
    real = var.type == "Real"
    for key, value in (("min", var.min), ("max", var.max), ("start", var.start)):
        if value is not None:
            attrs[key] = _num(value) if real else str(int(value))
    return attrs


def model_description_xml(spec: FmuSpec, guid: str, fmi_version: str = "2.0") -> str:
    """modelDescription.xml of the spec for FMI 2.0 or 3.0 (``guid`` is the 3.0 token)."""
    if fmi_version == "3.0":
        return _model_description_xml3(spec, guid)
    compiled = compiled_sources(spec, fmi_version)
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": spec.name,
            "guid": guid,
            "description": spec.description,
            "version": spec.version,
            "generationTool": "mtaps fmus/spec.py",
            "variableNamingConvention": spec.naming_convention,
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
    for src in compiled:
        ET.SubElement(files, "File", {"name": src})

    _unit_log_experiment(root, spec)

    mvars = ET.SubElement(root, "ModelVariables")
    for vr, var in enumerate(spec.variables):
        sv = ET.SubElement(mvars, "ScalarVariable", _variable_attrs(vr, var))
        ET.SubElement(sv, var.type, _type_attrs(var))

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

    return _xml_text(root)


def _xml_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _unit_log_experiment(
    root: ET.Element, spec: FmuSpec, extra_units: tuple[str, ...] = ()
) -> None:
    """UnitDefinitions, LogCategories and DefaultExperiment: the same in FMI 2.0 and 3.0."""
    used_units = sorted({v.unit for v in spec.variables if v.unit} | set(extra_units))
    if used_units:
        defs = ET.SubElement(root, "UnitDefinitions")
        for unit in used_units:
            base, shown = UNITS[unit]
            u = ET.SubElement(defs, "Unit", {"name": unit})
            ET.SubElement(u, "BaseUnit", {k: str(e) for k, e in base.items()})
            for display, factor in shown:
                ET.SubElement(u, "DisplayUnit", {"name": display, "factor": _num(factor)})

    cats = ET.SubElement(root, "LogCategories")
    for name, text in _LOG_CATEGORIES:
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


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32"}


def time_vr(spec: FmuSpec) -> int:
    """Value reference of FMI 3.0's independent variable ``time``: the one after the spec's
    variables (the C code's N_VARIABLES), so the spec's own references are unchanged."""
    return len(spec.variables)


def _model_description_xml3(spec: FmuSpec, token: str) -> str:
    """FMI 3.0 Co-Simulation description: Float64/Int32 scalars with the same value
    references, causalities, variabilities, units, ranges and start values as FMI 2.0;
    ModelStructure by value reference (FMI 3.0 drops FMI 2.0's 1-based indices)."""
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": spec.name,
            "instantiationToken": token,
            "description": spec.description,
            "version": spec.version,
            "generationTool": "mtaps fmus/spec.py",
            "variableNamingConvention": spec.naming_convention,
        },
    )
    _co_simulation3(root, spec)
    _unit_log_experiment(root, spec, extra_units=("s",))
    _model_variables3(root, spec)
    _model_structure3(root, spec)
    return _xml_text(root)


def _co_simulation3(root: ET.Element, spec: FmuSpec) -> None:
    """FMI 3.0's CoSimulation element: what the C layer can do."""
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.name,
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true",
            "providesDirectionalDerivatives": "false",
            "providesAdjointDerivatives": "false",
            "providesPerElementDependencies": "false",
            "canHandleVariableCommunicationStepSize": "true",
            "maxOutputDerivativeOrder": "0",
            "providesIntermediateUpdate": "false",
            "mightReturnEarlyFromDoStep": "false",
            "canReturnEarlyAfterIntermediateUpdate": "false",
            "hasEventMode": "false",
            "providesEvaluateDiscreteStates": "false",
        },
    )


def _model_variables3(root: ET.Element, spec: FmuSpec) -> None:
    """FMI 3.0's ModelVariables: the independent ``time`` first, then one typed element per
    spec variable."""
    mvars = ET.SubElement(root, "ModelVariables")
    ET.SubElement(
        mvars,
        "Float64",
        {
            "name": "time",
            "valueReference": str(time_vr(spec)),
            "causality": "independent",
            "variability": "continuous",
            "description": "Simulation time (the communication point)",
            "unit": "s",
        },
    )
    for vr, var in enumerate(spec.variables):
        attrs = _variable_attrs(vr, var) | _type_attrs(var)  # FMI 3: one element per variable
        ET.SubElement(mvars, _FMI3_TYPES[var.type], attrs)


def _model_structure3(root: ET.Element, spec: FmuSpec) -> None:
    """FMI 3.0's ModelStructure: the outputs and initial unknowns by value reference."""
    structure = ET.SubElement(root, "ModelStructure")
    vrs = {v.name: k for k, v in enumerate(spec.variables)}
    inputs = " ".join(str(vrs[v.name]) for v in spec.by_causality("input"))
    deps = {"dependencies": inputs} if spec.outputs_depend_on_inputs else {"dependencies": ""}
    for var in spec.by_causality("output"):
        ET.SubElement(structure, "Output", {"valueReference": str(vrs[var.name]), **deps})
    for var in spec.by_causality("output"):
        ET.SubElement(structure, "InitialUnknown", {"valueReference": str(vrs[var.name])})


def build_description_xml(spec: FmuSpec, fmi_version: str = "3.0") -> str:
    """sources/buildDescription.xml (FMI 3.0): the C files and language an importer builds."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": spec.name})
    files = ET.SubElement(config, "SourceFileSet", {"language": "C99"})
    for src in compiled_sources(spec, fmi_version):
        ET.SubElement(files, "SourceFile", {"name": src})
    return _xml_text(root)


_C_CAUSALITY = {
    "parameter": "CORE_PARAMETER",
    "input": "CORE_INPUT",
    "output": "CORE_OUTPUT",
    "local": "CORE_LOCAL",
}


def _vector_lines(spec: FmuSpec) -> list[str]:
    """The [[vectors]] as C initialisers (value references, or positions in the vector they lie
    within) and the [model] c_limits as MIN_/MAX_ macros; nothing for a spec without them."""
    lines: list[str] = []
    if spec.vectors:
        lines += ["", "/* [[vectors]]: the lists the law indexes, in its order */"]
    for vec in spec.vectors:
        lines.append(f"#define N_{vec.name} {len(vec.variables)}")
        if vec.within is None:
            items = ", ".join(f"VR_{n}" for n in vec.variables)
            lines.append(f"#define VRS_{vec.name} {{{items}}}")
        else:
            items = ", ".join(map(str, spec.positions(vec.name)))
            lines.append(f"#define IN_{vec.name} {{{items}}} /* positions in {vec.within} */")
    if spec.c_limits:
        lines += ["", "/* [model] c_limits: ranges the C code checks against */"]
    for name in spec.c_limits:
        var = spec.variable(name)
        if var.min is not None:
            lines.append(f"#define MIN_{name} {_num(var.min)}")
        if var.max is not None:
            lines.append(f"#define MAX_{name} {_num(var.max)}")
    return lines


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
        *([f"#define MODEL_PRIVATE_REALS {spec.private_reals}"] if spec.private_reals else []),
        "",
    ]
    in_array = {a.base_vr + k for a in spec.arrays for k in range(a.size)}
    for vr, var in enumerate(spec.variables):
        if vr in in_array:
            continue
        unit = f" [{var.unit}]" if var.unit else ""
        lines.append(f"#define VR_{var.name} {vr} /* {var.type} {var.causality}{unit} */")
    for a in spec.arrays:
        dims = ",".join(map(str, a.shape))
        lines.append(
            f"#define VR_{a.name} {a.base_vr} /* base of {a.type} {a.causality} "
            f"{a.name}[{dims}], row-major, element [i,j] (1-based) at "
            f"VR_{a.name} + (i-1)*DIM_{a.name}_2 + (j-1) */"
        )
        for d, n in enumerate(a.shape, 1):
            lines.append(f"#define DIM_{a.name}_{d} {n}")
        lines.append(f"#define N_{a.name} {a.size}")
    lines += _vector_lines(spec)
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
