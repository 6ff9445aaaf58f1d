"""Validation records written by tests: complete and well-formed (every required check, all
passed), for an FMU file's current bytes, so a test of the gateway needs no minutes of
`mtaps validate`. The gateway reads them exactly as it reads the real ones."""

from __future__ import annotations

from pathlib import Path

from gateway.record import CheckResult, make_record, sha256_file, write_record
from gateway.validation.results import CHECKS
from gateway.validation.rigfile import DEFAULT_RIG


def passing_checks(detail: str = "written by a test (tests/records.py)") -> list[CheckResult]:
    """Every required check, passed."""
    return [CheckResult(name, True, detail, {"problems": []}) for name in CHECKS]


def write_passing_record(
    fmu: Path | str,
    path: Path | str,
    rig: Path | str = DEFAULT_RIG,
    sign_key: Path | str | None = None,
    **changes: object,
) -> Path:
    """A passing record for the FMU's current bytes at `path` (signed with `sign_key` if
    given); its model and mode those of the FMU (MtapsController: tension_law, MtapsPositioner:
    positioning)."""
    from gateway.validation.static_checks import fmu_model

    model = fmu_model(Path(fmu))
    mode = "positioning" if model == "MtapsPositioner" else "tension_law"
    record = make_record(fmu, sha256_file(fmu), passing_checks(), rig, model=model, mode=mode)
    if changes:
        import dataclasses

        record = dataclasses.replace(record, **changes)
    return write_record(record, path, sign_key=sign_key)


def write_failing_record(
    fmu: Path | str,
    path: Path | str,
    failed: tuple[str, ...] = ("swing_reduction",),
    rig: Path | str = DEFAULT_RIG,
) -> Path:
    """A well-formed record for the FMU's current bytes with every required check present and
    the `failed` ones failed (verdict "fail")."""
    checks = [
        CheckResult(c.name, False, "failed in a test", c.measured) if c.name in failed else c
        for c in passing_checks()
    ]
    record = make_record(fmu, sha256_file(fmu), checks, rig)
    assert record.verdict == "fail"
    return write_record(record, path)
