"""`mtaps bound` end to end on the real linear plant: bad input exits 2 with one clear line; a
coarse run writes bound.json with what the tables need."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from orchestrator.control.bound import BoundError, LPSettings, compute_bound
from tests.conftest import run_mtaps

RIG_ASPD = "scenarios/paper/table5_condition_1_with.toml"
RIG_HOOK = "scenarios/paper/table4_condition_1_with.toml"
COARSE = LPSettings(control_dt=1.0, grid_dt=0.1)


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("hook.no_such=1", "unknown key"),
        ("hook.tagline_drop=abc", "must be a number"),
        ("hook.tagline_drop=0.5", "tagline_drop must be in"),
        ("band_scale=-1", "must be >= 0"),
        ("ship.preset=storm", "ship.preset"),
        ("ship.roll_period=8.48528137423857", "incommensurate"),
        ("ship.preset=calm", "calm sea"),
        ("delta_1", "KEY=VALUE"),
    ],
)
def test_bad_input_exits_2_with_one_message(setting: str, message: str, fmu_dir: Path) -> None:
    res = run_mtaps("bound", RIG_ASPD, "--set", setting, "--fmus", fmu_dir, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert message in res.stderr
    assert "Traceback" not in res.stderr


def test_coarse_bound_writes_json(tmp_path: Path, fmu_dir: Path) -> None:
    res = run_mtaps(
        "bound",
        RIG_HOOK,
        "--reference",
        "linear",
        "--control-dt",
        "1.0",
        "--out",
        tmp_path,
        "--fmus",
        fmu_dir,
        "--format",
        "json",
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "bound.json").read_text())
    assert json.loads(res.stdout) == data
    assert set(data["angles"]) == {"theta1", "psi1"}  # a regular payload: the hook's angles
    assert data["period_s"] == pytest.approx(30.0)
    for e in data["angles"].values():
        assert 0.0 <= e["reduction"] <= 1.0
        assert e["bound_deg"] <= e["pretension_deg"] + 1e-9
    assert data["lp"]["status"] == "optimal"
    assert data["lp"]["form"] == "state-space"  # the real plant's LP: every grid point at once
    assert data["lp"]["rounds"] in (1, 2)
    for t in data["taglines"]:
        assert t["F_s_N"] - t["delta_N"] - 0.01 <= t["tension_min_N"]
        assert t["tension_max_N"] <= t["F_s_N"] + t["delta_N"] + 0.01


def test_zero_band_is_the_pretension_response_on_the_plant(fmu_dir: Path) -> None:
    r = compute_bound(
        RIG_ASPD, {"band_scale": 0}, reference="linear", settings=COARSE, fmu_dir=fmu_dir
    )
    for e in r.summary["angles"].values():
        assert e["bound_deg"] == pytest.approx(e["pretension_deg"], rel=1e-6, abs=1e-9)
        assert e["reduction"] == pytest.approx(e["pretension_reduction"], abs=1e-8)


def test_overrides_reach_the_plant_and_bands(fmu_dir: Path) -> None:
    base = compute_bound(RIG_HOOK, {}, reference="linear", settings=COARSE, fmu_dir=fmu_dir)
    wide = compute_bound(
        RIG_HOOK, {"band_scale": 2}, reference="linear", settings=COARSE, fmu_dir=fmu_dir
    )
    assert [t["delta_N"] for t in wide.summary["taglines"]] == pytest.approx(
        [2 * t["delta_N"] for t in base.summary["taglines"]]
    )
    assert wide.average_reduction >= base.average_reduction - 1e-6
    longer = compute_bound(
        RIG_HOOK, {"hoist.length": 1.5}, reference="linear", settings=COARSE, fmu_dir=fmu_dir
    )
    a, b = base.summary["angles"]["theta1"], longer.summary["angles"]["theta1"]
    assert not math.isclose(a["uncontrolled_linear_deg"], b["uncontrolled_linear_deg"])
    with pytest.raises(BoundError, match="unknown key"):
        compute_bound(RIG_HOOK, {"nonsense": 1}, settings=COARSE, fmu_dir=fmu_dir)


def test_max_offset_holds_the_means_at_a_cost(tmp_path: Path, fmu_dir: Path) -> None:
    """--max-offset-deg (the positioning requirement): the optimum's means of theta1 and psi1
    within +-X, reported in bound.json, and the bound no better than without it."""
    free = compute_bound(RIG_ASPD, {}, reference="linear", settings=COARSE, fmu_dir=fmu_dir)
    assert free.summary["offset_constraint"]["applied"] is False
    assert abs(free.summary["angles"]["theta1"]["mean_deg"]) > 0.5  # the pretensions' pull
    res = run_mtaps(
        "bound",
        RIG_ASPD,
        "--reference",
        "linear",
        "--control-dt",
        "1.0",
        "--max-offset-deg",
        "0.5",
        "--out",
        tmp_path,
        "--fmus",
        fmu_dir,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    assert "Positioning: the means of theta1 and psi1 held within +-0.5 deg" in res.stdout
    data = json.loads((tmp_path / "bound.json").read_text())
    oc = data["offset_constraint"]
    assert oc["applied"] is True and oc["max_offset_deg"] == 0.5
    for a in ("theta1", "psi1"):
        assert abs(oc[f"{a}_mean_deg"]) <= 0.5 + 1e-6
        assert oc[f"{a}_mean_deg"] == pytest.approx(data["angles"][a]["mean_deg"])
    assert data["average"]["reduction_linear"] <= free.summary["average"]["reduction_linear"] + 1e-6


def test_bad_max_offset_exits_2(fmu_dir: Path) -> None:
    res = run_mtaps("bound", RIG_ASPD, "--max-offset-deg", "nan", "--fmus", fmu_dir, timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "--max-offset-deg must be finite and >= 0" in res.stderr
    assert "Traceback" not in res.stderr
