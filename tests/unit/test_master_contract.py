"""The master's contract on toy components (orchestrator/master.py): the clock, the order of
set-up, stepping and observing, what a failure says (component, time, cause, written out in
full), events and outside inputs, and connections between buffered components (compiled into
direct copies) giving the same values as the named path."""

from __future__ import annotations

from collections.abc import Mapping

import pytest

from orchestrator.component import Port, StepError
from orchestrator.fmu_archive import FmuError
from orchestrator.master import (
    Connection,
    Event,
    EventError,
    Master,
    SetupError,
    split,
    whole_ns,
)
from orchestrator.sensors import SensorChannel, SensorSpec


class Toy:
    """Output x counts steps from x0 and y = 100 + x; inputs u and v are recorded each step.
    `fail` maps a method name to the exception it raises (do_step: from step `fail_at` on)."""

    def __init__(self, name: str, fail: Mapping[str, BaseException] | None = None) -> None:
        self.name = name
        self.inputs = {"u": Port("u", start=0.0), "v": Port("v", start=0.0)}
        self.outputs = {"x": Port("x"), "y": Port("y")}
        self.fail = dict(fail or {})
        self.fail_at = 0
        self.u = [0.0, 0.0]  # u, v
        self.x = [0.0]
        self.seen: list[tuple[float, float]] = []
        self.times: list[float] = []
        self.steps: list[float] = []
        self.params: dict[str, float] = {}
        self.set_inputs_calls: list[dict] = []

    def _maybe_fail(self, method: str) -> None:
        if method in self.fail:
            raise self.fail[method]

    def setup(self, t0: float, params) -> None:
        self._maybe_fail("setup")
        self.x[0] = float(params.get("x0", 0.0))

    def set_inputs(self, values) -> None:
        self.set_inputs_calls.append(dict(values))
        for i, port in enumerate(("u", "v")):
            if port in values:
                self.u[i] = values[port]

    def do_step(self, t: float, h: float) -> None:
        if len(self.times) >= self.fail_at:
            self._maybe_fail("do_step")
        self.seen.append((self.u[0], self.u[1]))
        self.times.append(t)
        self.steps.append(h)
        self.x[0] += 1.0

    def get_outputs(self) -> dict[str, float]:
        self._maybe_fail("get_outputs")
        return {"x": self.x[0], "y": 100.0 + self.x[0]}

    def set_parameter(self, name: str, value: float) -> None:
        self._maybe_fail("set_parameter")
        self.params[name] = value

    def terminate(self) -> None:
        pass


class BufferedToy(Toy):
    """A Toy whose inputs and output x live in lists the master may copy between (as an FMU's
    ctypes arrays); y has no buffer (it reaches others by name only)."""

    def input_buffers(self) -> dict[str, tuple[object, object]]:
        return {"u": (self.u, 0), "v": (self.u, 1)}

    def output_buffers(self) -> dict[str, tuple[object, object]]:
        return {"x": (self.x, 0)}


class Log:
    """An observer recording (k, t, a copy of the signals); raises from observation `fail_at`."""

    def __init__(self, fail_at: int | None = None) -> None:
        self.rows: list[tuple[int, float, dict[str, float]]] = []
        self.fail_at = fail_at

    def observe(self, k: int, t: float, signals: Mapping[str, float]) -> None:
        if self.fail_at is not None and len(self.rows) == self.fail_at:
            raise ZeroDivisionError("float division by zero")
        self.rows.append((k, t, dict(signals)))


def two(kind=Toy, kind_b=None, conns=(("a.x", "b.u"),), **kw) -> tuple[Master, Toy, Toy]:
    a, b = kind("a"), (kind_b or kind)("b")
    m = Master([a, b], [Connection(s, t) for s, t in conns], step=0.1, **kw)
    m.initialize({"a": {"x0": 10.0}})
    return m, a, b


# ---- the clock ---------------------------------------------------------------------------


def test_whole_nanoseconds_within_one_picosecond():
    assert whole_ns(0.01) == 10_000_000  # 0.01 * 1e9 is 10000000.000000002
    assert whole_ns(2.0) == 2_000_000_000
    assert whole_ns(1e-12) == 0  # exactly 1 ps from a whole nanosecond: taken as it
    assert whole_ns(2e-12) is None
    assert whole_ns(1.5e-9) is None
    assert whole_ns(1e-10 / 3) is None


def test_a_one_nanosecond_step_runs_on_the_nanosecond_clock():
    a = Toy("a")
    m = Master([a], [], step=1e-9)
    m.initialize({})
    m.run(10)
    assert a.times == [k / 1e9 for k in range(10)]
    assert a.times != [k * 1e-9 for k in range(10)]  # (3e-9 is not 3 * 1e-9)


def test_a_step_below_a_nanosecond_keeps_t0_plus_k_h():
    """1e-13 s rounds to 0 ns: no nanosecond clock can carry it."""
    a = Toy("a")
    m = Master([a], [], step=1e-13, t0=0.0)
    m.initialize({})
    m.run(5)
    assert a.times == [k * 1e-13 for k in range(5)]
    assert a.steps == [1e-13] * 5
    assert m.time == 5 * 1e-13


def test_a_non_nanosecond_step_of_more_than_a_nanosecond_keeps_t0_plus_k_h():
    a = Toy("a")
    m = Master([a], [], step=1.5e-9, t0=1.0)
    m.initialize({})
    m.run(3)
    assert a.times == [1.0, 1.0 + 1.5e-9, 1.0 + 2 * 1.5e-9]
    assert a.steps == [1.5e-9] * 3


def test_gauss_seidel_steps_every_component_at_the_same_time_and_step():
    m, a, b = two(algorithm="gauss-seidel", t0=2.0)
    m.run(3)
    assert a.times == b.times == [2.0, 2.1, 2.2]
    h_k = [(k + 1) * 100_000_000 / 1e9 - k * 100_000_000 / 1e9 for k in (20, 21, 22)]
    assert h_k[0] == 0.10000000000000009  # t_1 - t_0 = 2.1 - 2.0, not 0.1
    assert a.steps == b.steps == h_k
    assert b.seen == [(11.0, 0.0), (12.0, 0.0), (13.0, 0.0)]


def test_observers_see_k_and_t_from_the_initial_state_on():
    log = Log()
    m, _, _ = two(t0=1.0, observers=[log])
    m.run(2)
    assert [(k, t) for k, t, _ in log.rows] == [(0, 1.0), (1, 1.1), (2, 1.2)]
    assert [s["a.x"] for _, _, s in log.rows] == [10.0, 11.0, 12.0]
    assert [s["b.y"] for _, _, s in log.rows] == [100.0, 101.0, 102.0]


def test_an_empty_system_initialises_and_runs():
    m = Master([], [], step=0.5)
    m.initialize({})
    m.run(3)
    assert m.time == 1.5 and m.signals == {}


# ---- failures: component, time and cause ------------------------------------------------


def test_a_refused_setup_names_the_component_t0_and_the_cause_on_one_line():
    a, b = Toy("a"), Toy("b", fail={"setup": ValueError("gain must be\n   positive")})
    m = Master([a, b], [], step=0.1, t0=0.5)
    with pytest.raises(SetupError) as info:
        m.initialize({})
    err = info.value
    assert str(err) == "b: set-up at t = 0.5 s failed: ValueError: gain must be positive"
    assert (err.component, err.t, err.cause) == ("b", 0.5, "ValueError: gain must be positive")
    assert isinstance(err, StepError)


def test_a_setup_error_without_message_says_so():
    a = Toy("a", fail={"setup": RuntimeError()})
    with pytest.raises(SetupError) as info:
        Master([a], [], step=0.1).initialize({})
    assert str(info.value) == "a: set-up at t = 0 s failed: RuntimeError: (no message)"


def test_a_components_own_step_error_at_setup_is_not_wrapped_twice():
    a = Toy("a", fail={"setup": StepError("a", 0.0, "x0 out of range")})
    with pytest.raises(SetupError) as info:
        Master([a], [], step=0.1).initialize({})
    assert info.value.cause == "a: step at t = 0 s failed: x0 out of range"


def test_an_fmu_error_at_setup_passes_unchanged():
    exc = FmuError("ship: fmi2Instantiate failed")
    a = Toy("a", fail={"setup": exc})
    with pytest.raises(FmuError) as info:
        Master([a], [], step=0.1).initialize({})
    assert info.value is exc


def test_a_malformed_source_is_the_masters_setup_error():
    a, b = Toy("a"), Toy("b")
    m = Master([a, b], [Connection("nodot", "b.u")], step=0.1)
    with pytest.raises(SetupError) as info:
        m.initialize({})
    assert str(info.value) == (
        "master: set-up at t = 0 s failed: ValueError: signal 'nodot' is not of the form "
        "component.port"
    )


def test_an_observer_failing_on_the_initial_state_is_named():
    m = Master([Toy("a")], [], step=0.1, t0=3.0, observers=[Log(fail_at=0)])
    with pytest.raises(SetupError) as info:
        m.initialize({})
    assert str(info.value) == (
        "observer: set-up at t = 3 s failed: ZeroDivisionError: float division by zero"
    )


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_a_foreign_exception_in_a_step_names_the_component_and_its_time(algorithm):
    a, b = Toy("a"), Toy("b", fail={"do_step": ValueError("solver  diverged")})
    b.fail_at = 2
    m = Master([a, b], [Connection("a.x", "b.u")], step=0.1, algorithm=algorithm)
    m.initialize({})
    with pytest.raises(StepError) as info:
        m.run(5)
    err = info.value
    assert str(err) == "b: step at t = 0.2 s failed: ValueError: solver diverged"
    assert (err.component, err.t, err.cause) == ("b", 0.2, "ValueError: solver diverged")
    assert m.k == 2


def test_outputs_that_cannot_be_read_name_their_component():
    m, _, b = two(observers=[Log()])
    b.fail["get_outputs"] = OSError("fmi2GetReal failed")
    with pytest.raises(StepError) as info:
        m.step()
    assert str(info.value) == "b: step at t = 0 s failed: OSError: fmi2GetReal failed"


def test_an_observer_failing_after_a_step_is_named_with_that_steps_time():
    log = Log(fail_at=3)  # the initial state, then after steps 1 and 2; fails after step 3
    m, _, _ = two(observers=[log])
    with pytest.raises(StepError) as info:
        m.run(5)
    err = info.value
    assert str(err) == (
        "observer: step at t = 0.2 s failed: ZeroDivisionError: float division by zero"
    )
    assert (err.component, err.t) == ("observer", 0.2)
    assert m.k == 3  # the step itself was done


def test_a_refused_event_names_the_component_and_the_events_time():
    ev = [Event(0.2, "b.gain", -1.0)]
    a, b = Toy("a"), Toy("b", fail={"set_parameter": ValueError("gain = -1 is below 0")})
    m = Master([a, b], [], step=0.1, events=ev)
    m.initialize({})
    with pytest.raises(EventError) as info:
        m.run(5)
    err = info.value
    assert str(err) == "b: event at t = 0.2 s failed: ValueError: gain = -1 is below 0"
    assert (err.component, err.t, err.cause) == ("b", 0.2, "ValueError: gain = -1 is below 0")
    assert isinstance(err, StepError)
    assert m.k == 2 and b.times == [0.0, 0.1]  # the step the event belongs to is not taken


def test_an_event_for_an_unknown_component_is_an_event_error():
    m = Master([Toy("a")], [], step=0.1, events=[Event(0.0, "zz.gain", 1.0)])
    m.initialize({})
    with pytest.raises(EventError) as info:
        m.step()
    assert str(info.value) == "zz: event at t = 0 s failed: KeyError: 'zz'"


# ---- events and outside inputs ----------------------------------------------------------


def test_events_act_before_the_first_step_that_starts_at_or_after_their_time():
    ev = [
        Event(1.5, "b.before_t0", 1.0),
        Event(2.0, "b.at_t0", 1.0),
        Event(2.2, "b.on_a_step", 1.0),
        Event(2.25, "b.between", 1.0),
    ]
    m, _, b = two(t0=2.0, events=ev)
    seen = []
    for _ in range(4):
        m.step()
        seen.append(sorted(b.params))
    assert seen == [
        ["at_t0", "before_t0"],
        ["at_t0", "before_t0"],
        ["at_t0", "before_t0", "on_a_step"],
        ["at_t0", "before_t0", "between", "on_a_step"],
    ]


def test_releasing_an_input_that_was_never_overridden_is_harmless():
    m, _, b = two(events=[Event(0.1, "b.u", None, kind="input")])
    m.run(3)
    assert [u for u, _ in b.seen] == [10.0, 11.0, 12.0]


def test_set_input_drives_an_input_from_outside_until_set_again():
    m, _, b = two()
    m.step()
    m.set_input("b.u", 7)
    m.run(2)
    m.set_input("b.u", -2.5)
    m.step()
    assert [u for u, _ in b.seen] == [10.0, 7.0, 7.0, -2.5]
    assert all(type(u) is float for u, _ in b.seen)
    m.set_input("a.v", 1.0)  # another component's input: b is not touched
    m.step()
    assert b.seen[-1] == (-2.5, 0.0)


def test_set_input_refuses_a_port_that_is_no_input():
    m, _, _ = two()
    with pytest.raises(KeyError, match=r"b has no input 'x'"):
        m.set_input("b.x", 1.0)


def test_split_takes_the_component_up_to_the_first_dot():
    assert split("ship.roll") == ("ship", "roll")
    assert split("a.b.c") == ("a", "b.c")
    for bad in ("nodot", ".roll", "ship.", "."):
        with pytest.raises(ValueError, match=r"is not of the form component\.port"):
            split(bad)


# ---- buffered components: compiled connections ------------------------------------------


@pytest.mark.parametrize(
    ("algorithm", "expected"),
    [("jacobi", [10.0, 11.0, 12.0]), ("gauss-seidel", [11.0, 12.0, 13.0])],
)
def test_buffered_links_carry_the_same_values_as_named_ones(algorithm, expected):
    m, _, b = two(BufferedToy, algorithm=algorithm)
    m.run(3)
    assert [u for u, _ in b.seen] == expected
    named, _, nb = two(Toy, algorithm=algorithm)
    named.run(3)
    assert nb.seen == b.seen


def test_between_buffered_components_alone_signals_are_not_refreshed():
    """Nobody reads names: the values travel buffer to buffer; `signals` keeps the set-up's."""
    m, _, b = two(BufferedToy)
    calls = len(b.set_inputs_calls)
    at_setup = dict(m.signals)
    assert at_setup == {"a.x": 10.0, "a.y": 110.0, "b.x": 0.0, "b.y": 100.0}
    m.run(3)
    assert m.signals == at_setup
    assert [u for u, _ in b.seen] == [10.0, 11.0, 12.0]
    assert b.set_inputs_calls[calls:] == []  # the linked input is copied, never passed by name


def test_every_input_of_a_buffered_component_is_linked():
    m, _, b = two(BufferedToy, conns=(("a.x", "b.u"), ("a.x", "b.v")))
    m.run(2)
    assert b.seen == [(10.0, 10.0), (11.0, 11.0)]


def test_an_output_without_a_buffer_travels_by_name():
    m, _, b = two(BufferedToy, conns=(("a.y", "b.u"), ("a.x", "b.v")))
    m.run(2)
    assert b.seen == [(110.0, 10.0), (111.0, 11.0)]


@pytest.mark.parametrize(("kind_a", "kind_b"), [(BufferedToy, Toy), (Toy, BufferedToy)])
def test_a_buffered_and_a_plain_component_connect_by_name(kind_a, kind_b):
    m, _, b = two(kind_a, kind_b)
    m.run(3)
    assert [u for u, _ in b.seen] == [10.0, 11.0, 12.0]


def test_an_observer_sees_fresh_signals_of_buffered_components():
    log = Log()
    m, _, _ = two(BufferedToy, observers=[log])
    m.run(2)
    assert [(s["a.x"], s["b.x"]) for _, _, s in log.rows] == [(10.0, 0.0), (11.0, 1.0), (12.0, 2.0)]


def test_a_sensed_source_is_measured_even_between_buffered_components():
    ch = SensorChannel("a.x", SensorSpec(bias=0.25), seed=0)
    a, b = BufferedToy("a"), BufferedToy("b")
    m = Master([a, b], [Connection("a.x", "b.u")], step=0.1, sensors=[ch])
    m.initialize({"a": {"x0": 10.0}})
    m.run(3)
    assert [u for u, _ in b.seen] == [10.25, 11.25, 12.25]


def test_a_sensed_signal_nobody_reads_is_still_measured():
    ch = SensorChannel("b.x", SensorSpec(bias=0.5), seed=0)
    a, b = BufferedToy("a"), BufferedToy("b")
    m = Master([a, b], [Connection("a.x", "b.u")], step=0.1, sensors=[ch])
    m.initialize({})
    m.run(3)
    assert m.measured == {"b.x": 3.5}


class Growing(Toy):
    """Reports an extra output z from its second step on (an FMU's outputs read lazily)."""

    def get_outputs(self) -> dict[str, float]:
        out = super().get_outputs()
        if len(self.times) >= 2:
            out["z"] = -self.x[0]
        return out


def test_an_output_that_appears_later_gets_its_name():
    log = Log()
    g = Growing("g")
    m = Master([g], [], step=0.1, observers=[log])
    m.initialize({})
    m.run(3)
    assert m.signals == {"g.x": 3.0, "g.y": 103.0, "g.z": -3.0}
    assert "g.z" not in log.rows[1][2] and log.rows[2][2]["g.z"] == -2.0
