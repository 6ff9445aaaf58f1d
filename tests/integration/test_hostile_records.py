"""Validation records and their signatures as an attacker with write access to the record
folder, or an operator at the wrong rig, meets them (issue 27): a number that parses to inf
or NaN, an oversized signature, a record validated for another rig. Each is one line naming
the problem, exit 2, no traceback, nothing run or written; and the gateway says which rig
file (and its sha256) the record it accepts was validated against."""

from __future__ import annotations

import hashlib
import shutil
import signal
from pathlib import Path

import pytest

from gateway.record import RECORD_NAME, RecordError, load_record, parse_record
from gateway.signing import keygen, signature_path
from orchestrator.cli import main
from tests.conftest import REPO
from tests.records import write_passing_record

MAP = REPO / "gateway" / "data" / "paper_rig_map.toml"
PAPER_RIG = REPO / "gateway" / "data" / "paper_rig.toml"


@pytest.fixture
def fmu(controller_fmu: Path, tmp_path: Path) -> Path:
    path = tmp_path / "MtapsController.fmu"
    shutil.copyfile(controller_fmu, path)
    return path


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
    argv = ["gateway", "--fmu", fmu, "--map", MAP, "--plc", "127.0.0.1:9", "--log", tmp / "gw.csv"]
    return [*map(str, argv), *timing, *map(str, extra)]


def refused(capsys, argv: list[str], *phrases: str) -> str:
    """Exit 2, one line on stderr naming the cause, no traceback, nothing run."""
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, out + err
    assert err.startswith(f"mtaps {argv[0]}: error: "), err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for phrase in phrases:
        assert phrase in err, err
    return err


def with_number(record: Path, literal: str) -> Path:
    """The record with one check's measured figure written as `literal` (raw JSON text)."""
    text = record.read_text()
    assert text.count('"problems": []') >= 1
    record.write_text(text.replace('"problems": []', f'"problems": [], "x": {literal}', 1))
    return record


@pytest.mark.parametrize("literal", ["1e400", "-1e400", "1E309", "NaN", "-Infinity", "1" * 30])
def test_a_number_that_parses_to_inf_or_nan_is_refused(capsys, fmu, tmp_path, literal):
    """Before: 1e400 parsed to inf and the record was accepted (NaN was refused already)."""
    record = with_number(write_passing_record(fmu, tmp_path / RECORD_NAME), literal)
    with pytest.raises(RecordError) as err:
        load_record(record)
    assert "\n" not in str(err.value) and str(err.value).startswith(f"{record}: malformed")
    refused(capsys, gateway(fmu, tmp_path, "--record", record), "refusing", "malformed")
    assert not (tmp_path / "gw.csv").exists()


def test_the_out_of_range_message_is_bounded():
    digits = "9" * 4000 + "e999999"
    with pytest.raises(RecordError) as err:
        parse_record(('{"x": ' + digits + "}").encode(), "R")
    assert "out of range" in str(err.value) and len(str(err.value)) < 200


def test_an_oversized_signature_names_its_real_limit(capsys, fmu, tmp_path):
    """Before: "record signature larger than 0 MiB" (the 4 KiB limit shifted by 20 bits)."""
    private, public = keygen(tmp_path / "keys")
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, sign_key=private)
    signature_path(record).write_bytes(b"A" * (4 << 10) + b"A\n")
    err = refused(
        capsys,
        gateway(fmu, tmp_path, "--record", record, "--trust", public),
        "record signature larger than 4 KiB, refused unread",
    )
    assert "0 MiB" not in err and not (tmp_path / "gw.csv").exists()


def test_the_gateway_names_the_rig_file_and_its_sha256(capsys, fmu, tmp_path, restore_signals):
    rig = tmp_path / "rig.toml"
    shutil.copyfile(PAPER_RIG, rig)
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, rig=rig)
    digest = hashlib.sha256(rig.read_bytes()).hexdigest()
    status = main(gateway(fmu, tmp_path, "--record", record, duration=0.1))
    out, err = capsys.readouterr()
    assert status == 1 and "never reached the PLC" in err, out + err  # accepted, and it ran
    assert f"validated for rig: {rig.resolve()} sha256 {digest} (present here" in out, out


def test_gateway_rig_refuses_a_record_for_another_rig(capsys, fmu, tmp_path, restore_signals):
    """--rig FILE: the record's rig_sha256 must be FILE's (before: no such option, a record
    for any rig was run)."""
    rig = tmp_path / "rig.toml"
    shutil.copyfile(PAPER_RIG, rig)
    record = write_passing_record(fmu, tmp_path / RECORD_NAME, rig=rig)
    other = tmp_path / "other_rig.toml"
    other.write_bytes(PAPER_RIG.read_bytes() + b"\n# another rig\n")
    refused(
        capsys,
        gateway(fmu, tmp_path, "--record", record, "--rig", other),
        "validated for another rig",
        str(other),
    )
    refused(capsys, gateway(fmu, tmp_path, "--record", record, "--rig", tmp_path / "no.toml"),
            "no rig file")  # fmt: skip
    assert not (tmp_path / "gw.csv").exists()
    copy = tmp_path / "elsewhere" / "same.toml"  # the same bytes elsewhere: the same rig
    copy.parent.mkdir()
    shutil.copyfile(rig, copy)
    status = main(gateway(fmu, tmp_path, "--record", record, "--rig", copy, duration=0.1))
    out, err = capsys.readouterr()
    assert status == 1 and "never reached the PLC" in err, out + err
    assert f"(the --rig {copy} given, same bytes)" in out
