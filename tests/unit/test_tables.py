"""tables.compare and its formats on synthetic results with known answers."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from orchestrator.tables import PaperRow, compare, format_csv, format_json, format_md, load_paper


class FakeScenario:
    def __init__(self, name: str, column: str, table: int = 4, case: str = "c") -> None:
        self.name = name
        self.path = Path(f"{name}.toml")
        self.paper = {"table": table, "case": case, "column": column}


def metrics(
    theta1: float, psi1: float, area: float, peak: tuple = (), mean: tuple = (0.0, 0.0)
) -> dict:
    """Run metrics with half p-p theta1/psi1; peak |angle| = half p-p + |offset| unless given."""
    peak = peak or (theta1 + abs(mean[0]), psi1 + abs(mean[1]))
    a = {
        k: {"amplitude": v, "mean": mu, "max_abs": pk, "rms": v}
        for k, v, mu, pk in (
            ("theta1", theta1, mean[0], peak[0]),
            ("psi1", psi1, mean[1], peak[1]),
            ("theta2", 0.0, 0.0, 0.0),
            ("psi2", 0.0, 0.0, 0.0),
        )
    }
    inertial = {k: {s: 2 * x for s, x in v.items()} for k, v in a.items()}  # any distinct values
    return {
        "angles_deg": a,
        "angles_inertial_deg": inertial,
        "projected_area_m2": {"hook": area, "beam": area},
    }


PAPER = [
    PaperRow(
        4, "c", "payload", "theta1",
        {"without": 4.0, "mtaps": 1.0}, {"mtaps": 75.0}, {"mtaps": 70.0}, {"mtaps": 90.0},
    ),
    PaperRow(
        4, "c", "payload", "psi1",
        {"without": 2.0, "mtaps": 1.0}, {"mtaps": 50.0}, {"mtaps": 70.0}, {"mtaps": 90.0},
    ),
]  # fmt: skip


def test_reductions_and_cells():
    """The controlled run halves theta1's half p-p (4 -> 2) but sits 6 deg off target, so its
    peak |theta1| (8) is twice the uncontrolled one (4): -100 % on the peak."""
    scs = [FakeScenario("w", "without"), FakeScenario("m", "mtaps")]
    results = {"w": metrics(4.0, 2.0, 1.0), "m": metrics(2.0, 1.5, 0.25, mean=(6.0, 0.0))}
    t = compare(scs, results, PAPER)
    cell = next(c for c in t["cells"] if c["angle"] == "theta1" and c["column"] == "mtaps")
    assert (cell["paper_deg"], cell["ours_amplitude_deg"], cell["diff_amplitude_deg"]) == (
        1.0, 2.0, 1.0,
    )  # fmt: skip
    assert (cell["ours_max_abs_deg"], cell["diff_max_abs_deg"], cell["ours_mean_deg"]) == (
        8.0, 7.0, 6.0,
    )  # fmt: skip
    assert (cell["ours_reduction_pct"], cell["ours_peak_reduction_pct"]) == (50.0, -100.0)
    assert cell["paper_reduction_pct"] == 75.0
    assert cell["inertial"] == {"amplitude": 4.0, "mean": 12.0, "max_abs": 16.0}
    base = next(c for c in t["cells"] if c["angle"] == "theta1" and c["column"] == "without")
    assert math.isnan(base["ours_reduction_pct"]) and base["ours_max_abs_deg"] == 4.0
    (case,) = t["cases"]
    assert case["angles"]["theta1"]["ours_pct"] == 50.0  # 1 - 2/4
    assert case["angles"]["theta1"]["ours_peak_pct"] == -100.0  # 1 - 8/4
    assert case["angles"]["theta1"]["ours_mean_deg"] == 6.0
    assert case["angles"]["psi1"]["ours_pct"] == 25.0  # 1 - 1.5/2
    assert case["angles"]["psi1"]["ours_peak_pct"] == 25.0  # no offset: the same
    assert case["average"]["ours_pct"] == 37.5
    assert case["average"]["ours_peak_pct"] == -37.5  # (-100 + 25) / 2
    assert case["area"]["ours_pct"] == 75.0 and case["area"]["body"] == "hook"
    md = format_md(t, results)
    assert "| c | mtaps | **average** | 70.0 | 37.5 | -37.5 | |" in md
    assert "| c | mtaps | theta1 | 75.0 | 50.0 | -100.0 | 6.00 |" in md
    assert (
        "| c | theta1 | mtaps | 1.00 | 2.00 | 1.00 | 8.00 | 7.00 | 6.00 | 50.0 | -100.0 |  |" in md
    )
    rows = list(csv.DictReader(io.StringIO(format_csv(t))))
    assert len(rows) == 4
    row = next(r for r in rows if (r["angle"], r["column"]) == ("theta1", "mtaps"))
    assert float(row["ours_amplitude_deg"]) == 2.0 and float(row["ours_max_abs_deg"]) == 8.0
    assert float(row["ours_mean_deg"]) == 6.0 and float(row["diff_max_abs_deg"]) == 7.0
    assert float(row["ours_reduction_pct"]) == 50.0
    assert float(row["ours_peak_reduction_pct"]) == -100.0
    assert float(row["inertial_mean_deg"]) == 12.0 and row["scenario"] == "m"
    assert json.loads(format_json(t))["cells"][1]["ours_max_abs_deg"] == 8.0


def test_positioning_and_bound_columns_beside_the_papers():
    """A positioning run (no paper value) and a bound (amplitudes per angle) get cells and a
    reduction entry each, against the same uncontrolled run; the paper's columns stay."""
    scs = [
        FakeScenario("w", "without"),
        FakeScenario("m", "mtaps"),
        FakeScenario("p", "positioning"),
    ]
    results = {
        "w": metrics(4.0, 2.0, 1.0),
        "m": metrics(2.0, 1.5, 0.25),
        "p": metrics(0.4, 0.1, 0.01, mean=(0.2, -0.1)),
    }
    t = compare(scs, results, PAPER, bounds={"c": {"theta1": 0.2, "psi1": 0.1}})
    assert [c["column"] for c in t["cells"] if c["angle"] == "theta1"] == [
        "without", "mtaps", "positioning", "bound",
    ]  # fmt: skip
    pos = next(c for c in t["cells"] if (c["angle"], c["column"]) == ("theta1", "positioning"))
    assert math.isnan(pos["paper_deg"]) and pos["scenario"] == "p"
    assert pos["ours_amplitude_deg"] == 0.4 and pos["ours_mean_deg"] == 0.2
    assert pos["ours_reduction_pct"] == 90.0  # 1 - 0.4/4
    assert pos["ours_peak_reduction_pct"] == 85.0  # 1 - 0.6/4
    bound = next(c for c in t["cells"] if (c["angle"], c["column"]) == ("psi1", "bound"))
    assert bound["ours_amplitude_deg"] == 0.1 and bound["ours_reduction_pct"] == 95.0
    assert math.isnan(bound["ours_max_abs_deg"])
    by_column = {e["column"]: e for e in t["cases"]}
    assert set(by_column) == {"mtaps", "positioning", "bound"}
    assert by_column["positioning"]["average"]["ours_pct"] == 92.5  # (90 + 95) / 2
    assert math.isnan(by_column["positioning"]["average"]["paper_pct"])
    assert by_column["bound"]["average"]["ours_pct"] == 95.0  # (95 + 95) / 2
    assert by_column["mtaps"]["average"]["ours_pct"] == 37.5  # unchanged
    # a bound keyed (table, case) wins over one keyed by the case name
    t2 = compare(scs, results, PAPER, bounds={(4, "c"): {"theta1": 2.0}, "c": {"theta1": 0.2}})
    cell = next(c for c in t2["cells"] if c["column"] == "bound")
    assert cell["ours_amplitude_deg"] == 2.0 and cell["ours_reduction_pct"] == 50.0
    # a bound with its statistics: peak and offset shown, peak reduction computed
    t3 = compare(scs, results, PAPER, bounds={"c": {"theta1": {"amplitude": 0.2, "mean": 0.1,
                                                            "max_abs": 0.4}}})  # fmt: skip
    cell = next(c for c in t3["cells"] if c["column"] == "bound")
    assert (cell["ours_max_abs_deg"], cell["ours_mean_deg"]) == (0.4, 0.1)
    assert cell["ours_peak_reduction_pct"] == 90.0  # 1 - 0.4/4
    md = format_md(t, results)
    assert "| c | theta1 | positioning | — | 0.40 | — | 0.60 | — | 0.20 | 90.0 | 85.0 |" in md


def test_failed_run_shows_as_missing_and_is_listed():
    paper = [
        PaperRow(
            4, "c", "payload", "theta1", {"without": 4.0, "mtaps": 1.0}, {"mtaps": 75.0}, {}, {}
        )
    ]
    scs = [FakeScenario("w", "without"), FakeScenario("m", "mtaps")]
    results = {"w": metrics(4.0, 2.0, 1.0), "m": "crane: step at t = 3 s failed: boom"}
    t = compare(scs, results, paper)
    cell = next(c for c in t["cells"] if c["column"] == "mtaps")
    assert math.isnan(cell["ours_amplitude_deg"]) and math.isnan(cell["ours_max_abs_deg"])
    assert math.isnan(cell["ours_reduction_pct"]) and math.isnan(
        t["cases"][0]["average"]["ours_pct"]
    )
    assert "run m failed: crane: step at t = 3 s failed" in format_md(t, results)


def test_packaged_paper_table_parses():
    rows = load_paper()
    assert len(rows) == 20
    t3 = next(r for r in rows if r.table == 3 and r.angle == "theta1")
    assert t3.pendulum == {"mtas": 80.0, "mtaps": 86.0, "nftsmc": 95.0}
    t4 = next(r for r in rows if r.table == 4)
    assert t4.pendulum == {"mtaps": 86.4} and t4.values["without"] == 3.6


def test_table3_ratios_are_against_table2_uncontrolled_run():
    """Table 3 has no uncontrolled column; its reductions use Table 2's run of the same case."""

    class Sc:
        def __init__(self, name: str, table: int, column: str) -> None:
            self.name, self.path = name, Path(f"{name}.toml")
            self.paper = {"table": table, "case": "sea_state_5", "column": column}

    paper = [
        PaperRow(2, "sea_state_5", "hook", "theta1", {"without": 10.0}, {}, {}, {}),
        PaperRow(3, "sea_state_5", "hook", "theta1", {"nftsmc": 0.5}, {"nftsmc": 95.0}, {}, {}),
    ]
    scs = [Sc("t2w", 2, "without"), Sc("t3n", 3, "nftsmc")]
    t = compare(scs, {"t2w": metrics(8.0, 1.0, 1.0), "t3n": metrics(2.0, 1.0, 0.5)}, paper)
    (case,) = [c for c in t["cases"] if c["table"] == 3]
    assert case["angles"]["theta1"]["ours_pct"] == 75.0  # 1 - 2/8
