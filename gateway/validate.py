"""Pre-deployment validation of a controller FMU: `mtaps validate` (design.md section 9).

Says whether a controller FMU is fit for the rig a rig file describes (by default the paper's
rig, gateway/data/paper_rig.toml, where every threshold is given with its reason):

- static: FMI validation (fmpy and fmutool), the interface of the FMU's own spec
  (fmus/controller or fmus/positioner variables.toml, by its model identifier: names,
  causality, type, units), every fmi2* function exported, sources inside the FMU, its
  deployed start values (and a positioner's sample_time against the rig's loop period);
- closed loop on the Exudyn rig model, each case with and without control (the ship motion
  wired into the controller's IMU inputs): swing reduction, mean offsets, every commanded and
  measured tension inside its band, no slack tagline;
- robustness: sensor noise, sensor delay, a stuck sensor, a NaN burst and a detuned sea;
- determinism (two runs bit-identical) and timing (p99 and worst-case step time over 1e5
  steps), with the commands of those steps checked against the bands (open loop).

The FMU is read once (orchestrator.fmu_archive.FmuArchive): every check, the worker
processes included, runs on that private copy of its bytes, and the record carries the sha256
of those bytes, so a file swapped while validate runs cannot get a passing record for its new
bytes. Simulations run in worker processes, so an FMU that crashes takes down a worker, not the
validation. The verdict goes to report.md, report.json, PNG figures and the validation record
(gateway.record) the gateway checks before it loads an FMU. SI units inside; degrees only in
the report.

This module is the entry point: it runs the checks of gateway.validation in order and writes
what they found; each part lives in its own module there.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from gateway.record import RECORD_NAME, CheckResult, make_record, sha256_file, write_record
from gateway.validation.closed_loop import (
    REPEAT,
    RunOutcome,
    check_determinism,
    check_detuned,
    check_mean_offset,
    check_no_slack,
    check_robust,
    check_swing_reduction,
    check_tension_bands,
    run_all,
    run_of,
    run_specs,
)
from gateway.validation.report import (
    REPORT_FILES,
    json_safe,
    progress_line,
    write_plots,
    write_reports,
)
from gateway.validation.results import CHECKS, Validation, check_result
from gateway.validation.rigfile import SECTIONS, Rig
from gateway.validation.static_checks import (
    check_deployed_parameters,
    check_exports,
    check_fmi_validation,
    check_fmutool,
    check_interface,
    check_sources,
    model_of,
    sample_time_problem,
)
from gateway.validation.timing import check_open_loop_bands, check_timing, timed_steps
from orchestrator.fmu_archive import FmuArchive


def static_checks(fmu: Path, rig: Rig) -> list[Callable[[], CheckResult]]:
    return [
        lambda: check_fmi_validation(fmu),
        lambda: check_fmutool(fmu),
        lambda: check_interface(fmu),
        lambda: check_exports(fmu),
        lambda: check_sources(fmu),
        lambda: check_deployed_parameters(fmu, rig),
    ]


def dynamic_checks(rig: Rig, runs: Mapping[str, RunOutcome]) -> list[Callable[[], CheckResult]]:
    delays = [f"delay_{n}" for n in rig.delays_steps]
    return [
        lambda: check_swing_reduction(rig, runs),
        lambda: check_mean_offset(rig, runs),
        lambda: check_tension_bands(rig, runs),
        lambda: check_no_slack(rig, runs),
        lambda: check_robust("robust_noise", ["noise"], rig, runs, "sensor noise"),
        lambda: check_robust("robust_delay", delays, rig, runs, f"delays {rig.delays_steps} steps"),
        lambda: check_robust("robust_dropout", ["dropout"], rig, runs, "stuck sensor"),
        lambda: check_robust(
            "robust_nan_burst", ["nan_burst"], rig, runs, "NaN burst, fault raised and cleared"
        ),
        lambda: check_detuned(rig, runs),
        lambda: check_determinism(
            run_of(runs, rig.cases[rig.determinism_case], "noise"), runs[str(REPEAT)]
        ),
    ]


def guarded(name: str, make: Callable[[], CheckResult]) -> CheckResult:
    """A static check that cannot crash validate: an FMU that breaks the check fails it."""
    try:
        return make()
    except Exception as exc:  # a malformed FMU can break fmpy or zipfile in many ways
        return check_result(name, [f"check could not run: {type(exc).__name__}: {exc}"], "")


def not_run(names: Sequence[str], reason: str) -> list[CheckResult]:
    return [CheckResult(n, False, f"not run: {reason}") for n in names]


def validate(
    fmu: FmuArchive | Path | str,
    rig: Rig,
    out_dir: Path | str,
    fmu_dir: Path | str = "build/fmus",
    workers: int = 2,
    say: Callable[[str], None] = print,
    sign_key: object = None,
    rig_sha256: str | None = None,
) -> Validation:
    """Run every check on the FMU against `rig`, write the report and the record into out_dir.

    `fmu`: an opened FmuArchive (a path is opened here, and closed after; FmuError if the
    archive is refused). Every check runs on the archive's private copy, and the record
    carries the sha256 of the bytes read (arc.sha256), never a re-read of the path.
    `sign_key`: an Ed25519 private key (PEM path or loaded key) to sign the record with.
    `rig_sha256`: the rig file's bytes as loaded (hashed now if None). The FMU's model
    identifier picks how the rig file applies (Rig.for_model: [controller] for
    MtapsController, [positioner] for MtapsPositioner); an FMU of another model fails the
    interface check and is not simulated."""
    if not isinstance(fmu, FmuArchive):
        with FmuArchive.open(fmu, name="controller") as arc:
            return validate(arc, rig, out_dir, fmu_dir, workers, say, sign_key, rig_sha256)
    return _validate(fmu, rig, out_dir, fmu_dir, workers, say, sign_key, rig_sha256)


def _validate(
    arc: FmuArchive,
    rig: Rig,
    out_dir: Path | str,
    fmu_dir: Path | str,
    workers: int,
    say: Callable[[str], None],
    sign_key: object,
    rig_sha256: str | None,
) -> Validation:
    t_start = time.perf_counter()
    if rig_sha256 is None:
        rig_sha256 = sha256_file(rig.path)
    fmu = Path(arc.copy)  # the private copy of the bytes hashed: every check reads only this
    out_dir, fmu_dir = Path(out_dir), Path(fmu_dir).resolve()
    checks: list[CheckResult] = []
    model = model_of(arc.model_description)
    if model in SECTIONS:  # otherwise the interface check fails: not a controller mtaps knows
        rig = rig.for_model(model)

    def done(result: CheckResult) -> None:
        result = dataclasses.replace(result, measured=json_safe(result.measured))
        checks.append(result)
        say(progress_line(len(checks), result))

    for name, make in zip(CHECKS, static_checks(fmu, rig), strict=False):
        done(guarded(name, make))
    drivable = all(c.passed for c in checks if c.name in ("interface", "exports"))
    reason = "the FMU cannot be driven (interface/exports)"
    step_issue = sample_time_problem(fmu, rig) if drivable else None
    if step_issue:
        drivable, reason = False, step_issue
    runs: dict[str, RunOutcome] = {}
    if drivable:
        specs = run_specs(rig)
        say(f"      simulating {len(specs)} runs of {rig.stop_s:g} s on {workers} worker(s) ...")
        t0 = time.perf_counter()
        runs = run_all(specs, rig, fmu, fmu_dir, workers)
        say(f"      {len(specs)} runs in {time.perf_counter() - t0:.1f} s")
        for make in dynamic_checks(rig, runs):
            done(make())
        say(f"      timing {rig.timing_steps} steps ...")
        steps = timed_steps(fmu, rig)
        done(check_timing(steps, rig))
        done(check_open_loop_bands(steps, rig))
    else:
        for result in not_run(CHECKS[len(checks) :], reason):
            done(result)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = make_record(
        Path(arc.path), arc.sha256, checks, rig.path, model, rig.mode, rig_sha256=rig_sha256
    )
    v = Validation(Path(arc.path).resolve(), rig, checks, record, out_dir)
    v.files.append(write_record(record, out_dir / RECORD_NAME, sign_key=sign_key))
    v.files += write_plots(rig, runs, out_dir)
    v.files += [out_dir / name for name in REPORT_FILES]
    v.wall_s = time.perf_counter() - t_start
    write_reports(v)
    return v
