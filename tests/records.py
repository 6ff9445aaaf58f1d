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


def _rig(rig: Path | str | None, record_path: Path | str) -> Path:
    """The rig file a test record names: `rig`, or a copy of the paper's rig beside the record
    (so an edit of gateway/data/paper_rig.toml while tests run cannot fail its rig hash)."""
    if rig is not None:
        return Path(rig)
    copy = Path(record_path).parent / "paper_rig.toml"
    Path(record_path).parent.mkdir(parents=True, exist_ok=True)
    if not copy.exists():
        copy.write_bytes(DEFAULT_RIG.read_bytes())
    return copy


def write_passing_record(
    fmu: Path | str,
    path: Path | str,
    rig: Path | str | None = None,
    sign_key: Path | str | None = None,
    **changes: object,
) -> Path:
    """A passing record for the FMU's current bytes at `path` (signed with `sign_key` if
    given); its model and mode those of the FMU (MtapsController: tension_law, MtapsPositioner:
    positioning); its rig file `rig`, by default a copy of the paper's rig beside it."""
    from gateway.validation.static_checks import fmu_model

    rig = _rig(rig, path)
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
    rig: Path | str | None = None,
) -> Path:
    """A well-formed record for the FMU's current bytes with every required check present and
    the `failed` ones failed (verdict "fail")."""
    checks = [
        CheckResult(c.name, False, "failed in a test", c.measured) if c.name in failed else c
        for c in passing_checks()
    ]
    record = make_record(fmu, sha256_file(fmu), checks, _rig(rig, path))
    assert record.verdict == "fail"
    return write_record(record, path)
