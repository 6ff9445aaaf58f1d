"""The clairvoyant bound's report as Markdown: the horizon and the ship record, per angle and
on average, per tagline, the positioning requirement, the LP and its check on the run's grid."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from orchestrator.control.bound_report import BoundReport, md_number, md_positioning, md_taglines


def _md_header(s: Mapping[str, Any]) -> list[str]:
    """The title, the horizon and the ship record."""
    what = ", ".join(f"{k}={v}" for k, v in s["overrides"].items()) or "none"
    hz, rec, sea = s["horizon"], s["record"], s["sea"] or {}
    sea_text = (
        f"{sea.get('spectrum')} Hs {sea.get('hs_m'):g} m, Tp {sea.get('tp_s'):g} s, heading "
        f"{sea.get('heading_deg'):g} deg, seed {s['ship'].get('seed')}"
        if sea
        else "regular sea"
    )
    return [
        f"### Clairvoyant bound: {s['scenario']} ({sea_text}; what-ifs: {what})",
        "",
        f"The best any controller could do knowing the whole ship record: window "
        f"{hz['window_s']:g} s after a {hz['warmup_s']:g} s warm-up from the {hz['start']} "
        f"start. Ship over the window: roll {rec['roll_rms_deg']:.2f} deg rms "
        f"({rec['roll_max_abs_deg']:.2f} peak), pitch {rec['pitch_rms_deg']:.2f} deg rms "
        f"({rec['pitch_max_abs_deg']:.2f} peak); heave {rec['heave_rms_m_left_out']:.3g} m rms "
        "is left out (the linear model has no heave input).",
        "",
    ]


def _md_angles(s: Mapping[str, Any]) -> list[str]:
    """Per angle and on average."""
    f = md_number
    lines = [
        f"Half peak-to-peak and rms / deg; reductions against the {s['reference']} "
        "uncontrolled run; the optimum's statistics on the run's grid.",
        "",
        "| angle | uncontrolled (Exudyn) p-p/2, rms | uncontrolled (linear) p-p/2, rms | "
        "pretension only | bound | reduction % | on the run's grid % | rms | rms reduction % "
        "| mean | peak abs |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for a, e in s["angles"].items():
        lines.append(
            f"| {a} | {f(e['uncontrolled_exudyn_deg'])}, {f(e['uncontrolled_exudyn_rms_deg'])} "
            f"| {f(e['uncontrolled_linear_deg'])}, {f(e['uncontrolled_linear_rms_deg'])} | "
            f"{f(e['pretension_deg'])} | {f(e['bound_deg'])} | {f(100 * e['reduction'], 1)} | "
            f"{f(100 * e['run_grid_reduction'], 1)} | {f(e['rms_deg'])} | "
            f"{f(100 * e['rms_reduction'], 1)} | {f(e['mean_deg'])} | {f(e['max_abs_deg'])} |"
        )
    av = s["average"]
    lines.append(
        f"| **average** | | | {f(100 * av['pretension_reduction'], 1)} % | | "
        f"**{f(100 * av['reduction'], 1)}** | {f(100 * av['run_grid_reduction'], 1)} | | "
        f"{f(100 * av['rms_reduction'], 1)} | | |"
    )
    return lines


def _md_tail(s: Mapping[str, Any]) -> list[str]:
    """Per tagline, the positioning requirement, the LP and its check."""
    lines = ["", *md_taglines(s["taglines"])]
    lines += md_positioning(s["offset_constraint"], " over the window")
    lp = s["lp"]
    lines += [
        "",
        f"LP ({lp['status']}): {lp['variables']} unknowns ({lp['command_samples_per_tagline']} "
        f"command samples per tagline, {lp['control_dt_s'] * 1000:.0f} ms apart, linearly "
        f"interpolated; angles on a {lp['grid_dt_s'] * 1000:.0f} ms grid), {lp['rows']} rows, "
        f"{lp['nonzeros']} nonzeros, HiGHS {lp['solve_s']:.1f} s ({lp['solves']} solve"
        f"{'s' if lp['solves'] > 1 else ''}). On the run's grid the optimum gives "
        f"{100 * lp['reduction_error']:.2f} points less, its tensions are within "
        f"{lp['band_violation_N']:.3g} N of the bands and change by at most "
        f"{lp['tension_step_max_N']:.3g} N per step (limit {lp['tension_step_limit_N']:.3g} N).",
    ]
    return lines


def format_md(result: BoundReport) -> str:
    """The clairvoyant bound as Markdown: per angle and on average, per tagline, the LP."""
    s = result.summary
    return "\n".join([*_md_header(s), *_md_angles(s), *_md_tail(s)])
