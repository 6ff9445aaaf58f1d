"""The full-scale plant uses the calibration result on file, and the gain rule is the stated one."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from exudyn_model.configs import CALIBRATED, DEG, full_scale
from orchestrator.system import LINEAR_SWING_RAD, default_controller_params, design_gains

REPO = Path(__file__).resolve().parents[2]


def test_configs_use_the_calibration_on_file():
    result = json.loads((REPO / "scenarios" / "calibration.json").read_text())
    for key, value in CALIBRATED.items():
        assert result[key] == value, key
    p = full_scale("aspd", "sbp")
    assert p.geometry.slew == result["slew_deg"] * DEG
    assert p.geometry.base_offset == (0.0, 0.0, result["foot_height_m"])
    assert p.hoist.length == result["hoist_length_m"]
    assert p.payload.length == result["beam_length_m"]


def test_calibration_file_is_fitted_to_uncontrolled_cells_only():
    result = json.loads((REPO / "scenarios" / "calibration.json").read_text())
    paper = {
        "ss4.theta1": 6.52, "ss4.psi1": 2.8, "ss4.theta2": 7.59, "ss4.psi2": 3.3,
        "ss5.theta1": 9.7, "ss5.psi1": 4.3, "ss5.theta2": 10.4, "ss5.psi2": 5.9,
    }  # fmt: skip  # Table 2, "without" column
    assert {k: v["paper_deg"] for k, v in result["cells"].items()} == paper
    cost = sum(math.log(v["ours_deg"] / v["paper_deg"]) ** 2 for v in result["cells"].values())
    assert math.isclose(cost / 8, result["final_cost"], rel_tol=0.01)


def test_gain_rule_saturates_the_band_at_half_a_degree_of_swing():
    K, B = design_gains(delta_min=12.0, hoist_length=1.2, gravity=9.81)
    assert K == 0.0
    omega_n = math.sqrt(9.81 / 1.2)
    assert math.isclose(B * omega_n * LINEAR_SWING_RAD, 12.0)  # damper force at 0.5 deg = delta


def test_default_controller_params_apply_the_rule_with_the_plants_own_band():
    p = full_scale("aspd", "sbp")
    c = default_controller_params(p)
    delta_min = min(c[f"delta_{j}"] for j in range(1, 5))
    assert (c["K"], c["B"]) == design_gains(delta_min, p.hoist.length, p.gravity)


def test_controller_fmu_defaults_are_the_rule_for_the_rig():
    """The gateway deploys the FMU with its own defaults: they must be the rig's rule gains."""
    import tomllib

    spec = tomllib.loads((REPO / "fmus" / "controller" / "variables.toml").read_text())
    start = {v["name"]: v.get("start") for v in spec["variables"]}
    K, B = design_gains(12.0, 1.2, 9.81)
    assert start["K"] == K and abs(start["B"] - B) < 0.01


def test_gain_rule_follows_a_scenarios_narrower_band():
    from exudyn_model.configs import rig
    from orchestrator.system import controller_params

    p = rig("aspd", "sbp")
    narrow = controller_params(p, {f"delta_{j}": 6.0 for j in range(1, 5)})
    assert (narrow["K"], narrow["B"]) == design_gains(6.0, p.hoist.length, p.gravity)
    explicit = controller_params(p, {"delta_1": 6.0, "B": 100.0})
    assert explicit["B"] == 100.0  # an explicit gain is kept


def load_calibrate():
    """scenarios/calibrate.py as a module (scenarios/ is not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("calibrate", REPO / "scenarios" / "calibrate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def without(d: dict, *keys: str) -> dict:
    return {k: v for k, v in d.items() if k not in keys}


def test_the_search_reproduces_on_its_reduced_grid(fmu_dir, tmp_path):
    """calibrate.py's search (grid, cost, Nelder-Mead, the scenario overrides) rerun on its
    REDUCED grid (10-s runs), in this process, against what `calibrate.py --reduced` stored
    through a Dask cluster: every point it evaluated in order (the grid, then each simplex
    and trial point) with its cost, the fitted values and cost. The runs are bit-reproducible
    here, so 1e-6 relative leaves room only for another machine's libm; a change to the
    search moves a cost or a trial point by far more. Regenerate the file (only when the
    search or the plant is meant to change) with `python scenarios/calibrate.py --reduced`."""
    cal = load_calibrate()
    stored = json.loads(cal.REDUCED_OUT.read_text())
    assert stored["reduced"] == cal.REDUCED, "REDUCED changed: run calibrate.py --reduced"
    ev = cal.Evaluator(0, fmu_dir, tmp_path, cal.REDUCED["run"])
    grid = cal.grid_points(cal.REDUCED["grid"], cal.REDUCED["slews_deg"])
    found = cal.search(ev, grid, cal.REDUCED["iterations"])

    # the search's own rules, whatever is on file
    costs = [g["cost"] for g in found["grid"]]
    assert found["grid_best"]["cost"] == min(costs) < costs[0]  # stage 1 takes the minimum
    assert found["cost"] == min(t["cost"] for t in found["trials"])  # stage 2 keeps the best
    assert found["cost"] < found["grid_best"]["cost"]  # and improved on the grid
    # ... and where it lands: the full calibration on file (120-s runs, 36 points, 15
    # iterations) has the same grid best and a fit within one step of its grid (10 m, 3 m,
    # 6 m) of the reduced one's (measured 1.7 m, 0 m, 0.4 m)
    full = json.loads((REPO / "scenarios" / "calibration.json").read_text())
    assert without(found["grid_best"], "cost") == without(full["grid_best"], "cost")
    assert found["slew_deg"] == full["slew_deg"]
    for name, (_, values, _, _) in cal.PARAMS.items():
        step = min(b - a for a, b in itertools.pairwise(values))
        assert abs(found["values"][name] - full[name]) < step, (name, found["values"], full)

    # the stored run of the same search, point by point
    assert found["evaluations"] == stored["evaluations"] == len(ev.history)
    for got, want in zip(found["trials"], stored["trials"], strict=True):
        assert got["errors"] == want["errors"] == [], got
        point = without(got, "cost", "errors")
        assert point == pytest.approx(without(want, "cost", "errors"), rel=0, abs=1e-9)
        assert got["cost"] == pytest.approx(want["cost"], rel=1e-6), (got, want)
    assert [without(g, "cost") for g in found["grid"]] == [
        without(g, "cost") for g in stored["grid"]
    ]
    assert costs == pytest.approx([g["cost"] for g in stored["grid"]], rel=1e-6)
    assert found["slew_deg"] == stored["slew_deg"]
    assert found["values"] == pytest.approx(stored["values"], rel=0, abs=1e-9)
    assert found["cost"] == pytest.approx(stored["cost"], rel=1e-6)
    assert found["amplitudes_deg"] == pytest.approx(stored["amplitudes_deg"], rel=1e-6)
