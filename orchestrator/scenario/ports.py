"""The components' ports as a scenario is checked against them: read from the FMUs' model
descriptions (the ship and the controller) and from the crane's declared port lists.

A typed record instead of a string-keyed table, so that a check asks `ports.controller.ranges`
and a misspelt field is an AttributeError at the first test, not a KeyError in one branch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.fmu_archive import FmuArchive, FmuError
from orchestrator.system import CONTROLLER_FMUS, CRANE_INPUTS, CRANE_OUTPUTS, SHIP_FMU

#: (type, min, max) of a parameter as its modelDescription declares it
Range = tuple[str, float | None, float | None]


@dataclass(frozen=True)
class ComponentPorts:
    """One component's ports: names by causality, the parameters an event may change
    (tunable), their declared ranges and start values, and the positioner's state slots."""

    model: str
    inputs: frozenset[str]
    outputs: frozenset[str]
    parameters: frozenset[str] = frozenset()
    tunable: frozenset[str] = frozenset()
    ranges: Mapping[str, Range] = field(default_factory=dict)
    state_slots: int = 0
    starts: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class KnownPorts:
    """The ship's, the crane's and the controller's ports (`component(name)` by name)."""

    ship: ComponentPorts
    controller: ComponentPorts
    crane: ComponentPorts = field(
        default_factory=lambda: ComponentPorts(
            "crane", frozenset(CRANE_INPUTS), frozenset(CRANE_OUTPUTS)
        )
    )

    def component(self, name: str) -> ComponentPorts | None:
        """The component a 'component.port' name starts with, None for an unknown one."""
        return {"ship": self.ship, "crane": self.crane, "controller": self.controller}.get(name)


def fmu_ports(md: object) -> ComponentPorts:
    """The ports an FMPy ModelDescription declares."""
    variables = md.modelVariables  # type: ignore[attr-defined]
    params = [v for v in variables if v.causality == "parameter"]
    return ComponentPorts(
        model=md.modelName,  # type: ignore[attr-defined]
        inputs=frozenset(v.name for v in variables if v.causality == "input"),
        outputs=frozenset(v.name for v in variables if v.causality == "output"),
        parameters=frozenset(v.name for v in params),
        tunable=frozenset(v.name for v in params if v.variability == "tunable"),
        ranges={
            v.name: (
                v.type,
                None if v.min is None else float(v.min),
                None if v.max is None else float(v.max),
            )
            for v in params
        },
        state_slots=sum(1 for v in variables if v.causality == "local" and v.name.startswith("x[")),
        starts={v.name: float(v.start) for v in params if v.start is not None},
    )


def read_ports(fmus: Mapping[str, Path], problems: list[str]) -> KnownPorts | None:
    """Ports of the ship and controller FMUs (`fmus` by component name), or None with one
    problem per FMU that is missing or refused. Each FMU is opened through FmuArchive, the
    loader the run uses: an archive it would refuse (unsafe members, sizes,
    modelIdentifier) is refused here, before anything runs."""
    found: dict[str, ComponentPorts] = {}
    for comp, f in fmus.items():
        where = "[ship].fmu" if comp == "ship" else "[controller].fmu"
        if not f.is_file():
            hint = (
                "build the FMUs: `mtaps build-fmus --out DIR`, then pass --fmus DIR"
                if f.name in (SHIP_FMU, *CONTROLLER_FMUS.values())
                else "check the path"
            )
            problems.append(f"{where}: FMU file {f} not found ({hint})")
            continue
        try:
            with FmuArchive.open(f, name=comp) as arc:
                md = arc.model_description
        except FmuError as exc:  # one line naming the file and the cause
            problems.append(f"{where}: {exc}")
            continue
        found[comp] = fmu_ports(md)
    if len(found) != len(fmus):
        return None
    return KnownPorts(ship=found["ship"], controller=found["controller"])
