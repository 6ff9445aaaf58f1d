"""Crane.fmu's interface: every variable with its type, causality, variability, unit,
description and start value, in value-reference order (the one home of that list).

Imports no Exudyn: the OSP export and the native host read it on machines without the plant.
The inputs and outputs are ExudynCrane's ports (exudyn_model.ports); the structural parameters
choose the configuration as integer codes, `plant_overrides` carries a scenario's
[plant.params] as text, and the set-up parameters are ExudynCrane.setup's.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from exudyn_model.ports import CRANE_INPUTS, CRANE_OUTPUTS, input_ports, output_ports
from orchestrator.signals import ANGLES, TAGLINES

#: the FMU's modelIdentifier and modelName (the file is Crane.fmu)
MODEL_IDENTIFIER = "Crane"
#: the exudyn versions the bundled crane code runs with (pyproject's pin; checked at
#: instantiation): the text and the [low, high) (major, minor) range
EXUDYN_SPEC = ">=1.13,<1.14"
EXUDYN_RANGE = ((1, 13), (1, 14))

#: code -> name of the structural parameters (exudyn_model.configs.CONFIGS, params.SUSPENSIONS,
#: params.PAYLOADS)
CONFIG_CODES: tuple[str, ...] = ("rig", "full_scale")
SUSPENSION_CODES: tuple[str, ...] = ("hook", "aspd")
PAYLOAD_CODES: tuple[str, ...] = ("none", "regular", "sbp")

#: the largest initial swing angle, rad: beyond the horizontal is no swing the plant starts
#: from (a scenario's [plant.initial] allows +-90 deg too)
MAX_INITIAL_ANGLE = math.pi / 2
#: the largest initial winch tension, N: the controller FMUs' largest pretension F_s_j
MAX_TENSION = 1.0e8
#: the longest plant_overrides text: every leaf of the full-scale plant at once encodes to
#: 934 characters, our scenarios' largest [plant.params] to 28
MAX_OVERRIDES_CHARS = 16384
#: plant_overrides' leaves the structural parameters choose, and where to set them instead
#: (exudyn_model.params.CHOSEN; the one check of an override says so in these words)
OVERRIDE_ELSEWHERE = {
    "name": "set with the config parameter, not in plant_overrides",
    "suspension": "set with the suspension parameter, not in plant_overrides",
    "payload.kind": "set with the payload parameter, not in plant_overrides",
}

#: the units the FMU uses, as FMI 2 BaseUnit exponents
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
}


@dataclass(frozen=True)
class Variable:
    """One FMI 2 scalar variable. `kind` is Real, Integer or String; `initial` is the FMI
    initial attribute (None: the default for the causality/variability); `low`/`high` its
    closed range (the modelDescription's min/max; the slave refuses a value outside it)."""

    name: str
    kind: str
    causality: str
    variability: str
    description: str
    unit: str = ""
    start: float | int | str | None = None
    initial: str | None = None
    low: float | None = None
    high: float | None = None


_SHIP_WORDS = {"roll": "roll angle", "pitch": "pitch angle"}
_ANGLE_WORDS = {
    "theta1": "hook/ASPD swing angle in the jib plane (theta1)",
    "psi1": "hook/ASPD swing angle out of the jib plane (psi1)",
    "theta2": "payload (beam) swing angle in the jib plane (theta2)",
    "psi2": "payload (beam) swing angle out of the jib plane (psi2)",
}


def _input_description(name: str) -> str:
    port = input_ports()[name]
    if port.description:
        return port.description
    base, _, rate = name.partition("_")
    what = {"": "", "dot": " rate", "ddot": " acceleration"}[rate]
    return f"ship {_SHIP_WORDS[base]}{what} (ship frame)"


def _output_description(name: str) -> str:
    port = output_ports()[name]
    if port.description:
        return f"{port.description} ({name[-1]})"
    if name in _ANGLE_WORDS:
        return _ANGLE_WORDS[name] + ", crane frame"
    if name.endswith("_dot") and name[:-4] in _ANGLE_WORDS:
        return "rate of the " + _ANGLE_WORDS[name[:-4]]
    if name.startswith("tension_meas_"):
        return f"measured tension of tagline {name.rsplit('_', 1)[1]}"
    if name == "hoist_length":
        return "hoist rope length, jib head D to the hoist point"
    return name


def _variables() -> tuple[Variable, ...]:
    ins = input_ports()
    outs = output_ports()
    out: list[Variable] = [
        Variable(n, "Real", "input", "continuous", _input_description(n), ins[n].unit, 0.0)
        for n in CRANE_INPUTS
    ]
    out += [
        Variable(
            n, "Real", "output", "continuous", _output_description(n), outs[n].unit,
            initial="calculated",
        )
        for n in CRANE_OUTPUTS
    ]  # fmt: skip
    codes = "; ".join
    out += [
        Variable(
            "config", "Integer", "parameter", "fixed",
            "crane configuration: " + codes(f"{i} = {c}" for i, c in enumerate(CONFIG_CODES)),
            start=0, low=0, high=len(CONFIG_CODES) - 1,
        ),
        Variable(
            "suspension", "Integer", "parameter", "fixed",
            "suspension: " + codes(f"{i} = {c}" for i, c in enumerate(SUSPENSION_CODES)),
            start=1, low=0, high=len(SUSPENSION_CODES) - 1,
        ),
        Variable(
            "payload", "Integer", "parameter", "fixed",
            "payload: " + codes(f"{i} = {c}" for i, c in enumerate(PAYLOAD_CODES)),
            start=2, low=0, high=len(PAYLOAD_CODES) - 1,
        ),
        Variable(
            "plant_overrides", "String", "parameter", "fixed",
            "plant parameter overrides 'path=value;path=value' (dotted CraneParams paths, "
            "a scenario's [plant.params]; tuples as comma-separated numbers)",
            start="",
        ),
    ]  # fmt: skip
    out += [
        Variable(
            f"{a}_0", "Real", "parameter", "fixed",
            f"initial {_ANGLE_WORDS[a].replace(f' ({a})', '')} ({a}), crane frame", "rad", 0.0,
            low=-MAX_INITIAL_ANGLE, high=MAX_INITIAL_ANGLE,
        )
        for a in ANGLES
    ]  # fmt: skip
    out += [
        Variable(
            f"tension_0_{j}", "Real", "parameter", "fixed",
            f"initial winch tension of tagline {j}", "N", 0.0, low=0.0, high=MAX_TENSION,
        )
        for j in TAGLINES
    ]  # fmt: skip
    out += [
        Variable("taglines", "Integer", "parameter", "fixed",
                 "taglines attached: 1 yes, 0 no", start=1, low=0, high=1),
        Variable("sea_fastened", "Integer", "parameter", "fixed",
                 "1: the hook is held rigidly to the jib (transport), 0: it hangs", start=0,
                 low=0, high=1),
    ]  # fmt: skip
    return tuple(out)


#: every variable in value-reference order (value reference = position, 0-based)
VARIABLES: tuple[Variable, ...] = _variables()
#: value reference by name
VALUE_REFERENCES: dict[str, int] = {v.name: i for i, v in enumerate(VARIABLES)}
#: the structural parameters (choose CraneParams) and the set-up parameters (ExudynCrane.setup)
STRUCTURAL = ("config", "suspension", "payload", "plant_overrides")
SETUP = tuple(v.name for v in VARIABLES if v.causality == "parameter" and v.name not in STRUCTURAL)

_SAFE_TEXT = re.compile(r"^[A-Za-z0-9_.+\-]+$")
_INT = re.compile(r"^[+-]?[0-9]+$")


def _format_value(path: str, value: Any) -> str:
    if isinstance(value, bool):
        raise ValueError(f"plant override {path!r}: a boolean is not a plant parameter value")
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back to the same double
    if isinstance(value, (tuple, list)):
        return ",".join(repr(float(x)) for x in value)
    if isinstance(value, str) and _SAFE_TEXT.match(value):
        return value
    raise ValueError(f"plant override {path!r}: cannot encode {value!r}")


def encode_overrides(overrides: Mapping[str, Any]) -> str:
    """[plant.params] as the `plant_overrides` text: `path=value;...` in sorted path order
    (floats as their shortest exact repr, tuples comma-separated)."""
    parts = []
    for path in sorted(overrides):
        if not _SAFE_TEXT.match(path):
            raise ValueError(f"plant override path {path!r} is not a dotted name")
        parts.append(f"{path}={_format_value(path, overrides[path])}")
    return ";".join(parts)


def _clip(text: str, limit: int = 120) -> str:
    """`text` cut to `limit` characters (a hostile value stays one short line)."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def parse_overrides(text: str) -> dict[str, Any]:
    """The `plant_overrides` text back as {path: value} (int, float, tuple of floats or str);
    raises ValueError naming the malformed entry, a path given twice, or a text longer than
    MAX_OVERRIDES_CHARS."""
    if len(text) > MAX_OVERRIDES_CHARS:
        raise ValueError(
            f"{len(text)} characters is longer than the {MAX_OVERRIDES_CHARS} allowed "
            "(every plant parameter at once takes under 1000)"
        )
    out: dict[str, Any] = {}
    for entry in text.split(";"):
        entry = entry.strip()
        if not entry:
            continue
        path, sep, raw = entry.partition("=")
        path, raw = path.strip(), raw.strip()
        if not sep or not path or not raw:
            raise ValueError(f"plant_overrides entry {_clip(entry)!r} is not 'path=value'")
        if path in out:
            raise ValueError(f"plant_overrides {_clip(path)}: given twice")
        if "," in raw:
            try:
                out[path] = tuple(float(x) for x in raw.split(","))
            except ValueError:
                raise ValueError(
                    f"plant_overrides {_clip(path)}: {_clip(raw)!r} is not a list of numbers"
                ) from None
            continue
        if _INT.match(raw):
            out[path] = int(raw)
            continue
        try:
            out[path] = float(raw)
        except ValueError:
            out[path] = raw
    return out


def parameter_problem(name: str, value: Any) -> str | None:
    """Why `value` cannot be the set-up or structural parameter `name` (not plant_overrides:
    that is exudyn_model.params.checked_override's), or None: an Integer's whole number, a
    Real's finite number, inside the variable's [low, high]."""
    var = VARIABLES[VALUE_REFERENCES[name]]
    number = not isinstance(value, bool) and isinstance(value, int | float)
    if var.kind == "Integer" and not (number and value == int(value)):
        return f"parameter {name} = {_clip(repr(value))} is not a whole number"
    if not number or not math.isfinite(value):
        return f"parameter {name} = {_clip(repr(value))} is not a finite number"
    if var.low is not None and var.high is not None and not var.low <= value <= var.high:
        unit = f" {var.unit}" if var.unit else ""
        return (
            f"parameter {name} = {value!r} is outside [{var.low:g}, {var.high:g}]{unit} "
            f"({var.description})"
        )
    return None


def override_message(problems: list[Any]) -> str:
    """exudyn_model.params.checked_override's problems as the text of one log line: each
    under its key, the first 5 in full, the rest counted."""
    shown = [
        _clip(p.why if p.key is None else f"{_clip(p.key, 60)!r}: {p.why}", 300)
        for p in problems[:5]
    ]
    more = f"; and {len(problems) - 5} more" if len(problems) > 5 else ""
    return "; ".join(shown) + more


def crane_start_values(
    config: str,
    suspension: str,
    payload: str,
    overrides: Mapping[str, Any],
    setup: Mapping[str, float],
) -> dict[str, int | float | str]:
    """Crane.fmu's parameter start values for a scenario: its plant configuration, suspension,
    payload, [plant.params] overrides and ExudynCrane.setup parameters (as
    orchestrator.system.build_system fills them; `tension_0` sets all four tensions)."""
    for label, value, codes in (
        ("config", config, CONFIG_CODES),
        ("suspension", suspension, SUSPENSION_CODES),
        ("payload", payload, PAYLOAD_CODES),
    ):
        if value not in codes:
            raise ValueError(f"Crane.fmu: {label} must be one of {codes}, not {value!r}")
    out: dict[str, int | float | str] = {
        "config": CONFIG_CODES.index(config),
        "suspension": SUSPENSION_CODES.index(suspension),
        "payload": PAYLOAD_CODES.index(payload),
        "plant_overrides": encode_overrides(overrides),
    }
    setup = dict(setup)
    common = setup.pop("tension_0", None)
    if common is not None:
        for j in TAGLINES:
            setup.setdefault(f"tension_0_{j}", common)
    for name, value in setup.items():
        if name not in SETUP:
            raise ValueError(f"Crane.fmu has no set-up parameter {name!r} (known: {SETUP})")
        number: int | float = float(value)
        if VARIABLES[VALUE_REFERENCES[name]].kind == "Integer" and float(number).is_integer():
            number = int(number)
        why = parameter_problem(name, number)
        if why is not None:
            raise ValueError(f"Crane.fmu: set-up {why}")
        out[name] = number
    return out
