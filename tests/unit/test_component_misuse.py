"""Both component kinds behave the same when misused (orchestrator/component.py): before
`setup`, do_step, get_outputs, set_parameter and the buffer methods raise
StepError(name, t, "<method> before setup") (t nan where the call has no time); set_inputs
before setup is allowed (the values apply at set-up)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import rig
from orchestrator.component import BufferedComponent, Component, StepError
from orchestrator.fmu import FmuComponent


@pytest.fixture(params=["crane", "ship", "controller"])
def fresh(request: pytest.FixtureRequest) -> Iterator[Component]:
    """A component of each kind, constructed but not set up."""
    if request.param == "crane":
        comp: Component = ExudynCrane(rig("hook", "regular"), name="crane")
    else:
        path: Path = request.getfixturevalue(f"{request.param}_fmu")
        comp = FmuComponent(path, request.param)
    try:
        yield comp
    finally:
        comp.terminate()


def _cause(call: Callable[[], object]) -> StepError:
    with pytest.raises(StepError) as info:
        call()
    return info.value


def test_both_kinds_implement_the_protocol(fresh: Component) -> None:
    assert isinstance(fresh, Component)
    assert isinstance(fresh, BufferedComponent)


def test_do_step_before_setup(fresh: Component) -> None:
    err = _cause(lambda: fresh.do_step(1.5, 0.01))
    assert (err.component, err.t, err.cause) == (fresh.name, 1.5, "do_step before setup")


@pytest.mark.parametrize("method", ["get_outputs", "input_buffers", "output_buffers"])
def test_queries_before_setup(fresh: Component, method: str) -> None:
    err = _cause(getattr(fresh, method))
    assert err.component == fresh.name
    assert math.isnan(err.t)
    assert err.cause == f"{method} before setup"


def test_set_inputs_before_setup_is_allowed(fresh: Component) -> None:
    fresh.set_inputs({name: 0.0 for name in list(fresh.inputs)[:1]})  # the ship has none


def test_unknown_input_refused_the_same_way(fresh: Component) -> None:
    with pytest.raises(KeyError, match="no input 'no_such_input'"):
        fresh.set_inputs({"no_such_input": 0.0})


def test_set_parameter_before_setup() -> None:
    """The crane has no tunable parameter: every name is refused, before and after setup;
    an FMU refuses a known parameter before setup with the common StepError."""
    crane = ExudynCrane(rig("hook", "regular"))
    with pytest.raises(KeyError, match="no tunable parameter 'x'"):
        crane.set_parameter("x", 1.0)


def test_fmu_set_parameter_before_setup(controller_fmu: Path) -> None:
    fmu = FmuComponent(controller_fmu, "controller")
    try:
        name = next(iter(fmu.parameters))
        err = _cause(lambda: fmu.set_parameter(name, 0.0))
        assert (err.component, err.cause) == ("controller", "set_parameter before setup")
        assert math.isnan(err.t)
    finally:
        fmu.terminate()


def test_after_terminate_the_crane_is_not_set_up() -> None:
    crane = ExudynCrane(rig("hook", "regular"))
    crane.setup(0.0, {"taglines": 0})
    crane.do_step(0.0, 0.01)
    assert set(crane.get_outputs()) >= set(crane.outputs)
    crane.terminate()
    assert _cause(lambda: crane.do_step(0.01, 0.01)).cause == "do_step before setup"
    assert _cause(crane.get_outputs).cause == "get_outputs before setup"
