"""What `mtaps export-osp` exports, built from a Scenario and independent of the file format:
the instances (ShipMotion, Crane.fmu, the controller) with their typed initial values, the
connections, the step and the events, and the refusals of what a fixed-step OSP master cannot
express (see orchestrator/osp/export_osp.py). export_osp.py writes it as OspSystemStructure.xml,
export_ssp.py as an SSP 1.0 SystemStructure.ssd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.errors import UsageError
from orchestrator.master import Event, split, whole_ns
from orchestrator.system import Scenario

#: Crane.fmu (fmus/crane, pythonfmu): the one FMU `mtaps run` does not load
CRANE_FMU = "Crane.fmu"
NS_PER_S = 1_000_000_000

Value = float | int | str


@dataclass(frozen=True)
class Variable:
    """One FMU variable an export names: its FMI type and causality."""

    name: str
    kind: str  # Real, Integer, Boolean or String
    causality: str


@dataclass(frozen=True)
class Instance:
    """One simulator of the exported system: its name, its FMU and its initial values."""

    name: str
    fmu: Path
    variables: dict[str, Variable]
    initial: dict[str, Value]


@dataclass(frozen=True)
class ExportEvent:
    """A libcosim scenario action: at `time` (s, on the step grid), override `variable` of
    `instance` with `value`, or reset it (value None)."""

    time: float
    instance: str
    variable: str
    kind: str
    value: Value | None


@dataclass(frozen=True)
class ExportedSystem:
    """What a scenario exports: instances, connections (source, target) as
    (instance, variable) pairs, step and stop (s), events."""

    scenario: Scenario
    instances: list[Instance]
    connections: list[tuple[tuple[str, str], tuple[str, str]]]
    step_ns: int
    stop: float
    events: list[ExportEvent] = field(default_factory=list)

    @property
    def step(self) -> float:
        return self.step_ns / NS_PER_S

    @property
    def n_steps(self) -> int:
        return round(self.stop * NS_PER_S / self.step_ns)


# ---- what is exported ------------------------------------------------------------------------


def fmu_variables(fmu: Path) -> dict[str, Variable]:
    """The variables of an FMU's model description by name."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {v.name: Variable(v.name, v.type, v.causality) for v in md.modelVariables}


def check_fmu_dir(fmu_dir: Path) -> None:
    """Refuse (one line) an FMU folder that is missing or lacks Crane.fmu."""
    if not fmu_dir.is_dir():
        raise UsageError(
            f"--fmus {fmu_dir}: no such folder (build the FMUs: `mtaps build-fmus --out DIR`)"
        )
    if not (fmu_dir / CRANE_FMU).is_file():
        raise UsageError(
            f"--fmus {fmu_dir}: {CRANE_FMU} not found (the crane as an FMU; `mtaps build-fmus "
            "--out DIR` builds it with the other FMUs)"
        )


def refusals(sc: Scenario) -> list[str]:
    """Why `sc` cannot be exported (each one line naming the file and the field), or []."""
    out = []
    where = sc.path
    if sc.algorithm != "jacobi":
        out.append(
            f"{where}: [master].algorithm = {sc.algorithm!r} cannot be exported: libcosim's "
            "fixed-step algorithm is Jacobi (outputs of a step reach the inputs at the next); "
            "use 'jacobi'"
        )
    for name, spec in sc.sensors.items():
        if any((spec.noise_std, spec.bias, spec.quantization, spec.delay_steps,
                spec.stuck_samples)):  # fmt: skip
            out.append(
                f"{where}: [sensors.{name}] cannot be exported: an OSP system has no sensor "
                "stage (noise, bias, quantisation, delay, dropout) between the crane and the "
                "controller; remove it or run the scenario with `mtaps run`"
            )
            break
    if whole_ns(sc.step) is None:
        out.append(
            f"{where}: [time].step = {sc.step} s is not a whole number of nanoseconds "
            "(libcosim's time unit)"
        )
    return out


def _typed(var: Variable, value: float | int | str, where: str) -> Value:
    """A set-up value as the variable's FMI type."""
    if var.kind == "String":
        return str(value)
    if var.kind in ("Integer", "Enumeration", "Boolean"):
        number = float(value)
        if number != int(number):
            raise UsageError(f"{where}: {var.name} = {value} is not an integer")
        return int(number)
    return float(value)


def exported_system(sc: Scenario, crane_fmu: Path) -> ExportedSystem:
    """The system `mtaps run` steps for `sc`, as an OSP master sees it (refuses, one line,
    what it cannot express)."""
    from fmus.crane.variables import crane_start_values
    from orchestrator.system import build_system

    problems = refusals(sc)
    if problems:
        raise UsageError(problems[0])
    system = build_system(sc)  # opens the FMU archives only: nothing is instantiated
    try:
        params = system.params
        connections = list(system.connections)
    finally:
        system.terminate()
    crane_values = crane_start_values(
        sc.plant_config, sc.suspension, sc.payload, sc.plant_overrides, params["crane"]
    )
    sources = {"ship": sc.ship_fmu, "crane": crane_fmu, "controller": sc.controller_fmu}
    values = {"ship": params["ship"], "crane": crane_values, "controller": params["controller"]}
    instances = []
    for name, fmu in sources.items():
        variables = fmu_variables(fmu)
        initial = {}
        for var_name, value in values[name].items():
            var = variables.get(var_name)
            if var is None or var.causality not in ("parameter", "input"):
                raise UsageError(f"{sc.path}: {fmu.name} has no parameter {var_name!r}")
            initial[var_name] = _typed(var, value, f"{sc.path}: {name}")
        instances.append(Instance(name, fmu, variables, initial))
    by_name = {i.name: i for i in instances}
    pairs = []
    for conn in connections:
        src, dst = split(conn.source), split(conn.target)
        for (inst, var), causality in ((src, "output"), (dst, "input")):
            found = by_name[inst].variables.get(var)
            if found is None or found.causality != causality:
                raise UsageError(
                    f"{sc.path}: connection {conn.source} -> {conn.target}: "
                    f"{by_name[inst].fmu.name} has no {causality} {var!r}"
                )
        pairs.append((src, dst))
    step_ns = whole_ns(sc.step) or round(sc.step * NS_PER_S)  # checked whole by problems()
    events = [_event(sc, ev, step_ns, by_name) for ev in sc.events]
    return ExportedSystem(sc, instances, pairs, step_ns, sc.stop, events)


def _event(sc: Scenario, ev: Event, step_ns: int, instances: dict[str, Instance]) -> ExportEvent:
    """A master event as a libcosim action at the time of the step before which the master
    applies it (orchestrator.master.Master: step k = ceil(t / h - 1e-9))."""
    inst, var_name = split(ev.target)
    var = instances[inst].variables[var_name]
    k = max(0, math.ceil(ev.time / (step_ns / NS_PER_S) - 1e-9))
    value = None if ev.value is None else _typed(var, ev.value, f"{sc.path}: [[events]]")
    if isinstance(value, float) and math.isinf(value):
        raise UsageError(f"{sc.path}: [[events]] {ev.target} = {value}: not exportable")
    return ExportEvent(k * step_ns / NS_PER_S, inst, var_name, var.kind, value)


def xml_value(value: Value) -> str:
    """A value as XML Schema text (xs:double: shortest exact repr, INF, NaN)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if math.isinf(value):
            return "INF" if value > 0 else "-INF"
        return repr(value)
    return str(value)
