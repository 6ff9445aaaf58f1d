"""`mtaps tables` on the paper scenarios present so far: Tables 4 and 5 (the rig). Tables 2
and 3 (full scale) wait for the plant calibration of issue 5.

Slow: runs each paper scenario for 120 s of simulated time on a 2-worker Dask LocalCluster.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import run_mtaps

REPO = Path(__file__).resolve().parents[2]
BANDS = [(15.0, 45.0), (13.0, 37.0), (13.0, 37.0), (15.0, 45.0)]  # rig, Eq. 52


@pytest.fixture(scope="module")
def tables(tmp_path_factory, fmu_dir):
    out = tmp_path_factory.mktemp("tables")
    proc = run_mtaps(
        "tables",
        "--format",
        "json",
        "--out",
        out,
        "--workers",
        "2",
        "--fmus",
        fmu_dir,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr
    return out, json.loads((out / "tables.json").read_text())


def test_every_rig_cell_has_a_scenario_that_produces_it(tables):
    _, table = tables
    assert len(table["cells"]) == 52  # every value of paper-tables.csv is listed
    rig = [c for c in table["cells"] if c["table"] in (4, 5)]
    assert len(rig) == 16
    for cell in rig:
        assert cell["scenario"] and math.isfinite(cell["ours_deg"]), cell


def test_control_reduces_every_angle(tables):
    _, table = tables
    for case in (c for c in table["cases"] if c["table"] in (4, 5)):
        for angle, v in case["angles"].items():
            assert v["ours_pct"] > 0, (case["case"], angle, v)


def test_no_tension_leaves_its_band(tables):
    out, _ = tables
    for ts_path in (out / "runs").glob("table[45]*/timeseries.csv"):
        ts = pd.read_csv(ts_path)
        for j, (lo, hi) in enumerate(BANDS, 1):
            cmd = ts[f"controller.tension_cmd_{j}"]
            assert cmd.between(lo, hi).all(), (ts_path.parent.name, j)
            if "without" not in ts_path.parent.name:
                meas = ts[f"crane.tension_meas_{j}"].iloc[1:]  # winches start at pretension
                assert meas.between(lo - 1e-9, hi + 1e-9).all(), (ts_path.parent.name, j)


def test_comparison_figures_are_written(tables):
    out, _ = tables
    for case in ("table4_rig_condition_1_regular_payload", "table5_rig_condition_1_sbp"):
        assert (out / case / "compare_angles.png").stat().st_size > 10_000
