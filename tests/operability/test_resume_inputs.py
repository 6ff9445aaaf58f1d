"""Resuming an operability study reuses a finished run only if it was made with today's
inputs: the FMUs it loads (sha256), the files its scenario names, the simulation code. A
record made with other ones is run again, and one line says how many and why.

A tiny study (one controller, one sea state, two seeds, 20 s rig runs) on a copy of the
built FMUs, which the tests change the way a rebuild from other sources does (one more
member in the archive: other bytes, the same model)."""

from __future__ import annotations

import argparse
import json
import shutil
import zipfile
from pathlib import Path

import pytest

from orchestrator.errors import EXIT_OK
from orchestrator.operability import spec as ops
from orchestrator.operability import study as op
from tests.operability.test_operability import BASE, CRITERIA, SPEC

TINY = (
    SPEC.replace('controllers = ["off", "tension_law"]', 'controllers = ["tension_law"]')
    .replace("hs_m = [1.5, 3.0]", "hs_m = [1.5]")
    .replace("tp_s = [8.0, 10.0]", "tp_s = [8.0]")
    .format(criteria=CRITERIA)
)


def _write(folder: Path, spec_text: str = TINY) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    (folder / "tiny.toml").write_text(spec_text)
    return folder / "tiny.toml"


def _copy_fmus(src: Path, dst: Path) -> Path:
    dst.mkdir(parents=True)
    for fmu in src.glob("*.fmu"):
        shutil.copy2(fmu, dst / fmu.name)
    return dst


def _rebuilt(fmu: Path, note: str) -> None:
    """The FMU as a rebuild from other sources leaves it: other bytes, still a loadable FMU."""
    with zipfile.ZipFile(fmu, "a") as z:
        z.writestr(f"documentation/{note}.txt", note)


def _study(spec: ops.Spec, out: Path, fmus: Path, lines: list[str]) -> op.StudyResult:
    options = op.StudyOptions(workers=1, show_progress=False, log=lines.append)
    return op.run_study(spec, out, fmus, options)


def _records(out: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}


@pytest.fixture(scope="module")
def first(tmp_path_factory, fmu_dir):
    """The study run once on a copy of the FMUs: (spec, result, out, the copy)."""
    folder = tmp_path_factory.mktemp("resume")
    fmus = _copy_fmus(Path(fmu_dir), folder / "fmus")
    spec = ops.load_spec(_write(folder))
    lines: list[str] = []
    result = _study(spec, folder / "out", fmus, lines)
    assert (result.executed, result.skipped, lines) == (2, 0, [])
    assert not result.failed and result.stale == {} and result.rerun_stale == 0
    return spec, result, folder / "out", fmus


def test_each_record_names_its_inputs(first):
    _, _, out, fmus = first
    for key, record in _records(out).items():
        inputs = record["inputs"]
        assert inputs["fmus"]["ship"] == _sha256(fmus / "ShipMotion.fmu"), key
        assert inputs["fmus"]["controller"] == _sha256(fmus / "MtapsController.fmu"), key
        assert inputs["code"] == op.code_digest() and len(inputs["code"]) == 64
        assert inputs["files"] == {"raos": None}  # the base names no raos.csv


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_same_inputs_reuse_the_records(first, tmp_path):
    """Another folder holding the same FMU bytes is the same inputs: nothing runs again."""
    spec, result, out, fmus = first
    same = _copy_fmus(fmus, tmp_path / "same_bytes")
    lines: list[str] = []
    again = _study(spec, out, same, lines)
    assert (again.executed, again.skipped, again.rerun_stale, lines) == (0, 2, 0, [])
    assert [r["mpm_deg.theta1"] for r in again.runs] == [r["mpm_deg.theta1"] for r in result.runs]


def test_a_rebuilt_fmu_reruns_the_runs_made_with_the_old_one(first, tmp_path):
    """A ShipMotion.fmu with other bytes reruns both runs; a record written before records
    named their inputs counts as made with other ones; the line says how many and why; the
    new records name the new FMU and the next resume reuses them."""
    spec, _, out, fmus = first
    work = tmp_path / "out"
    shutil.copytree(out / "runs", work / "runs")
    keys = sorted(_records(work))
    old = work / "runs" / f"{keys[0]}.json"
    record = json.loads(old.read_text())
    del record["inputs"]  # as the records of an earlier mtaps
    old.write_text(json.dumps(record))
    changed = _copy_fmus(fmus, tmp_path / "rebuilt")
    _rebuilt(changed / "ShipMotion.fmu", "rebuilt")
    lines: list[str] = []
    result = _study(spec, work, changed, lines)
    assert (result.executed, result.skipped, result.rerun_stale) == (2, 0, 2)
    assert not result.failed
    assert result.stale == {"no inputs recorded": 1, "ship FMU": 1}
    assert lines == [
        "operability: 2 of 2 finished runs run again: their records were made with other "
        "inputs (no inputs recorded: 1, ship FMU: 1)"
    ]
    for record in _records(work).values():
        assert record["inputs"]["fmus"]["ship"] == _sha256(changed / "ShipMotion.fmu")
    lines.clear()
    again = _study(spec, work, changed, lines)
    assert (again.executed, again.skipped, again.rerun_stale, lines) == (0, 2, 0, [])


def test_rerun_flag_runs_everything_without_the_stale_line(first, tmp_path):
    spec, _, out, fmus = first
    changed = _copy_fmus(fmus, tmp_path / "rebuilt")
    _rebuilt(changed / "MtapsController.fmu", "rerun")
    work = tmp_path / "out"
    shutil.copytree(out / "runs", work / "runs")
    lines: list[str] = []
    options = op.StudyOptions(workers=1, show_progress=False, rerun=True, log=lines.append)
    result = op.run_study(spec, work, changed, options)
    assert (result.executed, result.rerun_stale, lines) == (2, 0, [])


def _cli(argv: list[str]) -> int:
    from orchestrator.operability.cli import add_parser

    parser = argparse.ArgumentParser(prog="mtaps")
    add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_says_how_many_finished_runs_run_again_and_why(first, tmp_path, capsys):
    spec, _, out, fmus = first
    changed = _copy_fmus(fmus, tmp_path / "rebuilt")
    _rebuilt(changed / "MtapsController.fmu", "cli")
    work = tmp_path / "out"
    shutil.copytree(out / "runs", work / "runs")
    code = _cli(["operability", str(spec.path), "--out", str(work), "--fmus", str(changed),
                 "--workers", "1"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == EXIT_OK
    stale = [ln for ln in captured.err.splitlines() if ln.startswith("operability:")]
    assert stale == [
        "operability: 2 of 2 finished runs run again: their records were made with other "
        "inputs (controller FMU: 2)"
    ]
    assert "2 of 2 runs completed (2 run now, 0 finished before)" in captured.out


# ---- the inputs themselves (no runs) -------------------------------------------------------


def test_changed_inputs_names_each_input_that_differs():
    today = {"fmus": {"ship": "a", "controller": "b"}, "files": {"raos": None}, "code": "c"}
    assert op.changed_inputs(today, today) == []
    assert op.changed_inputs(None, today) == ["no inputs recorded"]
    assert op.changed_inputs("junk", today) == ["no inputs recorded"]
    other = {**today, "fmus": {"ship": "a", "controller": "x"}, "code": "y"}
    assert op.changed_inputs(other, today) == ["controller FMU", "code"]
    assert op.changed_inputs({**today, "fmus": "junk"}, today) == ["ship FMU", "controller FMU"]
    raos = {**today, "files": {"raos": "r"}}
    assert op.changed_inputs(raos, today) == ["scenario files"]


def test_the_raos_file_a_run_names_is_an_input(tmp_path, fmu_dir):
    """A raos.csv named by the spec: its content is in the inputs (the path is in the key)."""
    raos = tmp_path / "raos.csv"
    raos.write_text("# first\n")
    text = TINY.replace('spectrum = "jonswap"', f'spectrum = "jonswap"\nraos = "{raos}"')
    spec = ops.load_spec(_write(tmp_path / "spec", text))
    run = op.plan(spec)[0]
    raw = op.scenario_for(spec, run)
    before = op.run_inputs(spec, raw, fmu_dir)
    assert before["files"]["raos"] == _sha256(raos)
    raos.write_text("# second\n")
    after = op.run_inputs(spec, raw, fmu_dir)
    assert op.changed_inputs(before, after) == ["scenario files"]
    assert op.run_key(spec, run, raw) == op.run_key(spec, run, op.scenario_for(spec, run))


def test_a_missing_fmu_gives_no_digest_and_the_run_says_why(tmp_path, fmu_dir):
    spec = ops.load_spec(_write(tmp_path / "spec"))
    raw = op.scenario_for(spec, op.plan(spec)[0])
    inputs = op.run_inputs(spec, raw, tmp_path / "no_fmus_here")
    assert inputs["fmus"] == {"ship": None, "controller": None}


def test_the_code_digest_sees_a_changed_source(monkeypatch, tmp_path):
    """code_digest hashes every source of the simulation packages: a package with one byte
    more in one file hashes otherwise."""
    pkg = tmp_path / "fake_sim_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "model.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(op, "SIMULATION_PACKAGES", ("fake_sim_pkg",))
    op.code_digest.cache_clear()
    try:
        one = op.code_digest()
        (pkg / "model.py").write_text("X = 1 \n")
        op.code_digest.cache_clear()
        assert op.code_digest() != one
    finally:
        op.code_digest.cache_clear()
