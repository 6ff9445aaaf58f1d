"""Fig. 11's and Fig. 12's claims on our runs: the ASPD shortens the stability time most when
the beam is long relative to the hoist rope (L = L1/L2 small, Fig. 11) and when the beam is heavy
relative to the ASPD (R = m1/m2 small, Fig. 12).

Slow: runs the real sweep files scenarios/sweeps/fig11_ss4_L_decreasing.toml and
fig12_ss4_R_decreasing.toml (10 full-scale runs each) through `mtaps sweep` on a 2-worker Dask
LocalCluster.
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
SWEEP12 = REPO / "scenarios" / "sweeps" / "fig12_ss4_R_decreasing.toml"
DEVIATIONS = tomllib.loads((REPO / "scenarios" / "known_deviations.toml").read_text())
KNOWN = [d for d in DEVIATIONS.get("deviation", []) if d["test"] == "fig11_trend"]
KNOWN12 = [d for d in DEVIATIONS.get("deviation", []) if d["test"] == "fig12_trend"]
#: how far a known deviation's recorded stability time may be from today's run (s): the
#: figures are recorded to 0.1 s and the runs are deterministic, so 0.2 s only absorbs the
#: rounding; a stability time that moves more is a change to read the entry's reason against
TOLERANCE_S = 0.2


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


@pytest.fixture(scope="module")
def sweep12(tmp_path_factory, fmu_dir) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("fig12")
    proc = run_mtaps("sweep", SWEEP12, "--out", out, "--workers", "2", "--fmus", fmu_dir)
    assert proc.returncode == 0, proc.stderr  # every point ran
    return pd.read_csv(out / "sweep.csv")


def _stability(
    rows: pd.DataFrame, value: float, suspension: str, key: str = "plant.params.payload.length"
) -> float:
    row = rows[(rows[key] == value) & (rows["plant.suspension"] == suspension)]
    t = float(row["stability_time_s"].iloc[0])
    return math.inf if math.isnan(t) else t  # never settled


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


@pytest.mark.xfail(
    bool(KNOWN12),
    strict=True,
    reason=f"known deviation: {KNOWN12[0]['reason']}" if KNOWN12 else "",
)
def test_aspd_shortens_stability_time_most_for_a_heavy_beam(sweep12):
    key = "plant.params.payload.mass"
    masses = sorted(set(sweep12[key]))  # R = 3 t / m2 decreasing
    figures = {
        m: (_stability(sweep12, m, "hook", key), _stability(sweep12, m, "aspd", key))
        for m in masses
    }
    gain = {m: 0.0 if h == a else h - a for m, (h, a) in figures.items()}
    assert gain[masses[-1]] > 0, f"(MTAS, MTAPS) stability time per beam mass: {figures}"
    assert gain[masses[-1]] > gain[masses[0]], f"(MTAS, MTAPS) per beam mass: {figures}"


def _stale(entry: dict, rows: pd.DataFrame, key: str) -> list[str]:
    """Where the entry's `measured` stability times (per suspension, at the entry's `at`
    values of `key`; NaN = never) are not today's."""
    out = []
    assert sorted(set(rows[key])) == entry["at"], (entry["at"], sorted(set(rows[key])))
    for suspension, recorded in entry["measured"].items():
        for value, want in zip(entry["at"], recorded, strict=True):
            got = _stability(rows, value, suspension, key)
            want = math.inf if math.isnan(want) else want
            if not (got == want or abs(got - want) <= TOLERANCE_S):
                out.append(f"{suspension} at {value}: recorded {want} s, today {got:.1f} s")
    return out


def test_the_fig11_known_deviation_is_todays(sweep):
    """The stability times scenarios/known_deviations.toml records for Fig. 11 are today's."""
    (entry,) = KNOWN
    stale = _stale(entry, sweep, "plant.params.payload.length")
    assert not stale, "fig11_trend is stale: " + "; ".join(stale)


def test_the_fig12_known_deviation_is_todays(sweep12):
    """The stability times scenarios/known_deviations.toml records for Fig. 12 are today's."""
    (entry,) = KNOWN12
    stale = _stale(entry, sweep12, "plant.params.payload.mass")
    assert not stale, "fig12_trend is stale: " + "; ".join(stale)
