"""ShipMotion follows its closed form exactly, with consistent derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

OUT = ["roll", "roll_dot", "roll_ddot", "pitch", "pitch_dot", "pitch_ddot"]


def analytic(t: float, a: float, period: float, phase: float) -> tuple[float, float, float]:
    w = 2.0 * math.pi / period
    return (
        a * math.sin(w * t + phase),
        a * w * math.cos(w * t + phase),
        -a * w * w * math.sin(w * t + phase),
    )


@pytest.mark.parametrize(
    "params",
    [
        {},  # defaults: sea state 4
        # rig condition 1: roll 4 sin(pi t / 3) deg, pitch 3 sin(pi t / 5) deg
        {
            "roll_amplitude": math.radians(4),
            "roll_period": 6.0,
            "pitch_amplitude": math.radians(3),
            "pitch_period": 10.0,
        },
        {
            "roll_amplitude": 0.2,
            "roll_period": 7.5,
            "roll_phase": 1.1,
            "pitch_amplitude": 0.05,
            "pitch_period": 3.3,
            "pitch_phase": -0.4,
        },
    ],
)
def test_outputs_equal_closed_form(ship_fmu, open_fmu, params):
    fmu = open_fmu(ship_fmu).initialize(params, t0=0.0)
    p = {
        "roll_amplitude": math.radians(6),
        "roll_period": 13.0,
        "roll_phase": 0.0,
        "pitch_amplitude": math.radians(1.5),
        "pitch_period": 6.0,
        "pitch_phase": 0.0,
    } | params
    h = 0.01
    worst = 0.0
    for k in range(3001):
        t = k * h
        if k:
            fmu.slave.doStep(currentCommunicationPoint=(k - 1) * h, communicationStepSize=h)
        got = fmu.get(*OUT)
        want = (
            *analytic(t, p["roll_amplitude"], p["roll_period"], p["roll_phase"]),
            *analytic(t, p["pitch_amplitude"], p["pitch_period"], p["pitch_phase"]),
        )
        worst = max(worst, float(np.max(np.abs(np.subtract(got, want)))))
    assert worst <= 1e-12


def test_derivatives_are_consistent(ship_fmu, open_fmu):
    """Central differences of the angle reproduce the rate, and of the rate the acceleration."""
    fmu = open_fmu(ship_fmu).initialize()
    h = 1e-4
    series = []
    for k in range(2001):
        if k:
            fmu.slave.doStep(currentCommunicationPoint=(k - 1) * h, communicationStepSize=h)
        series.append(fmu.get(*OUT))
    s = np.array(series)
    d_roll = (s[2:, 0] - s[:-2, 0]) / (2 * h)
    dd_roll = (s[2:, 1] - s[:-2, 1]) / (2 * h)
    assert np.max(np.abs(d_roll - s[1:-1, 1])) < 1e-8
    assert np.max(np.abs(dd_roll - s[1:-1, 2])) < 1e-8


def test_default_is_sea_state_4(ship_fmu, open_fmu):
    fmu = open_fmu(ship_fmu)
    defaults = {v.name: v.start for v in fmu.md.modelVariables if v.causality == "parameter"}
    assert float(defaults["roll_amplitude"]) == pytest.approx(math.radians(6))
    assert float(defaults["roll_period"]) == 13.0
    assert float(defaults["pitch_amplitude"]) == pytest.approx(math.radians(1.5))
    assert float(defaults["pitch_period"]) == 6.0


def test_start_time_is_respected(ship_fmu, open_fmu):
    fmu = open_fmu(ship_fmu).initialize(t0=2.5)
    want = analytic(2.5, math.radians(6), 13.0, 0.0)
    assert fmu.get("roll", "roll_dot", "roll_ddot") == pytest.approx(want, abs=1e-15)


def test_regular_heave_follows_its_closed_form(ship_fmu, open_fmu):
    """Heave: heave_amplitude/period/phase give a sin heave like roll and pitch; the other
    DOFs are untouched by it and the wave elevation stays 0 (no sea in regular mode)."""
    params = {"heave_amplitude": 0.8, "heave_period": 9.0, "heave_phase": 0.3}
    fmu = open_fmu(ship_fmu).initialize(params)
    h, worst = 0.05, 0.0
    for k in range(801):
        if k:
            fmu.slave.doStep(currentCommunicationPoint=(k - 1) * h, communicationStepSize=h)
        got = fmu.get("heave", "heave_dot", "heave_ddot", "roll", "wave_elevation")
        want = (*analytic(k * h, 0.8, 9.0, 0.3), analytic(k * h, math.radians(6), 13.0, 0.0)[0])
        worst = max(worst, float(np.max(np.abs(np.subtract(got[:4], want)))))
        assert got[4] == 0.0
    assert worst <= 1e-12


def test_default_has_no_heave(ship_fmu, open_fmu):
    fmu = open_fmu(ship_fmu).initialize()
    for k in range(100):
        fmu.slave.doStep(currentCommunicationPoint=k * 0.1, communicationStepSize=0.1)
        assert fmu.get("heave", "heave_dot", "heave_ddot", "wave_elevation") == [0.0] * 4


def test_the_masters_communication_point_is_the_time(ship_fmu, open_fmu):
    """FMI: the master's communication point is the truth. A jumped point (0.01 -> 0.5) and a
    repeated one give the closed form at t + h exactly, so the FMU's time follows the master
    and is never accumulated (`time += h` would be 0.49 s off after the jump and drift by one
    step on the repeat)."""
    period = 6.0
    fmu = open_fmu(ship_fmu).initialize(
        {"roll_amplitude": 0.1, "roll_period": period, "pitch_amplitude": 0.0}, t0=0.0
    )
    h = 0.01
    for t in (0.0, 0.5, 0.5, 2.25, 1.0):  # forward, jumped, repeated, jumped, backwards
        fmu.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        roll = fmu.get("roll")[0]
        assert roll == analytic(t + h, 0.1, period, 0.0)[0], t
