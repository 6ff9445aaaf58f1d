"""The validation record: what `mtaps validate` concluded about one controller FMU's bytes.

The gateway only loads a controller FMU whose sha256 matches a well-formed record with verdict
"pass", so a file changed after validation (rebuilt, patched, swapped) is refused. The record
is plain JSON so an operator can read it; it names the FMU, the sha256 of the exact bytes
validate loaded, the rig file the checks used and its sha256, every check with its measured
figures, and the verdict.

Reading is strict (format "mtaps-validation-record/2"): UTF-8 JSON object of at most
MAX_RECORD_BYTES, no duplicate keys, no NaN, every field present with its type and nothing
else, the names the gateway prints (paths, model, mode, version, check names) printable, a
real UTC time, every required check (gateway.validation.results.CHECKS) present once, and the
verdict the one the checks give. Anything else is a RecordError with one line naming the
file and the field. A record can also carry a detached Ed25519 signature (gateway.signing).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from gateway.record_io import RecordError, read_capped

RECORD_NAME = "validation-record.json"
FORMAT = "mtaps-validation-record/2"
OLD_FORMATS = ("mtaps-validation-record/1",)
#: a record larger than this is refused unread (a real one is well under 1 MiB)
MAX_RECORD_BYTES = 16 << 20
#: a rig file larger than this is not hashed (a real one is a few KiB)
MAX_RIG_BYTES = 16 << 20

_HEX64 = re.compile(r"[0-9a-f]{64}")
_UTC = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")


@dataclass(frozen=True)
class CheckResult:
    """One validation check: its name, whether it passed, a one-line reason, the figures."""

    name: str
    passed: bool
    detail: str
    measured: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Record:
    """A validation record as written by make_record / read by load_record."""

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


#: the record's fields and their JSON types, "format" included
_FIELDS: dict[str, type] = {
    "format": str,
    "fmu": str,
    "fmu_sha256": str,
    "verdict": str,
    "checks": list,
    "rig_file": str,
    "rig_sha256": str,
    "created_utc": str,
    "mtaps_version": str,
    "model": str,
    "mode": str,
}
_CHECK_FIELDS: dict[str, type] = {"name": str, "passed": bool, "detail": str, "measured": dict}
#: fields the gateway prints or opens (and check names): a newline or an escape sequence in
#: one would break a one-line message or forge a line of the gateway's output
_PRINTED = ("fmu", "rig_file", "model", "mode", "mtaps_version")


#: Every check a passing record must hold, in the order `mtaps validate` runs them (the same
#: list for MtapsController and MtapsPositioner: validate runs all of them on either). The
#: record's schema owns it; gateway.validation.results re-exports it as CHECKS.
REQUIRED_CHECKS = (
    "fmi_validation",
    "fmutool_check",
    "interface",
    "exports",
    "sources",
    "deployed_parameters",
    "swing_reduction",
    "mean_offset",
    "tension_bands",
    "no_slack",
    "robust_noise",
    "robust_delay",
    "robust_dropout",
    "robust_nan_burst",
    "robust_detuned_sea",
    "determinism",
    "timing",
    "open_loop_bands",
)


def required_checks() -> tuple[str, ...]:
    """Every check a passing record must hold (REQUIRED_CHECKS)."""
    return REQUIRED_CHECKS


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path | str) -> str:
    """The sha256 of a file's current bytes (for tests and tools; validate and the gateway hash
    the bytes they loaded, FmuArchive.sha256)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verdict_of(checks: list[CheckResult] | tuple[CheckResult, ...]) -> tuple[str, str]:
    """("pass", "") if every required check is present and every check passed, else
    ("fail", why)."""
    names = [c.name for c in checks]
    missing = [n for n in required_checks() if n not in names]
    failed = [c.name for c in checks if not c.passed]
    if not checks:
        return "fail", "no checks"
    if failed:
        return "fail", f"failed checks: {', '.join(failed)}"
    if missing:
        return "fail", f"missing required checks: {', '.join(missing)}"
    return "pass", ""


def make_record(
    fmu: Path | str,
    fmu_sha256: str,
    checks: list[CheckResult],
    rig_file: Path | str,
    model: str = "",
    mode: str = "",
    rig_sha256: str | None = None,
) -> Record:
    """A record for the FMU bytes whose sha256 is `fmu_sha256` (the bytes the checks ran on;
    `fmu` names the file for people only). The verdict is "pass" only if every required check
    is present and every check passed. `rig_sha256`: the rig file's bytes as validate read
    them (hashed from the file now if None). `model` and `mode` name what was validated."""
    if not _HEX64.fullmatch(fmu_sha256):
        raise ValueError(f"fmu_sha256 must be 64 lower-case hex digits, got {fmu_sha256!r}")
    try:
        version = metadata.version("mtaps")
    except metadata.PackageNotFoundError:
        version = "unknown"
    verdict, _ = verdict_of(checks)
    return Record(
        fmu=str(Path(fmu).resolve()),
        fmu_sha256=fmu_sha256,
        verdict=verdict,
        checks=tuple(checks),
        rig_file=str(Path(rig_file).resolve()),
        rig_sha256=rig_sha256 if rig_sha256 is not None else sha256_file(rig_file),
        created_utc=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        mtaps_version=version,
        model=model,
        mode=mode,
    )


def record_bytes(record: Record) -> bytes:
    """The exact bytes write_record writes (and a signature covers): strict UTF-8 JSON."""
    data = _finite({"format": FORMAT, **asdict(record)})
    return (json.dumps(data, indent=2, allow_nan=False) + "\n").encode("utf-8")


def write_record(record: Record, path: Path | str, sign_key: object = None) -> Path:
    """Write the record (atomically: a reader sees the old one or the new one). With
    `sign_key` (an Ed25519 private key: a PEM file's path or a loaded key) also its detached
    signature beside it (gateway.signing.signature_path); without, a stale signature of an
    earlier record there is removed."""
    from gateway.signing import sign, signature_path

    path = Path(path)
    data = record_bytes(record)
    signature = sign(data, sign_key) if sign_key is not None else None
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_atomic(path, data)
    sig = signature_path(path)
    if signature is not None:
        _write_atomic(sig, signature)
    else:
        sig.unlink(missing_ok=True)
    return path


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _finite(value: Any) -> Any:
    """NaN/inf become null, numpy scalars and arrays plain JSON (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str | bytes):
        return _finite(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_record_bytes(path: Path | str) -> bytes:
    """The record file's bytes, read once and capped at MAX_RECORD_BYTES."""
    path = Path(path)
    if not path.exists():
        raise RecordError(f"{path}: no validation record (run `mtaps validate FMU` first)")
    return read_capped(path, MAX_RECORD_BYTES, "validation record")


def load_record(path: Path | str) -> Record:
    """Read and check a record file (see parse_record)."""
    return parse_record(read_record_bytes(path), path)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


def _no_constant(name: str) -> Any:
    raise ValueError(f"non-standard JSON constant {name}")


#: the largest integer a record may hold (a count or a step index is far below; a bigger one
#: would turn into inf where a reader takes it as a float)
MAX_RECORD_INT = 2**63


def _finite_float(text: str) -> float:
    """A JSON number with a fraction or exponent, refused if it parses to inf (1e400) or NaN:
    strict JSON has neither, and a check's figure of inf would compare as passing."""
    value = float(text)
    if not math.isfinite(value):
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise ValueError(f"number {shown} is out of range (it parses to {value})")
    return value


def _bounded_int(text: str) -> int:
    """A JSON integer, refused beyond +-MAX_RECORD_INT (float() of it could be inf)."""
    if len(text.lstrip("-")) > 19 or abs(value := int(text)) > MAX_RECORD_INT:
        shown = text if len(text) <= 40 else text[:40] + "..."
        raise ValueError(f"integer {shown} is out of range (beyond +-2**63)")
    return value


def _strict_json(data: bytes, where: str) -> Any:
    """The JSON value of `data`: UTF-8, no duplicate keys, no NaN or Infinity, no number that
    parses to inf, no integer beyond 2**63; RecordError "<where>: <why>" otherwise."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RecordError(f"{where}: not UTF-8 (byte {exc.start})") from None
    try:
        return json.loads(
            text,
            object_pairs_hook=_no_duplicates,
            parse_constant=_no_constant,
            parse_float=_finite_float,
            parse_int=_bounded_int,
        )
    except json.JSONDecodeError as exc:
        raise RecordError(
            f"{where}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    except (ValueError, RecursionError) as exc:
        raise RecordError(f"{where}: {exc}") from None


def parse_record(data: bytes, source: Path | str) -> Record:
    """The record these bytes hold, every field checked; RecordError with one line naming
    `source` and the first problem otherwise."""
    where = f"{source}: malformed validation record"
    raw = _strict_json(data, where)
    if not isinstance(raw, dict):
        raise RecordError(f"{where}: a JSON {_json_type(raw)}, not an object")
    fmt = raw.get("format")
    if fmt in OLD_FORMATS:
        raise RecordError(
            f"{source}: validation record of an older format ({fmt}); re-run `mtaps validate`"
        )
    if fmt != FORMAT:
        raise RecordError(f"{where}: format {fmt!r}, expected {FORMAT!r}")
    _check_fields(raw, _FIELDS, where, "")
    for name in _PRINTED:
        if not raw[name].isprintable():
            raise RecordError(f"{where}: {name} {raw[name]!r} holds a non-printable character")
    for name in ("fmu_sha256", "rig_sha256"):
        if not _HEX64.fullmatch(raw[name]):
            raise RecordError(f"{where}: {name} is not 64 lower-case hex digits")
    if raw["verdict"] not in ("pass", "fail"):
        raise RecordError(f"{where}: verdict {raw['verdict']!r}, expected 'pass' or 'fail'")
    if not _is_utc(raw["created_utc"]):
        raise RecordError(
            f"{where}: created_utc {raw['created_utc']!r} is not YYYY-MM-DDTHH:MM:SSZ"
        )
    checks = []
    seen: set[str] = set()
    for i, item in enumerate(raw["checks"]):
        label = f"checks[{i}]"
        if not isinstance(item, dict):
            raise RecordError(f"{where}: {label} is of type {_json_type(item)}, not an object")
        _check_fields(item, _CHECK_FIELDS, where, label + ".")
        if not item["name"]:
            raise RecordError(f"{where}: {label}.name is empty")
        if not item["name"].isprintable():
            raise RecordError(
                f"{where}: {label}.name {item['name']!r} holds a non-printable character"
            )
        if item["name"] in seen:
            raise RecordError(f"{where}: check {item['name']!r} listed twice")
        seen.add(item["name"])
        checks.append(CheckResult(**item))
    verdict, why = verdict_of(checks)
    if raw["verdict"] == "pass" and verdict != "pass":
        raise RecordError(f"{where}: verdict 'pass' contradicts its checks ({why})")
    if raw["verdict"] == "fail" and verdict == "pass":
        raise RecordError(f"{where}: verdict 'fail' contradicts its checks (all passed)")
    fields = {k: v for k, v in raw.items() if k not in ("format", "checks")}
    return Record(**fields, checks=tuple(checks))


def _is_utc(text: str) -> bool:
    """Whether `text` is a real UTC time written YYYY-MM-DDTHH:MM:SSZ (no month 13)."""
    try:
        datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ")
    except ValueError:
        return False
    return _UTC.fullmatch(text) is not None  # strptime also takes "2026-1-2T3:4:5Z"


def _shown(text: str) -> str:
    """A key from the record as a refusal message shows it: as is if printable, else its
    repr (see _PRINTED)."""
    return text if text.isprintable() else repr(text)


def _json_type(value: Any) -> str:
    return {
        dict: "object",
        list: "list",
        str: "string",
        bool: "boolean",
        int: "number",
        float: "number",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def _check_fields(obj: dict, fields: dict[str, type], where: str, prefix: str) -> None:
    for name, want in fields.items():
        if name not in obj:
            raise RecordError(f"{where}: missing field {prefix}{name}")
        value = obj[name]
        if type(value) is not want:  # exact: a bool is no number, a number no bool
            raise RecordError(
                f"{where}: {prefix}{name} is of type {_json_type(value)}, expected "
                f"{_json_type(want())}"
            )
    unknown = sorted(set(obj) - set(fields))
    if unknown:
        raise RecordError(f"{where}: unknown field {prefix}{_shown(unknown[0])}")


def check_rig_file(record: Record, source: Path | str) -> None:
    """If the rig file the record names is present, its bytes must be the ones validated."""
    rig = Path(record.rig_file)
    if not os.path.lexists(rig):
        return  # the record travelled without its rig file: nothing to compare
    digest = sha256_bytes(read_capped(rig, MAX_RIG_BYTES, "rig file"))
    if digest != record.rig_sha256:
        raise RecordError(
            f"{source}: rig file {rig} has sha256 {digest[:16]}…, the record says "
            f"{record.rig_sha256[:16]}…: the rig file changed after validation"
        )


def check_expected_rig(record: Record, rig: Path | str, source: Path | str) -> str:
    """The sha256 of the rig file `rig` (the gateway's --rig: the rig it is about to drive)
    if the record was validated against those bytes; RecordError with one line otherwise
    (a record for another rig, or a rig file that cannot be read). The bytes count, not the
    path: a copy of the validated rig file elsewhere is the same rig."""
    digest = sha256_bytes(read_capped(rig, MAX_RIG_BYTES, "rig file"))
    if digest != record.rig_sha256:
        raise RecordError(
            f"{source}: validated for another rig: rig file {_shown(record.rig_file)} "
            f"(sha256 {record.rig_sha256[:16]}…), not --rig {_shown(str(rig))} "
            f"(sha256 {digest[:16]}…); validate the FMU for this rig "
            f"(`mtaps validate FMU --rig {_shown(str(rig))}`)"
        )
    return digest


def require_valid(
    fmu: Path | str,
    record_path: Path | str,
    sha256: str | None = None,
    trust: Path | str | None = None,
    rig: Path | str | None = None,
) -> Record:
    """The record for this FMU if it is well-formed, passed, matches the FMU's bytes (their
    sha256 `sha256`, as loaded; hashed from the file `fmu` now if None) and its rig file,
    with `trust` (an Ed25519 public key, PEM) carries a valid signature by that key, and with
    `rig` (a rig file) was validated against that rig file's bytes (check_expected_rig).
    RecordError with one line otherwise. The record file is read once: the bytes checked
    against the signature are the bytes parsed."""
    data = read_record_bytes(record_path)
    if trust is not None:
        from gateway.signing import verify

        verify(data, record_path, trust)
    record = parse_record(data, record_path)
    digest = sha256 if sha256 is not None else sha256_file(fmu)
    if record.fmu_sha256 != digest:
        raise RecordError(
            f"{fmu}: sha256 {digest[:16]}… does not match the validation record {record_path} "
            f"({record.fmu_sha256[:16]}…): the FMU changed after validation"
        )
    if not record.passed:
        raise RecordError(
            f"{fmu}: its validation record {record_path} says FAIL ({verdict_of(record.checks)[1]})"
        )
    check_rig_file(record, record_path)
    if rig is not None:
        check_expected_rig(record, rig, record_path)
    return record
