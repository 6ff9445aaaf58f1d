"""Sweeps on a real Dask LocalCluster with 2 worker processes."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from orchestrator.sweep import SweepError, apply_point, load_sweep, run_sweep

BASE = """
name = "base"
[time]
stop = 3.0
step = 0.01
[plant]
config = "rig"
payload = "regular"
suspension = "hook"
[ship]
preset = "rig_condition_1"
[controller]
mode = "tension_law"
"""

SWEEP = """
name = "four"
base = "base.toml"
[grid]
"controller.params.B" = [0.0, 60.0]
[[points]]
"controller.params.B" = 20.0
[[points]]
"plant.params.hoist.length" = -1.0
[plot]
x = "controller.params.B"
y = "angles_deg.psi1.amplitude"
"""


def test_four_point_sweep_with_one_failure(tmp_path, fmu_dir):
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "four.toml").write_text(SWEEP)
    sweep = load_sweep(tmp_path / "four.toml")
    assert len(sweep.points) == 4
    rows = run_sweep(sweep, tmp_path / "out", fmu_dir, workers=2, show_progress=False)
    table = pd.read_csv(tmp_path / "out" / "sweep.csv", keep_default_na=False)
    assert len(table) == 4 and [r["point"] for r in rows] == [0, 1, 2, 3]
    ok = [r for r in rows if not r["error"]]
    assert len(ok) == 3  # the bad point did not stop the others
    bad = rows[3]
    assert "hoist.length must be a finite number > 0" in bad["error"]
    assert math.isnan(bad["angles_deg.psi1.amplitude"])
    amp = {r["controller.params.B"]: r["angles_deg.psi1.amplitude"] for r in ok}
    assert len(set(amp.values())) == 3  # the parameter reached the runs
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 5_000


def test_apply_point_sets_dotted_paths_and_override_names():
    raw = {"plant": {"config": "rig"}, "controller": {}}
    out = apply_point(
        raw,
        {
            "plant.params.hoist.length": 2.0,
            "controller.params.K": 5.0,
            "plant.initial.theta2_deg": 15.0,
            "ship.preset": "sea_state_4",
        },
    )
    assert out["plant"]["params"] == {"hoist.length": 2.0}
    assert out["controller"]["params"] == {"K": 5.0}
    assert out["plant"]["initial"] == {"theta2_deg": 15.0}
    assert out["ship"] == {"preset": "sea_state_4"} and raw == {
        "plant": {"config": "rig"},
        "controller": {},
    }


def test_bad_sweep_file_names_the_problems(tmp_path):
    (tmp_path / "s.toml").write_text("colour = 1\n[grid]\nx = []\n")
    with pytest.raises(SweepError) as err:
        load_sweep(tmp_path / "s.toml")
    text = str(err.value)
    assert "colour: unknown key" in text and "base: required" in text
    assert "grid: must be a table of non-empty lists" in text


def test_sweep_cli_on_an_existing_scheduler(tmp_path, fmu_dir):
    """--scheduler sends the runs to a cluster someone else started (here: this test)."""
    from distributed import LocalCluster

    from tests.conftest import run_mtaps

    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "two.toml").write_text(
        'name = "two"\nbase = "base.toml"\n[grid]\n"controller.params.B" = [0.0, 60.0]\n'
    )
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        proc = run_mtaps(
            "sweep",
            tmp_path / "two.toml",
            "--out",
            tmp_path / "out",
            "--scheduler",
            cluster.scheduler_address,
            "--fmus",
            fmu_dir,
            timeout=300,
        )
    assert proc.returncode == 0, proc.stderr
    assert "2 of 2 points ran" in proc.stdout
    table = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert len(table) == 2 and table["angles_deg.psi1.amplitude"].notna().all()
