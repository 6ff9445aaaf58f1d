"""tables.compare and its formats on synthetic results with known answers."""

from __future__ import annotations

import math
from pathlib import Path

from orchestrator.tables import PaperRow, compare, format_csv, format_md, load_paper


class FakeScenario:
    def __init__(self, name: str, column: str) -> None:
        self.name = name
        self.path = Path(f"{name}.toml")
        self.paper = {"table": 4, "case": "c", "column": column}


def metrics(theta1: float, psi1: float, area: float) -> dict:
    a = {
        k: {"amplitude": v, "max_abs": v, "rms": v}
        for k, v in (("theta1", theta1), ("psi1", psi1), ("theta2", 0.0), ("psi2", 0.0))
    }
    return {"angles_deg": a, "projected_area_m2": {"hook": area, "beam": area}}


def test_reductions_and_cells():
    paper = [
        PaperRow(
            4,
            "c",
            "payload",
            "theta1",
            {"without": 4.0, "mtaps": 1.0},
            {"mtaps": 75.0},
            {"mtaps": 70.0},
            {"mtaps": 90.0},
        ),
        PaperRow(
            4,
            "c",
            "payload",
            "psi1",
            {"without": 2.0, "mtaps": 1.0},
            {"mtaps": 50.0},
            {"mtaps": 70.0},
            {"mtaps": 90.0},
        ),
    ]
    scs = [FakeScenario("w", "without"), FakeScenario("m", "mtaps")]
    results = {"w": metrics(4.0, 2.0, 1.0), "m": metrics(2.0, 1.5, 0.25)}
    t = compare(scs, results, paper)
    cell = next(c for c in t["cells"] if c["angle"] == "theta1" and c["column"] == "mtaps")
    assert (cell["paper_deg"], cell["ours_deg"], cell["diff_deg"]) == (1.0, 2.0, 1.0)
    (case,) = t["cases"]
    assert case["angles"]["theta1"]["ours_pct"] == 50.0  # 1 - 2/4
    assert case["angles"]["psi1"]["ours_pct"] == 25.0  # 1 - 1.5/2
    assert case["average"]["ours_pct"] == 37.5
    assert case["area"]["ours_pct"] == 75.0 and case["area"]["body"] == "hook"
    md = format_md(t, results)
    assert "| c | mtaps | **average** | 70.0 | 37.5 |" in md
    assert "| c | theta1 | mtaps | 1.00 | 2.00 | 1.00 |  |" in md
    assert "4,c,theta1,mtaps,1.0,2,1" in format_csv(t)


def test_failed_run_shows_as_missing_and_is_listed():
    paper = [
        PaperRow(
            4, "c", "payload", "theta1", {"without": 4.0, "mtaps": 1.0}, {"mtaps": 75.0}, {}, {}
        )
    ]
    scs = [FakeScenario("w", "without"), FakeScenario("m", "mtaps")]
    results = {"w": metrics(4.0, 2.0, 1.0), "m": "crane: step at t = 3 s failed: boom"}
    t = compare(scs, results, paper)
    assert math.isnan(next(c for c in t["cells"] if c["column"] == "mtaps")["ours_deg"])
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
