"""The Component protocol every co-simulated part implements (design.md section 3).

The master never knows what kind of component it drives: an FMU, the Exudyn crane or a
sensor stage all expose named ports and one `do_step`. Signals are named `component.port`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable


@dataclass(frozen=True)
class Port:
    name: str
    unit: str = ""
    start: float | None = None
    description: str = ""


class StepError(RuntimeError):
    """A component could not advance: names the component, the time and the cause."""

    def __init__(self, component: str, t: float, cause: str) -> None:
        super().__init__(f"{component}: step at t = {t:.6g} s failed: {cause}")
        self.component = component
        self.t = t
        self.cause = cause


@runtime_checkable
class Component(Protocol):
    name: str
    inputs: Mapping[str, Port]
    outputs: Mapping[str, Port]

    def setup(self, t0: float, params: Mapping[str, float]) -> None: ...

    def set_inputs(self, values: Mapping[str, float]) -> None: ...

    def do_step(self, t: float, h: float) -> None: ...

    def get_outputs(self) -> dict[str, float]: ...

    def terminate(self) -> None: ...
