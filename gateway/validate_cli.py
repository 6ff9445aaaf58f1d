"""`mtaps validate FMU [--rig FILE] [--out DIR]`: is a controller FMU fit for the rig?"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

DESCRIPTION = """\
Validate a controller FMU before it drives the rig, and write a report and the validation
record the gateway requires (`mtaps gateway` loads only an FMU whose sha256 matches a passing
record).

Two controller FMUs are known, told apart by their model identifier: MtapsController (the
rig file's [controller] table: the tension law) and MtapsPositioner (its [positioner] table:
mode positioning, the design deployed as the FMU's start values). The report and the record
name the model and mode validated.

Checks, each PASS or FAIL:
  static       fmi_validation (fmpy), fmutool_check (fmu-manipulation-toolbox), interface
               (the variables of the FMU's own spec, fmus/controller or fmus/positioner
               variables.toml, with their causality, type and unit), exports (every fmi2*
               function), sources (C sources inside the FMU), deployed_parameters (the start
               values the gateway deploys are the ones validated; a positioner's sample_time
               is the rig's loop period, else nothing is simulated)
  closed loop  on the Exudyn rig model, every case of the rig file with and without control,
               the ship motion wired into the controller's IMU inputs: swing_reduction,
               mean_offset (the offset from vertical; gated where the rig file says so),
               tension_bands (every commanded and measured tension inside F_s +- delta),
               no_slack
  robustness   robust_noise, robust_delay, robust_dropout (a stuck sensor), robust_nan_burst
               (fault raised during the burst and cleared after), robust_detuned_sea (ship
               periods off the design): stable, bands held
  other        determinism (two runs bit-identical), timing (p99 and worst-case step time
               against the loop budget), open_loop_bands (commands in band for varied and
               non-finite inputs)

The rig file gives every threshold with its reason; the default is the paper's rig
(gateway/data/paper_rig.toml, shipped with mtaps).

Writes DIR/report.md, DIR/report.json, DIR/angles_*.png, DIR/tensions_*.png and
DIR/validation-record.json. Exit status: 0 every check passed, 1 a check failed, 2 bad input
(no such FMU, not an FMU, a malformed rig file, a missing ShipMotion.fmu).
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps validate`."""
    from gateway.validation.rigfile import DEFAULT_RIG

    p = sub.add_parser(
        "validate",
        help="check a controller FMU against the rig (static, closed loop, robustness, timing)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("fmu", metavar="FMU", help="the controller FMU to validate")
    p.add_argument(
        "--rig",
        default=str(DEFAULT_RIG),
        metavar="FILE",
        help="rig file: cases, thresholds, bands, loop budget (default: the paper's rig, "
        "gateway/data/paper_rig.toml)",
    )
    p.add_argument(
        "--out",
        default="results/validate",
        metavar="DIR",
        help="report and record directory (default: results/validate, where the gateway "
        "looks for the record)",
    )
    p.add_argument(
        "--fmus",
        default="build/fmus",
        metavar="DIR",
        help="where ShipMotion.fmu is, for the closed-loop runs (default: build/fmus)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        metavar="N",
        help="simulation worker processes (default: 2, or 1 on a single core)",
    )
    p.set_defaults(func=_cmd_validate)


def _cmd_validate(args: argparse.Namespace) -> int:
    from gateway.validate import validate
    from gateway.validation.report import verdict_table
    from gateway.validation.rigfile import SECTIONS, ValidationInputError, load_rig
    from gateway.validation.static_checks import check_fmu_file, fmu_model
    from orchestrator.cli import EXIT_CHECK_FAILED, EXIT_OK, UsageError

    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    ship = Path(args.fmus) / "ShipMotion.fmu"
    try:
        fmu = check_fmu_file(args.fmu)
        rig = load_rig(args.rig)
        check_fmu_file(ship)
        model = fmu_model(fmu)
        if model in SECTIONS:
            rig.for_model(model)  # the rig file's table for this FMU is usable
    except ValidationInputError as exc:
        hint = (
            " (build it: `mtaps build-fmus`, or pass --fmus DIR)"
            if "ShipMotion" in str(exc)
            else ""
        )
        raise UsageError(f"{exc}{hint}") from None
    out = Path(args.out)
    try:  # before minutes of simulation, not after
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the report directory: {exc}") from None
    what = f"{model}, mode {rig.for_model(model).mode}" if model in SECTIONS else model
    print(f"validating {fmu} ({what}) against {rig.path} ({rig.name})")
    result = validate(fmu, rig, Path(args.out), Path(args.fmus), workers=args.workers)
    print()
    print(verdict_table(result.checks))
    print()
    failed = result.record.failed_checks
    verdict = "PASS" if result.passed else f"FAIL ({', '.join(failed)})"
    rec = result.record
    print(f"verdict: {verdict} in {result.wall_s:.0f} s ({rec.model} {rec.mode})")
    print(f"report: {Path(args.out) / 'report.md'}; record: {result.files[0]}")
    return EXIT_OK if result.passed else EXIT_CHECK_FAILED
