"""`mtaps validate FMU [--rig FILE] [--out DIR]`: is a controller FMU fit for the rig?"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.errors import EXIT_CHECK_FAILED, EXIT_OK, UsageError

if TYPE_CHECKING:
    from gateway.validation.results import Validation
    from gateway.validation.rigfile import Rig
    from orchestrator.fmu_archive import FmuArchive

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

The FMU is read once: every check runs on a private copy of those bytes, and the record
(format mtaps-validation-record/2) carries their sha256, so a file swapped while validate runs
cannot get a passing record. --sign-key KEY.pem (Ed25519, `mtaps keygen DIR` makes a pair)
also writes DIR/validation-record.json.sig, the detached signature over the record's exact
bytes that `mtaps gateway --trust KEY.pub` requires.

Writes DIR/report.md, DIR/report.json, DIR/angles_*.png, DIR/tensions_*.png and
DIR/validation-record.json. Exit status: 0 every check passed, 1 a check failed, 2 bad input
(no such FMU, not an FMU or one refused on loading or that cannot be instantiated, e.g. a
GUID mismatch, a malformed rig file, a missing ShipMotion.fmu, an unusable signing key).
"""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register `mtaps validate` (importing nothing of the validation: the rig PC's
    `mtaps gateway --help` builds this parser too)."""
    p = sub.add_parser(
        "validate",
        help="check a controller FMU against the rig (static, closed loop, robustness, timing)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("fmu", metavar="FMU", help="the controller FMU to validate")
    p.add_argument(
        "--rig",
        default=None,  # gateway.validation.rigfile.DEFAULT_RIG, set when the command runs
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
    p.add_argument(
        "--sign-key",
        metavar="KEY.pem",
        help="sign the record with this Ed25519 private key (PEM; `mtaps keygen DIR`): writes "
        "validation-record.json.sig for `mtaps gateway --trust KEY.pub`",
    )
    p.set_defaults(func=_cmd_validate, extra="sim")


def _cmd_validate(args: argparse.Namespace) -> int:
    from gateway.validate import validate
    from orchestrator.fmu import FmuError
    from orchestrator.fmu_archive import FmuArchive

    key = _check_options(args)
    rig, digest = _read_inputs(args)
    out = Path(args.out)
    try:  # before minutes of simulation, not after
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot create the report directory: {exc}") from None
    try:
        arc = FmuArchive.open(args.fmu, name="controller")
    except FmuError as exc:
        raise UsageError(str(exc)) from None
    with arc:
        what = _check_loadable(arc, rig)
        print(
            f"validating {arc.path} ({what}) against {rig.path} ({rig.name}); "
            f"sha256 {arc.sha256[:16]}… (every check runs on a private copy of those bytes)"
        )
        result = validate(
            arc, rig, out, Path(args.fmus), args.workers, sign_key=key, rig_sha256=digest
        )
    _print_verdict(result, out, signed=key is not None)
    return EXIT_OK if result.passed else EXIT_CHECK_FAILED


def _check_options(args: argparse.Namespace) -> object:
    """--rig's default, --workers, and the --sign-key loaded (None without one): before
    minutes of simulation, not after."""
    from gateway.record import RecordError
    from gateway.signing import load_private_key
    from gateway.validation.rigfile import DEFAULT_RIG

    if args.rig is None:
        args.rig = str(DEFAULT_RIG)
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.sign_key is None:
        return None
    try:
        return load_private_key(args.sign_key)
    except RecordError as exc:
        raise UsageError(f"--sign-key: {exc}") from None


def _rig_digest(path: str) -> str | None:
    """sha256 of the rig file's bytes (None if there is no such file: load_rig says so)."""
    from gateway.record import MAX_RIG_BYTES, read_capped, sha256_bytes

    if not Path(path).is_file():
        return None
    return sha256_bytes(read_capped(path, MAX_RIG_BYTES, "rig file"))


def _read_inputs(args: argparse.Namespace) -> tuple[Rig, str]:
    """The FMU and ShipMotion.fmu files checked, the rig file loaded: (rig, the sha256 of the
    bytes load_rig parsed, for the record). UsageError for any of them unusable."""
    from gateway.record import RecordError
    from gateway.validation.rigfile import ValidationInputError, load_rig
    from gateway.validation.static_checks import check_fmu_file

    ship = Path(args.fmus) / "ShipMotion.fmu"
    try:
        check_fmu_file(args.fmu)  # the plain "not found" / "not an FMU" messages
        before = _rig_digest(args.rig)
        rig = load_rig(args.rig)
        digest = _rig_digest(args.rig)  # the record's rig_sha256: the bytes load_rig parsed
        if digest is None or digest != before:
            raise ValidationInputError(f"rig file {args.rig} changed while it was read")
        check_fmu_file(ship)
    except RecordError as exc:
        raise UsageError(str(exc)) from None
    except ValidationInputError as exc:
        hint = (
            " (build it: `mtaps build-fmus`, or pass --fmus DIR)"
            if "ShipMotion" in str(exc)
            else ""
        )
        raise UsageError(f"{exc}{hint}") from None
    return rig, digest


def _check_loadable(arc: FmuArchive, rig: Rig) -> str:
    """The rig file's table for this FMU is usable and the FMU instantiates (a GUID mismatch:
    exit 2, not 12 FAILs); what is validated, "model, mode m" for a known controller."""
    from gateway.validation.rigfile import SECTIONS, ValidationInputError
    from gateway.validation.static_checks import model_of
    from orchestrator.fmu import FmuError, check_instantiates

    model = model_of(arc.model_description)
    try:
        if model in SECTIONS:
            rig.for_model(model)  # the rig file's table for this FMU is usable
        check_instantiates(arc, "controller")  # a GUID mismatch: exit 2, not 12 FAILs
    except ValidationInputError as exc:
        raise UsageError(str(exc)) from None
    except FmuError as exc:
        raise UsageError(f"{exc} (nothing validated)") from None
    return f"{model}, mode {rig.for_model(model).mode}" if model in SECTIONS else model


def _print_verdict(result: Validation, out: Path, signed: bool) -> None:
    """The verdict table, the verdict and where the report and the record are."""
    from gateway.validation.report import verdict_table

    print()
    print(verdict_table(result.checks))
    print()
    failed = result.record.failed_checks
    verdict = "PASS" if result.passed else f"FAIL ({', '.join(failed)})"
    rec = result.record
    print(f"verdict: {verdict} in {result.wall_s:.0f} s ({rec.model} {rec.mode})")
    signature = f"; signature: {result.files[0]}.sig" if signed else ""
    print(f"report: {out / 'report.md'}; record: {result.files[0]}{signature}")
