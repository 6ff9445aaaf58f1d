"""Sensor dropouts (a reading stuck at its last value) in the sensor stage."""

from __future__ import annotations

import pytest

from orchestrator.master import Connection, Master
from orchestrator.sensors import SensorChannel, SensorSpec


def readings(spec: SensorSpec, values: list[float], seed: int = 0) -> list[float]:
    ch = SensorChannel("crane.theta1", spec, seed)
    return [ch.measure(v) for v in values]


def test_stuck_readings_repeat_the_last_reading_before_the_dropout():
    out = readings(SensorSpec(stuck_from=2, stuck_samples=3), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert out == [0.0, 1.0, 1.0, 1.0, 1.0, 5.0, 6.0]


def test_no_dropout_by_default_and_with_zero_samples():
    values = [0.5 * k for k in range(6)]
    assert readings(SensorSpec(), values) == values
    assert readings(SensorSpec(stuck_from=1, stuck_samples=0), values) == values


def test_dropout_from_the_first_reading_holds_that_reading():
    assert readings(SensorSpec(stuck_from=0, stuck_samples=2), [7.0, 8.0, 9.0]) == [7.0, 7.0, 9.0]


def test_noise_stream_after_a_dropout_is_unchanged():
    noisy = SensorSpec(noise_std=0.1)
    stuck = SensorSpec(noise_std=0.1, stuck_from=3, stuck_samples=4)
    values = [0.0] * 12
    a, b = readings(noisy, values, seed=5), readings(stuck, values, seed=5)
    assert b[:3] == a[:3]
    assert b[3:7] == [a[2]] * 4
    assert b[7:] == a[7:]


def test_dropout_holds_the_delayed_reading():
    spec = SensorSpec(delay_steps=1, stuck_from=3, stuck_samples=2)
    # delayed by one: 0, 0, 1, 2, 3, 4 ; readings 3 and 4 stuck at reading 2 (= 1.0)
    assert readings(spec, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]) == [0.0, 0.0, 1.0, 1.0, 1.0, 4.0]


def test_negative_counts_are_rejected():
    with pytest.raises(ValueError):
        SensorSpec(stuck_samples=-1)
    with pytest.raises(ValueError):
        SensorSpec(stuck_from=-2)


class Ramp:
    """Toy component: output x = 10 k after step k."""

    name = "a"
    inputs: dict = {}  # noqa: RUF012
    outputs: dict = {"x": None}  # noqa: RUF012

    def __init__(self) -> None:
        self.k = 0

    def setup(self, t0, params) -> None:
        self.k = 0

    def set_inputs(self, values) -> None:
        pass

    def do_step(self, t, h) -> None:
        self.k += 1

    def get_outputs(self) -> dict[str, float]:
        return {"x": 10.0 * self.k}

    def terminate(self) -> None:
        pass


class Sink:
    name = "b"
    inputs: dict = {"u": None}  # noqa: RUF012
    outputs: dict = {}  # noqa: RUF012

    def __init__(self) -> None:
        self.seen: list[float] = []
        self.u = 0.0

    def setup(self, t0, params) -> None:
        pass

    def set_inputs(self, values) -> None:
        self.u = values["u"]

    def do_step(self, t, h) -> None:
        self.seen.append(self.u)

    def get_outputs(self) -> dict[str, float]:
        return {}

    def terminate(self) -> None:
        pass


def test_reading_n_is_the_one_after_step_n_in_the_master():
    ch = SensorChannel("a.x", SensorSpec(stuck_from=2, stuck_samples=2), seed=0)
    a, b = Ramp(), Sink()
    m = Master([a, b], [Connection("a.x", "b.u")], step=0.1, sensors=[ch])
    m.initialize({})
    m.run(6)
    # readings after steps 0..5: 0, 10, [10, 10] stuck, 40, 50; b sees them one step later
    assert b.seen == [0.0, 10.0, 10.0, 10.0, 40.0, 50.0]
