"""`mtaps tables`: run the paper scenarios and print ours beside the paper's.

Every scenario under scenarios/paper/ names its table cell in a [paper] table (table, case,
column). The paper's values come from paper-tables.csv (a copy ships as package data). Per
cell the output shows the paper's value beside ours twice: as half the peak-to-peak swing over
the evaluation window (the oscillation) and as the peak |angle| (max_abs: an offset counts),
with our offset (mean) and the reductions of both; per case the pendulum reduction ratios on
both statistics, their average and the projected-area reduction, the paper's beside ours
(docs/design.md section 7). The projected area is the beam's for slender-beam cases and the
hook's otherwise. Beside the paper's columns: our positioning controller ([paper] column =
"positioning") and, when given, the bound any controller can reach inside the bands.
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
#: our columns beside the paper's: the positioning controller and the bound
EXTRA = ("positioning", "bound")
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


def _cell(
    number: int, case: str, angle: str, column: str, paper: float, name: str | None,
    m: object, base_m: object, paper_pct: float, note: str,
) -> dict:  # fmt: skip
    """One cell: the paper's value beside our half p-p and our peak |angle|, our offset,
    and the reductions of both against the uncontrolled run of the same case."""
    amp, peak = _stat(m, angle, "amplitude"), _stat(m, angle, "max_abs")
    return {
        "table": number,
        "case": case,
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
        "scenario": name,
        "note": note,
    }


def compare(
    scenarios: Sequence[Scenario],
    results: dict[str, dict | str],
    paper: Sequence[PaperRow],
    bounds: Mapping | None = None,
) -> dict:
    """Cells and per-case reductions, paper beside ours.

    Every cell carries our half p-p (`ours_amplitude_deg`), peak |angle| (`ours_max_abs_deg`)
    and offset (`ours_mean_deg`), and the reductions of the first two. Beside the paper's
    columns: runs of scenarios with `[paper] column = "positioning"` (no paper value), and,
    if `bounds` is given ({case or (table, case): {angle: amplitude_deg, or {"amplitude",
    "mean", "max_abs"}}}, e.g. from orchestrator.control.bound), a "bound" column, its reductions
    against our uncontrolled run.
    """
    by_cell = {(s.paper["table"], s.paper["case"], s.paper["column"]): s.name for s in scenarios}
    uncontrolled = {(r.case, r.angle): r.values.get("without") for r in paper if r.table == 2}

    def baseline(number: int, case: str) -> object:
        # Table 3 has no uncontrolled column: its ratios are against Table 2's, same case.
        base = by_cell.get((number, case, "without")) or by_cell.get((2, case, "without"))
        return results.get(base) if base else None

    cells, cases = [], []
    for row in paper:
        base_m = baseline(row.table, row.case)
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
            m = results.get(name) if name else None
            cells.append(
                _cell(
                    row.table, row.case, row.angle, column, value, name, m, base_m,
                    row.pendulum.get(column, math.nan), note,
                )
            )  # fmt: skip
        name = by_cell.get((row.table, row.case, "positioning"))
        if name:
            m = results.get(name)
            cells.append(
                _cell(
                    row.table, row.case, row.angle, "positioning", math.nan, name, m, base_m,
                    math.nan, "new controller, not in the paper",
                )
            )  # fmt: skip
        bound = _bound_for(bounds, row.table, row.case)
        if bound is not None and row.angle in bound["angles_deg"]:
            cells.append(
                _cell(
                    row.table, row.case, row.angle, "bound", math.nan, None, bound, base_m,
                    math.nan, "best any controller can reach in the bands (mtaps bound)",
                )
            )  # fmt: skip
    seen = set()
    for row in paper:
        key = (row.table, row.case)
        if key in seen:
            continue
        seen.add(key)
        rows = [r for r in paper if (r.table, r.case) == key]
        base_m = baseline(row.table, row.case)
        bound = _bound_for(bounds, row.table, row.case)
        for column in (*CONTROLLED, *EXTRA):
            if column in CONTROLLED and not any(column in r.pendulum for r in rows):
                continue
            if column == "positioning":
                # only where the paper reports reductions, so a case has one positioning entry
                if not by_cell.get((*key, column)) or not any(r.pendulum for r in rows):
                    continue
                m = results.get(by_cell[(*key, column)])
            elif column == "bound":
                if bound is None or not any(r.pendulum for r in rows):
                    continue
                m = bound
            else:
                name = by_cell.get((row.table, row.case, column))
                m = results.get(name) if name else None
            entry = {"table": row.table, "case": row.case, "column": column, "angles": {}}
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
            cases.append(entry)
    return {"cells": cells, "cases": cases}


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
        lines += [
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
        lines += [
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
        lines.append("")
        known = [d for d in deviations if d.get("table") == number]
        if known:
            lines.append(f"Known deviations in Table {number} (scenarios/known_deviations.toml):")
            for d in known:
                what = d.get("angle") or d.get("column", "")
                reason = " ".join(str(d.get("reason", "")).split())
                measured = " ".join(str(d.get("measured", "")).split())
                lines.append(f"- {d.get('case', '')} {what}, {d['test']}: {measured}. {reason}")
            lines.append("")
    failed = {k: v for k, v in results.items() if isinstance(v, str)}
    for name, err in failed.items():
        lines.append(f"run {name} failed: {err}")
    return "\n".join(lines)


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
