"""The validation record: what `mtaps validate` concluded about one controller FMU file.

The gateway only loads a controller FMU whose sha256 matches a record with verdict "pass", so a
file changed after validation (rebuilt, patched, swapped) is refused. The record is plain JSON
so an operator can read it; it names the FMU, its sha256, the rig file the checks used, every
check with its measured figures, and the verdict.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

RECORD_NAME = "validation-record.json"
FORMAT = "mtaps-validation-record/1"


class RecordError(ValueError):
    """The record is missing, unreadable, failed, or does not match the FMU's bytes."""


@dataclass(frozen=True)
class CheckResult:
    """One validation check: its name, whether it passed, a one-line reason, the figures."""

    name: str
    passed: bool
    detail: str
    measured: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Record:
    fmu: str
    fmu_sha256: str
    verdict: str  # "pass" or "fail"
    checks: tuple[CheckResult, ...]
    rig_file: str
    rig_sha256: str
    created_utc: str
    mtaps_version: str
    model: str = ""  # the FMU's model identifier, e.g. MtapsController, MtapsPositioner
    mode: str = ""  # the controller mode the checks ran, e.g. tension_law, positioning

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"

    @property
    def failed_checks(self) -> list[str]:
        return [c.name for c in self.checks if not c.passed]


def sha256_file(path: Path | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def make_record(
    fmu: Path | str,
    checks: list[CheckResult],
    rig_file: Path | str,
    model: str = "",
    mode: str = "",
) -> Record:
    """A record for the FMU's current bytes; the verdict is "pass" only if every check passed.
    `model` and `mode` name what was validated (the FMU's model identifier and the mode its
    closed-loop checks ran in)."""
    try:
        version = metadata.version("mtaps")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return Record(
        fmu=str(Path(fmu).resolve()),
        fmu_sha256=sha256_file(fmu),
        verdict="pass" if checks and all(c.passed for c in checks) else "fail",
        checks=tuple(checks),
        rig_file=str(Path(rig_file).resolve()),
        rig_sha256=sha256_file(rig_file),
        created_utc=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        mtaps_version=version,
        model=model,
        mode=mode,
    )


def write_record(record: Record, path: Path | str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, **asdict(record)}
    path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    return path


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def load_record(path: Path | str) -> Record:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise RecordError(
            f"{path}: no validation record (run `mtaps validate FMU` first)"
        ) from None
    except (OSError, json.JSONDecodeError) as exc:
        raise RecordError(f"{path}: unreadable validation record: {exc}") from None
    if data.get("format") != FORMAT:
        raise RecordError(f"{path}: not a validation record (format {data.get('format')!r})")
    try:
        checks = tuple(CheckResult(**c) for c in data["checks"])
        optional = {"model", "mode"}  # absent from records written before issue 10
        return Record(
            **{
                k: data[k] if k not in optional else str(data.get(k, ""))
                for k in Record.__dataclass_fields__
                if k != "checks"
            },
            checks=checks,
        )
    except (KeyError, TypeError) as exc:
        raise RecordError(f"{path}: incomplete validation record: {exc}") from None


def require_valid(fmu: Path | str, record_path: Path | str) -> Record:
    """The record for this FMU if it passed and matches the FMU's bytes; RecordError otherwise."""
    record = load_record(record_path)
    digest = sha256_file(fmu)
    if record.fmu_sha256 != digest:
        raise RecordError(
            f"{fmu}: sha256 {digest[:16]}… does not match the validation record {record_path} "
            f"({record.fmu_sha256[:16]}…): the FMU changed after validation"
        )
    if not record.passed:
        raise RecordError(
            f"{fmu}: its validation record {record_path} says FAIL "
            f"(failed: {', '.join(record.failed_checks) or 'no checks'})"
        )
    return record
