"""`mtaps tables`: run the paper scenarios and print ours beside the paper's.

Every scenario under scenarios/paper/ names its table cell in a [paper] table (table, case,
column). The paper's values come from paper-tables.csv (a copy ships as package data). Per
cell the output shows the paper's value beside ours twice: as half the peak-to-peak swing over
the evaluation window (the oscillation) and as the peak |angle| (max_abs: an offset counts),
with our offset (mean) and the reductions of both; per case the pendulum reduction ratios on
both statistics, their average and the projected-area reduction, the paper's beside ours
(docs/design.md section 7). The projected area is the beam's for slender-beam cases and the
hook's otherwise. Beside the paper's columns: our controllers ([paper] column =
"positioning", MtapsPositioner; "mpc", MtapsMpc) and, when given, the bound any controller
can reach inside the bands.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.metrics import reduction_ratio
from orchestrator.scenario.reader import load_scenario
from orchestrator.system import Scenario

PAPER_CSV = Path(__file__).resolve().parent / "data" / "paper-tables.csv"
CONTROLLED = ("mtas", "mtaps", "nftsmc")
#: our controllers' columns beside the paper's (runs, no paper value), with the note a cell says
OURS = {
    "positioning": "new controller, not in the paper",
    "mpc": "model predictive controller (MtapsMpc), not in the paper",
}
#: our columns beside the paper's: our controllers and the bound
EXTRA = (*OURS, "bound")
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


def _stat(metrics: object, angle: str, stat: str, frame: str = "angles_deg") -> float:
    """One statistic of one angle of a run's metrics (NaN if the run failed or lacks it)."""
    if not isinstance(metrics, dict):
        return math.nan
    return float(metrics.get(frame, {}).get(angle, {}).get(stat, math.nan))


def _ratio(controlled: float, uncontrolled: float) -> float:
    if math.isnan(controlled) or math.isnan(uncontrolled):
        return math.nan
    return 100 * reduction_ratio(controlled, uncontrolled)


def _bound_for(bounds: Mapping | None, number: int, case: str) -> dict | None:
    """The bound of a case, keyed (table, case) or by the case name alone, as run metrics:
    {"angles_deg": {angle: stats}}. A value per angle is the amplitude (deg) or a mapping of
    the statistics (amplitude, and optionally mean, max_abs)."""
    if not bounds:
        return None
    bound = bounds.get((number, case), bounds.get(case))
    if bound is None:
        return None
    stats = {
        a: ({"amplitude": float(v)} if isinstance(v, int | float) else {**v})
        for a, v in bound.items()
    }
    return {"angles_deg": stats}


@dataclass(frozen=True)
class _Ours:
    """Our side of a cell: the scenario that ran it (None for the bound), its metrics, and the
    metrics of the uncontrolled run of the same case (the reductions are against those)."""

    name: str | None
    metrics: object
    base: object


def _cell(
    row: PaperRow, column: str, paper: float, paper_pct: float, ours: _Ours, note: str
) -> dict:
    """One cell: the paper's value beside our half p-p and our peak |angle|, our offset,
    and the reductions of both against the uncontrolled run of the same case."""
    angle, m, base_m = row.angle, ours.metrics, ours.base
    amp, peak = _stat(m, angle, "amplitude"), _stat(m, angle, "max_abs")
    return {
        "table": row.table,
        "case": row.case,
        "angle": angle,
        "column": column,
        "paper_deg": paper,
        "ours_amplitude_deg": amp,
        "diff_amplitude_deg": amp - paper,
        "ours_max_abs_deg": peak,
        "diff_max_abs_deg": peak - paper,
        "ours_mean_deg": _stat(m, angle, "mean"),
        "ours_rms_deg": _stat(m, angle, "rms"),
        "paper_reduction_pct": paper_pct,
        "ours_reduction_pct": math.nan
        if column == "without"
        else _ratio(amp, _stat(base_m, angle, "amplitude")),
        "ours_peak_reduction_pct": math.nan
        if column == "without"
        else _ratio(peak, _stat(base_m, angle, "max_abs")),
        "inertial": {
            k: _stat(m, angle, k, "angles_inertial_deg") for k in ("amplitude", "mean", "max_abs")
        },
        "scenario": ours.name,
        "note": note,
    }


@dataclass(frozen=True)
class _Runs:
    """Our runs found by paper cell: the scenario name per (table, case, column) and the
    metrics (or error text) per scenario name."""

    by_cell: dict[tuple[int, str, str], str]
    results: dict[str, dict | str]

    def baseline(self, number: int, case: str) -> object:
        """The metrics of the uncontrolled run of a case (None if there is none)."""
        # Table 3 has no uncontrolled column: its ratios are against Table 2's, same case.
        base = self.by_cell.get((number, case, "without")) or self.by_cell.get((2, case, "without"))
        return self.results.get(base) if base else None


def compare(
    scenarios: Sequence[Scenario],
    results: dict[str, dict | str],
    paper: Sequence[PaperRow],
    bounds: Mapping | None = None,
) -> dict:
    """Cells and per-case reductions, paper beside ours.

    Every cell carries our half p-p (`ours_amplitude_deg`), peak |angle| (`ours_max_abs_deg`)
    and offset (`ours_mean_deg`), and the reductions of the first two. Beside the paper's
    columns: runs of scenarios with `[paper] column = "positioning"` or `"mpc"` (no paper
    value), and,
    if `bounds` is given ({case or (table, case): {angle: amplitude_deg, or {"amplitude",
    "mean", "max_abs"}}}, e.g. from orchestrator.control.bound), a "bound" column, its reductions
    against our uncontrolled run.
    """
    by_cell = {(s.paper["table"], s.paper["case"], s.paper["column"]): s.name for s in scenarios}
    runs = _Runs(by_cell, results)
    uncontrolled = {(r.case, r.angle): r.values.get("without") for r in paper if r.table == 2}
    cells = []
    for row in paper:
        base_m = runs.baseline(row.table, row.case)
        cells += _paper_cells(row, runs, uncontrolled, base_m)
        cells += _extra_cells(row, runs, bounds, base_m)
    return {"cells": cells, "cases": _case_entries(paper, runs, bounds)}


def _paper_cells(
    row: PaperRow, runs: _Runs, uncontrolled: Mapping[tuple[str, str], float | None], base_m: object
) -> list[dict]:
    """The cells of one paper row's columns, each with a note where the paper's value is odd
    or we have no scenario for it."""
    cells = []
    for column, value in row.values.items():
        note = ""
        if row.table == 3 and column == "mtas" and value == uncontrolled.get((row.case, row.angle)):
            note = "paper prints Table 2's uncontrolled value here"
        name = runs.by_cell.get((row.table, row.case, column))
        if name is None:
            note = "; ".join(filter(None, ("no scenario yet", note)))
        m = runs.results.get(name) if name else None
        ours = _Ours(name, m, base_m)
        cells.append(_cell(row, column, value, row.pendulum.get(column, math.nan), ours, note))
    return cells


def _extra_cells(row: PaperRow, runs: _Runs, bounds: Mapping | None, base_m: object) -> list[dict]:
    """Our cells beside the paper's of one row: our controllers' runs and the bound, where we
    have them."""
    cells = []
    for column, note in OURS.items():
        name = runs.by_cell.get((row.table, row.case, column))
        if name:
            ours = _Ours(name, runs.results.get(name), base_m)
            cells.append(_cell(row, column, math.nan, math.nan, ours, note))
    bound = _bound_for(bounds, row.table, row.case)
    if bound is not None and row.angle in bound["angles_deg"]:
        ours = _Ours(None, bound, base_m)
        note = "best any controller can reach in the bands (mtaps bound)"
        cells.append(_cell(row, "bound", math.nan, math.nan, ours, note))
    return cells


def _case_entries(paper: Sequence[PaperRow], runs: _Runs, bounds: Mapping | None) -> list[dict]:
    """Per case (in the paper's order) and column, the reduction ratios per angle, their
    average and the projected-area reduction."""
    cases = []
    seen = set()
    for row in paper:
        key = (row.table, row.case)
        if key in seen:
            continue
        seen.add(key)
        rows = [r for r in paper if (r.table, r.case) == key]
        base_m = runs.baseline(row.table, row.case)
        bound = _bound_for(bounds, row.table, row.case)
        for column in (*CONTROLLED, *EXTRA):
            if not _has_case_entry(column, key, rows, runs, bound):
                continue
            m = _case_metrics(column, key, runs, bound)
            cases.append(_case_entry(key, column, rows, m, base_m))
    return cases


def _has_case_entry(
    column: str, key: tuple[int, str], rows: Sequence[PaperRow], runs: _Runs, bound: dict | None
) -> bool:
    """Whether a case has a reduction entry in a column: a paper column where the paper
    reports its reductions; ours where we have it and the paper reports any."""
    if column in CONTROLLED:
        return any(column in r.pendulum for r in rows)
    if column in OURS:
        # only where the paper reports reductions, so a case has one entry per controller
        return bool(runs.by_cell.get((*key, column))) and any(r.pendulum for r in rows)
    return bound is not None and any(r.pendulum for r in rows)


def _case_metrics(column: str, key: tuple[int, str], runs: _Runs, bound: dict | None) -> object:
    """The metrics of a case's column: our run's, or the bound's."""
    if column in OURS:
        return runs.results.get(runs.by_cell[(*key, column)])
    if column == "bound":
        return bound
    name = runs.by_cell.get((*key, column))
    return runs.results.get(name) if name else None


def _case_entry(
    key: tuple[int, str], column: str, rows: Sequence[PaperRow], m: object, base_m: object
) -> dict:
    """One case's entry in one column: the reductions per angle (half p-p and peak), their
    average and the projected-area reduction, the paper's beside ours."""
    entry = {"table": key[0], "case": key[1], "column": column, "angles": {}}
    amp_ratios, peak_ratios = [], []
    for r in rows:
        amp = _ratio(_stat(m, r.angle, "amplitude"), _stat(base_m, r.angle, "amplitude"))
        peak = _ratio(_stat(m, r.angle, "max_abs"), _stat(base_m, r.angle, "max_abs"))
        amp_ratios.append(amp)
        peak_ratios.append(peak)
        entry["angles"][r.angle] = {
            "paper_pct": r.pendulum.get(column, math.nan),
            "ours_pct": amp,
            "ours_peak_pct": peak,
            "ours_mean_deg": _stat(m, r.angle, "mean"),
            "uncontrolled_mean_deg": _stat(base_m, r.angle, "mean"),
        }
    entry["average"] = {
        "paper_pct": rows[0].average.get(column, math.nan),
        "ours_pct": _mean(amp_ratios),
        "ours_peak_pct": _mean(peak_ratios),
    }
    body = "beam" if any(r.body == "beam" for r in rows) else "hook"
    area = math.nan
    if isinstance(m, dict) and isinstance(base_m, dict) and "projected_area_m2" in m:
        area = 100 * reduction_ratio(_area(m, body), _area(base_m, body))
    entry["area"] = {
        "paper_pct": rows[0].area.get(column, math.nan),
        "ours_pct": area,
        "body": body,
    }
    return entry


def _mean(values: Sequence[float]) -> float:
    """Mean of the values; NaN if there are none or any is NaN (a missing run)."""
    if not values or any(math.isnan(v) for v in values):
        return math.nan
    return sum(values) / len(values)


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
    lines = [
        "Ours beside the paper's value, twice: as half peak-to-peak over the window (the",
        "oscillation; blind to an offset) and as peak |angle| (max_abs, what a limit is checked",
        "against); offset = our mean angle (the positioning error). Crane-frame angles, deg.",
        "",
    ]
    for number in sorted({c["table"] for c in table["cells"]}):
        lines += _md_swing(table, number)
        lines += _md_reductions(table, number)
        lines.append("")
        lines += _md_deviations(deviations, number)
    failed = {k: v for k, v in results.items() if isinstance(v, str)}
    for name, err in failed.items():
        lines.append(f"run {name} failed: {err}")
    return "\n".join(lines)


def _md_swing(table: dict, number: int) -> list[str]:
    """One table's swing cells: the paper's value beside our half p-p, peak and offset."""
    lines = [
        f"### Table {number}: swing / deg (paper | ours half p-p | ours peak |angle| | offset)",
        "",
        "| case | angle | column | paper | half p-p | diff | peak | diff | offset | "
        "red. p-p % | red. peak % | note |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for c in (c for c in table["cells"] if c["table"] == number):
        lines.append(
            f"| {c['case']} | {c['angle']} | {c['column']} | {_f(c['paper_deg'])} | "
            f"{_f(c['ours_amplitude_deg'])} | {_f(c['diff_amplitude_deg'])} | "
            f"{_f(c['ours_max_abs_deg'])} | {_f(c['diff_max_abs_deg'])} | "
            f"{_f(c['ours_mean_deg'])} | {_f(c['ours_reduction_pct'], 1)} | "
            f"{_f(c['ours_peak_reduction_pct'], 1)} | {c.get('note', '')} |"
        )
    return lines


def _md_reductions(table: dict, number: int) -> list[str]:
    """One table's reduction ratios per case and column: per angle, the average, the area."""
    lines = [
        "",
        f"### Table {number}: reduction ratios / % (paper | ours on half p-p | ours on peak)",
        "",
        "| case | column | angle | paper | ours p-p | ours peak | offset / deg |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for e in (e for e in table["cases"] if e["table"] == number):
        for angle, v in e["angles"].items():
            lines.append(
                f"| {e['case']} | {e['column']} | {angle} | {_f(v['paper_pct'], 1)} | "
                f"{_f(v['ours_pct'], 1)} | {_f(v['ours_peak_pct'], 1)} | "
                f"{_f(v['ours_mean_deg'])} |"
            )
        a = e["average"]
        lines.append(
            f"| {e['case']} | {e['column']} | **average** | {_f(a['paper_pct'], 1)} | "
            f"{_f(a['ours_pct'], 1)} | {_f(a['ours_peak_pct'], 1)} | |"
        )
        lines.append(
            f"| {e['case']} | {e['column']} | **area ({e['area']['body']})** | "
            f"{_f(e['area']['paper_pct'], 1)} | {_f(e['area']['ours_pct'], 1)} | | |"
        )
    return lines


def _md_deviations(deviations: Sequence[dict[str, Any]], number: int) -> list[str]:
    """The known deviations in one table, as a list (nothing if there are none)."""
    known = [d for d in deviations if d.get("table") == number]
    if not known:
        return []
    lines = [f"Known deviations in Table {number} (scenarios/known_deviations.toml):"]
    for d in known:
        what = d.get("angle") or d.get("column", "")
        reason = " ".join(str(d.get("reason", "")).split())
        measured = " ".join(str(d.get("measured", "")).split())
        lines.append(f"- {d.get('case', '')} {what}, {d['test']}: {measured}. {reason}")
    lines.append("")
    return lines


CSV_FIELDS = (
    "table", "case", "angle", "column", "paper_deg",
    "ours_amplitude_deg", "diff_amplitude_deg", "ours_max_abs_deg", "diff_max_abs_deg",
    "ours_mean_deg", "ours_rms_deg",
    "paper_reduction_pct", "ours_reduction_pct", "ours_peak_reduction_pct",
    "inertial_amplitude_deg", "inertial_mean_deg", "inertial_max_abs_deg", "scenario",
)  # fmt: skip


def _csv_value(x: object) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return "nan" if math.isnan(x) else f"{x:.6g}"
    return str(x)


def format_csv(table: dict) -> str:
    """One line per cell: the paper's value, ours as half p-p and as peak, offset, rms,
    reductions (half p-p and peak) and the inertial statistics."""
    out = [",".join(CSV_FIELDS)]
    for c in table["cells"]:
        flat = dict(c)
        for k, v in c.get("inertial", {}).items():
            flat[f"inertial_{k}_deg"] = v
        out.append(",".join(_csv_value(flat.get(k)) for k in CSV_FIELDS))
    return "\n".join(out)


def format_json(table: dict) -> str:
    return json.dumps(table, indent=2, allow_nan=True)
