"""`mtaps design-controller`: the deployed defaults are its output, bad input is exit 2, and the
design's own prediction (the linear model with the clamp) holds on the real chain.

The real chain is ShipMotion.fmu + the Exudyn crane + MtapsPositioner.fmu with the committed
rig design (scenarios/rig/condition_1_sbp_positioning.toml, 120 s, last 60 s).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator.control.design import matrices
from orchestrator.run import run_scenario
from orchestrator.scenario.reader import load_scenario
from tests.conftest import run_mtaps

REPO = Path(__file__).resolve().parents[2]
RIG = REPO / "scenarios" / "rig" / "condition_1_sbp_positioning.toml"
DEFAULTS = REPO / "fmus" / "positioner" / "defaults.toml"
COMMITTED = REPO / "scenarios" / "designs" / "rig_condition_1_sbp"
ANGLES = ("theta1", "psi1", "theta2", "psi2")


def _same_design(a: dict, b: dict) -> None:
    """Same settings; operating point and matrices to 1e-3 of each matrix's largest entry.

    The design is not bit-reproducible across library builds: the plant's linearisation
    (finite differences of Exudyn at rest, Newton tolerance relTol x hanging weight) and the
    Riccati solutions move at the 1e-4 level with the numpy/scipy/exudyn build (measured on
    2026-12-17, exudyn 1.13.6, numpy 2.4.6, scipy 1.17.1: largest deviation 1.0e-4 of Ac's
    largest entry, 2e-5 of Cc's). A change of the design itself (weights, horizon, nx, the
    plant) moves entries by percent, far above this: 1e-3 is 10x the measured spread."""
    scalars = [k for k in a if "[" not in k or k.startswith(("u0[", "y0["))]
    assert sorted(scalars) == sorted(k for k in b if "[" not in k or k.startswith(("u0[", "y0[")))
    for k in scalars:
        if k.startswith(("u0[", "y0[")):  # an operating point: N, rad; near-zero angles
            assert a[k] == pytest.approx(b[k], rel=1e-4, abs=1e-6), k
        else:
            assert a[k] == pytest.approx(b[k], rel=1e-9, abs=1e-12), k
    for m_a, m_b, name in zip(matrices(a), matrices(b), ("Ac", "Bc", "Cc", "y0"), strict=True):
        assert m_a.shape == m_b.shape, name
        scale = max(1.0, float(np.abs(m_b).max()))
        assert np.allclose(m_a, m_b, rtol=0, atol=1e-3 * scale), name


def test_design_reproduces_the_deployed_defaults(tmp_path: Path, fmu_dir: Path) -> None:
    """Re-running the rig's design gives fmus/positioner/defaults.toml (and the committed copy)."""
    res = run_mtaps("design-controller", RIG, "--out", tmp_path, "--fmus", fmu_dir)
    assert res.returncode == 0, res.stderr
    new = tomllib.loads((tmp_path / "controller_params.toml").read_text())
    _same_design(new, tomllib.loads(DEFAULTS.read_text()))
    _same_design(new, tomllib.loads((COMMITTED / "controller_params.toml").read_text()))
    info = json.loads((tmp_path / "design.json").read_text())
    assert info["nx"] == int(new["nx"]) <= 32
    for key in ("settings", "lqr", "kalman", "feedforward", "predicted", "u0"):
        assert key in info, key
    # the bands it assumed are in the file, and u0 lies inside them
    for j in range(1, 5):
        fs, dl, u0 = new[f"F_s_{j}"], new[f"delta_{j}"], new[f"u0[{j}]"]
        assert fs - dl - 1e-9 <= u0 <= fs + dl + 1e-9


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[time]\nstop = 10.0\n[plant]\nconfig = 'nowhere'\n", "config"),
        ("[time]\nstop = 10.0\n[ship]\npreset = 'calm'\n", "calm sea"),
        ("[time]\nstop = 10.0\n[ship]\npreset = 'sea_state_4'\n[controller]\nmode = 'off'\n",
         "taglines"),
        ("not toml [", "TOML"),
    ],
    ids=["bad-config", "calm-sea", "taglines-off", "invalid-toml"],
)  # fmt: skip
def test_bad_scenario_is_exit_2_with_one_message(
    text: str, needle: str, tmp_path: Path, fmu_dir: Path
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    res = run_mtaps("design-controller", bad, "--out", tmp_path / "out", "--fmus", fmu_dir)
    assert res.returncode == 2
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in res.stderr, res.stderr
    assert not (tmp_path / "out").exists()


def test_missing_scenario_is_exit_2(tmp_path: Path) -> None:
    res = run_mtaps("design-controller", tmp_path / "nope.toml", "--out", tmp_path / "out")
    assert res.returncode == 2 and "not found" in res.stderr


def test_real_chain_matches_the_design_prediction(tmp_path: Path, fmu_dir: Path) -> None:
    """The committed rig design through MtapsPositioner.fmu on the Exudyn plant: half p-p of
    every angle within 6 % + 0.1 deg and its mean within 0.1 deg of what the design predicted
    on the linear model (design.json), every tension inside its band. (The 0.1 deg: Exudyn's
    roll x pitch intermodulation, which the linear model lacks: psi1 0.08 vs 0.003 deg.)"""
    sc = load_scenario(RIG, fmu_dir)
    res = run_scenario(sc, tmp_path, progress=False)
    assert res.error is None
    predicted = json.loads((COMMITTED / "design.json").read_text())["predicted"]["controlled"]
    a = res.metrics["angles_deg"]
    for i, k in enumerate(ANGLES):
        amp, pred = a[k]["amplitude"], predicted["amplitude_deg"][i]
        print(f"{k}: half p-p {amp:.3f} (predicted {pred:.3f}), mean {a[k]['mean']:+.3f} "
              f"(predicted {predicted['mean_deg'][i]:+.3f}) deg")  # fmt: skip
        assert abs(amp - pred) <= 0.06 * pred + 0.1, k
        assert abs(a[k]["mean"] - predicted["mean_deg"][i]) <= 0.1, k
    t = res.metrics["tension_N"]
    for j in range(4):
        fs, dl = sc.controller_params[f"F_s_{j + 1}"], sc.controller_params[f"delta_{j + 1}"]
        assert fs - dl - 1e-9 <= t["min"][j] and t["max"][j] <= fs + dl + 1e-9
