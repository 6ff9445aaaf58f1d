"""The shared core's FMI contract in both builds (FMI 2.0 and 3.0 layers): the master's
communication point is the FMU's time, the value references end where the description
ends, and a restored FMU state continues exactly like the original.

Each test names the C mutant of tests/fmus/c_mutants.py it was written to kill.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2LastSuccessfulTime

from tests.fmus.test_fmi3 import Slave

PERIOD, AMP = 6.0, 0.1
SHIP = {"roll_amplitude": AMP, "roll_period": PERIOD, "pitch_amplitude": 0.0}
# forward, jumped, repeated, jumped, backwards (FMI: the master's point is the truth)
POINTS = (0.0, 0.5, 0.5, 2.25, 1.0)


def roll_at(t: float) -> float:
    return AMP * math.sin(2.0 * math.pi / PERIOD * t)


@pytest.fixture(params=["2.0", "3.0"])
def ship(request, fmu_dir, fmu3_dir):
    """ShipMotion through the FMI 2.0 or the FMI 3.0 layer."""
    folder = fmu_dir if request.param == "2.0" else fmu3_dir
    s = Slave(folder / "ShipMotion.fmu").initialize(SHIP)
    yield s
    s.close()


def _roll(s: Slave) -> float:
    vr = [s.vars["roll"].valueReference]
    return (s.slave.getFloat64 if s.v3 else s.slave.getReal)(vr)[0]


def test_each_step_ends_at_the_masters_point_plus_h(ship):
    """Kills core_time_accumulates, fmi2_step_ignores_point, fmi3_step_ignores_point: after
    doStep(t, h) the closed form is evaluated at t + h exactly, whatever the previous point."""
    h = 0.01
    for t in POINTS:
        ship.step(t, h)
        assert _roll(ship) == roll_at(t + h), t


def test_fmi3_time_variable_and_last_successful_time_follow_the_point(fmu3_dir):
    """Kills fmi3_time_variable: FMI 3.0's independent variable `time` and doStep's
    lastSuccessfulTime are the end of the step the master asked for."""
    s = Slave(fmu3_dir / "ShipMotion.fmu").instantiate()
    try:
        s.slave.enterInitializationMode(startTime=0.0, stopTime=100.0)
        s.slave.exitInitializationMode()
        vr = s.vars["time"].valueReference
        for t in POINTS:
            flags = s.slave.doStep(t, 0.25)
            assert flags[-1] == t + 0.25
            assert s.slave.getFloat64([vr]) == [t + 0.25]
    finally:
        s.close()


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_start_time_is_respected_in_both_layers(fmu_dir, fmu3_dir, version):
    """Kills core_start_time_ignored: before any step the outputs are at the start time."""
    folder = fmu_dir if version == "2.0" else fmu3_dir
    s = Slave(folder / "ShipMotion.fmu").instantiate()
    try:
        if s.v3:
            s.slave.enterInitializationMode(startTime=2.5)
        else:
            s.slave.setupExperiment(startTime=2.5)
            s.slave.enterInitializationMode()
        s.set(SHIP)
        s.slave.exitInitializationMode()
        assert _roll(s) == roll_at(2.5)
    finally:
        s.close()


@pytest.mark.parametrize("model", ["ShipMotion", "MtapsController"])
def test_value_reference_one_past_the_last_is_refused(fmu_dir, open_fmu, model):
    """Value references are 0..N-1 (N variables in the description); N itself is unknown
    for get and set. (Not a catalogue kill: check_vr accepting N would read past the
    variable table, which these builds happen to refuse anyway; see c_mutants.py.)"""
    fmu = open_fmu(fmu_dir / f"{model}.fmu").initialize()
    n = len(fmu.md.modelVariables)
    assert max(v.valueReference for v in fmu.md.modelVariables) == n - 1
    with pytest.raises(FMICallException):
        fmu.slave.getReal([n])
    assert f"unknown value reference {n}" in fmu.messages()
    with pytest.raises(FMICallException):
        fmu.slave.setReal([n], [1.0])


def test_get_and_set_address_the_variable_asked_for(fmu_dir, open_fmu):
    """Kills core_get_real_vr_plus_one / core_set_real_vr_plus_one / core_get_integer_...:
    every tunable parameter reads back what was set, by its own value reference, and the
    neighbours keep theirs."""
    fmu = open_fmu(fmu_dir / "MtapsController.fmu").initialize()
    names = ["K", "B", "nftsmc_k", "nftsmc_eta", "transfer_s"]
    values = [11.0, 22.0, 33.0, 4.5, 0.75]
    fmu.set(**dict(zip(names, values, strict=True)))
    assert fmu.get(*names) == values
    fmu.set(mode=2)
    assert fmu.get("mode", "fault") == [2, 0]


def test_a_value_reference_names_a_variable_of_one_type(fmu_dir, open_fmu):
    """Kills core_vr_type_unchecked: FMI 2.0 addresses a variable by its reference and its
    type together. fmi2GetReal/SetReal of the Integer `mode`, fmi2GetInteger/SetInteger of the
    Real `K`, are refused (an error with a log line naming the variable and the type asked for,
    nothing written), not reads of an unused slot."""
    fmu = open_fmu(fmu_dir / "MtapsController.fmu").initialize({"mode": 2, "K": 7.0})
    mode, k = fmu.vr["mode"], fmu.vr["K"]
    for call, args, message in (
        (
            fmu.slave.getReal,
            ([mode],),
            f"fmi2GetReal: value reference {mode} (mode) is not of type Real",
        ),
        (
            fmu.slave.setReal,
            ([mode], [1.0]),
            f"fmi2SetReal: value reference {mode} (mode) is not of type Real",
        ),
        (
            fmu.slave.getInteger,
            ([k],),
            f"fmi2GetInteger: value reference {k} (K) is not of type Integer",
        ),
        (
            fmu.slave.setInteger,
            ([k], [1]),
            f"fmi2SetInteger: value reference {k} (K) is not of type Integer",
        ),
    ):
        with pytest.raises(FMICallException):
            call(*args)
        assert message in fmu.messages(), call
    assert fmu.get("mode", "K") == [2, 7.0]  # nothing written


@pytest.mark.parametrize(
    "name,lo,hi",
    [("transfer_s", 0.0, 10.0), ("luff", -math.pi / 2, math.pi / 2), ("mode", 0, 2)],
)
def test_a_parameter_range_includes_both_ends(fmu_dir, open_fmu, name, lo, hi):
    """Kills core_min_exclusive, core_max_exclusive, core_refused_value_written:
    variables.toml's min and max are inclusive (FMI: min <= value <= max), so a parameter
    may be set to exactly either end; the next representable value outside is refused and
    the parameter keeps the value it had."""
    fmu = open_fmu(fmu_dir / "MtapsController.fmu").instantiate()
    fmu.slave.setupExperiment(startTime=0.0)
    fmu.slave.enterInitializationMode()  # luff is fixed: settable until initialization ends
    integer = isinstance(lo, int)
    for edge in (lo, hi):
        fmu.set(**{name: edge})
        assert fmu.get(name) == [edge]
    fmu.set(**{name: (lo + hi) / 2 if not integer else 1})
    kept = fmu.get(name)
    below = lo - 1 if integer else float(np.nextafter(lo, -math.inf))
    above = hi + 1 if integer else float(np.nextafter(hi, math.inf))
    for outside in (below, above):
        with pytest.raises(FMICallException):
            fmu.set(**{name: outside})
        assert f"parameter '{name}'" in fmu.messages()
        assert fmu.get(name) == kept


# ---- FMU state: every variable restored -------------------------------------------------

CMD = [f"tension_cmd_{j}" for j in range(1, 5)]
GOOD = {
    "hoist_length": 1.2,
    "theta1": 0.02,
    "theta1_dot": 0.005,  # tagline 4 active: last_cmd[4] away from F_s_4, inside its band
    "psi1_dot": -0.005,  # tagline 3 active
    **{f"tension_meas_{j}": 28.0 for j in range(1, 5)},
}


def _continue(fmu, k0: int, h: float) -> list[list[float]]:
    """A fault at step k0 (its ramp starts from last_cmd), then 4 more steps."""
    out = []
    fmu.set(theta1=math.nan)
    for k in range(k0, k0 + 5):
        fmu.slave.doStep(k * h, h)
        out.append(fmu.get(*CMD))
    fmu.set(**GOOD)
    return out


@pytest.mark.parametrize("how", ["set", "deserialize"])
def test_a_restored_controller_state_continues_like_the_original(fmu_dir, open_fmu, how):
    """Kills core_restore_omits_last_variable, core_restore_omits_time,
    core_deserialize_drops_time: the transfer ramp started after a restore begins at the
    restored last_cmd (every variable of the state counts), and the time is the saved one."""
    h = 1.0 / 64.0
    fmu = open_fmu(fmu_dir / "MtapsController.fmu").initialize({"transfer_s": 8 * h})
    fmu.set(**GOOD)
    for k in range(10):
        fmu.slave.doStep(k * h, h)
    law = fmu.get(*CMD)
    assert 30.0 < law[3] < 45.0 and 25.0 < law[2] < 37.0
    state = fmu.slave.getFMUState()
    blob = fmu.slave.serializeFMUState(state)
    first = _continue(fmu, 10, h)
    # elsewhere: different commands everywhere (psi and theta rates reversed), many steps
    fmu.set(theta1_dot=-0.3, psi1_dot=0.2)  # elsewhere
    for k in range(15, 40):
        fmu.slave.doStep(k * h, h)
    assert fmu.get(*CMD) != law
    if how == "set":
        fmu.slave.setFMUState(state)
    else:
        restored = fmu.slave.deserializeFMUState(blob)
        fmu.slave.setFMUState(restored)
        fmu.slave.freeFMUState(restored)
    assert fmu.get(*CMD) == law
    assert fmu.slave.getRealStatus(fmi2LastSuccessfulTime) == 10 * h  # the saved time
    assert _continue(fmu, 10, h) == first
    fmu.slave.freeFMUState(state)
