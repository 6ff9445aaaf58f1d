"""`mtaps tables` on every paper scenario (Tables 2-5), and the paper's claims checked on our runs.

Slow: runs each paper scenario for 120 s of simulated time on a 2-worker Dask LocalCluster
(once per session: the `paper_tables` fixture in conftest.py).

Every reduction claim is judged per angle (theta1, psi1, theta2, psi2: one test each, so an
angle that regresses is never hidden inside another angle's expected failure) and twice: on
half peak-to-peak (the oscillation; test names "reduces", ...) and on peak |angle| (max_abs,
test names "..._peak"). The peak sees an offset: a controller that halves the oscillation but
pushes the payload off target has not reduced the swing an engineer checks against a limit.
Every message also gives the mean offset and the reduction of the rms about the target 0.

"Reduces" means by at least FLOOR_PCT (10 %), not by any amount > 0: see
test_control_reduces_every_angle for why 10 % and not the paper's figure.

Where our physics disagrees with a paper claim, scenarios/known_deviations.toml lists the case,
the angles that deviate (`angles`), today's figures per angle (`measured`, machine-readable,
checked against the run by test_known_deviations_are_todays_figures so a stale entry fails)
and the reason; the test of each listed angle is then an expected failure (strict: if it starts
to pass, it fails until the entry is changed).
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.scenario.reader import load_scenario
from orchestrator.system import controller_params, plant_params
from orchestrator.tables import CONTROLLED, EXTRA, load_paper

REPO = Path(__file__).resolve().parents[2]
PAPER = load_paper()
DEVIATIONS = tomllib.loads((REPO / "scenarios" / "known_deviations.toml").read_text())
BEAM = ("theta2", "psi2")
#: the statistic each claim is judged on: test-name suffix -> key of a reduction in tables.json
METRICS = {"": "ours_pct", "_peak": "ours_peak_pct"}
#: the smallest reduction that counts as "reduces" (%): see test_control_reduces_every_angle
FLOOR_PCT = 10.0
#: how far a known deviation's `measured` figure may be from today's run (see
#: test_known_deviations_are_todays_figures): percentage points, and deg
TOLERANCE = {"%": 0.5, "deg": 0.02}
#: the columns a claim compares, in the order of a `measured` pair
CLAIM_COLUMNS = {
    "mtaps_beats_mtas": ("mtas", "mtaps"),
    "nftsmc_at_least_mtaps": ("mtaps", "nftsmc"),
}


def known(test: str, angle: str, **key: object) -> list[pytest.MarkDecorator]:
    """A strict xfail mark if scenarios/known_deviations.toml lists this angle of this case
    for this test."""
    for d in DEVIATIONS.get("deviation", []):
        if (
            d["test"] == test
            and angle in d.get("angles", ())
            and all(d.get(k) == v for k, v in key.items())
        ):
            why = " ".join(f"{d.get('summary', '')}; {d['reason']}".split())
            return [pytest.mark.xfail(strict=True, reason=f"known deviation: {why}")]
    return []


def _angles(number: int, case: str) -> list[str]:
    return [r.angle for r in PAPER if (r.table, r.case) == (number, case)]


def case_params(test: str, pairs: list[tuple]) -> list:
    """(table, case, column, angle, metric key) per pair, per angle of its case and per
    statistic; `test` + suffix names the known deviation (e.g. "reduces" on half p-p,
    "reduces_peak" on peak |angle|)."""
    names = ("table", "case", "column")
    return [
        pytest.param(
            *p, angle, key, id="-".join(map(str, (*p, angle))) + suffix,
            marks=known(test + suffix, angle, **dict(zip(names, p, strict=True))),
        )
        for p in pairs
        for angle in _angles(p[0], p[1])
        for suffix, key in METRICS.items()
    ]  # fmt: skip


def beam_params(test: str, pairs: list[tuple]) -> list:
    """(table, case, column, angle, metric key) per pair, per beam angle and per statistic."""
    return [
        pytest.param(
            *p, angle, key, id="-".join(map(str, (p[0], p[1], angle))) + suffix,
            marks=known(test + suffix, angle, table=p[0], case=p[1], column=p[2]),
        )
        for p in pairs
        for angle in BEAM
        for suffix, key in METRICS.items()
    ]  # fmt: skip


CONTROLLED_CASES = sorted(
    {(r.table, r.case, c) for r in PAPER for c in r.values if c != "without" and r.pendulum}
)
UNCONTROLLED_RIG = sorted(
    {(r.table, r.case, r.angle) for r in PAPER if r.table in (4, 5) and "without" in r.values}
)
BEATS_CASES = [(2, "sea_state_4", "mtaps"), (2, "sea_state_5", "mtaps")]
NFTSMC_CASES = [(3, "sea_state_5", "nftsmc")]


@pytest.fixture(scope="module")
def tables(paper_tables):
    return paper_tables


def _case(table: dict, number: int, case: str, column: str) -> dict:
    return next(
        e for e in table["cases"]
        if (e["table"], e["case"], e["column"]) == (number, case, column)
    )  # fmt: skip


def test_every_cell_has_a_scenario_that_produces_it(tables):
    _, table = tables
    n_values = sum(len(r.values) for r in PAPER)
    paper_cells = [c for c in table["cells"] if c["column"] not in EXTRA]
    assert len(paper_cells) == n_values == 52
    for cell in paper_cells:
        assert cell["scenario"], cell
        assert math.isfinite(cell["ours_amplitude_deg"]), cell  # the run finished
        assert cell["ours_max_abs_deg"] >= cell["ours_amplitude_deg"] - 1e-9, cell
        assert abs(cell["ours_mean_deg"]) <= cell["ours_max_abs_deg"], cell


def _cell(table: dict, number: int, case: str, angle: str, column: str) -> dict | None:
    return next(
        (
            c for c in table["cells"]
            if (c["table"], c["case"], c["angle"], c["column"]) == (number, case, angle, column)
        ),
        None,
    )  # fmt: skip


def _rms_reduction(table: dict, number: int, case: str, angle: str, column: str) -> float:
    """Reduction (%) of the rms about the target 0 (offset and oscillation together) against
    the uncontrolled run; Table 3's against Table 2's, as for the other ratios."""
    ours = _cell(table, number, case, angle, column)
    base = _cell(table, number, case, angle, "without") or _cell(table, 2, case, angle, "without")
    return 100.0 * (1.0 - ours["ours_rms_deg"] / base["ours_rms_deg"])


def _describe(table: dict, number: int, case: str, column: str, angle: str) -> str:
    v = _case(table, number, case, column)["angles"][angle]
    return (
        f"{column} {angle}: reduction half p-p {v['ours_pct']:.1f} %, peak |angle| "
        f"{v['ours_peak_pct']:.1f} %, rms about 0 "
        f"{_rms_reduction(table, number, case, angle, column):.1f} % "
        f"(paper {v['paper_pct']} %); offset {v['ours_mean_deg']:.2f} deg "
        f"(uncontrolled {v['uncontrolled_mean_deg']:.2f} deg)"
    )


@pytest.mark.parametrize(
    ("number", "case", "column", "angle", "key"), case_params("reduces", CONTROLLED_CASES)
)
def test_control_reduces_every_angle(tables, number, case, column, angle, key):
    """Each controlled column reduces each angle by at least FLOOR_PCT (10 %), on half p-p
    (key ours_pct) and on peak |angle| (ours_peak_pct, which sees the offset the tagline
    pretensions push the hook to).

    Why a floor of 10 % and not the paper's figure minus a tolerance: the claim checked here is
    the qualitative one (control reduces every angle); the paper's figures (69-97 %) are printed
    beside ours in every cell by `mtaps tables`, and our full-scale plant is calibrated on the
    uncontrolled column only, so the paper's figure as a threshold would make nearly every
    full-scale angle an expected failure and stop telling "reduces less than the paper" from
    "does not reduce". Why not > 0: a reduction of a few % is no reduction an operator would
    rely on (0.3-0.8 deg of a 3-10 deg swing here), yet "> 0" passed it (Table 2 sea state 5
    MTAS theta2: 4.9 %; sea state 4 MTAS peak theta1: 8.4 %). 10 % is 20 times the staleness
    tolerance of the recorded figures (0.5 points) and far below the paper's smallest claimed
    reduction (69 %)."""
    e = _case(tables[1], number, case, column)
    got = e["angles"][angle][key]
    assert got >= FLOOR_PCT, f"{key} {got:.1f} % < {FLOOR_PCT} %; " + _describe(
        tables[1], number, case, column, angle
    )


@pytest.mark.parametrize(
    ("number", "case", "column", "angle", "key"), beam_params("mtaps_beats_mtas", BEATS_CASES)
)
def test_mtaps_reduces_the_beam_angles_more_than_mtas(tables, number, case, column, angle, key):
    """MTAPS reduces each beam angle more than MTAS, and by at least FLOOR_PCT (beating MTAS
    by making the beam swing less badly is not the paper's claim)."""
    mtas = _case(tables[1], number, case, "mtas")["angles"][angle][key]
    mtaps = _case(tables[1], number, case, "mtaps")["angles"][angle][key]
    assert mtaps > mtas and mtaps >= FLOOR_PCT, (
        f"{key} (MTAS, MTAPS) {angle}: ({mtas:.1f}, {mtaps:.1f}) %, floor {FLOOR_PCT} %; "
        + _describe(tables[1], number, case, "mtaps", angle)
    )


@pytest.mark.parametrize(
    ("number", "case", "column", "angle", "key"), beam_params("nftsmc_at_least_mtaps", NFTSMC_CASES)
)
def test_nftsmc_reduces_the_beam_angles_at_least_as_much_as_mtaps(
    tables, number, case, column, angle, key
):
    """NFTSMC reduces each beam angle at least as much as MTAPS, and by at least FLOOR_PCT."""
    mtaps = _case(tables[1], number, case, "mtaps")["angles"][angle][key]
    nft = _case(tables[1], number, case, "nftsmc")["angles"][angle][key]
    assert nft >= mtaps and nft >= FLOOR_PCT, (
        f"{key} (MTAPS, NFTSMC) {angle}: ({mtaps:.1f}, {nft:.1f}) %, floor {FLOOR_PCT} %; "
        + _describe(tables[1], number, case, "nftsmc", angle)
    )


@pytest.mark.parametrize(
    ("number", "case", "angle"),
    [
        pytest.param(
            *k, id="-".join(map(str, k)),
            marks=known("uncontrolled_within_25pct", k[2], table=k[0], case=k[1]),
        )
        for k in UNCONTROLLED_RIG
    ],
)  # fmt: skip
def test_uncontrolled_rig_amplitude_within_25_percent_of_the_paper(tables, number, case, angle):
    """The rig's geometry and masses are the paper's, so its uncontrolled swing is a test of
    the plant model (no calibration involved)."""
    cell = _cell(tables[1], number, case, angle, "without")
    error = cell["ours_amplitude_deg"] / cell["paper_deg"] - 1
    assert abs(error) <= 0.25, (
        f"ours {cell['ours_amplitude_deg']:.2f} deg half p-p "
        f"(peak {cell['ours_max_abs_deg']:.2f}), paper {cell['paper_deg']}"
    )


#: the tests of this file a known deviation can name, and the parametrised cases each covers
CLAIMS = {
    **{f"reduces{s}": {(t, c, col, a) for t, c, col in CONTROLLED_CASES for a in _angles(t, c)}
       for s in METRICS},
    **{f"mtaps_beats_mtas{s}": {(*p, a) for p in BEATS_CASES for a in BEAM} for s in METRICS},
    **{f"nftsmc_at_least_mtaps{s}": {(*p, a) for p in NFTSMC_CASES for a in BEAM}
       for s in METRICS},
    "uncontrolled_within_25pct": {(t, c, None, a) for t, c, a in UNCONTROLLED_RIG},
}  # fmt: skip
TABLE_DEVIATIONS = [d for d in DEVIATIONS.get("deviation", []) if d["test"] in CLAIMS]
#: known deviations judged elsewhere (tests/paper/test_fig11.py)
OTHER_CLAIMS = ("fig11_trend", "fig12_trend")


def test_every_known_deviation_names_a_claim():
    """An entry whose test is misspelt would mark nothing and be checked by nothing."""
    names = [d["test"] for d in DEVIATIONS.get("deviation", [])]
    assert names and all(n in CLAIMS or n in OTHER_CLAIMS for n in names), names


def _today(table: dict, d: dict, angle: str) -> tuple[list[float], str]:
    """Today's figures for a `measured` entry of angle `angle`, and their unit."""
    test, number, case = d["test"], d["table"], d["case"]
    if test == "uncontrolled_within_25pct":
        return [_cell(table, number, case, angle, "without")["ours_amplitude_deg"]], "deg"
    base = test.removesuffix("_peak")
    key = METRICS["_peak" if test.endswith("_peak") else ""]
    columns = CLAIM_COLUMNS.get(base, (d["column"],))
    return [_case(table, number, case, c)["angles"][angle][key] for c in columns], "%"


def _entry_id(d: dict) -> str:
    return "-".join(str(d[k]) for k in ("test", "table", "case", "column") if k in d)


@pytest.mark.parametrize("d", TABLE_DEVIATIONS, ids=_entry_id)
def test_known_deviations_are_todays_figures(tables, d):
    """Every figure a known deviation records (`measured`: per angle, the claim's statistic;
    `offset_deg`: the controlled run's mean angle) is today's, within TOLERANCE, and the entry
    names real test cases. A stale entry fails here even when its angles still fail the claim.

    Why 0.5 points and 0.02 deg: the runs are deterministic (same FMUs, same fixed steps: the
    tables' JSON is byte-identical from one run to the next), so the tolerance only has to
    absorb the rounding of the recorded figures (0.05 points, 0.005 deg) and a libm that
    differs in the last bits on another machine. 0.5 points is the controlled amplitude moving
    0.02 deg on the rig's 4 deg swing, the scale of the calibration check's 0.01 deg; anything
    larger is a change of the physics or the controller that the entry's reason must be read
    against again."""
    table = tables[1]
    key = (d["table"], d["case"], d.get("column"))
    covered = {c[3] for c in CLAIMS[d["test"]] if c[:3] == key}
    assert covered, f"{_entry_id(d)} names no case of the test"
    assert set(d["angles"]) <= set(d["measured"]) <= covered, (d["angles"], d["measured"])
    stale = []
    for angle, recorded in d["measured"].items():
        recorded = recorded if isinstance(recorded, list) else [recorded]
        got, unit = _today(table, d, angle)
        if len(got) != len(recorded) or any(
            abs(g - r) > TOLERANCE[unit] for g, r in zip(got, recorded, strict=False)
        ):
            stale.append(f"{angle}: recorded {recorded} {unit}, today {[round(g, 2) for g in got]}")
    for angle, recorded in d.get("offset_deg", {}).items():
        got = _case(table, d["table"], d["case"], d["column"])["angles"][angle]["ours_mean_deg"]
        if abs(got - recorded) > TOLERANCE["deg"]:
            stale.append(f"offset {angle}: recorded {recorded} deg, today {got:.2f}")
    assert not stale, f"{_entry_id(d)} is stale: " + "; ".join(stale)


def test_no_commanded_or_measured_tension_leaves_its_band(tables, fmu_dir):
    out, _ = tables
    checked = 0
    for path in sorted((REPO / "scenarios" / "paper").glob("*.toml")):
        sc = load_scenario(path, fmu_dir)
        if sc.controller_mode == "off":
            continue
        params = controller_params(plant_params(sc), sc.controller_params)
        ts = pd.read_csv(out / "runs" / sc.name / "timeseries.csv")
        for j in range(1, 5):
            lo = params[f"F_s_{j}"] - params[f"delta_{j}"]
            hi = params[f"F_s_{j}"] + params[f"delta_{j}"]
            tol = 1e-9 * hi
            cmd = ts[f"controller.tension_cmd_{j}"]
            meas = ts[f"crane.tension_meas_{j}"].iloc[1:]  # winches start at pretension
            assert cmd.between(lo - tol, hi + tol).all(), (sc.name, j, cmd.min(), cmd.max())
            assert meas.between(lo - tol, hi + tol).all(), (sc.name, j, meas.min(), meas.max())
        checked += sc.paper.get("column") in CONTROLLED  # positioning runs are checked too
    assert checked == 10  # the paper's columns: Table 2: 4, Table 3: 3, Table 4: 2, Table 5: 1


def test_comparison_figures_are_written(tables):
    out, _ = tables
    cases = ("table2_sea_state_4", "table3_sea_state_5", "table4_rig_condition_1_regular_payload")
    for case in cases:
        for figure in ("compare_angles.png", "compare_trajectories.png"):
            assert (out / case / figure).stat().st_size > 10_000, (case, figure)


def test_the_calibration_on_file_is_what_the_model_gives_now(tables):
    """scenarios/calibration.json's "ours" cells (Table 2, uncontrolled) are reproduced by
    today's plant, so the calibration is not stale: a change to the full-scale physics that
    moves them fails here and calls for `python scenarios/calibrate.py` again. Measured drift
    since the fit: at most 0.0044 deg (sea state 5, theta2, 10.4536 vs 10.458 on file)."""
    _, table = tables
    cal = json.loads((REPO / "scenarios" / "calibration.json").read_text())["cells"]
    seen = 0
    for cell in table["cells"]:
        if cell["table"] != 2 or cell["column"] != "without":
            continue
        key = {"sea_state_4": "ss4", "sea_state_5": "ss5"}[cell["case"]] + "." + cell["angle"]
        assert cell["ours_amplitude_deg"] == pytest.approx(cal[key]["ours_deg"], abs=0.01), key
        seen += 1
    assert seen == len(cal) == 8
