"""Fig. 11's claim on our runs: the ASPD shortens the stability time most when the beam is long
relative to the hoist rope (L = L1/L2 small).

Slow: runs the real sweep file scenarios/sweeps/fig11_ss4_L_decreasing.toml (10 full-scale
runs) through `mtaps sweep` on a 2-worker Dask LocalCluster.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import run_mtaps

REPO = Path(__file__).resolve().parents[2]
SWEEP = REPO / "scenarios" / "sweeps" / "fig11_ss4_L_decreasing.toml"
DEVIATIONS = tomllib.loads((REPO / "scenarios" / "known_deviations.toml").read_text())
KNOWN = [d for d in DEVIATIONS.get("deviation", []) if d["test"] == "fig11_trend"]


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory, fmu_dir) -> Path:
    out = tmp_path_factory.mktemp("fig11")
    proc = run_mtaps("sweep", SWEEP, "--out", out, "--workers", "2", "--fmus", fmu_dir)
    assert proc.returncode == 0, proc.stderr  # every point ran
    assert (out / "sweep.png").stat().st_size > 10_000
    return out


@pytest.fixture(scope="module")
def sweep(sweep_dir):
    return pd.read_csv(sweep_dir / "sweep.csv")


def _stability(rows: pd.DataFrame, beam: float, suspension: str) -> float:
    row = rows[
        (rows["plant.params.payload.length"] == beam) & (rows["plant.suspension"] == suspension)
    ]
    value = float(row["stability_time_s"].iloc[0])
    return math.inf if math.isnan(value) else value  # never settled


def test_sweep_covers_both_suspensions_at_every_length(sweep):
    assert len(sweep) == 10 and set(sweep["plant.suspension"]) == {"hook", "aspd"}


def test_aspd_runs_start_the_beam_straight_in_the_clamp(sweep, sweep_dir):
    """Every MTAPS point starts with the beam at the 15 deg initial angle under a vertical rope
    (ASPD + beam tilted as one body, tests/integration/test_aspd_initial_pose.py), and the 5 t
    beam never slips in the clamp. Before the beam started straight, the clamp held it bent by
    15 deg and every MTAPS point here slipped (4e-5 to 0.22 rad)."""
    for i in sweep.index[sweep["plant.suspension"] == "aspd"]:
        ts = pd.read_csv(sweep_dir / f"point_{i:03d}" / "timeseries.csv")
        first = ts.iloc[0]
        assert math.degrees(first["crane.theta2"]) == pytest.approx(15.0, abs=0.05), i
        assert abs(math.degrees(first["crane.theta1"])) < 0.05, i
        assert ts["crane.gripper_slip"].iloc[-1] == 0.0, i


@pytest.mark.xfail(
    bool(KNOWN), strict=True, reason=f"known deviation: {KNOWN[0]['reason']}" if KNOWN else ""
)
def test_aspd_shortens_stability_time_most_for_a_long_beam(sweep):
    beams = sorted(set(sweep["plant.params.payload.length"]))
    gain = {}  # how much the ASPD shortens the stability time (s; inf-inf counts as no gain)
    for b in (beams[0], beams[-1]):
        hook, aspd = _stability(sweep, b, "hook"), _stability(sweep, b, "aspd")
        gain[b] = 0.0 if hook == aspd else hook - aspd
    figures = {b: (_stability(sweep, b, "hook"), _stability(sweep, b, "aspd")) for b in beams}
    assert gain[beams[-1]] > 0, f"(MTAS, MTAPS) stability time per beam length: {figures}"
    assert gain[beams[-1]] > gain[beams[0]], f"(MTAS, MTAPS) per beam length: {figures}"
