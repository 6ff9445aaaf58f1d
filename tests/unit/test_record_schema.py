"""The validation record's contract, without an FMU: the verdict rule, the exact bytes written
(what a signature covers), and every way a hostile or broken record is refused: each field
missing, of the wrong JSON type, out of its format, unknown, names that would break a
one-line message, impossible times, garbage bytes; the rig file and the FMU's bytes compared;
each refusal one RecordError line naming the file and the field, never another exception.

Every expected message is written out in full, so a changed word, field name or file name
fails. (tests/integration/test_record.py tries the same records through `mtaps gateway`.)
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import stat
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from gateway import record as rec
from gateway.record import (
    FORMAT,
    MAX_RECORD_BYTES,
    MAX_RIG_BYTES,
    REQUIRED_CHECKS,
    CheckResult,
    Record,
    RecordError,
    check_rig_file,
    load_record,
    make_record,
    parse_record,
    record_bytes,
    require_valid,
    required_checks,
    sha256_bytes,
    sha256_file,
    verdict_of,
    write_record,
)
from gateway.signing import keygen, sign, signature_path

ABC_SHA256 = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"  # FIPS 180-2
EMPTY_SHA256 = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
WHERE = "REC: malformed validation record"


def passing(*names: str) -> list[CheckResult]:
    return [CheckResult(n, True, "ok") for n in (names or REQUIRED_CHECKS)]


def good() -> dict:
    """A complete passing record as JSON data, written by hand (not by make_record)."""
    return {
        "format": FORMAT,
        "fmu": "/rig/MtapsController.fmu",
        "fmu_sha256": ABC_SHA256,
        "verdict": "pass",
        "checks": [
            {"name": n, "passed": True, "detail": "ok", "measured": {}} for n in REQUIRED_CHECKS
        ],
        "rig_file": "/nonexistent/rig.toml",
        "rig_sha256": "b" * 64,
        "created_utc": "2026-01-02T03:04:05Z",
        "mtaps_version": "1.2",
        "model": "MtapsController",
        "mode": "tension_law",
    }


def refusal(data: dict | bytes) -> str:
    """parse_record's one-line refusal of `data` (a dict is written as JSON first)."""
    raw = data if isinstance(data, bytes) else json.dumps(data).encode()
    with pytest.raises(RecordError) as err:
        parse_record(raw, "REC")
    message = str(err.value)
    assert "\n" not in message, message
    return message


def edited(edit) -> dict:
    data = good()
    edit(data)
    return data


def check(i: int, **changes) -> callable:
    return lambda d: d["checks"][i].update(changes)


# ---- the verdict rule ------------------------------------------------------------------------


def test_required_checks_are_the_schemas_list():
    assert required_checks() == REQUIRED_CHECKS
    assert len(REQUIRED_CHECKS) == 18 and REQUIRED_CHECKS[0] == "fmi_validation"


@pytest.mark.parametrize(
    ("checks", "want"),
    [
        ([], ("fail", "no checks")),
        (passing(), ("pass", "")),
        ([*passing(), CheckResult("extra", True, "")], ("pass", "")),
        (
            [CheckResult(c.name, c.name not in ("sources", "timing"), "") for c in passing()],
            ("fail", "failed checks: sources, timing"),
        ),
        (
            passing(*REQUIRED_CHECKS[:-2]),
            ("fail", "missing required checks: timing, open_loop_bands"),
        ),
        (  # a failed check is named before the missing ones
            [CheckResult("fmi_validation", False, "")],
            ("fail", "failed checks: fmi_validation"),
        ),
    ],
    ids=["none", "all", "extra", "failed", "missing", "failed_and_missing"],
)
def test_verdict_of(checks, want):
    assert verdict_of(checks) == want


def test_record_passed_and_failed_checks():
    checks = (CheckResult("a", True, ""), CheckResult("b", False, ""), CheckResult("c", False, ""))
    r = Record("f", "a" * 64, "fail", checks, "r", "b" * 64, "t", "v")
    assert not r.passed and r.failed_checks == ["b", "c"]
    assert Record("f", "a" * 64, "pass", (), "r", "b" * 64, "t", "v").passed


# ---- hashing and making a record -------------------------------------------------------------


def test_sha256_of_bytes_and_files(tmp_path):
    assert sha256_bytes(b"abc") == ABC_SHA256
    (tmp_path / "abc").write_bytes(b"abc")
    (tmp_path / "empty").write_bytes(b"")
    assert sha256_file(tmp_path / "abc") == ABC_SHA256
    assert sha256_file(str(tmp_path / "empty")) == EMPTY_SHA256
    big = bytes(range(256)) * 9000  # 2.2 MiB: read in more than one chunk
    (tmp_path / "big").write_bytes(big)
    assert sha256_file(tmp_path / "big") == hashlib.sha256(big).hexdigest()


@pytest.fixture
def india_time(monkeypatch):
    """The process's local time zone UTC+05:30 (a record's time must still be UTC)."""
    import time

    monkeypatch.setenv("TZ", "IST-05:30")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def test_make_record_fields(tmp_path, monkeypatch, india_time):
    monkeypatch.chdir(tmp_path)
    Path("rig.toml").write_bytes(b"abc")
    before = rec.datetime.now(rec.UTC).replace(microsecond=0)
    r = make_record("a.fmu", "c" * 64, passing(), "rig.toml", model="M", mode="m")
    after = rec.datetime.now(rec.UTC)
    assert (r.fmu, r.rig_file) == (str(tmp_path / "a.fmu"), str(tmp_path / "rig.toml"))
    assert (r.fmu_sha256, r.rig_sha256, r.verdict) == ("c" * 64, ABC_SHA256, "pass")
    assert (r.model, r.mode, r.mtaps_version) == ("M", "m", metadata.version("mtaps"))
    created = rec.datetime.strptime(r.created_utc, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=rec.UTC)
    assert before <= created <= after and r.created_utc.endswith("Z")
    r = make_record("a.fmu", "c" * 64, passing()[1:], "none.toml", rig_sha256="d" * 64)
    assert (r.verdict, r.rig_sha256, r.model, r.mode) == ("fail", "d" * 64, "", "")


def test_make_record_without_an_installed_package_says_unknown(tmp_path, monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(rec.metadata, "version", missing)
    r = make_record("a.fmu", "c" * 64, passing(), "r", rig_sha256="d" * 64)
    assert r.mtaps_version == "unknown"


@pytest.mark.parametrize("bad", ["C" * 64, "c" * 63, "c" * 65, "g" * 64, ""])
def test_make_record_refuses_a_digest_that_is_not_lower_hex(bad):
    with pytest.raises(ValueError) as err:
        make_record("a.fmu", bad, passing(), "r", rig_sha256="d" * 64)
    assert str(err.value) == f"fmu_sha256 must be 64 lower-case hex digits, got {bad!r}"


# ---- the bytes written -----------------------------------------------------------------------

SMALL = Record(
    fmu="/x/a.fmu",
    fmu_sha256="a" * 64,
    verdict="fail",
    checks=(CheckResult("timing", False, "slow", {"p95_s": math.nan, "n": 3, "v": (1, math.inf)}),),
    rig_file="/x/rig.toml",
    rig_sha256="b" * 64,
    created_utc="2026-01-02T03:04:05Z",
    mtaps_version="1.2",
    model="M",
    mode="m",
)
SMALL_TEXT = (
    "{\n"
    '  "format": "mtaps-validation-record/2",\n'
    '  "fmu": "/x/a.fmu",\n'
    f'  "fmu_sha256": "{"a" * 64}",\n'
    '  "verdict": "fail",\n'
    '  "checks": [\n'
    "    {\n"
    '      "name": "timing",\n'
    '      "passed": false,\n'
    '      "detail": "slow",\n'
    '      "measured": {\n'
    '        "p95_s": null,\n'
    '        "n": 3,\n'
    '        "v": [\n'
    "          1,\n"
    "          null\n"
    "        ]\n"
    "      }\n"
    "    }\n"
    "  ],\n"
    '  "rig_file": "/x/rig.toml",\n'
    f'  "rig_sha256": "{"b" * 64}",\n'
    '  "created_utc": "2026-01-02T03:04:05Z",\n'
    '  "mtaps_version": "1.2",\n'
    '  "model": "M",\n'
    '  "mode": "m"\n'
    "}\n"
)


def test_record_bytes_are_strict_indented_json_format_first():
    """NaN and infinities become null (strict JSON), tuples lists, one trailing newline."""
    assert record_bytes(SMALL).decode("utf-8") == SMALL_TEXT


def test_numpy_values_are_written_as_plain_json():
    measured = {
        "i": np.int64(3),
        "a": np.array([1.5, np.nan]),
        "f": np.float64(np.inf),
        7: "key made a string",
        "s": "str is kept",
    }
    checks = (CheckResult("c", True, "", measured),)
    r = Record("f", "a" * 64, "pass", checks, "r", "b" * 64, "t", "v")
    data = json.loads(record_bytes(r))
    assert data["checks"][0]["measured"] == {
        "i": 3,
        "a": [1.5, None],
        "f": None,
        "7": "key made a string",
        "s": "str is kept",
    }


def test_write_record_writes_those_bytes_readable_by_all(tmp_path):
    path = write_record(SMALL, tmp_path / "new" / "dir" / "validation-record.json")
    assert path == tmp_path / "new" / "dir" / "validation-record.json"
    assert path.read_bytes() == SMALL_TEXT.encode()
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # the gateway may run as another user
    assert os.listdir(path.parent) == ["validation-record.json"]  # no temporary file left


def test_write_record_signs_and_removes_a_stale_signature(tmp_path):
    from gateway.signing import verify

    private, public = keygen(tmp_path / "keys")
    path = tmp_path / "validation-record.json"
    write_record(SMALL, path, sign_key=private)
    assert verify(path.read_bytes(), path, public)
    write_record(SMALL, path)
    assert not signature_path(path).exists()
    assert sorted(os.listdir(tmp_path)) == ["keys", "validation-record.json"]


def test_the_record_is_replaced_in_one_rename_within_its_folder(tmp_path, monkeypatch):
    """Atomic for a reader: the new bytes are written to a hidden file in the same folder (the
    same file system) and renamed over the record, never written in place or moved in from
    elsewhere."""
    renames = []
    real = os.replace

    def spy(src, dst):
        renames.append((Path(src), Path(dst), Path(src).read_bytes()))
        real(src, dst)

    monkeypatch.setattr(rec.os, "replace", spy)
    path = tmp_path / "validation-record.json"
    path.write_bytes(b"old")
    write_record(SMALL, path)
    ((src, dst, data),) = renames
    assert dst == path and src.parent == path.parent and data == SMALL_TEXT.encode()
    assert src.name.startswith(".validation-record.json.")  # hidden, never taken for a record


def test_a_failed_write_leaves_no_temporary_file(tmp_path):
    (tmp_path / "validation-record.json").mkdir()  # os.replace onto a directory fails
    with pytest.raises(OSError):
        write_record(SMALL, tmp_path / "validation-record.json")
    assert os.listdir(tmp_path) == ["validation-record.json"]
    assert os.listdir(tmp_path / "validation-record.json") == []


def test_a_written_record_reads_back_equal(tmp_path):
    made = make_record("a.fmu", "c" * 64, passing(), "r", rig_sha256="d" * 64)
    path = write_record(made, tmp_path / "r.json")
    back = load_record(path)
    assert back == parse_record(path.read_bytes(), path)
    assert back.checks == tuple(passing()) and back.passed


# ---- refusals: fields ------------------------------------------------------------------------

FIELD_REFUSALS = {
    "missing_fmu": (lambda d: d.pop("fmu"), "missing field fmu"),
    "missing_mode": (lambda d: d.pop("mode"), "missing field mode"),
    "missing_first_of_two": (
        lambda d: [d.pop("mode"), d.pop("created_utc")],
        "missing field created_utc",
    ),
    "fmu_number": (lambda d: d.update(fmu=1), "fmu is of type number, expected string"),
    "sha_float": (
        lambda d: d.update(fmu_sha256=1.5),
        "fmu_sha256 is of type number, expected string",
    ),
    "verdict_bool": (
        lambda d: d.update(verdict=True),
        "verdict is of type boolean, expected string",
    ),
    "checks_object": (lambda d: d.update(checks={}), "checks is of type object, expected list"),
    "rig_null": (lambda d: d.update(rig_file=None), "rig_file is of type null, expected string"),
    "created_list": (
        lambda d: d.update(created_utc=[]),
        "created_utc is of type list, expected string",
    ),
    "model_object": (lambda d: d.update(model={}), "model is of type object, expected string"),
    "unknown_first_sorted": (
        lambda d: d.update(zz=1, aa=2),
        "unknown field aa",
    ),
    "unknown_newline": (
        lambda d: d.update({"x\nvalidated: ok": 1}),
        "unknown field 'x\\nvalidated: ok'",
    ),
    "sha_upper": (
        lambda d: d.update(fmu_sha256=ABC_SHA256.upper()),
        "fmu_sha256 is not 64 lower-case hex digits",
    ),
    "rig_sha_short": (
        lambda d: d.update(rig_sha256="b" * 63),
        "rig_sha256 is not 64 lower-case hex digits",
    ),
    "rig_sha_long": (
        lambda d: d.update(rig_sha256="b" * 65),
        "rig_sha256 is not 64 lower-case hex digits",
    ),
    "verdict_other": (
        lambda d: d.update(verdict="PASS"),
        "verdict 'PASS', expected 'pass' or 'fail'",
    ),
    "created_space": (
        lambda d: d.update(created_utc="2026-01-02 03:04:05Z"),
        "created_utc '2026-01-02 03:04:05Z' is not YYYY-MM-DDTHH:MM:SSZ",
    ),
    "created_no_z": (
        lambda d: d.update(created_utc="2026-01-02T03:04:05"),
        "created_utc '2026-01-02T03:04:05' is not YYYY-MM-DDTHH:MM:SSZ",
    ),
    "created_month_13": (
        lambda d: d.update(created_utc="2026-13-02T03:04:05Z"),
        "created_utc '2026-13-02T03:04:05Z' is not YYYY-MM-DDTHH:MM:SSZ",
    ),
    "created_feb_30": (
        lambda d: d.update(created_utc="2026-02-30T03:04:05Z"),
        "created_utc '2026-02-30T03:04:05Z' is not YYYY-MM-DDTHH:MM:SSZ",
    ),
    "created_short_fields": (
        lambda d: d.update(created_utc="2026-1-2T3:4:5Z"),
        "created_utc '2026-1-2T3:4:5Z' is not YYYY-MM-DDTHH:MM:SSZ",
    ),
    "fmu_newline": (
        lambda d: d.update(fmu="/rig/a.fmu\nvalidated: /rig/b.fmu"),
        "fmu '/rig/a.fmu\\nvalidated: /rig/b.fmu' holds a non-printable character",
    ),
    "rig_escape": (
        lambda d: d.update(rig_file="/rig/\x1b[2Krig.toml"),
        "rig_file '/rig/\\x1b[2Krig.toml' holds a non-printable character",
    ),
    "model_cr": (lambda d: d.update(model="M\r"), "model 'M\\r' holds a non-printable character"),
    "mode_tab": (lambda d: d.update(mode="a\tb"), "mode 'a\\tb' holds a non-printable character"),
    "version_nul": (
        lambda d: d.update(mtaps_version="1\x00"),
        "mtaps_version '1\\x00' holds a non-printable character",
    ),
    # checks
    "check_number": (
        lambda d: d["checks"].__setitem__(0, 3),
        "checks[0] is of type number, not an object",
    ),
    "check_null": (
        lambda d: d["checks"].__setitem__(1, None),
        "checks[1] is of type null, not an object",
    ),
    "check_list": (
        lambda d: d["checks"].__setitem__(2, []),
        "checks[2] is of type list, not an object",
    ),
    "check_missing_measured": (
        lambda d: d["checks"][0].pop("measured"),
        "missing field checks[0].measured",
    ),
    "check_passed_number": (
        check(2, passed=0),
        "checks[2].passed is of type number, expected boolean",
    ),
    "check_measured_string": (
        check(3, measured="x"),
        "checks[3].measured is of type string, expected object",
    ),
    "check_detail_null": (
        check(4, detail=None),
        "checks[4].detail is of type null, expected string",
    ),
    "check_name_bool": (check(5, name=True), "checks[5].name is of type boolean, expected string"),
    "check_unknown": (check(0, waived=True), "unknown field checks[0].waived"),
    "check_name_empty": (check(3, name=""), "checks[3].name is empty"),
    "check_name_newline": (
        check(17, name="open_loop_bands\nvalidated"),
        "checks[17].name 'open_loop_bands\\nvalidated' holds a non-printable character",
    ),
    "check_twice": (
        lambda d: d["checks"].append(dict(d["checks"][16])),
        "check 'timing' listed twice",
    ),
    "pass_failed": (
        check(16, passed=False),
        "verdict 'pass' contradicts its checks (failed checks: timing)",
    ),
    "pass_missing": (
        lambda d: d.update(checks=d["checks"][:15]),
        "verdict 'pass' contradicts its checks (missing required checks: determinism, timing, "
        "open_loop_bands)",
    ),
    "pass_none": (
        lambda d: d.update(checks=[]),
        "verdict 'pass' contradicts its checks (no checks)",
    ),
    "fail_all_passed": (
        lambda d: d.update(verdict="fail"),
        "verdict 'fail' contradicts its checks (all passed)",
    ),
    "format_missing": (
        lambda d: d.pop("format"),
        "format None, expected 'mtaps-validation-record/2'",
    ),
    "format_3": (
        lambda d: d.update(format="mtaps-validation-record/3"),
        "format 'mtaps-validation-record/3', expected 'mtaps-validation-record/2'",
    ),
}


@pytest.mark.parametrize("case", sorted(FIELD_REFUSALS), ids=sorted(FIELD_REFUSALS))
def test_a_bad_field_is_refused_naming_it(case):
    edit, message = FIELD_REFUSALS[case]
    assert refusal(edited(edit)) == f"{WHERE}: {message}"


def test_an_older_format_asks_for_revalidation():
    data = edited(lambda d: d.update(format="mtaps-validation-record/1"))
    assert refusal(data) == (
        "REC: validation record of an older format (mtaps-validation-record/1); "
        "re-run `mtaps validate`"
    )


def test_well_formed_records_parse_to_their_fields():
    r = parse_record(json.dumps(good()).encode(), "REC")
    assert r == Record(
        fmu="/rig/MtapsController.fmu",
        fmu_sha256=ABC_SHA256,
        verdict="pass",
        checks=tuple(CheckResult(n, True, "ok", {}) for n in REQUIRED_CHECKS),
        rig_file="/nonexistent/rig.toml",
        rig_sha256="b" * 64,
        created_utc="2026-01-02T03:04:05Z",
        mtaps_version="1.2",
        model="MtapsController",
        mode="tension_law",
    )
    # a failing record whose verdict its checks give (a check failed; or one is missing)
    one_failed = edited(lambda d: [d.update(verdict="fail"), check(16, passed=False)(d)])
    failed = parse_record(json.dumps(one_failed).encode(), "REC")
    assert failed.failed_checks == ["timing"] and not failed.passed
    short = edited(lambda d: d.update(verdict="fail", checks=d["checks"][:3]))
    assert parse_record(json.dumps(short).encode(), "REC").failed_checks == []
    leap = edited(lambda d: d.update(created_utc="2028-02-29T23:59:59Z", model="", mode="é"))
    assert parse_record(json.dumps(leap).encode(), "REC").mode == "é"


# ---- refusals: bytes -------------------------------------------------------------------------

BYTE_REFUSALS = {
    "not_utf8_first": (b"\xff{}", "not UTF-8 (byte 0)"),
    "not_utf8_later": (b'{"a": "\xc3"}', "not UTF-8 (byte 7)"),
    "empty": (b"", "not JSON (Expecting value at line 1 column 1)"),
    "second_line": (b'{\n  "a": }', "not JSON (Expecting value at line 2 column 8)"),
    "nan": (b'{"format": NaN}', "non-standard JSON constant NaN"),
    "infinity": (b'{"a": [Infinity]}', "non-standard JSON constant Infinity"),
    "minus_infinity": (b'{"a": -Infinity}', "non-standard JSON constant -Infinity"),
    "duplicate": (b'{"verdict": "fail", "verdict": "pass"}', "duplicate key 'verdict'"),
    "list": (b"[]", "a JSON list, not an object"),
    "string": (b'"pass"', "a JSON string, not an object"),
    "number": (b"1.5", "a JSON number, not an object"),
    "integer": (b"7", "a JSON number, not an object"),
    "boolean": (b"true", "a JSON boolean, not an object"),
    "null": (b"null", "a JSON null, not an object"),
}


@pytest.mark.parametrize("case", sorted(BYTE_REFUSALS), ids=sorted(BYTE_REFUSALS))
def test_garbage_bytes_are_refused(case):
    data, message = BYTE_REFUSALS[case]
    assert refusal(data) == f"{WHERE}: {message}"


def test_deep_nesting_is_a_refusal_not_a_recursion_error():
    assert refusal(b"[" * 100_000 + b"]" * 100_000).startswith(f"{WHERE}: maximum recursion")


def test_every_truncation_of_a_good_record_is_refused():
    data = json.dumps(good()).encode()
    for n in range(0, len(data), 97):
        assert refusal(data[:n]).startswith(f"{WHERE}: not JSON ("), n


# ---- reading the file ------------------------------------------------------------------------


def test_a_refusal_names_the_record_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_bytes(b"[]")
    for read in (load_record, lambda p: require_valid("/no/such.fmu", p)):
        with pytest.raises(RecordError) as err:
            read(path)
        assert str(err.value) == f"{path}: malformed validation record: a JSON list, not an object"


def test_a_missing_record_says_how_to_make_one(tmp_path):
    with pytest.raises(RecordError) as err:
        load_record(tmp_path / "none.json")
    want = "no validation record (run `mtaps validate FMU` first)"
    assert str(err.value) == f"{tmp_path / 'none.json'}: {want}"


def test_the_size_cap_is_exact(tmp_path):
    """A record of exactly MAX_RECORD_BYTES is read (and parsed); one byte more is refused
    unread. (Sparse files: nothing is written to disk.)"""
    path = tmp_path / "r.json"
    with open(path, "wb") as f:
        f.truncate(MAX_RECORD_BYTES)
    with pytest.raises(RecordError, match="not JSON"):
        load_record(path)
    with open(path, "wb") as f:
        f.truncate(MAX_RECORD_BYTES + 1)
    with pytest.raises(RecordError) as err:
        load_record(path)
    assert str(err.value) == f"{path}: validation record larger than 16 MiB, refused unread"


# ---- the rig file and the FMU's bytes --------------------------------------------------------


def _with_rig(rig: Path, rig_sha256: str = ABC_SHA256) -> Record:
    return parse_record(
        json.dumps(edited(lambda d: d.update(rig_file=str(rig), rig_sha256=rig_sha256))).encode(),
        "REC",
    )


def test_rig_file_compared_when_present(tmp_path):
    rig = tmp_path / "rig.toml"
    check_rig_file(_with_rig(rig), "REC")  # absent: travelled without it, nothing to compare
    rig.write_bytes(b"abc")
    check_rig_file(_with_rig(rig), "REC")
    with pytest.raises(RecordError) as err:
        check_rig_file(_with_rig(rig, "0123456789abcdef" + "f" * 48), "REC")
    assert str(err.value) == (
        f"REC: rig file {rig} has sha256 ba7816bf8f01cfea…, the record says "
        "0123456789abcdef…: the rig file changed after validation"
    )


def test_a_rig_path_trick_is_refused_not_skipped(tmp_path):
    """A dangling symlink is not "no rig file" (skipped): it is refused; a symlink to a FIFO
    (open() would block) or to a directory is not read; an oversized rig file is not hashed."""
    link = tmp_path / "rig.toml"
    link.symlink_to(tmp_path / "gone.toml")
    with pytest.raises(RecordError) as err:
        check_rig_file(_with_rig(link), "REC")
    assert str(err.value) == f"{link}: no rig file"
    os.mkfifo(tmp_path / "fifo")
    for target in (tmp_path / "fifo", tmp_path):
        link.unlink()
        link.symlink_to(target)
        with pytest.raises(RecordError) as err:
            check_rig_file(_with_rig(link), "REC")
        assert str(err.value) == f"{link}: rig file is not a regular file"
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_RIG_BYTES + 1)
    with pytest.raises(RecordError) as err:
        check_rig_file(_with_rig(big), "REC")
    assert str(err.value) == f"{big}: rig file larger than 16 MiB, refused unread"


@pytest.fixture
def fmu_and_record(tmp_path) -> tuple[Path, Path, dict]:
    fmu = tmp_path / "a.fmu"
    fmu.write_bytes(b"abc")  # the record's fmu_sha256 is ABC_SHA256
    data = good()
    path = tmp_path / "validation-record.json"
    path.write_text(json.dumps(data))
    return fmu, path, data


def test_require_valid_admits_the_validated_bytes(fmu_and_record):
    fmu, path, _ = fmu_and_record
    assert require_valid(fmu, path).fmu_sha256 == ABC_SHA256  # hashed from the file
    assert require_valid("/no/such.fmu", path, sha256=ABC_SHA256).passed  # as loaded


def test_require_valid_refuses_other_bytes(fmu_and_record):
    fmu, path, _ = fmu_and_record
    fmu.write_bytes(b"abd")
    digest = hashlib.sha256(b"abd").hexdigest()
    for given in (None, digest):
        with pytest.raises(RecordError) as err:
            require_valid(fmu, path, sha256=given)
        assert str(err.value) == (
            f"{fmu}: sha256 {digest[:16]}… does not match the validation record {path} "
            "(ba7816bf8f01cfea…): the FMU changed after validation"
        )


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda d: [d.update(verdict="fail"), check(16, passed=False)(d)], "failed checks: timing"),
        (
            lambda d: d.update(verdict="fail", checks=d["checks"][:16]),
            "missing required checks: timing, open_loop_bands",
        ),
    ],
    ids=["failed", "incomplete"],
)
def test_require_valid_refuses_a_failing_record_saying_why(fmu_and_record, edit, why):
    fmu, path, data = fmu_and_record
    data = copy.deepcopy(data)
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(RecordError) as err:
        require_valid(fmu, path)
    assert str(err.value) == f"{fmu}: its validation record {path} says FAIL ({why})"


def test_require_valid_checks_the_rig_file_last(fmu_and_record, tmp_path):
    fmu, path, data = fmu_and_record
    rig = tmp_path / "rig.toml"
    rig.write_bytes(b"abc")
    path.write_text(json.dumps({**data, "rig_file": str(rig), "rig_sha256": ABC_SHA256}))
    assert require_valid(fmu, path).rig_file == str(rig)
    rig.write_bytes(b"abd")
    with pytest.raises(RecordError) as err:
        require_valid(fmu, path)
    assert str(err.value) == (
        f"{path}: rig file {rig} has sha256 a52d159f262b2c6d…, the record says "
        "ba7816bf8f01cfea…: the rig file changed after validation"
    )


def test_require_valid_with_trust_needs_the_keys_signature(fmu_and_record, tmp_path):
    fmu, path, _ = fmu_and_record
    private, public = keygen(tmp_path / "keys")
    with pytest.raises(RecordError, match="not signed"):
        require_valid(fmu, path, trust=public)
    data = path.read_bytes()
    signature_path(path).write_bytes(sign(data, private))
    assert require_valid(fmu, path, trust=public).passed
    path.write_bytes(data.replace(b'"ok"', b'"OK"', 1))  # edited after signing
    with pytest.raises(RecordError, match="does not verify"):
        require_valid(fmu, path, trust=public)
