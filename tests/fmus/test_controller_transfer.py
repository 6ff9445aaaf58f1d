"""Bumpless transfer in closed loop: the NaN-burst kick is gone, and validate's gate sees it.

On the Exudyn rig model (gateway/validation/closed_loop.py, as `mtaps validate` runs it), a
0.5 s NaN burst on the hook encoder at a bad moment, once with the transfer ramp off
(transfer_s = 0: the commands step into and out of the safe state, the behaviour before issue
11) and once with the FMU's default transfer_s. The step kicks the swing above the
uncontrolled one over the evaluation window (measured: MtapsController 1.30 x, condition 2
with the beam, burst at 20 s; MtapsPositioner 1.17 x, burst at 14 s) and the rig file's
max_transient_swing_ratio refuses it; the ramp keeps it under the gate (0.82 x, 0.79 x).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from gateway.validation.closed_loop import RunSpec, nan_burst_events, robust_problems, simulate
from gateway.validation.rigfile import DEFAULT_RIG, load_rig


def _burst_runs(fmu: Path, model: str, start_s: float, transfer_s: float | None):
    rig = load_rig(DEFAULT_RIG).for_model(model)
    assert rig.max_transient_swing_ratio == 1.0
    params = dict(rig.controller_params)
    if transfer_s is not None:
        params["transfer_s"] = transfer_s
    burst = dataclasses.replace(rig.nan_burst, start_s=start_s)
    rig = dataclasses.replace(rig, controller_params=params, nan_burst=burst)
    case = next(c for c in rig.cases if c.condition == "rig_condition_2" and c.payload == "sbp")
    events = nan_burst_events(burst)
    off = simulate(RunSpec(f"{case.slug}/off", case, False), rig, fmu, fmu.parent)
    on = simulate(
        RunSpec(f"{case.slug}/nan_burst", case, True, events=events), rig, fmu, fmu.parent
    )
    assert off.ok and on.ok, (off.error, on.error)
    return robust_problems(case, on, off, rig, burst=True, disturbance=burst)


@pytest.mark.parametrize("model,start_s", [("MtapsController", 20.0), ("MtapsPositioner", 14.0)])
def test_transfer_ramp_removes_the_kick_the_gate_refuses(fmu_dir, model, start_s):
    fmu = fmu_dir / f"{model}.fmu"
    stepped, figures = _burst_runs(fmu, model, start_s, transfer_s=0.0)
    assert figures["transient_swing_ratio"] > 1.0, figures
    assert any("max_transient_swing_ratio" in p for p in stepped), stepped
    ramped, figures = _burst_runs(fmu, model, start_s, transfer_s=None)  # the FMU's default
    assert figures["transient_swing_ratio"] <= 0.95, figures
    assert ramped == [], ramped
