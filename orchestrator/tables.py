"""`mtaps tables`: run the paper scenarios and print ours beside the paper's.

Every scenario under scenarios/paper/ names its table cell in a [paper] table (table, case,
column). The paper's values come from paper-tables.csv (a copy ships as package data). Per
cell the output shows the paper's amplitude, ours and the difference; per case the pendulum
reduction ratios, their average and the projected-area reduction, the paper's beside ours.
Our amplitude is half the peak-to-peak swing over the evaluation window (design.md section 7).
The projected area is the beam's for slender-beam cases and the hook's otherwise.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.metrics import reduction_ratio
from orchestrator.scenario import Scenario, load_scenario

PAPER_CSV = Path(__file__).resolve().parent / "data" / "paper-tables.csv"
CONTROLLED = ("mtas", "mtaps", "nftsmc")
#: order of the controlled columns in the paper's "78/85/95" reduction strings, per table
REPORTED_ORDER = {
    2: ("mtas", "mtaps"),
    3: ("mtas", "mtaps", "nftsmc"),
    4: ("mtaps",),
    5: ("mtaps",),
}


@dataclass(frozen=True)
class PaperRow:
    table: int
    case: str
    body: str
    angle: str
    values: dict[str, float]  # column -> deg
    pendulum: dict[str, float]  # column -> % reduction reported
    average: dict[str, float]
    area: dict[str, float]


def _split(text: str, table: int) -> dict[str, float]:
    if not text:
        return {}
    parts = [float(x) for x in text.split("/")]
    return dict(zip(REPORTED_ORDER[table][: len(parts)], parts, strict=False))


def load_paper(path: Path = PAPER_CSV) -> list[PaperRow]:
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            table = int(r["table"])
            values = {c: float(r[f"{c}_deg"]) for c in ("without", *CONTROLLED) if r[f"{c}_deg"]}
            rows.append(
                PaperRow(
                    table,
                    r["case"],
                    r["body"],
                    r["angle"],
                    values,
                    _split(r["reported_pendulum_reduction_pct"], table),
                    _split(r["reported_average_reduction_pct"], table),
                    _split(r["reported_area_reduction_pct"], table),
                )
            )
    return rows


def paper_scenarios(directory: Path, fmu_dir: Path) -> list[Scenario]:
    scenarios = [load_scenario(p, fmu_dir) for p in sorted(Path(directory).glob("*.toml"))]
    return [s for s in scenarios if s.paper]


def _run_one(path: str, fmu_dir: str, out_dir: str) -> tuple[str, dict | None, str | None]:
    """Worker: load and run one scenario (each process has its own FMUs and Exudyn)."""
    from orchestrator.run import run_scenario

    sc = load_scenario(path, fmu_dir)
    res = run_scenario(sc, Path(out_dir) / sc.name, progress=False)
    return sc.name, res.metrics, str(res.error) if res.error else None


def run_all(
    scenarios: Sequence[Scenario],
    out_dir: Path,
    workers: int,
    progress: bool = True,
    scheduler: str | None = None,
) -> dict[str, dict | str]:
    """Metrics per scenario name (or the error text of a failed run), run on Dask through
    the sweep engine: a LocalCluster of `workers` processes, or an existing scheduler."""
    from tqdm import tqdm

    from orchestrator.sweep import map_on_dask

    bar = tqdm(total=len(scenarios), desc="paper scenarios", unit="run", disable=not progress)
    args = [
        (str(s.path), str(s.controller_fmu.parent.resolve()), str(Path(out_dir).resolve()))
        for s in scenarios
    ]
    outcomes = map_on_dask(_run_one, args, workers, scheduler, progress=lambda: bar.update(1))
    bar.close()
    return {name: (metrics if error is None else error) for name, metrics, error in outcomes}


def _area(metrics: dict, body: str) -> float:
    return metrics["projected_area_m2"]["beam" if body == "beam" else "hook"]


def compare(
    scenarios: Sequence[Scenario], results: dict[str, dict | str], paper: Sequence[PaperRow]
) -> dict:
    """Cells and per-case reductions, paper beside ours."""
    by_cell = {(s.paper["table"], s.paper["case"], s.paper["column"]): s.name for s in scenarios}
    uncontrolled = {(r.case, r.angle): r.values.get("without") for r in paper if r.table == 2}
    cells, cases = [], []
    for row in paper:
        for column, value in row.values.items():
            note = ""
            if (
                row.table == 3
                and column == "mtas"
                and value == uncontrolled.get((row.case, row.angle))
            ):
                note = "paper prints Table 2's uncontrolled value here"
            name = by_cell.get((row.table, row.case, column))
            if name is None:
                note = "; ".join(filter(None, ("no scenario yet", note)))
            ours = math.nan
            if name and isinstance(results.get(name), dict):
                ours = results[name]["angles_deg"][row.angle]["amplitude"]
            cells.append(
                {
                    "table": row.table,
                    "case": row.case,
                    "angle": row.angle,
                    "column": column,
                    "paper_deg": value,
                    "ours_deg": ours,
                    "diff_deg": ours - value,
                    "scenario": name,
                    "note": note,
                }
            )
    seen = set()
    for row in paper:
        key = (row.table, row.case)
        if key in seen:
            continue
        seen.add(key)
        rows = [r for r in paper if (r.table, r.case) == key]
        # Table 3 has no uncontrolled column: its ratios are against Table 2's, same case.
        base = by_cell.get((row.table, row.case, "without")) or by_cell.get(
            (2, row.case, "without")
        )
        base_m = results.get(base) if base else None
        for column in CONTROLLED:
            name = by_cell.get((row.table, row.case, column))
            m = results.get(name) if name else None
            if not any(column in r.pendulum for r in rows):
                continue
            entry = {"table": row.table, "case": row.case, "column": column, "angles": {}}
            ours_ratios = []
            for r in rows:
                ours = math.nan
                if isinstance(m, dict) and isinstance(base_m, dict):
                    ours = 100 * reduction_ratio(
                        m["angles_deg"][r.angle]["amplitude"],
                        base_m["angles_deg"][r.angle]["amplitude"],
                    )
                    ours_ratios.append(ours)
                entry["angles"][r.angle] = {
                    "paper_pct": r.pendulum.get(column, math.nan),
                    "ours_pct": ours,
                }
            entry["average"] = {
                "paper_pct": rows[0].average.get(column, math.nan),
                "ours_pct": (sum(ours_ratios) / len(ours_ratios) if ours_ratios else math.nan),
            }
            body = "beam" if any(r.body == "beam" for r in rows) else "hook"
            area = math.nan
            if isinstance(m, dict) and isinstance(base_m, dict):
                area = 100 * reduction_ratio(_area(m, body), _area(base_m, body))
            entry["area"] = {
                "paper_pct": rows[0].area.get(column, math.nan),
                "ours_pct": area,
                "body": body,
            }
            cases.append(entry)
    return {"cells": cells, "cases": cases}


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def load_deviations(path: Path) -> list[dict[str, Any]]:
    """The known deviations from the paper's claims (scenarios/known_deviations.toml), if any."""
    if not Path(path).is_file():
        return []
    return list(tomllib.loads(Path(path).read_text()).get("deviation", []))


def format_md(
    table: dict, results: dict[str, dict | str], deviations: Sequence[dict[str, Any]] = ()
) -> str:
    lines = []
    for number in sorted({c["table"] for c in table["cells"]}):
        lines += [
            f"### Table {number}: swing amplitude / deg (paper | ours | ours - paper)",
            "",
            "| case | angle | column | paper | ours | diff | note |",
            "| --- | --- | --- | ---: | ---: | ---: | --- |",
        ]
        for c in (c for c in table["cells"] if c["table"] == number):
            lines.append(
                f"| {c['case']} | {c['angle']} | {c['column']} | {_f(c['paper_deg'])} | "
                f"{_f(c['ours_deg'])} | {_f(c['diff_deg'])} | {c.get('note', '')} |"
            )
        lines += [
            "",
            f"### Table {number}: reduction ratios / % (paper | ours)",
            "",
            "| case | column | angle | paper | ours |",
            "| --- | --- | --- | ---: | ---: |",
        ]
        for e in (e for e in table["cases"] if e["table"] == number):
            for angle, v in e["angles"].items():
                lines.append(
                    f"| {e['case']} | {e['column']} | {angle} | {_f(v['paper_pct'], 1)} | "
                    f"{_f(v['ours_pct'], 1)} |"
                )
            lines.append(
                f"| {e['case']} | {e['column']} | **average** | "
                f"{_f(e['average']['paper_pct'], 1)} | {_f(e['average']['ours_pct'], 1)} |"
            )
            lines.append(
                f"| {e['case']} | {e['column']} | **area ({e['area']['body']})** | "
                f"{_f(e['area']['paper_pct'], 1)} | {_f(e['area']['ours_pct'], 1)} |"
            )
        lines.append("")
        known = [d for d in deviations if d.get("table") == number]
        if known:
            lines.append(f"Known deviations in Table {number} (scenarios/known_deviations.toml):")
            for d in known:
                what = d.get("angle") or d.get("column", "")
                reason = " ".join(str(d.get("reason", "")).split())
                lines.append(
                    f"- {d.get('case', '')} {what}, {d['test']}: {d.get('measured', '')}. {reason}"
                )
            lines.append("")
    failed = {k: v for k, v in results.items() if isinstance(v, str)}
    for name, err in failed.items():
        lines.append(f"run {name} failed: {err}")
    return "\n".join(lines)


def format_csv(table: dict) -> str:
    out = ["table,case,angle,column,paper_deg,ours_deg,diff_deg"]
    out += [
        f"{c['table']},{c['case']},{c['angle']},{c['column']},{c['paper_deg']},"
        f"{c['ours_deg']:.6g},{c['diff_deg']:.6g}"
        for c in table["cells"]
    ]
    return "\n".join(out)


def format_json(table: dict) -> str:
    return json.dumps(table, indent=2, allow_nan=True)
