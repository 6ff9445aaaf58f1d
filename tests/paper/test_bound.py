"""`mtaps bound` on the paper's rig (slow): the issue's acceptance points.

The LP here uses command samples 0.4 s apart (the CLI's default is 0.2 s): a coarser basis is a
subset of the finer one, so its bound can only be lower, which keeps "never below a measured
run" a fair test; the figures against the feasibility study use the default basis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.control.bound import (
    LPSettings,
    case_angles,
    compute_bound,
    exudyn_uncontrolled,
)
from orchestrator.run import run_scenario
from orchestrator.scenario.reader import load_scenario

RIG_ASPD = "scenarios/paper/table5_condition_1_with.toml"
COARSE = LPSettings(control_dt=0.4)


def test_bound_is_never_below_the_measured_eq51_run(fmu_dir: Path, tmp_path: Path) -> None:
    sc = load_scenario(RIG_ASPD, fmu_dir)
    res = run_scenario(sc, tmp_path / "with", progress=False)
    assert res.error is None
    ref = exudyn_uncontrolled(sc)  # the same uncontrolled run the bound divides by
    measured = np.mean(
        [
            1 - np.radians(res.metrics["angles_deg"][a]["amplitude"]) / ref[a]
            for a in case_angles(sc.payload)
        ]
    )
    bound = compute_bound(sc, {}, settings=COARSE)
    print(
        f"rig cond. 1 ASPD: Eq. 51 measured {100 * measured:.1f} %, "
        f"bound {100 * bound.average_reduction:.1f} %"
    )
    assert bound.average_reduction >= measured


def test_rig_baseline_near_the_feasibility_study(fmu_dir: Path) -> None:
    """The issue's study: 78.1 % on rig cond. 1 (ASPD + beam). Ours: 78.1 % with the default
    0.2 s basis, 78.0 % with this 0.4 s one; Eq. 51 measured 34.8 %."""
    r = compute_bound(RIG_ASPD, {}, fmu_dir=fmu_dir, settings=COARSE)
    assert 100 * r.average_reduction == pytest.approx(78.1, abs=3.0)
    assert r.summary["lp"]["amplitude_rel_error"] < 0.01
    assert r.summary["lp"]["band_violation_N"] < 0.01 * 12.0


def test_tagline_drop_what_if_reaches_85_percent(fmu_dir: Path) -> None:
    """The issue's what-if: taglines attached 0.12 m below the pin: ~85 % average."""
    r = compute_bound(RIG_ASPD, {"hook.tagline_drop": 0.12}, fmu_dir=fmu_dir, settings=COARSE)
    assert 100 * r.average_reduction == pytest.approx(85.0, abs=4.0)
