"""The Component protocol every co-simulated part implements (design.md section 3).

The master never knows what kind of component it drives: an FMU, the Exudyn crane or a
sensor stage all expose named ports and one `do_step`. Signals are named `component.port`.

`Component` is everything the master calls. A component that keeps its port values in
stores the master may copy between directly (the FMUs' ctypes arrays, the crane's port
dictionaries) is also a `BufferedComponent`; the master then compiles its connections into
direct copies. Both component kinds behave the same when misused: `do_step`, `get_outputs`,
`set_parameter` and the buffer methods before `setup` raise
`StepError(name, t, "<method> before setup")` (t is nan where the call has no time);
`set_inputs` before `setup` is allowed (the values apply at set-up).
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

    def set_parameter(self, name: str, value: float) -> None:
        """Change a tunable parameter between steps (a scenario event); raises if the
        component has no such parameter or refuses the value."""
        ...

    def terminate(self) -> None: ...


@runtime_checkable
class BufferedComponent(Component, Protocol):
    """A component whose port values live in stores the master may copy between directly:
    each port's (store, index), valid after `setup` (outputs: after every `do_step`)."""

    def input_buffers(self) -> dict[str, tuple[object, object]]: ...

    def output_buffers(self) -> dict[str, tuple[object, object]]: ...
