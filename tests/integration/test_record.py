"""The validation record and its gate, tried as an attacker with write access to the FMU and
record folders would: malformed and forged records, files swapped while `mtaps validate` and
`mtaps gateway` run, signatures missing, broken or by another key, and bad options.

The gateway runs in-process here (orchestrator.cli.main, no PLC: it holds the safe state and
keeps reconnecting for --duration), so a test can act at the exact line the gateway prints and
see which library the process mapped.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from gateway.record import (
    FORMAT,
    MAX_RECORD_BYTES,
    RECORD_NAME,
    RecordError,
    load_record,
    parse_record,
    require_valid,
    sha256_file,
)
from gateway.signing import PRIVATE_NAME, PUBLIC_NAME, keygen, signature_path, verify
from gateway.validation.results import CHECKS
from orchestrator.cli import main
from tests.conftest import REPO
from tests.records import write_passing_record

MAP = REPO / "gateway" / "data" / "paper_rig_map.toml"


# ---- helpers ---------------------------------------------------------------------------------


@pytest.fixture
def fmu(controller_fmu: Path, tmp_path: Path) -> Path:
    """A private copy of the real controller FMU (tests edit or swap it)."""
    path = tmp_path / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, path)
    return path


@pytest.fixture
def record(fmu: Path, tmp_path: Path) -> Path:
    """A complete passing record of `fmu`'s bytes."""
    return write_passing_record(fmu, tmp_path / RECORD_NAME)


@pytest.fixture
def keys(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    private, public = keygen(tmp_path_factory.mktemp("keys"))
    return private, public


@pytest.fixture
def restore_signals():
    """The in-process gateway installs SIGINT/SIGTERM handlers: put pytest's back after."""
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


def gateway(fmu: Path, tmp: Path, *extra: object, duration: float | None = None) -> list[str]:
    """`mtaps gateway` argv against a PLC port nothing listens on."""
    timing = [] if duration is None else ["--duration", str(duration)]
    return [
        "gateway",
        "--fmu",
        str(fmu),
        "--map",
        str(MAP),
        "--plc",
        "127.0.0.1:9",
        "--log",
        str(tmp / "gw.csv"),
        *timing,
        *map(str, extra),
    ]


def assert_refused(capsys, argv: list[str], *phrases: str) -> str:
    """Exit 2, one line on stderr naming the cause, no traceback, nothing run."""
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, out + err
    assert err.startswith(f"mtaps {argv[0]}: error: "), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    for phrase in phrases:
        assert phrase in err, err
    return err


def rewrite(path: Path, edit) -> Path:
    """The record at `path` as JSON, changed by `edit(dict)` (in place), written back."""
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data, indent=2))
    return path


# ---- the record's format ---------------------------------------------------------------------


def test_a_passing_record_reads_back_and_admits_its_fmu(fmu, record):
    back = load_record(record)
    assert json.loads(record.read_text())["format"] == FORMAT == "mtaps-validation-record/2"
    assert back.passed and [c.name for c in back.checks] == list(CHECKS)
    assert (back.model, back.mode) == ("MtapsController", "tension_law")
    assert require_valid(fmu, record).fmu_sha256 == sha256_file(fmu)


def _set(path: str, value: object):
    """An edit setting a (dotted, list-indexed) field of the record."""

    def edit(data: dict) -> None:
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node[key]
        if isinstance(node, list):
            node[int(last)] = value
        else:
            node[last] = value

    return edit


def _delete(path: str):
    def edit(data: dict) -> None:
        *parents, last = path.split(".")
        node = data
        for key in parents:
            node = node[int(key)] if isinstance(node, list) else node[key]
        del node[last]

    return edit


def _fail_check(name: str):
    def edit(data: dict) -> None:
        check = next(c for c in data["checks"] if c["name"] == name)
        check["passed"] = False

    return edit


def _drop_check(name: str):
    def edit(data: dict) -> None:
        data["checks"] = [c for c in data["checks"] if c["name"] != name]

    return edit


def _duplicate_check(data: dict) -> None:
    data["checks"].append(dict(data["checks"][0]))


#: edits of a passing record -> a phrase of the one-line refusal
EDITS = {
    "missing_fmu_sha256": (_delete("fmu_sha256"), "missing field fmu_sha256"),
    "missing_format": (_delete("format"), "format None"),
    "missing_verdict": (_delete("verdict"), "missing field verdict"),
    "missing_checks": (_delete("checks"), "missing field checks"),
    "missing_rig_sha256": (_delete("rig_sha256"), "missing field rig_sha256"),
    "missing_check_passed": (_delete("checks.0.passed"), "missing field checks[0].passed"),
    "missing_check_measured": (_delete("checks.3.measured"), "checks[3].measured"),
    "sha256_number": (_set("fmu_sha256", 12345), "fmu_sha256 is of type number, expected string"),
    "sha256_short": (_set("fmu_sha256", "abc123"), "fmu_sha256 is not 64 lower-case hex"),
    "sha256_upper": (lambda d: d.update(fmu_sha256=d["fmu_sha256"].upper()), "not 64 lower"),
    "verdict_bool": (_set("verdict", True), "verdict is of type boolean, expected string"),
    "verdict_other": (_set("verdict", "PASS!"), "verdict 'PASS!'"),
    "checks_object": (_set("checks", {"timing": True}), "checks is of type object, expected list"),
    "check_a_string": (
        _set("checks.0", "fmi_validation"),
        "checks[0] is of type string, not an object",
    ),
    "passed_string": (
        _set("checks.0.passed", "yes"),
        "checks[0].passed is of type string, expected boolean",
    ),
    "passed_number": (
        _set("checks.0.passed", 1),
        "checks[0].passed is of type number, expected boolean",
    ),
    "measured_list": (
        _set("checks.1.measured", []),
        "checks[1].measured is of type list, expected object",
    ),
    "name_number": (_set("checks.2.name", 7), "checks[2].name is of type number"),
    "name_empty": (_set("checks.2.name", ""), "checks[2].name is empty"),
    "model_null": (_set("model", None), "model is of type null"),
    "created_garbage": (_set("created_utc", "yesterday"), "created_utc 'yesterday'"),
    "unknown_field": (_set("approved_by", "me"), "unknown field approved_by"),
    # a newline in a name would break the one-line refusal (and could forge a gateway line)
    "unknown_field_newline": (_set("a\nvalidated: ok", 1), "unknown field 'a\\nvalidated: ok'"),
    "fmu_newline": (_set("fmu", "/x\nvalidated: /y"), "fmu '/x\\nvalidated: /y' holds a non-"),
    "created_month_13": (_set("created_utc", "2026-13-01T00:00:00Z"), "created_utc '2026-13-"),
    "unknown_check_field": (_set("checks.0.waived", True), "unknown field checks[0].waived"),
    "old_format": (_set("format", "mtaps-validation-record/1"), "older format"),
    "other_format": (_set("format", "mtaps-validation-report/1"), "format 'mtaps-validation-"),
    "pass_no_checks": (_set("checks", []), "verdict 'pass' contradicts its checks (no checks)"),
    "pass_failed_check": (_fail_check("timing"), "contradicts its checks (failed checks: timing)"),
    "missing_required": (_drop_check("determinism"), "missing required checks: determinism"),
    "duplicate_check": (_duplicate_check, "check 'fmi_validation' listed twice"),
    "fail_all_passed": (_set("verdict", "fail"), "verdict 'fail' contradicts its checks"),
}

#: raw bytes -> a phrase of the refusal
RAW = {
    "not_utf8": (b'{"format": "\xff\xfe"}', "not UTF-8"),
    "json_list": (b'[{"format": "mtaps-validation-record/2"}]', "a JSON list, not an object"),
    "json_string": (b'"pass"', "a JSON string, not an object"),
    "empty": (b"", "not JSON"),
    "nan": (b'{"format": NaN}', "non-standard JSON constant NaN"),
    "duplicate_key": (
        b'{"format": "mtaps-validation-record/2", "verdict": "fail", "verdict": "pass"}',
        "duplicate key 'verdict'",
    ),
    "deep": (b"[" * 200_000 + b"]" * 200_000, "malformed validation record"),
}


@pytest.mark.parametrize("case", sorted(EDITS), ids=sorted(EDITS))
def test_malformed_record_is_one_line(case, record):
    edit, phrase = EDITS[case]
    rewrite(record, edit)
    with pytest.raises(RecordError) as err:
        load_record(record)
    assert phrase in str(err.value) and "\n" not in str(err.value), err.value


def test_truncated_record_is_refused(record):
    data = record.read_bytes()
    for n in (1, len(data) // 2, len(data) - 3):
        with pytest.raises(RecordError, match="not JSON"):
            parse_record(data[:n], record)


@pytest.mark.parametrize("case", sorted(RAW), ids=sorted(RAW))
def test_garbage_record_bytes_are_one_line(case, tmp_path):
    data, phrase = RAW[case]
    path = tmp_path / RECORD_NAME
    path.write_bytes(data)
    with pytest.raises(RecordError) as err:
        load_record(path)
    assert phrase in str(err.value) and "\n" not in str(err.value), err.value


def test_huge_record_is_refused_unread(tmp_path):
    path = tmp_path / RECORD_NAME
    with open(path, "wb") as f:
        f.write(b'{"format": "' + b"x" * MAX_RECORD_BYTES + b'"}')
    with pytest.raises(RecordError, match="larger than 16 MiB, refused unread"):
        load_record(path)


def test_a_record_that_is_no_regular_file_is_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo.json")  # open() of a FIFO would block the gateway
    with pytest.raises(RecordError, match="not a regular file"):
        load_record(tmp_path / "fifo.json")
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(RecordError, match="not a regular file"):
        load_record(tmp_path / "dir.json")


def test_record_of_another_file_is_refused(fmu, record, tmp_path, fmu_dir):
    other = tmp_path / "other.fmu"
    shutil.copyfile(fmu_dir / "MtapsPositioner.fmu", other)
    with pytest.raises(RecordError, match="does not match the validation record"):
        require_valid(other, record)


def test_rig_file_changed_after_validation_is_refused(fmu, tmp_path):
    rig = tmp_path / "rig.toml"
    shutil.copyfile(REPO / "gateway" / "data" / "paper_rig.toml", rig)
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, rig=rig)
    assert require_valid(fmu, record).passed
    rig.write_text(rig.read_text() + "\n# edited\n")
    with pytest.raises(RecordError, match=r"rig file .* changed after validation"):
        require_valid(fmu, record)
    rig.unlink()  # a record that travelled without its rig file: nothing to compare
    assert require_valid(fmu, record).passed


# ---- the gateway refuses every malformed record: exit 2, one line ------------------------------


@pytest.mark.parametrize("case", sorted(EDITS), ids=sorted(EDITS))
def test_gateway_refuses_malformed_record(case, capsys, fmu, record, tmp_path):
    edit, phrase = EDITS[case]
    rewrite(record, edit)
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", record), "refusing", phrase)
    assert not (tmp_path / "gw.csv").exists()


@pytest.mark.parametrize("case", sorted(RAW), ids=sorted(RAW))
def test_gateway_refuses_garbage_record(case, capsys, fmu, tmp_path):
    data, phrase = RAW[case]
    path = tmp_path / RECORD_NAME
    path.write_bytes(data)
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", path), "refusing", phrase)
    assert not (tmp_path / "gw.csv").exists()


def test_gateway_refuses_huge_and_truncated_records(capsys, fmu, record, tmp_path):
    data = record.read_bytes()
    record.write_bytes(data[: len(data) // 2])
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", record), "not JSON")
    record.write_bytes(b" " * (MAX_RECORD_BYTES + 1))
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", record), "refused unread")


def test_gateway_refuses_a_wrong_rig_hash(capsys, fmu, tmp_path):
    rig = tmp_path / "rig.toml"
    shutil.copyfile(REPO / "gateway" / "data" / "paper_rig.toml", rig)
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, rig=rig, rig_sha256="0" * 64)
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", record), "rig file", "changed")


def test_gateway_refuses_a_hostile_archive(capsys, fmu, tmp_path):
    """An FMU the one loader refuses (a '..' member) is exit 2 before any record is read."""
    from tests.fmus.hostile import dotdot_member

    bad = dotdot_member(fmu, tmp_path)
    record = write_passing_record(bad, tmp_path / RECORD_NAME)  # even with a matching record
    assert_refused(capsys, gateway(bad, tmp_path, "--record", record), "refused", "'..'")


# ---- a file swapped while the gateway runs ---------------------------------------------------


def _mapped_controller_libs() -> list[str]:
    """Paths of the MtapsController.so files mapped into this process (/proc/self/maps)."""
    libs = []
    for line in Path("/proc/self/maps").read_text().splitlines():
        lib = line.split()[-1] if len(line.split()) >= 6 else ""
        if lib.endswith("MtapsController.so"):
            libs.append(lib)
    return libs


class SwapAt:
    """sys.stdout that swaps `target` for `other` (atomically, os.replace) when a line holding
    `trigger` is printed, and records the controller libraries mapped into this process when
    a line holding `probe` is printed (the loop is running by then)."""

    def __init__(self, out, target: Path, other: Path, trigger: str, probe: str) -> None:
        self.out, self.target, self.other = out, target, other
        self.trigger, self.probe = trigger, probe
        self.swapped = False
        self.mapped: dict[str, str] = {}  # library path -> sha256 of its bytes then
        self.copies: dict[str, str] = {}  # private FMU copy beside that extraction -> sha256
        # libraries earlier tests of this process mapped (ctypes never unloads them): only
        # what the gateway maps counts
        self.before = set(_mapped_controller_libs())

    def write(self, text: str) -> int:
        if self.trigger in text and not self.swapped:
            tmp = self.target.with_name(".swap.fmu")
            shutil.copyfile(self.other, tmp)
            os.replace(tmp, self.target)
            self.swapped = True
        if self.probe in text:
            for lib in _mapped_controller_libs():
                if lib not in self.before and os.path.isfile(lib):
                    self.mapped[lib] = hashlib.sha256(Path(lib).read_bytes()).hexdigest()
                    roots = [p for p in Path(lib).parents if p.name.startswith("mtaps-fmu-")]
                    for copy in roots[0].glob("*.fmu") if roots else ():  # asserted below
                        self.copies[str(copy)] = sha256_file(copy)
        return self.out.write(text)

    def flush(self) -> None:
        self.out.flush()


def _library_sha256(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as zf:
        return hashlib.sha256(zf.read("binaries/linux64/MtapsController.so")).hexdigest()


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc/self/maps")
def test_fmu_swapped_at_validated_line_cannot_run(
    capsys, fmu, record, tmp_path, fmu_dir, restore_signals, monkeypatch
):
    """The FMU file is replaced (by a controller that is another build: the wrong-sign
    variant) the moment the gateway prints "validated:". The gateway still runs the bytes it
    checked: the controller library mapped into the process lies in the private extraction
    folder of the archive (mtaps-fmu-*/x-*) and is the validated FMU's library, not the
    swapped one's, and the private copy beside that folder hashes to the record; and a fresh
    gateway refuses the swapped file."""
    from tests.variants import WRONG_SIGN, build_controller_variant

    original_lib = _library_sha256(fmu)
    other = build_controller_variant(tmp_path / "variant", WRONG_SIGN)
    assert _library_sha256(other) != original_lib
    swap = SwapAt(sys.stdout, fmu, other, "validated:", "against 127.0.0.1")
    monkeypatch.setattr(sys, "stdout", swap)
    status = main(gateway(fmu, tmp_path, "--record", record, duration=0.3))
    monkeypatch.undo()
    out, err = capsys.readouterr()
    # it ran (nothing listens on the PLC port: exit 1, "never reached the PLC")
    assert status == 1 and "never reached the PLC" in err, out + err
    assert swap.swapped and sha256_file(fmu) == sha256_file(other)
    assert swap.mapped, f"no MtapsController.so mapped while the loop ran: {out}"
    for lib, digest in swap.mapped.items():
        parts = Path(lib).parts
        assert any(p.startswith("mtaps-fmu-") for p in parts), lib
        assert any(p.startswith("x-") for p in parts), lib
        assert digest == original_lib, f"{lib} is not the validated library"
    # the extraction sits beside the archive's private copy, and that copy is the record's bytes
    assert swap.copies and set(swap.copies.values()) == {load_record(record).fmu_sha256}
    assert f"sha256 {load_record(record).fmu_sha256[:16]}" in out
    assert (tmp_path / "gw.csv").exists()
    (tmp_path / "gw.csv").unlink()
    assert_refused(capsys, gateway(fmu, tmp_path, "--record", record), "does not match")


# ---- signing -------------------------------------------------------------------------------


def test_keygen_makes_a_private_key_only_the_owner_reads(capsys, tmp_path):
    assert main(["keygen", str(tmp_path / "k")]) == 0
    private, public = tmp_path / "k" / PRIVATE_NAME, tmp_path / "k" / PUBLIC_NAME
    assert stat.S_IMODE(private.stat().st_mode) == 0o600
    assert b"BEGIN PRIVATE KEY" in private.read_bytes()
    assert b"BEGIN PUBLIC KEY" in public.read_bytes()
    capsys.readouterr()
    before = private.read_bytes()
    assert_refused(capsys, ["keygen", str(tmp_path / "k")], "exists (not overwritten)")
    assert private.read_bytes() == before


def test_signed_record_is_accepted_with_trust(capsys, fmu, tmp_path, keys, restore_signals):
    private, public = keys
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=private)
    assert signature_path(record).name == RECORD_NAME + ".sig"
    verify(record.read_bytes(), record, public)
    status = main(gateway(fmu, tmp_path, "--record", record, "--trust", public, duration=0.2))
    out, err = capsys.readouterr()
    # accepted, and it ran (nothing listens on the PLC port: exit 1, "never reached the PLC")
    assert status == 1 and "never reached the PLC" in err, out + err
    assert f"signed by {public}" in out


def _other_key(tmp_path: Path) -> tuple[Path, Path]:
    return keygen(tmp_path / "other")


def _edit_after_signing(record: Path, sig: Path, tmp: Path) -> None:
    """One check's detail changed: still a well-formed passing record, but not what was
    signed."""
    rewrite(record, _set("checks.0.detail", "reviewed"))


def _reindent(record: Path, sig: Path, tmp: Path) -> None:
    record.write_text(json.dumps(json.loads(record.read_text())))  # same content, new bytes


def _no_signature(record: Path, sig: Path, tmp: Path) -> None:
    sig.unlink()


def _garbage_signature(record: Path, sig: Path, tmp: Path) -> None:
    sig.write_text("not a signature\n")


def _short_signature(record: Path, sig: Path, tmp: Path) -> None:
    sig.write_text("AAAA\n")


def _flipped_signature(record: Path, sig: Path, tmp: Path) -> None:
    import base64

    raw = bytearray(base64.b64decode(sig.read_text()))
    raw[0] ^= 1
    sig.write_bytes(base64.b64encode(bytes(raw)) + b"\n")


def _other_key_signature(record: Path, sig: Path, tmp: Path) -> None:
    """A passing record forged by someone with write access, signed with their own key."""
    from gateway.signing import sign

    private, _ = _other_key(tmp)
    sig.write_bytes(sign(record.read_bytes(), private))


def _replayed_signature(record: Path, sig: Path, tmp: Path) -> None:
    """The signature of an earlier (genuine) record next to a forged record."""
    forged = json.loads(record.read_text())
    forged["created_utc"] = "2030-01-01T00:00:00Z"
    record.write_text(json.dumps(forged, indent=2) + "\n")


SIGNATURE_ATTACKS = {
    "edited_after_signing": (_edit_after_signing, "does not verify"),
    "reindented": (_reindent, "does not verify"),
    "missing_signature": (_no_signature, "not signed"),
    "garbage_signature": (_garbage_signature, "malformed signature"),
    "short_signature": (_short_signature, "malformed signature"),
    "flipped_bit": (_flipped_signature, "does not verify"),
    "other_key": (_other_key_signature, "signed by another key"),
    "replayed": (_replayed_signature, "does not verify"),
}


@pytest.mark.parametrize("case", sorted(SIGNATURE_ATTACKS), ids=sorted(SIGNATURE_ATTACKS))
def test_trust_refuses_a_record_not_signed_by_the_key(case, capsys, fmu, tmp_path, keys):
    private, public = keys
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=private)
    attack, phrase = SIGNATURE_ATTACKS[case]
    attack(record, signature_path(record), tmp_path)
    require_valid(fmu, record)  # without --trust the record itself is still fine
    argv = gateway(fmu, tmp_path, "--record", record, "--trust", public)
    assert_refused(capsys, argv, "refusing", phrase)
    assert not (tmp_path / "gw.csv").exists()


def test_an_unsigned_record_from_the_same_folder_is_refused(capsys, fmu, tmp_path, keys):
    """Re-validating without --sign-key removes the stale signature of the earlier record."""
    private, public = keys
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=private)
    assert signature_path(record).exists()
    write_passing_record(fmu, record)
    assert not signature_path(record).exists()
    assert_refused(
        capsys, gateway(fmu, tmp_path, "--record", record, "--trust", public), "not signed"
    )


def test_trust_file_must_be_an_ed25519_public_key(capsys, fmu, tmp_path, keys):
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    private, _ = keys
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=private)
    ec_pub = tmp_path / "ec.pub"
    ec_pub.write_bytes(
        ec.generate_private_key(ec.SECP256R1())
        .public_key()
        .public_bytes(serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo)
    )
    for trust, phrase in (
        (tmp_path / "none.pub", "no trusted public key"),
        (private, "not a PEM public key"),  # the private key given by mistake
        (record, "not a PEM public key"),
        (ec_pub, "not an Ed25519 public key"),
    ):
        assert_refused(capsys, gateway(fmu, tmp_path, "--record", record, "--trust", trust), phrase)


def test_trust_and_allow_unvalidated_contradict(capsys, fmu, tmp_path, keys):
    _, public = keys
    argv = gateway(fmu, tmp_path, "--allow-unvalidated", "--trust", public)
    assert_refused(capsys, argv, "contradict")


@pytest.mark.skipif(shutil.which("openssl") is None, reason="no openssl")
def test_openssl_keys_work_as_documented(fmu, tmp_path):
    key, pub = tmp_path / "key.pem", tmp_path / "key.pub"
    subprocess.run(["openssl", "genpkey", "-algorithm", "ed25519", "-out", key], check=True)
    subprocess.run(["openssl", "pkey", "-in", key, "-pubout", "-out", pub], check=True)
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=key)
    assert require_valid(fmu, record, trust=pub).passed


# ---- gateway options -------------------------------------------------------------------------


@pytest.mark.parametrize(("rate", "timeout"), [(100, 0.01), (100, 0.02), (1000, 0.0015), (10, 0.1)])
def test_timeout_not_shorter_than_the_period_is_refused(
    capsys, fmu, record, tmp_path, rate, timeout
):
    argv = gateway(fmu, tmp_path, "--record", record, "--rate", rate, "--timeout", timeout)
    assert_refused(capsys, argv, "--timeout", "shorter than the period")


def test_default_timeout_is_shorter_than_the_period_at_any_rate():
    from gateway.gateway_cli import default_timeout

    for rate in (0.01, 1.0, 10.0, 20.0, 100.0, 999.0, 1000.0, 5000.0, 10_000.0):
        assert 0 < default_timeout(rate) < 1.0 / rate, rate
        assert default_timeout(rate) <= 0.05


# ---- mtaps validate: signing, hostile archives ------------------------------------------------


def test_validate_refuses_a_hostile_archive_and_a_bad_key(capsys, fmu, tmp_path, fmu_dir):
    from tests.fmus.hostile import dotdot_member

    bad = dotdot_member(fmu, tmp_path)
    out = tmp_path / "out"
    argv = ["validate", str(bad), "--out", str(out), "--fmus", str(fmu_dir)]
    assert_refused(capsys, argv, "refused", "'..'")
    assert not (out / RECORD_NAME).exists()
    not_a_key = tmp_path / "key.pem"
    not_a_key.write_text("-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n")
    argv = ["validate", str(fmu), "--out", str(out), "--fmus", str(fmu_dir), "--sign-key"]
    assert_refused(capsys, [*argv, str(not_a_key)], "--sign-key", "not a PEM private key")
    assert_refused(capsys, [*argv, str(tmp_path / "none.pem")], "--sign-key", "no signing key")
    assert not (out / RECORD_NAME).exists()


def test_validate_refuses_an_fmu_that_cannot_be_instantiated(capsys, fmu, tmp_path, fmu_dir):
    """A GUID that does not match the binary: one line, exit 2, no record (not 12 FAILs)."""
    from tests.fmus.hostile import guid_mismatch

    bad = guid_mismatch(fmu, tmp_path)
    out = tmp_path / "out"
    argv = ["validate", str(bad), "--out", str(out), "--fmus", str(fmu_dir)]
    assert_refused(capsys, argv, "fmi2Instantiate", "GUID", "nothing validated")
    assert not (out / RECORD_NAME).exists()


def test_validate_signs_the_record_it_writes(capsys, fmu_dir, tmp_path, keys):
    """`mtaps validate --sign-key` writes RECORD.sig over the exact record bytes. (The FMU is
    ShipMotion, not a controller: the interface check fails, nothing is simulated, the record
    says FAIL: signing does not depend on the verdict.)"""
    private, public = keys
    out = tmp_path / "out"
    argv = ["validate", str(fmu_dir / "ShipMotion.fmu"), "--out", str(out)]
    status = main([*argv, "--fmus", str(fmu_dir), "--sign-key", str(private)])
    stdout, err = capsys.readouterr()
    assert status == 1, stdout + err
    record = out / RECORD_NAME
    assert f"signature: {record}.sig" in stdout
    assert verify(record.read_bytes(), record, public)
    assert load_record(record).fmu_sha256 == sha256_file(fmu_dir / "ShipMotion.fmu")
    with pytest.raises(RecordError, match="says FAIL"):
        require_valid(fmu_dir / "ShipMotion.fmu", record, trust=public)


# ---- a file swapped while validate runs ------------------------------------------------------


def test_fmu_swapped_while_validate_runs_gets_no_passing_record(fmu, fmu_dir, tmp_path):
    """The real controller is swapped for the wrong-sign variant right after the first check
    (at validate's first progress line). Every later check still judges the original bytes
    (swing reduced: the wrong-sign variant pumps energy in and fails swing_reduction on this
    rig), the record carries the original bytes' sha256, and the gateway refuses the file
    that is there now."""
    from gateway.validate import validate
    from gateway.validation.rigfile import load_rig
    from tests.integration.test_validate import quick_rig_text
    from tests.variants import WRONG_SIGN, build_controller_variant

    rig_path = tmp_path / "quick_rig.toml"
    rig_path.write_text(quick_rig_text())
    other = build_controller_variant(tmp_path / "variant", WRONG_SIGN)
    original = sha256_file(fmu)
    lines: list[str] = []

    def say(line: str) -> None:
        if not lines:
            tmp = tmp_path / ".swap.fmu"
            shutil.copyfile(other, tmp)
            os.replace(tmp, fmu)
        lines.append(line)

    result = validate(fmu, load_rig(rig_path), tmp_path / "out", fmu_dir, workers=1, say=say)
    record = load_record(tmp_path / "out" / RECORD_NAME)
    assert sha256_file(fmu) == sha256_file(other) != original
    assert record.fmu_sha256 == original == result.record.fmu_sha256
    checks = {c.name: c for c in record.checks}
    assert checks["swing_reduction"].passed, checks["swing_reduction"].detail
    assert checks["interface"].passed and checks["exports"].passed
    with pytest.raises(RecordError, match="does not match the validation record"):
        require_valid(fmu, tmp_path / "out" / RECORD_NAME)
