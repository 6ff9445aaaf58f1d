"""`mtaps tables --bound`: the bound column beside the paper's and the positioner's, on Table 4
condition 1 (the fast case: a regular payload on the hook, 30 s common ship period)."""

from __future__ import annotations

import json
import math

from tests.conftest import REPO, run_mtaps

CASE = "rig_condition_1_regular_payload"


def test_bound_column_is_never_below_a_measured_controlled_run(tmp_path, fmu_dir):
    paper = tmp_path / "scenarios" / "paper"
    paper.mkdir(parents=True)
    (tmp_path / "scenarios" / "designs").symlink_to(REPO / "scenarios" / "designs")
    for column in ("without", "with", "positioning"):
        name = f"table4_condition_1_{column}.toml"
        (paper / name).symlink_to(REPO / "scenarios" / "paper" / name)
    proc = run_mtaps(
        "tables", "--scenarios", paper, "--out", tmp_path / "out", "--fmus", fmu_dir,
        "--bound", "--format", "json", "--workers", "1",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    cases = {c["column"]: c for c in json.loads(proc.stdout)["cases"] if c["case"] == CASE}
    assert {"mtaps", "positioning", "bound"} <= set(cases)
    bound = cases["bound"]["average"]["ours_pct"]
    assert math.isfinite(bound) and bound <= 100.0 + 1e-6
    for column in ("mtaps", "positioning"):  # Eq. 51 and the positioner, measured on Exudyn
        measured = cases[column]["average"]["ours_pct"]
        assert measured < bound, (column, measured, bound)  # the bound is on the average
