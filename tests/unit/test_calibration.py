"""The full-scale plant uses the calibration result on file, and the gain rule is the stated one."""

from __future__ import annotations

import json
import math
from pathlib import Path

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
