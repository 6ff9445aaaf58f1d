"""The targets set for the positioning controller (MtapsPositioner + `mtaps design-controller`).

Slow: every run is the real chain (ShipMotion.fmu, the Exudyn crane, MtapsPositioner.fmu with
the scenario's committed design under scenarios/designs/), 120 s, metrics over the last 60 s,
reductions of the half peak-to-peak of the crane-frame angles against the uncontrolled run
(taglines detached) at the same sea. Targets:
- average reduction within 2 points of the bound (rig condition 1, sea states 4 and 5; beam in
  the ASPD); >= 90 % on theta1 and psi1 with a regular payload on the hook (Table 4);
- every tension inside [F_s - delta, F_s + delta], no slack line; mean offsets of theta1 and
  psi1 under 0.5 deg;
- ship periods 10 % off the design's lose at most 5 points of average reduction;
- ship amplitudes 30 % above the design's keep every tension in its band.
A missed target is a strict xfail whose reason gives the measured numbers and the cause.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import pytest

from orchestrator.run import run_scenario
from orchestrator.scenario.reader import parse_scenario
from orchestrator.system import SHIP_PRESETS, controller_params, plant_params

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "scenarios" / "paper"
ANGLES = ("theta1", "psi1", "theta2", "psi2")
#: the best average reduction any controller reaches inside the bands (`mtaps bound`, the
#: periodic optimum on the linear plant; no positioning constraint), the feasibility study's
#: figures for these three cases
BOUND = {"table5_condition_1": 0.781, "table2_sea_state_4": 0.722, "table2_sea_state_5": 0.648}

CASES = {
    "table5_condition_1": 4,
    "table2_sea_state_4": 4,
    "table2_sea_state_5": 4,
    "table4_condition_1": 2,
    "table4_condition_2": 2,
}


def _raw(case: str) -> dict:
    return tomllib.loads((PAPER / f"{case}_positioning.toml").read_text())


_CACHE: dict[tuple[str, str], dict] = {}


def _run(raw: dict, case: str, tmp: Path, fmu_dir: Path, label: str) -> dict:
    """metrics.json of a run (plus the bands in force); runs of the design sea ("ctl", "unc")
    are shared by the tests of a case."""
    key = (case, label)
    if label in ("ctl", "unc") and key in _CACHE and raw == _CACHE[key]["_raw"]:
        return _CACHE[key]
    sc = parse_scenario(copy.deepcopy(raw), PAPER / f"{case}_positioning.toml", fmu_dir)
    res = run_scenario(sc, tmp / label, progress=False)
    assert res.error is None, res.error
    m = res.metrics
    p = plant_params(sc)
    cp = controller_params(p, sc.controller_params)
    m["bands"] = [(cp[f"F_s_{j}"], cp[f"delta_{j}"]) for j in range(1, 5)]
    m["_raw"] = copy.deepcopy(raw)
    _CACHE[key] = m
    return m


def _ship(raw: dict, period_scale: float = 1.0, amplitude_scale: float = 1.0) -> dict:
    """The scenario with its sea's periods and amplitudes scaled (explicit [ship] values)."""
    out = copy.deepcopy(raw)
    preset = SHIP_PRESETS[out["ship"].get("preset", "calm")]
    ship = {"preset": out["ship"].get("preset", "calm")}
    for axis in ("roll", "pitch"):
        ship[f"{axis}_period"] = preset[f"{axis}_period"] * period_scale
        ship[f"{axis}_amplitude_deg"] = math.degrees(preset[f"{axis}_amplitude"]) * amplitude_scale
    out["ship"] = ship
    return out


def _uncontrolled(raw: dict) -> dict:
    out = copy.deepcopy(raw)
    out["controller"] = {"mode": "off"}
    out.pop("paper", None)
    return out


def _reductions(ctl: dict, unc: dict, n: int) -> list[float]:
    a, b = ctl["angles_deg"], unc["angles_deg"]
    return [1.0 - a[k]["amplitude"] / b[k]["amplitude"] for k in ANGLES[:n]]


def _band_problems(m: dict) -> list[str]:
    """Every tension (commanded and measured) inside its band, none slack."""
    t = m["tension_N"]
    out = []
    for j, (fs, dl) in enumerate(m["bands"]):
        lo, hi = t["min"][j], t["max"][j]
        if lo < fs - dl - 1e-9 or hi > fs + dl + 1e-9:
            out.append(
                f"tagline {j + 1}: [{lo:.6g}, {hi:.6g}] N outside [{fs - dl:g}, {fs + dl:g}]"
            )
        if lo <= 0.0:
            out.append(f"tagline {j + 1}: slack ({lo:.6g} N)")
    return out


def _summary(m: dict, n: int) -> str:
    a = m["angles_deg"]
    return (
        ", ".join(
            f"{k} {a[k]['amplitude']:.2f}/{a[k]['mean']:+.2f}/{a[k]['max_abs']:.2f}"
            for k in ANGLES[:n]
        )
        + " deg (half p-p/mean/peak)"
    )


def _xfail(reason: str) -> pytest.MarkDecorator:
    return pytest.mark.xfail(strict=True, reason=" ".join(reason.split()))


# ---- reduction, bands, offsets at the design sea ---------------------------------------------

REDUCTION = [
    pytest.param(
        "table5_condition_1",
        marks=_xfail(
            "measured 53.7 % average (theta1 33.9, psi1 98.8, theta2 28.2, psi2 53.9) against the "
            "bound 78.1 %: 24.4 points short. Positioning costs most of the band: the pretensions "
            "alone put theta1 at +5.8 deg; to hold its mean under 0.5 deg the F tagline sits at "
            "its band minimum (15 N, 66 % of the window at the edge) and K at 41.4 of 45 N, so F "
            "and K have almost nothing left for the swing. The bound has no positioning "
            "constraint: the same design without it (mtaps design-controller --set "
            "offset_tolerance_deg=20) reaches 75.5 % (theta1 99.0, psi1 98.7, theta2 49.5, psi2 "
            "54.8), 2.6 points from the bound, with theta1 hanging 9.2 deg off vertical."
        ),
    ),
    pytest.param(
        "table2_sea_state_4",
        marks=_xfail(
            "measured 58.9 % average (theta1 96.9, psi1 83.5, theta2 38.2, psi2 16.8) against the "
            "bound 72.2 %: 13.3 points short, in the beam angles. The law is linear (LTI + the "
            "band clamp): its commands are sinusoids at the roll and pitch frequencies, while "
            "the bound's periodic optimum uses every harmonic the band allows (square-like "
            "commands, flat-topped residuals). Positioning is not the cause here: without it "
            "(--set offset_tolerance_deg=20) 58.7 %."
        ),
    ),
    pytest.param(
        "table2_sea_state_5",
        marks=_xfail(
            "measured 46.6 % average (theta1 67.9, psi1 83.2, theta2 19.1, psi2 16.1) against the "
            "bound 64.8 %: 18.2 points short, for the same reason as sea state 4 (sinusoidal "
            "commands against the bound's full waveforms); at sea state 5 the band no longer "
            "nulls theta1 either. Without positioning 48.2 %."
        ),
    ),
]


@pytest.mark.parametrize("case", REDUCTION)
def test_average_reduction_near_the_bound(case: str, tmp_path: Path, fmu_dir: Path) -> None:
    raw = _raw(case)
    ctl = _run(raw, case, tmp_path, fmu_dir, "ctl")
    unc = _run(_uncontrolled(raw), case, tmp_path, fmu_dir, "unc")
    red = _reductions(ctl, unc, 4)
    avg = sum(red) / 4
    per = [round(100 * r, 1) for r in red]
    print(f"{case}: average {100 * avg:.1f} % (bound {100 * BOUND[case]:.1f} %), per angle {per}")
    print(f"  with: {_summary(ctl, 4)}; without: {_summary(unc, 4)}")
    assert avg >= BOUND[case] - 0.02


TABLE4 = [
    pytest.param(
        "table4_condition_1",
        marks=_xfail(
            "measured theta1 58.0 %, psi1 99.0 %: theta1 is 32 points short. The pretensions "
            "alone pull the hook +5.2 deg toward F; holding its mean under 0.5 deg puts F at its "
            "band minimum (15 N, 60 % of the window at the edge), so only K (and S/N's small x "
            "components) act on theta1. Without positioning (--set offset_tolerance_deg=20) the "
            "same law gives theta1 99.5 %, psi1 99.0 %, with theta1 5.0 deg off vertical."
        ),
    ),
    pytest.param(
        "table4_condition_2",
        marks=_xfail(
            "measured theta1 44.8 %, psi1 92.1 %: theta1 is 45 points short, for the same reason "
            "as condition 1 (positioning takes F to its band minimum). Without positioning "
            "theta1 99.4 %, psi1 92.5 %, theta1 4.1 deg off vertical."
        ),
    ),
]


@pytest.mark.parametrize("case", TABLE4)
def test_table4_hook_angles_reduced_90_percent(case: str, tmp_path: Path, fmu_dir: Path) -> None:
    raw = _raw(case)
    ctl = _run(raw, case, tmp_path, fmu_dir, "ctl")
    unc = _run(_uncontrolled(raw), case, tmp_path, fmu_dir, "unc")
    red = _reductions(ctl, unc, 2)
    print(f"{case}: theta1 {100 * red[0]:.1f} %, psi1 {100 * red[1]:.1f} %; {_summary(ctl, 2)}")
    assert min(red) >= 0.90


@pytest.mark.parametrize("case", list(CASES))
def test_bands_and_offsets(case: str, tmp_path: Path, fmu_dir: Path) -> None:
    """Every tension in band, no slack line, |mean theta1|, |mean psi1| < 0.5 deg."""
    ctl = _run(_raw(case), case, tmp_path, fmu_dir, "ctl")
    a = ctl["angles_deg"]
    print(f"{case}: {_summary(ctl, CASES[case])}; tensions {ctl['tension_N']}")
    assert not _band_problems(ctl)
    assert abs(a["theta1"]["mean"]) < 0.5 and abs(a["psi1"]["mean"]) < 0.5


# ---- robustness: a sea the design was not made for -----------------------------------------


DETUNED = [
    pytest.param(
        case,
        scale,
        id=f"{case}-periods{'-' if scale < 1 else '+'}10pct",
        marks=_xfail(
            "measured 52.1 % with both periods 10 % longer against 58.9 % at the design sea: "
            "6.8 points lost (psi1 83.5 -> 74.7 %, psi2 16.8 -> 1.4 %). The linear model "
            "predicts 60.8 % there (1.2 points lost). The Exudyn plant's roll x pitch "
            "intermodulation line at f_roll + f_pitch = 0.2214 Hz, which the linear model lacks, "
            "falls next to the plant's 0.225 Hz pendulum mode in the longer sea (0.244 Hz at the "
            "design sea): it carries most of the controlled psi1 (0.55 of 0.67 deg half p-p) and "
            "0.93 deg of psi2, and the taglines damp that mode only to a damping ratio of 0.014 "
            "(closed loop, design.json)."
        )
        if (case, scale) == ("table2_sea_state_4", 1.1)
        else (),
    )
    for case in CASES
    for scale in (0.9, 1.1)
]


@pytest.mark.parametrize(("case", "scale"), DETUNED)
def test_detuned_periods_lose_at_most_5_points(
    case: str, scale: float, tmp_path: Path, fmu_dir: Path
) -> None:
    raw, n = _raw(case), CASES[case]
    ctl0 = _run(raw, case, tmp_path, fmu_dir, "ctl")
    design = sum(_reductions(ctl0, _run(_uncontrolled(raw), case, tmp_path, fmu_dir, "unc"), n)) / n
    off = _ship(raw, period_scale=scale)
    ctl = _run(off, case, tmp_path, fmu_dir, "ctl_off")
    red = sum(_reductions(ctl, _run(_uncontrolled(off), case, tmp_path, fmu_dir, "unc_off"), n)) / n
    print(f"{case} periods x{scale}: {100 * red:.1f} % vs {100 * design:.1f} % at the design sea")
    assert not _band_problems(ctl)
    assert red >= design - 0.05


@pytest.mark.parametrize("case", list(CASES))
def test_amplitudes_plus_30_percent_keep_the_bands(
    case: str, tmp_path: Path, fmu_dir: Path
) -> None:
    ctl = _run(_ship(_raw(case), amplitude_scale=1.3), case, tmp_path, fmu_dir, "ctl")
    print(f"{case} amplitudes x1.3: {_summary(ctl, CASES[case])}; tensions {ctl['tension_N']}")
    assert not _band_problems(ctl)
