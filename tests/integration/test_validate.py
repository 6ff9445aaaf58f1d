"""`mtaps validate` on real FMUs: the real controller, deliberately broken variants built from
the real sources, bad input; and the threshold and report logic on small synthetic data."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gateway.record import RECORD_NAME, CheckResult, RecordError, load_record, require_valid
from gateway.validation.closed_loop import (
    RunOutcome,
    band_violations,
    check_determinism,
    fault_problems,
    fault_rows,
    reduction_problems,
)
from gateway.validation.report import verdict_table
from gateway.validation.results import CHECKS
from gateway.validation.rigfile import DEFAULT_RIG, ValidationInputError, load_rig
from gateway.validation.timing import check_open_loop_bands, check_timing
from tests.conftest import REPO
from tests.variants import NO_CLAMP, WRONG_SIGN, build_controller_variant

# Checks the real controller may fail on the paper's rig, honestly (not tuned away); empty:
# it passes all. (The FMUs ramp into and out of the safe state over transfer_s; the rig file
# gates the transient at max_transient_swing_ratio, see test below.)
KNOWN_FAILURES: set[str] = set()


def run_mtaps(*args: object) -> subprocess.CompletedProcess:
    """`mtaps ARGS` as the console script runs it (orchestrator.cli imported as itself: under
    `python -m orchestrator.cli` the CLI module is __main__, and a UsageError raised by a
    subcommand's handler is a different class from the one main() catches)."""
    return subprocess.run(
        [sys.executable, "-c", "import sys; from orchestrator.cli import main; sys.exit(main())"]
        + [str(a) for a in args],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        timeout=600,
    )


ONE_CASE = """[[cases]]
condition = "rig_condition_2"
suspension = "aspd"
payload = "sbp"
angles = ["theta1", "psi1", "theta2", "psi2"]
"""


def untimed(text: str) -> str:
    """A rig file's text with timing budgets no machine misses (10 s): the tests check that
    the timing check runs and reports its figures, never how fast this machine is (speed is
    measured by bench/fmu_step.py; the budget logic by test_timing_budget_logic)."""
    text, n = re.subn(r"(?m)^(p99_budget_s|max_budget_s) = .*$", r"\1 = 10.0", text)
    assert n == 2, "paper_rig.toml changed shape: update untimed"
    return text


def quick_rig_text() -> str:
    """The paper's rig with one case (condition 2, beam in the ASPD) and 5000 timing steps:
    enough to see a broken controller fail, in a fraction of the time."""
    text = untimed(DEFAULT_RIG.read_text())
    text, n_cases = re.subn(r"\[\[cases\]\].*?(?=\n\[controller\])", ONE_CASE, text, flags=re.S)
    text, n_steps = re.subn(r"(?m)^steps = 100000$", "steps = 5000", text)
    text, n_detuned = re.subn(r"(?m)^cases = \[0, 1\]", "cases = [0]", text)
    assert n_cases == 1 and n_steps == 1 and n_detuned == 1, (
        "paper_rig.toml changed shape: update quick_rig_text"
    )
    return text


@pytest.fixture(scope="module")
def quick_rig(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rig") / "quick_rig.toml"
    path.write_text(quick_rig_text())
    return path


@pytest.fixture(scope="module")
def real_validation(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("validate_real")
    rig = out / "paper_rig_untimed.toml"
    rig.write_text(untimed(DEFAULT_RIG.read_text()))
    fmu = fmu_dir / "MtapsController.fmu"
    proc = run_mtaps("validate", fmu, "--rig", rig, "--out", out, "--fmus", fmu_dir)
    return proc, out, fmu


# ---- the real controller on the paper's rig ------------------------------------------------------


def test_real_controller_passes_every_check(real_validation):
    proc, out, fmu = real_validation
    record = load_record(out / RECORD_NAME)
    assert set(record.failed_checks) == KNOWN_FAILURES, proc.stdout + proc.stderr
    assert proc.returncode == (1 if KNOWN_FAILURES else 0), proc.stderr
    assert [c.name for c in record.checks] == list(CHECKS)
    assert record.fmu_sha256 and Path(record.rig_file) == out / "paper_rig_untimed.toml"
    for name in CHECKS:  # one progress line per check, and a verdict table row
        assert re.search(rf"^\[\s*\d+/{len(CHECKS)}\] {name}\s+(PASS|FAIL)", proc.stdout, re.M)
        assert re.search(rf"^\| {name} \| (PASS|\*\*FAIL\*\*) \|", proc.stdout, re.M)
    if KNOWN_FAILURES:
        with pytest.raises(RecordError, match="FAIL"):
            require_valid(fmu, out / RECORD_NAME)
    else:
        assert require_valid(fmu, out / RECORD_NAME).passed


def test_real_controller_figures_are_in_the_record(real_validation):
    _, out, _ = real_validation
    checks = {c.name: c for c in load_record(out / RECORD_NAME).checks}
    rig = load_rig(DEFAULT_RIG)
    cases = checks["swing_reduction"].measured["cases"]
    assert set(cases) == {c.label for c in rig.cases}
    for figures in cases.values():
        assert figures["average_reduction"] >= rig.min_average_reduction
        # the peak |angle| beside the half peak-to-peak it is judged on: never below it, and
        # with the tension law theta1's peak holds the pretensions' offset (about 6 deg toward
        # F) that half peak-to-peak does not see
        for a, amp in figures["amplitude_on_deg"].items():
            assert (
                figures["peak_on_deg"][a] >= amp
                and figures["peak_off_deg"][a] >= (figures["amplitude_off_deg"][a])
            )
        theta1 = figures["peak_on_deg"]["theta1"] - figures["amplitude_on_deg"]["theta1"]
        assert theta1 > 3.0, figures
    extremes = checks["tension_bands"].measured["cases"]
    for e in extremes.values():
        for j in range(4):
            lo, hi = rig.band(j)
            assert lo <= e["cmd_min"][j] <= e["cmd_max"][j] <= hi
    timing = checks["timing"].measured
    assert timing["steps"] == 100_000
    assert 0 < timing["wall_median_s"] <= timing["wall_p99_s"] <= timing["wall_max_s"], timing
    assert checks["determinism"].passed and checks["determinism"].measured["differing"] == []
    nan_runs = checks["robust_nan_burst"].measured["runs"]
    assert all(r["fault_samples"] == 50 for r in nan_runs.values())  # 0.5 s at 100 Hz
    for r in nan_runs.values():  # the transient is measured, over the whole window
        assert r["transient_swing_ratio"] > 0 and r["judged_window_s"] < rig.window_s
        assert r["transient_swing_ratio"] <= rig.max_transient_swing_ratio


def report_cases(report: dict) -> dict:
    (swing,) = [c for c in report["checks"] if c["name"] == "swing_reduction"]
    return swing["measured"]["cases"]


def test_report_files_are_written(real_validation):
    _, out, _ = real_validation
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"] == ("fail" if KNOWN_FAILURES else "pass")
    assert [c["name"] for c in report["checks"]] == list(CHECKS)
    md = (out / "report.md").read_text()
    assert "## Verdict" in md and "paper average" in md
    assert "| peak without / deg | peak with / deg |" in md
    for label, c in report_cases(report).items():  # every row shows its run's peaks
        row = f"| {label} | theta1 | "
        line = next(x for x in md.splitlines() if x.startswith(row))
        assert line.endswith(
            f"| {c['peak_off_deg']['theta1']:.3f} | {c['peak_on_deg']['theta1']:.3f} |"
        ), line
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) == 8  # angles and tensions for each of the four cases
    for name in pngs:
        assert f"]({name})" in md
        assert (out / name).stat().st_size > 10_000


# ---- deliberately broken controllers -------------------------------------------------------------


@pytest.mark.parametrize(
    ("variant", "must_fail"),
    [
        pytest.param(WRONG_SIGN, {"swing_reduction"}, id="wrong_sign"),
        pytest.param(NO_CLAMP, {"tension_bands", "open_loop_bands"}, id="no_clamp"),
    ],
)
def test_broken_variant_fails_naming_the_check(variant, must_fail, fmu_dir, quick_rig, tmp_path):
    fmu = build_controller_variant(tmp_path / "variant", variant)
    out = tmp_path / "out"
    proc = run_mtaps("validate", fmu, "--rig", quick_rig, "--out", out, "--fmus", fmu_dir)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    record = load_record(out / RECORD_NAME)
    assert not record.passed
    assert must_fail <= set(record.failed_checks), record.failed_checks
    for name in must_fail:
        assert re.search(rf"^\| {name} \| \*\*FAIL\*\* \|", proc.stdout, re.M), proc.stdout
    assert "verdict: FAIL" in proc.stdout
    with pytest.raises(RecordError, match="FAIL"):
        require_valid(fmu, out / RECORD_NAME)
    # the static checks cannot tell: the variants are valid FMUs from the same build
    passed = {c.name for c in record.checks if c.passed}
    assert {"fmi_validation", "fmutool_check", "interface", "exports", "sources"} <= passed


# ---- bad input: exit 2, one clear message --------------------------------------------------------


def _assert_usage_error(proc, *phrases: str) -> None:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("mtaps validate: error:"), proc.stderr
    for phrase in phrases:
        assert phrase in proc.stderr, proc.stderr


def test_missing_fmu_is_exit_2(tmp_path, fmu_dir):
    proc = run_mtaps("validate", tmp_path / "nope.fmu", "--out", tmp_path, "--fmus", fmu_dir)
    _assert_usage_error(proc, "nope.fmu", "not found")
    assert not (tmp_path / RECORD_NAME).exists()


def test_a_file_that_is_not_an_fmu_is_exit_2(tmp_path, fmu_dir):
    bogus = tmp_path / "bogus.fmu"
    bogus.write_text("not a zip")
    proc = run_mtaps("validate", bogus, "--out", tmp_path, "--fmus", fmu_dir)
    _assert_usage_error(proc, "not an FMU")


def test_malformed_rig_file_is_exit_2(tmp_path, controller_fmu, fmu_dir):
    rig = tmp_path / "bad_rig.toml"
    text = quick_rig_text().replace("stop_s = 36.0", 'stop_s = "long"')
    rig.write_text(text.replace("[swing]\n", "[swing]\nthreshold = 0.5\n"))
    proc = run_mtaps("validate", controller_fmu, "--rig", rig, "--out", tmp_path, "--fmus", fmu_dir)
    _assert_usage_error(proc, "[run].stop_s", "[swing].threshold: unknown key")


def test_rig_file_that_is_not_toml_is_exit_2(tmp_path, controller_fmu, fmu_dir):
    rig = tmp_path / "broken.toml"
    rig.write_text("[run\nstep_s = 0.01\n")
    proc = run_mtaps("validate", controller_fmu, "--rig", rig, "--out", tmp_path, "--fmus", fmu_dir)
    _assert_usage_error(proc, "not valid TOML")


def test_help_explains_the_checks_and_exit_status():
    proc = run_mtaps("validate", "--help")
    assert proc.returncode == 0
    for word in ("swing_reduction", "robust_nan_burst", "timing", "--rig", "Exit status"):
        assert word in proc.stdout


# ---- threshold and report logic (no simulation) --------------------------------------------------


@pytest.fixture(scope="module")
def rig():
    return load_rig(DEFAULT_RIG)


def test_paper_rig_loads_with_its_cases_and_bands(rig):
    assert [c.label for c in rig.cases] == [
        "condition_1/sbp",
        "condition_1/regular",
        "condition_2/sbp",
        "condition_2/regular",
    ]
    assert [rig.band(j) for j in range(4)] == [(15, 45), (13, 37), (13, 37), (15, 45)]
    assert rig.step_s == 0.01 and rig.timing_steps == 100_000


def test_rig_problems_are_all_listed_with_their_keys(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(
        quick_rig_text()
        .replace("F_s = [30.0, 25.0, 25.0, 30.0]", "F_s = [30.0, 25.0]")
        .replace('payload = "sbp"', 'payload = "piano"')
        .replace("delays_steps = [1, 3]", "delays_steps = [0]")
    )
    with pytest.raises(ValidationInputError) as info:
        load_rig(path)
    text = str(info.value)
    for phrase in ("[bands].F_s", "[cases #1].payload", "[robustness].delays_steps"):
        assert phrase in text


def test_reduction_threshold_logic(rig):
    assert reduction_problems({"theta1": 0.5, "psi1": 0.3}, rig) == []
    low = reduction_problems({"theta1": 0.1, "psi1": 0.1}, rig)
    assert len(low) == 1 and "average reduction 10.0% < 15%" in low[0]
    worse = reduction_problems({"theta1": 0.9, "psi1": -0.05}, rig)
    assert worse == ["psi1 reduction -5.0% < 0%"]
    assert reduction_problems({"theta1": math.nan}, rig)  # NaN never passes


def _series(cmd: list[float], meas: list[float]) -> dict[str, np.ndarray]:
    s = {}
    for j in range(4):
        s[f"controller.tension_cmd_{j + 1}"] = np.array([cmd[j], 30.0])
        s[f"crane.tension_meas_{j + 1}"] = np.array([meas[j], 30.0])
    return s


def test_band_logic(rig):
    inside = [15.0, 13.0, 37.0, 45.0]
    assert band_violations(_series(inside, inside), rig) == []
    out = band_violations(_series([45.1, 13.0, 25.0, 30.0], [15.0, 12.9, 25.0, 30.0]), rig)
    assert len(out) == 2
    assert "tagline 1 commanded" in out[0] and "tagline 2 measured" in out[1]
    nan = band_violations(_series([math.nan, 25.0, 25.0, 30.0], inside), rig)
    assert any("not finite" in p for p in nan)


def test_fault_logic(rig):
    first, last = fault_rows(rig)  # NaN inputs in steps k..k+n-1: rows k+1..k+n
    k = round(rig.nan_burst.start_s / rig.step_s)
    n = round(rig.nan_burst.duration_s / rig.step_s)
    assert (first, last) == (k + 1, k + n) and n == 50
    fault = np.zeros(3601, dtype=int)
    assert fault_problems(fault, rig, burst=False) == []
    assert fault_problems(fault, rig, burst=True)  # never raised
    fault[first : last + 1] = 1
    assert fault_problems(fault, rig, burst=True) == []
    assert fault_problems(fault, rig, burst=False)  # raised without a sensor fault
    late = fault.copy()
    late[first] = 0
    assert "not raised" in fault_problems(late, rig, burst=True)[0]
    stuck = fault.copy()
    stuck[last + 1 : last + 5] = 1
    assert "not cleared" in fault_problems(stuck, rig, burst=True)[0]


def test_determinism_compares_bits():
    a = {"time": np.arange(3.0), "x": np.array([0.1, math.nan, 0.3])}
    same = RunOutcome("a", a)
    assert check_determinism(same, RunOutcome("b", {k: v.copy() for k, v in a.items()})).passed
    b = {"time": a["time"].copy(), "x": np.array([0.1, math.nan, np.nextafter(0.3, 1)])}
    result = check_determinism(same, RunOutcome("b", b))
    assert not result.passed and result.measured["differing"] == ["x"]
    assert not check_determinism(same, RunOutcome("c", None, "crashed")).passed


def test_timing_budget_logic(rig):
    n = 1000
    fast = {
        "wall_ns": np.full(n, 10_000),
        "cpu_ns": np.full(n, 9_000),
        "recheck_wall_ns": np.full(100, 10_000),
    }
    assert check_timing(fast, rig).passed
    spiky = {k: v.copy() for k, v in fast.items()}
    spiky["wall_ns"][:5] = 8_000_000  # preemption: single samples, gone when re-timed
    spiky["cpu_ns"][:5] = 3_000_000
    result = check_timing(spiky, rig)
    assert result.passed and result.measured["wall_max_s"] == 8e-3
    spiky["recheck_wall_ns"][0] = 3_000_000  # one input takes 3 ms on every repeat
    result = check_timing(spiky, rig)
    assert not result.passed and "worst case 3000.0 us > budget 2000.0 us" in result.detail
    slow = {**fast, "wall_ns": np.full(n, 600_000)}
    assert "p99 600.0 us > budget" in check_timing(slow, rig).detail
    assert not check_timing({"error": "crashed"}, rig).passed


def test_open_loop_band_logic(rig):
    cmd = np.tile([30.0, 25.0, 25.0, 30.0], (4, 1))
    bad = np.array([False, True, False, False])
    fault = np.array([0, 1, 0, 0])
    assert check_open_loop_bands({"cmd": cmd, "fault": fault, "bad": bad}, rig).passed
    cmd[2, 0] = 50.0
    fault[1] = 0
    result = check_open_loop_bands({"cmd": cmd, "fault": fault, "bad": bad}, rig)
    assert not result.passed
    assert any("tension_cmd_1 outside" in p for p in result.measured["problems"])
    assert any("fault not raised" in p for p in result.measured["problems"])


def test_verdict_table_marks_failures():
    table = verdict_table(
        [CheckResult("exports", True, "all 44"), CheckResult("timing", False, "p99 | slow")]
    )
    lines = table.splitlines()
    assert lines[2] == "| exports | PASS | all 44 |"
    assert lines[3] == "| timing | **FAIL** | p99 \\| slow |"


def test_deployed_parameters_must_be_the_validated_ones(fmu_dir: Path):
    """The gateway sets no parameter: a rig file that validates other gains than the FMU's
    start values must fail, naming the parameter."""
    import dataclasses

    from gateway.validation.static_checks import check_deployed_parameters

    rig = load_rig(DEFAULT_RIG)
    fmu = fmu_dir / "MtapsController.fmu"
    assert check_deployed_parameters(fmu, rig).passed
    other = dataclasses.replace(rig, controller_params={"B": 100.0})
    result = check_deployed_parameters(fmu, other)
    assert not result.passed and "B: the gateway deploys 480.94" in result.detail


# ---- MtapsPositioner: its own spec, its own table of the rig file --------------------------------

# Checks the deployed positioner fails on the paper's rig, honestly (see the report for the
# measured figures). While fmus/positioner/defaults.toml holds the placeholder (nx = 0: it
# commands the pretensions u0 = F_s, no control), every closed-loop swing check fails; with a
# design deployed (nx > 0), POSITIONER_DESIGN_FAILURES.
POSITIONER_DESIGN_FAILURES: set[str] = set()
POSITIONER_PLACEHOLDER_FAILURES: set[str] = {
    "swing_reduction",
    "mean_offset",
    "robust_noise",
    "robust_delay",
    "robust_dropout",
    "robust_nan_burst",
    "robust_detuned_sea",
}


def positioner_rig_text() -> str:
    """The paper's rig, condition 1 with the beam only (the design's plant) and its detuned
    sea, 5000 timing steps, untimed budgets."""
    text = untimed(DEFAULT_RIG.read_text())
    one = ONE_CASE.replace("rig_condition_2", "rig_condition_1")
    text, n_cases = re.subn(r"\[\[cases\]\].*?(?=\n\[controller\])", one, text, flags=re.S)
    text, n_steps = re.subn(r"(?m)^steps = 100000$", "steps = 5000", text)
    text, n_detuned = re.subn(r"(?m)^cases = \[0, 1\]", "cases = [0]", text)
    assert n_cases == n_steps == n_detuned == 1, "paper_rig.toml changed shape"
    return text


@pytest.fixture(scope="module")
def positioner_validation(fmu_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("validate_positioner")
    rig = out / "positioner_rig.toml"
    rig.write_text(positioner_rig_text())
    fmu = fmu_dir / "MtapsPositioner.fmu"
    proc = run_mtaps("validate", fmu, "--rig", rig, "--out", out, "--fmus", fmu_dir)
    return proc, out, fmu


def test_positioner_is_validated_against_its_own_spec_and_table(positioner_validation):
    proc, out, _ = positioner_validation
    record = load_record(out / RECORD_NAME)
    assert (record.model, record.mode) == ("MtapsPositioner", "positioning")
    assert "(MtapsPositioner, mode positioning)" in proc.stdout
    checks = {c.name: c for c in record.checks}
    assert [c.name for c in record.checks] == list(CHECKS)
    static = ("fmi_validation", "fmutool_check", "interface", "exports", "sources")
    assert all(checks[n].passed for n in (*static, "deployed_parameters")), proc.stdout
    assert "fmus/positioner/variables.toml" in checks["interface"].detail
    assert checks["interface"].measured["required"] > 1800  # the matrices are part of it
    assert "sample_time 0.01 s" in checks["deployed_parameters"].detail
    nx = checks["deployed_parameters"].measured["nx"]
    known = POSITIONER_DESIGN_FAILURES if nx > 0 else POSITIONER_PLACEHOLDER_FAILURES
    assert set(record.failed_checks) == known, proc.stdout
    assert proc.returncode == (1 if known else 0), proc.stderr
    # the design sea and its detuned twin were run; the offsets are gated for the positioner
    detuned = checks["robust_detuned_sea"].measured["runs"]["condition_1/sbp"]
    assert detuned["ship"] == {"roll_period": 6.6, "pitch_period": 11.0}
    offsets = checks["mean_offset"].measured
    assert set(offsets["runs"]) == {"condition_1/sbp", "condition_1/sbp detuned"}
    assert offsets["max_mean_offset_deg"] == pytest.approx(0.5)
    # every command inside its band, whatever the design does to the swing
    assert checks["tension_bands"].passed and checks["no_slack"].passed
    timing = checks["timing"].measured
    assert timing["nx"] == 32 and timing["steps"] == 5000
    assert checks["open_loop_bands"].passed and checks["determinism"].passed
    print("\n" + verdict_table(record.checks))


def test_positioner_runs_see_the_ship_motion(fmu_dir: Path):
    """Every closed-loop run of the positioner feeds ship roll, pitch and rates into its IMU
    inputs, and the uncontrolled baseline has the taglines detached."""
    from gateway.validation.closed_loop import build_scenario, run_specs

    rig = load_rig(DEFAULT_RIG).for_model("MtapsPositioner")
    fmu = fmu_dir / "MtapsPositioner.fmu"
    for spec in run_specs(rig):
        sc = build_scenario(spec, rig, fmu, fmu_dir)
        wired = {c.target: c.source for c in sc.connections}
        for s in ("roll", "pitch", "roll_dot", "pitch_dot"):
            assert wired[f"controller.{s}"] == f"ship.{s}", spec.key
        assert sc.controller_mode == "positioning" and sc.controller_fmu == fmu
        assert sc.taglines == spec.controlled, spec.key


def test_positioner_with_another_sample_time_is_refused(fmu_dir: Path, tmp_path: Path):
    """A rig whose loop runs at 50 Hz: the positioner (designed for 10 ms) fails
    deployed_parameters naming sample_time, and nothing is simulated."""
    rig = tmp_path / "rig_50hz.toml"
    text = positioner_rig_text().replace("step_s = 0.01", "step_s = 0.02")
    rig.write_text(text)
    out = tmp_path / "out"
    fmu = fmu_dir / "MtapsPositioner.fmu"
    proc = run_mtaps("validate", fmu, "--rig", rig, "--out", out, "--fmus", fmu_dir)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    checks = {c.name: c for c in load_record(out / RECORD_NAME).checks}
    assert not checks["deployed_parameters"].passed
    assert (
        "sample_time: the FMU steps only at 0.01 s (100 Hz)" in checks["deployed_parameters"].detail
    )
    assert "0.02 s (50 Hz)" in checks["deployed_parameters"].detail
    for name in CHECKS[CHECKS.index("swing_reduction") :]:
        assert not checks[name].passed and checks[name].detail.startswith("not run: sample_time")
    assert "simulating" not in proc.stdout


def test_an_fmu_that_is_no_controller_fails_the_interface(fmu_dir: Path, tmp_path: Path):
    proc = run_mtaps("validate", fmu_dir / "ShipMotion.fmu", "--out", tmp_path, "--fmus", fmu_dir)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    checks = {c.name: c for c in load_record(tmp_path / RECORD_NAME).checks}
    assert "'ShipMotion' is not a controller FMU of mtaps" in checks["interface"].detail
    assert checks["swing_reduction"].detail.startswith("not run")


# ---- the rig file's tables per controller, the detuned sea, offsets (no simulation) --------------


def test_rig_file_applies_per_controller_model(rig):
    ctrl = rig.for_model("MtapsController")
    assert ctrl.mode == "tension_law" and ctrl.max_mean_offset is None
    assert [c.label for c in ctrl.cases] == [c.label for c in rig.cases]
    assert ctrl.detuned.cases == (0, 1) and ctrl.detuned.period_factor == 1.1
    pos = rig.for_model("MtapsPositioner")
    assert pos.mode == "positioning" and pos.model == "MtapsPositioner"
    assert pos.cases == ctrl.cases and pos.detuned.cases == (0, 1)
    assert pos.max_mean_offset == pytest.approx(math.radians(0.5), rel=1e-6)
    assert pos.offset_angles == ("theta1", "psi1")
    with pytest.raises(ValidationInputError, match="ShipMotion"):
        rig.for_model("ShipMotion")
    # a rig that only carries the beam restricts the positioner to its design's plant
    beam = dataclasses.replace(
        rig,
        setups={
            **rig.setups,
            "positioner": dataclasses.replace(rig.setups["positioner"], payloads=("sbp",)),
        },
    )
    only = beam.for_model("MtapsPositioner")
    assert [c.label for c in only.cases] == ["condition_1/sbp", "condition_2/sbp"]
    assert only.detuned.cases == (0,) and only.determinism_case == 0


def test_detuned_sea_runs_and_ship(rig):
    from gateway.validation.closed_loop import detuned_ship, run_specs

    ctrl = rig.for_model("MtapsController")
    keys = [s.key for s in run_specs(ctrl)]
    assert keys.count("condition_1_sbp/detuned_on") == 1
    assert "condition_1_regular/detuned_off" in keys and "condition_2_sbp/detuned_on" not in keys
    assert detuned_ship(ctrl.cases[0], ctrl) == {"roll_period": 6.6, "pitch_period": 11.0}
    assert len(keys) == 4 * 7 + 2 * 2 + 1


def test_rig_file_table_problems_name_their_keys(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(
        quick_rig_text()
        .replace('mode = "positioning"', 'mode = "tension_law"\npayloads = ["piano"]')
        .replace("period_factor = 1.1", "period_factor = 1.0")
        .replace("cases = [0]", "cases = [3]")
    )
    with pytest.raises(ValidationInputError) as info:
        load_rig(path)
    text = str(info.value)
    for phrase in (
        "[positioner].payloads",
        "[positioner].mode: bad value 'tension_law'",
        "[robustness.detuned_sea].period_factor",
        "[robustness.detuned_sea].cases",
    ):
        assert phrase in text, text


def _offset_runs(theta1_on: float, off: float = 0.0) -> dict[str, RunOutcome]:
    """Synthetic runs: theta1 = offset + 3 deg at the pitch period + 1 deg at the roll period,
    psi1 = 4 deg at the roll period (each case's own sea, the detuned one too)."""
    from gateway.validation.closed_loop import ship_periods

    t = np.arange(0.0, 36.005, 0.01)
    rig = load_rig(DEFAULT_RIG).for_model("MtapsPositioner")

    def series(mean: float, roll: float, pitch: float) -> dict[str, np.ndarray]:
        wr, wp = 2 * np.pi / roll, 2 * np.pi / pitch
        theta1 = mean + np.radians(3.0) * np.sin(wp * t) + np.radians(1.0) * np.cos(wr * t)
        return {"time": t, "crane.theta1": theta1, "crane.psi1": np.radians(4.0) * np.sin(wr * t)}

    runs = {}
    for case in rig.cases:
        roll, pitch = ship_periods(case)
        for kind, mean in (("on", theta1_on), ("off", off)):
            runs[f"{case.slug}/{kind}"] = RunOutcome(kind, series(mean, roll, pitch))
    for k in rig.detuned.cases:
        case = rig.cases[k]
        roll, pitch = 1.1 * np.array(ship_periods(case))
        for kind, mean in (("on", theta1_on), ("off", off)):
            runs[f"{case.slug}/detuned_{kind}"] = RunOutcome(kind, series(mean, roll, pitch))
    return runs


def test_mean_offset_logic(rig):
    """The offset is the fitted constant (the ship's harmonics removed), whatever part of a
    period the window holds; the plain mean is reported beside it and is biased here."""
    from gateway.validation.closed_loop import check_mean_offset

    pos = rig.for_model("MtapsPositioner")
    ok = check_mean_offset(pos, _offset_runs(math.radians(0.3)))
    assert ok.passed, ok.detail
    c1 = ok.measured["runs"]["condition_1/sbp"]
    assert c1["offset_on_deg"]["theta1"] == pytest.approx(0.3, abs=1e-6)
    assert c1["offset_on_deg"]["psi1"] == pytest.approx(0.0, abs=1e-6)
    assert abs(c1["mean_on_deg"]["theta1"] - 0.3) > 0.1  # 24 s = 2.4 pitch periods of 10 s
    assert c1["ship_periods_s"] == [6.0, 10.0]
    bad = check_mean_offset(pos, _offset_runs(math.radians(-0.7)))
    assert not bad.passed
    # every case and detuned sea, theta1 only
    assert len(bad.measured["problems"]) == len(pos.cases) + len(pos.detuned.cases)
    assert "theta1 offset -0.70 deg" in bad.detail
    # the tension law is not gated: the same offsets are reported, the check passes
    ctrl = dataclasses.replace(pos, mode="tension_law", max_mean_offset=None)
    reported = check_mean_offset(ctrl, _offset_runs(math.radians(6.0)))
    assert reported.passed and "not gated for tension_law" in reported.detail
    assert "6.00 deg" in reported.detail


def test_record_names_model_and_mode_and_refuses_old_records(tmp_path, fmu_dir: Path):
    from gateway.record import make_record, sha256_file, write_record
    from tests.records import passing_checks

    fmu = fmu_dir / "MtapsPositioner.fmu"
    rec = make_record(
        fmu, sha256_file(fmu), passing_checks(), DEFAULT_RIG, "MtapsPositioner", "positioning"
    )
    path = write_record(rec, tmp_path / RECORD_NAME)
    back = load_record(path)
    assert (back.model, back.mode) == ("MtapsPositioner", "positioning") and back.passed
    data = json.loads(path.read_text())
    del data["model"], data["mode"]
    data["format"] = "mtaps-validation-record/1"  # a record in the older format 1
    path.write_text(json.dumps(data))
    with pytest.raises(RecordError, match="older format"):
        load_record(path)


def test_positioner_deployed_parameters_must_be_the_validated_ones(fmu_dir: Path):
    """A rig file that deploys another design entry than the FMU carries fails, naming it."""
    from gateway.validation.static_checks import check_deployed_parameters, start_values

    rig = load_rig(DEFAULT_RIG).for_model("MtapsPositioner")
    fmu = fmu_dir / "MtapsPositioner.fmu"
    result = check_deployed_parameters(fmu, rig)
    assert result.passed, result.detail
    assert {"F_s_1", "delta_4", "tension_meas_min"} <= set(result.measured["compared"])
    deployed = start_values(fmu)["Cc[1,1]"]
    other = dataclasses.replace(rig, controller_params={"Cc[1,1]": deployed + 1.0})
    result = check_deployed_parameters(fmu, other)
    assert not result.passed
    assert f"Cc[1,1]: the gateway deploys {deployed:g}" in result.detail
