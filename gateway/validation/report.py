"""What `mtaps validate` writes and prints: the progress line of each check, report.md
(verdict, swing, tension, robustness and timing tables), report.json (strict JSON) and the
PNG figures of each case.

Kept apart so the checks only compute results and the presentation can change without them.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gateway.record import CheckResult
from gateway.validation.closed_loop import RunOutcome, run_if_made
from gateway.validation.results import CHECKS, Validation
from gateway.validation.rigfile import Rig
from gateway.validation.signals import N_TAGLINES
from gateway.validation.timing import format_us

REPORT_FILES = ("report.md", "report.json")


def progress_line(n: int, result: CheckResult) -> str:
    mark = "PASS" if result.passed else "FAIL"
    return f"[{n:2d}/{len(CHECKS)}] {result.name:<17s} {mark}  {result.detail}"


def verdict_table(checks: Sequence[CheckResult]) -> str:
    """Markdown table of every check: name, PASS/FAIL, the one-line detail."""
    lines = ["| check | result | detail |", "| --- | --- | --- |"]
    for c in checks:
        detail = c.detail.replace("|", "\\|")
        lines.append(f"| {c.name} | {'PASS' if c.passed else '**FAIL**'} | {detail} |")
    return "\n".join(lines)


def reduction_table(check: CheckResult) -> str:
    """Per case and angle: amplitude (half peak-to-peak) without and with control, reduction,
    the paper's claim, and the peak |angle| without and with control beside it (half
    peak-to-peak is blind to an offset; the peak is not)."""
    lines = [
        "| case | angle | without / deg | with / deg | reduction | case average | paper average "
        "| peak without / deg | peak with / deg |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, c in check.measured.get("cases", {}).items():
        paper, avg = _fmt(c["paper_average_reduction"], ".1%"), _fmt(c["average_reduction"], ".1%")
        peak_off, peak_on = c.get("peak_off_deg", {}), c.get("peak_on_deg", {})
        for a, r in c["reduction"].items():
            off, on = _fmt(c["amplitude_off_deg"][a], ".3f"), _fmt(c["amplitude_on_deg"][a], ".3f")
            p_off, p_on = _fmt(peak_off.get(a), ".3f"), _fmt(peak_on.get(a), ".3f")
            lines.append(
                f"| {label} | {a} | {off} | {on} | {_fmt(r, '.1%')} | {avg} | {paper} "
                f"| {p_off} | {p_on} |"
            )
    return "\n".join(lines)


def tension_table(check: CheckResult, rig: Rig) -> str:
    lines = [
        "| case | tagline | band / N | commanded / N | measured / N |",
        "| --- | --- | --- | --- | --- |",
    ]
    for label, e in check.measured.get("cases", {}).items():
        for j in range(N_TAGLINES):
            lo, hi = rig.band(j)
            cmd = f"{_fmt(e['cmd_min'][j], '.2f')} .. {_fmt(e['cmd_max'][j], '.2f')}"
            meas = f"{_fmt(e['meas_min'][j], '.2f')} .. {_fmt(e['meas_max'][j], '.2f')}"
            lines.append(f"| {label} | {j + 1} | {lo:g} .. {hi:g} | {cmd} | {meas} |")
    return "\n".join(lines)


def robust_table(checks: Sequence[CheckResult]) -> str:
    gates = {c.measured.get("max_transient_swing_ratio") for c in checks} - {None}
    gate = f", gate <= {min(gates):g}" if gates else ", not gated"
    lines = [
        "| check | run | judged: max swing / uncontrolled "
        f"| transient (whole window{gate}) | fault samples |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in checks:
        for tag, f in c.measured.get("runs", {}).items():
            if f and "max_swing_ratio" in f:
                ratio = _fmt(f["max_swing_ratio"], ".3f")
                transient = _fmt(f.get("transient_swing_ratio"), ".3f")
                lines.append(f"| {c.name} | {tag} | {ratio} | {transient} | {f['fault_samples']} |")
    return "\n".join(lines)


def offset_table(check: CheckResult) -> str:
    """Per controlled run: the offset from the crane-frame vertical (the ship's harmonics
    fitted out) and the plain window mean, without and with control."""
    lines = [
        "| run | angle | offset without / deg | offset with / deg | plain mean without / deg "
        "| plain mean with / deg |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for tag, f in check.measured.get("runs", {}).items():
        for a, on in f["offset_on_deg"].items():
            off = f["offset_off_deg"].get(a)
            m_on, m_off = f["mean_on_deg"].get(a), f["mean_off_deg"].get(a)
            lines.append(
                f"| {tag} | {a} | {_fmt(off, '+.3f')} | {_fmt(on, '+.3f')} "
                f"| {_fmt(m_off, '+.3f')} | {_fmt(m_on, '+.3f')} |"
            )
    return "\n".join(lines)


def detuned_table(check: CheckResult) -> str:
    lines = [
        "| case | ship periods roll / pitch, s | reduction | design-sea reduction | loss, points "
        "| max swing / uncontrolled |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for tag, f in check.measured.get("runs", {}).items():
        ship = f.get("ship", {})
        periods = f"{_fmt(ship.get('roll_period'), 'g')} / {_fmt(ship.get('pitch_period'), 'g')}"
        lines.append(
            f"| {tag} | {periods} | {_fmt(f.get('average_reduction'), '.1%')} "
            f"| {_fmt(f.get('design_sea_average_reduction'), '.1%')} "
            f"| {_fmt(f.get('loss_points'), '.1f')} | {_fmt(f.get('max_swing_ratio'), '.3f')} |"
        )
    return "\n".join(lines)


def _fmt(value: float | None, spec: str) -> str:
    """A figure for a table; '-' where there is none (NaN became null in the record)."""
    return "-" if value is None or value != value else format(value, spec)


def report_markdown(v: Validation) -> str:
    """report.md: the header and verdict table, then each section the checks have figures
    for (swing, offsets, tensions, robustness, detuned sea, timing), the figures and the
    problems of every failed check."""
    by_name = {c.name: c for c in v.checks}
    parts = _header_section(v)
    parts += _swing_section(by_name, v.rig)
    parts += _offset_section(by_name, v.rig)
    parts += _tension_section(by_name, v.rig)
    parts += _robust_section(by_name)
    parts += _detuned_section(by_name)
    parts += _timing_section(by_name)
    parts += _figures_section(v)
    parts += _problems_section(v)
    return "\n".join(parts) + "\n"


def _header_section(v: Validation) -> list[str]:
    """The title, what was validated against which rig file, and the verdict table."""
    rec, rig = v.record, v.rig
    verdict = "PASS" if v.passed else "FAIL"
    return [
        f"# Controller FMU validation: {verdict}",
        "",
        f"- FMU: `{rec.fmu}` (sha256 `{rec.fmu_sha256}`)",
        f"- validated as: {rec.model or '?'}, mode {rec.mode or '?'}; cases: "
        + ", ".join(c.label for c in rig.cases),
        f"- rig file: `{rec.rig_file}` ({rig.name}, sha256 `{rec.rig_sha256[:16]}…`)",
        f"- created {rec.created_utc}, mtaps {rec.mtaps_version}, {v.wall_s:.0f} s",
        f"- failed: {', '.join(rec.failed_checks) or 'none'}",
        "",
        "## Verdict",
        "",
        verdict_table(v.checks),
    ]


def _swing_section(by_name: Mapping[str, CheckResult], rig: Rig) -> list[str]:
    """Swing without and with control per case, with its gate (if the check has cases)."""
    if not ("swing_reduction" in by_name and by_name["swing_reduction"].measured.get("cases")):
        return []
    return [
        "",
        "## Swing without and with control",
        "",
        f"Amplitude = half peak-to-peak over the last {rig.window_s:g} s of {rig.stop_s:g} s. "
        f"Gate: case average >= {rig.min_average_reduction:.0%}, every angle >= "
        f"{rig.min_angle_reduction:.0%}. The paper's figure is reported, not gated "
        "(see the rig file).",
        "",
        reduction_table(by_name["swing_reduction"]),
    ]


def _offset_section(by_name: Mapping[str, CheckResult], rig: Rig) -> list[str]:
    """The offsets per controlled run, with the gate or "not gated" (if it has runs)."""
    if not ("mean_offset" in by_name and by_name["mean_offset"].measured.get("runs")):
        return []
    gate = by_name["mean_offset"].measured.get("max_mean_offset_deg")
    rule = (
        f"Gate: |offset| <= {gate:.2f} deg with control."
        if gate is not None
        else f"Not gated for {rig.mode} (reported only)."
    )
    return [
        "",
        "## Offsets (crane frame, over the window)",
        "",
        "Offset = the constant of a least-squares fit of a constant plus a sine and cosine "
        "at each ship period over the window (a plain mean over a window that is not a "
        "whole number of every ship period keeps part of the swing; it is shown beside). " + rule,
        "",
        offset_table(by_name["mean_offset"]),
    ]


def _tension_section(by_name: Mapping[str, CheckResult], rig: Rig) -> list[str]:
    """Commanded and measured tensions per case against the bands (if it has cases)."""
    if not ("tension_bands" in by_name and by_name["tension_bands"].measured.get("cases")):
        return []
    return [
        "",
        "## Tensions (controlled runs)",
        "",
        tension_table(by_name["tension_bands"], rig),
    ]


def _robust_section(by_name: Mapping[str, CheckResult]) -> list[str]:
    """Every robustness run: judged swing ratio, transient, fault samples."""
    robust = [by_name[n] for n in CHECKS if n.startswith("robust_") and n in by_name]
    if not any(c.measured.get("runs") for c in robust):
        return []
    return ["", "## Robustness", "", robust_table(robust)]


def _detuned_section(by_name: Mapping[str, CheckResult]) -> list[str]:
    """The detuned sea against the design sea (if that check has runs)."""
    detuned = by_name.get("robust_detuned_sea")
    if detuned is None or not detuned.measured.get("runs"):
        return []
    return [
        "",
        "## Detuned sea",
        "",
        f"Ship periods x {detuned.measured.get('period_factor')} against the preset; "
        "reduction against the uncontrolled run in the same sea.",
        "",
        detuned_table(detuned),
    ]


def _timing_section(by_name: Mapping[str, CheckResult]) -> list[str]:
    """The step-time figures against the budget (if the timing check measured them)."""
    if not ("timing" in by_name and "wall_p99_s" in by_name["timing"].measured):
        return []
    t = by_name["timing"].measured
    return [
        "",
        "## Timing",
        "",
        f"{t['steps']} steps: wall median {format_us(t['wall_median_s'])}, p99 "
        f"{format_us(t['wall_p99_s'])}, p99.99 {format_us(t['wall_p99_99_s'])}, "
        f"max {format_us(t['wall_max_s'])}; "
        f"CPU p99 {format_us(t['cpu_p99_s'])}, max {format_us(t['cpu_max_s'])}. "
        "Repeatable worst case "
        f"(the {t['rechecked_steps']} slowest inputs re-timed, fastest of the repeats kept): "
        f"{format_us(t['worst_case_s'])}. Budget: p99 {format_us(t['p99_budget_s'])}, "
        "worst case "
        f"{format_us(t['max_budget_s'])}.",
    ]


def _figures_section(v: Validation) -> list[str]:
    """The PNG figures written beside the report."""
    plots = [f for f in v.files if f.suffix == ".png"]
    if not plots:
        return []
    return ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in plots]


def _problems_section(v: Validation) -> list[str]:
    """Every problem of each failed check (its detail where it lists none)."""
    failed = [c for c in v.checks if not c.passed]
    if not failed:
        return []
    parts = ["", "## Problems", ""]
    for c in failed:
        parts.append(f"- **{c.name}**")
        parts += [f"  - {p}" for p in c.measured.get("problems", [c.detail])]
    return parts


def json_safe(value: Any) -> Any:
    """NaN/inf become null, numpy scalars plain numbers (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def report_json(v: Validation) -> dict:
    rec = v.record
    return json_safe(
        {
            "format": "mtaps-validation-report/1",
            "verdict": rec.verdict,
            "failed_checks": rec.failed_checks,
            "fmu": rec.fmu,
            "fmu_sha256": rec.fmu_sha256,
            "rig_file": rec.rig_file,
            "rig_sha256": rec.rig_sha256,
            "created_utc": rec.created_utc,
            "mtaps_version": rec.mtaps_version,
            "model": rec.model,
            "mode": rec.mode,
            "wall_s": round(v.wall_s, 2),
            "checks": [dataclasses.asdict(c) for c in v.checks],
            "files": [f.name for f in v.files],
        }
    )


def write_reports(v: Validation) -> None:
    """report.md and report.json into the output directory."""
    md, js = (v.out_dir / name for name in REPORT_FILES)
    md.write_text(report_markdown(v))
    js.write_text(json.dumps(report_json(v), indent=2, allow_nan=False) + "\n")


# ---- figures -------------------------------------------------------------------------------------


def write_plots(rig: Rig, runs: Mapping[str, RunOutcome], out_dir: Path) -> list[Path]:
    """Per case: swing angles without/with control, and tensions with their bands."""
    from orchestrator.views.plots import plot_angles

    files = []
    for case in rig.cases:
        off, on = run_if_made(runs, case, "off"), run_if_made(runs, case, "on")
        series = {
            label: r.series
            for label, r in (("without control", off), ("with control", on))
            if r is not None and r.series is not None
        }
        if series:
            path = out_dir / f"angles_{case.slug}.png"
            files.append(plot_angles(series, path, f"{case.label}: swing without / with control"))
        if on is not None and on.series is not None:
            files.append(
                plot_tensions(on.series, rig, out_dir / f"tensions_{case.slug}.png", case.label)
            )
    return files


def plot_tensions(series: Mapping[str, np.ndarray], rig: Rig, path: Path, title: str) -> Path:
    """One panel per tagline: commanded and measured tension, the band and the slack limit."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    t = series["time"]
    for j, ax in enumerate(axes.flat):
        lo, hi = rig.band(j)
        ax.plot(t, series[f"controller.tension_cmd_{j + 1}"], lw=0.9, label="commanded")
        ax.plot(t, series[f"crane.tension_meas_{j + 1}"], lw=0.9, label="measured")
        ax.axhspan(lo, hi, color="green", alpha=0.08, label="band F_s ± delta")
        for y in (lo, hi):
            ax.axhline(y, color="green", lw=0.8, ls="--")
        ax.axhline(rig.min_tension, color="red", lw=0.8, ls=":", label="slack limit")
        ax.set_title(f"tagline {j + 1}")
        ax.set_ylabel("N")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time / s")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{title}: tagline tensions")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
