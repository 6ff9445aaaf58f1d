"""The system file of an export folder (OspSystemStructure.xml, or the SSP .ssd), read
strictly (orchestrator/osp/strict_xml.py) into what `mtaps run-osp` checks before libcosim
sees it: the times, the simulators and their FMU files, the initial values as typed
values, the connections.

The grammars are what orchestrator/osp/export_osp.py and export_ssp.py write, nothing more
(no sub-systems, functions, variable groups, external parameter files, step sizes per
simulator). The times pass the scenario reader's own bounds (orchestrator.scenario.reader:
MIN_STEP_S, MAX_STOP_S, MAX_STEPS); a value passes the rules of its FMI type (a finite
xs:double, a 32-bit integer, a boolean, a string of at most MAX_STRING characters).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from orchestrator.errors import UsageError
from orchestrator.osp.export_ssp import NAMESPACES
from orchestrator.osp.strict_xml import Grammar, Node, parse, refuse

Value = float | int | bool | str

#: xs:double as our export writes it and every reader agrees on (no inf, nan, hex, '_')
_DECIMAL = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_BOOLEANS = {"true": True, "false": False, "1": True, "0": False}
INT32 = (-(2**31), 2**31 - 1)
#: the longest String value (Crane.fmu's plant_overrides; ours are under 1 KB)
MAX_STRING = 65536
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
_OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
_NONE: frozenset[str] = frozenset()


def _values(prefix: str) -> dict[str, frozenset[str]]:
    return {f"{prefix}{t}": frozenset({"value"}) for t in TYPES}


OSP_GRAMMAR = Grammar(
    children={
        None: {"OspSystemStructure": frozenset({"version"})},
        "OspSystemStructure": {
            "StartTime": _NONE,
            "EndTime": _NONE,
            "BaseStepSize": _NONE,
            "Algorithm": _NONE,
            "Simulators": _NONE,
            "Connections": _NONE,
        },
        "Simulators": {"Simulator": frozenset({"name", "source"})},
        "Simulator": {"InitialValues": _NONE},
        "InitialValues": {"InitialValue": frozenset({"variable"})},
        "InitialValue": _values(""),
        "Connections": {"VariableConnection": _NONE},
        "VariableConnection": {"Variable": frozenset({"simulator", "name"})},
    },
    text=frozenset({"StartTime", "EndTime", "BaseStepSize", "Algorithm"}),
    root_attributes={"xmlns": _OSP_NS},
)

SSD_GRAMMAR = Grammar(
    children={
        None: {"ssd:SystemStructureDescription": frozenset({"name", "version"})},
        "ssd:SystemStructureDescription": {
            "ssd:System": frozenset({"name", "description"}),
            "ssd:DefaultExperiment": frozenset({"startTime", "stopTime"}),
        },
        "ssd:System": {"ssd:Elements": _NONE, "ssd:Connections": _NONE},
        "ssd:Elements": {"ssd:Component": frozenset({"name", "source"})},
        "ssd:Component": {"ssd:Connectors": _NONE, "ssd:ParameterBindings": _NONE},
        "ssd:Connectors": {"ssd:Connector": frozenset({"name", "kind"})},
        "ssd:Connector": {f"ssc:{t}": _NONE for t in TYPES},
        # no `source`: libcosim would read a .ssv file from any path
        "ssd:ParameterBindings": {"ssd:ParameterBinding": _NONE},
        "ssd:ParameterBinding": {"ssd:ParameterValues": _NONE},
        "ssd:ParameterValues": {"ssv:ParameterSet": frozenset({"version", "name"})},
        "ssv:ParameterSet": {"ssv:Parameters": _NONE},
        "ssv:Parameters": {"ssv:Parameter": frozenset({"name"})},
        "ssv:Parameter": _values("ssv:"),
        "ssd:Connections": {
            "ssd:Connection": frozenset(
                {"startElement", "startConnector", "endElement", "endConnector"}
            )
        },
        "ssd:DefaultExperiment": {"ssd:Annotations": _NONE},
        "ssd:Annotations": {"ssc:Annotation": frozenset({"type"})},
        "ssc:Annotation": {"osp:Algorithm": _NONE},
        "osp:Algorithm": {"osp:FixedStepAlgorithm": frozenset({"baseStepSize"})},
    },
    root_attributes={f"xmlns:{p}": u for p, u in NAMESPACES.items()},
)


@dataclass(frozen=True)
class InitialValue:
    """One initial value: simulator, variable, FMI type, the value, and its line."""

    simulator: str
    variable: str
    kind: str
    value: Value
    line: int


@dataclass(frozen=True)
class SystemFile:
    """What a system file says: step (ns), stop (s), simulator -> FMU file, initial values,
    connections ((simulator, variable) -> (simulator, variable))."""

    path: Path
    step_ns: int
    stop: float
    simulators: dict[str, str]
    initial: list[InitialValue]
    connections: list[tuple[tuple[str, str], tuple[str, str]]]


def read_system_file(data: bytes, path: Path, ssp: bool) -> SystemFile:
    """The OSP XML (or, with `ssp`, the .ssd) at `path` holding `data`, checked (UsageError
    of one line if refused)."""
    if ssp:
        return _ssd(parse(data, path, SSD_GRAMMAR), path)
    return _osp(parse(data, path, OSP_GRAMMAR), path)


# ---- OspSystemStructure.xml ------------------------------------------------------------------


def _osp(root: Node, path: Path) -> SystemFile:
    start = _time_text(root, "StartTime", path, required=False)
    if start not in (None, 0.0):
        raise refuse(path, root.line, f"StartTime = {start}: an export starts at 0")
    algorithm = root.one("Algorithm")
    if algorithm is not None and algorithm.text != "fixedStep":
        raise refuse(path, algorithm.line, f"Algorithm {algorithm.text!r}: must be 'fixedStep'")
    step = _time_text(root, "BaseStepSize", path)
    stop = _time_text(root, "EndTime", path)
    step_ns = check_times(step, stop, path, "BaseStepSize", "EndTime")
    simulators: dict[str, str] = {}
    initial: list[InitialValue] = []
    holder = root.one("Simulators")
    for sim in holder.all("Simulator") if holder else []:
        name = _attribute(sim, "name", path)
        _add_simulator(simulators, name, _attribute(sim, "source", path), sim, path)
        values = sim.one("InitialValues")
        for iv in values.all("InitialValue") if values else []:
            initial.append(_initial(name, _attribute(iv, "variable", path), iv, "", path))
    connections = []
    holder = root.one("Connections")
    for conn in holder.all("VariableConnection") if holder else []:
        ends = conn.all("Variable")
        if len(ends) != 2:
            raise refuse(path, conn.line, "a <VariableConnection> needs two <Variable>s")
        a, b = ((_attribute(v, "simulator", path), _attribute(v, "name", path)) for v in ends)
        connections.append((a, b))
    return SystemFile(path, step_ns, stop, simulators, initial, connections)


def _time_text(root: Node, name: str, path: Path, required: bool = True) -> float | None:
    node = root.one(name)
    if node is None:
        if required:
            raise refuse(path, root.line, f"no <{name}>")
        return None
    return decimal(node.text, path, node.line, name)


# ---- SystemStructure.ssd ---------------------------------------------------------------------


def _ssd(root: Node, path: Path) -> SystemFile:
    experiment = root.one("ssd:DefaultExperiment")
    if experiment is None:
        raise refuse(path, root.line, "no <ssd:DefaultExperiment> (the run's times and step)")
    start = decimal(experiment.attributes.get("startTime", "0"), path, experiment.line, "startTime")
    if start != 0.0:
        raise refuse(path, experiment.line, f"startTime = {start}: an export starts at 0")
    stop = decimal(_attribute(experiment, "stopTime", path), path, experiment.line, "stopTime")
    fixed = _fixed_step(experiment, path)
    step = decimal(_attribute(fixed, "baseStepSize", path), path, fixed.line, "baseStepSize")
    step_ns = check_times(step, stop, path, "baseStepSize", "stopTime")
    system = root.one("ssd:System")
    if system is None:
        raise refuse(path, root.line, "no <ssd:System>")
    simulators: dict[str, str] = {}
    initial: list[InitialValue] = []
    elements = system.one("ssd:Elements")
    for comp in elements.all("ssd:Component") if elements else []:
        name = _attribute(comp, "name", path)
        _add_simulator(simulators, name, _attribute(comp, "source", path), comp, path)
        initial += _ssd_values(name, comp, path)
    connections = []
    holder = system.one("ssd:Connections")
    for conn in holder.all("ssd:Connection") if holder else []:
        a = (_attribute(conn, "startElement", path), _attribute(conn, "startConnector", path))
        b = (_attribute(conn, "endElement", path), _attribute(conn, "endConnector", path))
        connections.append((a, b))
    return SystemFile(path, step_ns, stop, simulators, initial, connections)


def _fixed_step(experiment: Node, path: Path) -> Node:
    """The osp:FixedStepAlgorithm of the DefaultExperiment (libcosim's step)."""
    node: Node | None = experiment
    for name in ("ssd:Annotations", "ssc:Annotation", "osp:Algorithm", "osp:FixedStepAlgorithm"):
        node = node.one(name) if node is not None else None
    if node is None:
        raise refuse(path, experiment.line, "no osp:FixedStepAlgorithm baseStepSize (the step)")
    return node


def _ssd_values(component: str, comp: Node, path: Path) -> list[InitialValue]:
    out = []
    for bindings in comp.all("ssd:ParameterBindings"):
        for binding in bindings.all("ssd:ParameterBinding"):
            for values in binding.all("ssd:ParameterValues"):
                for pset in values.all("ssv:ParameterSet"):
                    for params in pset.all("ssv:Parameters"):
                        for p in params.all("ssv:Parameter"):
                            variable = _attribute(p, "name", path)
                            out.append(_initial(component, variable, p, "ssv:", path))
    return out


# ---- shared ----------------------------------------------------------------------------------


def _attribute(node: Node, name: str, path: Path) -> str:
    value = node.attributes.get(name)
    if value is None or not value:
        raise refuse(path, node.line, f"<{node.name}> needs a non-empty {name!r}")
    return value


def _add_simulator(found: dict[str, str], name: str, source: str, node: Node, path: Path) -> None:
    if name in found:
        raise refuse(path, node.line, f"two simulators are called {name!r}")
    found[name] = source


def _initial(simulator: str, variable: str, node: Node, prefix: str, path: Path) -> InitialValue:
    """The one typed value element of an InitialValue / ssv:Parameter."""
    if len(node.children) != 1:
        raise refuse(path, node.line, f"{simulator}.{variable}: needs exactly one typed value")
    element = node.children[0]
    kind = element.name.removeprefix(prefix)
    text = _attribute(element, "value", path) if kind != "String" else None
    where = f"{simulator}.{variable}"
    if kind == "String":
        value: Value = element.attributes.get("value", "")
        if len(value) > MAX_STRING:
            raise refuse(path, element.line, f"{where}: a String longer than {MAX_STRING}")
    elif kind == "Real":
        value = decimal(text, path, element.line, where)
    elif kind == "Boolean":
        if text not in _BOOLEANS:
            raise refuse(path, element.line, f"{where} = {text!r}: not true, false, 1 or 0")
        value = _BOOLEANS[text]
    else:
        value = integer(text, path, element.line, where)
    return InitialValue(simulator, variable, kind, value, element.line)


def decimal(text: str | None, path: Path, line: int, what: str) -> float:
    """A finite decimal number (what every reader parses the same way)."""
    text = (text or "").strip()
    if not _DECIMAL.fullmatch(text):
        raise refuse(path, line, f"{what} = {text[:40]!r}: not a finite decimal number")
    value = float(text)
    if not math.isfinite(value):
        raise refuse(path, line, f"{what} = {text[:40]}: out of the range of a double")
    return value


def integer(text: str | None, path: Path, line: int, what: str) -> int:
    """A 32-bit integer (FMI 2's fmi2Integer)."""
    text = (text or "").strip()
    if not _INTEGER.fullmatch(text) or len(text) > 12 or not INT32[0] <= int(text) <= INT32[1]:
        raise refuse(
            path, line, f"{what} = {text[:40]!r}: not an integer in [{INT32[0]}, {INT32[1]}]"
        )
    return int(text)


def check_times(step: float, stop: float, path: Path, step_name: str, stop_name: str) -> int:
    """The step in whole nanoseconds, after checking step and stop against the scenario
    reader's bounds (UsageError of one line)."""
    from orchestrator.master import whole_ns
    from orchestrator.scenario.reader import MAX_STEPS, MAX_STOP_S, MIN_STEP_S

    if not MIN_STEP_S <= step <= MAX_STOP_S:
        raise UsageError(
            f"{path}: {step_name} = {step} s is outside [{MIN_STEP_S:g}, {MAX_STOP_S:g}] s"
        )
    step_ns = whole_ns(step)
    if step_ns is None:
        raise UsageError(
            f"{path}: {step_name} = {step} s is not a whole number of nanoseconds "
            "(libcosim's time unit)"
        )
    if not 0 < stop <= MAX_STOP_S:
        raise UsageError(f"{path}: {stop_name} = {stop} s is outside (0, {MAX_STOP_S:g}] s")
    steps = stop / step
    if steps > MAX_STEPS:
        raise UsageError(
            f"{path}: {stop_name} / {step_name} = {steps:.3g} steps, more than the "
            f"{MAX_STEPS:g} a run may record"
        )
    if steps < 1 or abs(steps - round(steps)) > 1e-6:
        raise UsageError(
            f"{path}: {stop_name} = {stop} s is not a whole number (>= 1) of {step} s steps"
        )
    return step_ns
